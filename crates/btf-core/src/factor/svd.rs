//! A randomised truncated SVD (Halko, Martinsson & Tropp 2011) of a matrix that is never held in
//! memory: the matrix is a row of column blocks that are loaded one at a time (for a BTF, one
//! light slice each), and every step touches it only through block products, one pass over the
//! blocks per product. A loaded block is read a panel of rows at a time, so it is never held as
//! floats: memory is a few `rows x (rank + oversample)` panels, the blocks loaded together (one
//! per thread, at most 256 M values in all: four 512 x 512 light slices, 256 MB as 8-bit) and a
//! panel per thread. The sums run in a fixed order, so the result does not depend on the thread
//! count either.

use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;
use std::ops::Range;

/// A matrix given as column blocks, loaded on demand and read by rows.
pub trait ColumnBlocks: Sync {
    /// The error loading a block can give.
    type Error: Send;
    /// A loaded block (for a BTF, a light slice as stored: 8-bit texels stay 8-bit).
    type Block: Send + Sync;
    /// Rows of the matrix (and of every block).
    fn rows(&self) -> usize;
    /// Columns of each block, in order.
    fn block_columns(&self) -> &[usize];
    /// Block `index`.
    ///
    /// # Errors
    ///
    /// [`ColumnBlocks::Error`] when block `index` cannot be loaded (for a BTF, when its light
    /// slice cannot be read or made).
    fn load(&self, index: usize) -> Result<Self::Block, Self::Error>;
    /// Rows `rows` of `block` into `panel` (`rows.len()` x the block's columns), as floats.
    fn read_rows(&self, block: &Self::Block, rows: Range<usize>, panel: &mut DMatrix<f32>);
}

/// Parameters of [`randomized_svd`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SvdOptions {
    /// Singular triplets kept.
    pub rank: usize,
    /// Extra random directions sampled beyond `rank` (Halko et al. suggest 5 to 10).
    pub oversample: usize,
    /// Power iterations: each sharpens the spectrum at the cost of two more passes.
    pub power_iterations: usize,
    /// Seed of the random test matrix.
    pub seed: u64,
}

impl Default for SvdOptions {
    fn default() -> Self {
        SvdOptions {
            rank: 16,
            oversample: 8,
            power_iterations: 1,
            seed: 0x5eed,
        }
    }
}

/// `matrix ≈ left * right`: `left` has orthonormal columns scaled by nothing, `right` carries the
/// singular values (row `k` is `σ_k v_kᵀ`).
#[derive(Clone, Debug)]
pub struct TruncatedSvd {
    /// `rows x rank`, orthonormal columns.
    pub left: DMatrix<f32>,
    /// `rank x columns`.
    pub right: DMatrix<f32>,
    /// The singular values, descending.
    pub singular_values: Vec<f64>,
}

/// A ±1 entry of the random test matrix (Rademacher; as good as Gaussian for range finding).
fn rademacher(column: usize, j: usize, seed: u64) -> f32 {
    let mut h = seed ^ (column as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (j as u64) << 40;
    h ^= h >> 30;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^= h >> 31;
    if h & 1 == 0 { 1.0 } else { -1.0 }
}

/// An orthonormal basis of the columns of `m` (thin Householder QR).
fn orthonormalize(m: DMatrix<f32>) -> DMatrix<f32> {
    if m.is_empty() { m } else { m.qr().q() }
}

fn offsets(src: &impl ColumnBlocks) -> Vec<usize> {
    let mut acc = 0;
    let mut out = Vec::with_capacity(src.block_columns().len() + 1);
    out.push(0);
    for c in src.block_columns() {
        acc += c;
        out.push(acc);
    }
    out
}

/// The first row of each group of consecutive rows, and the end.
fn group_starts(groups: &[usize]) -> Vec<usize> {
    let mut starts = vec![0];
    for g in groups {
        starts.push(starts.last().unwrap_or(&0) + g);
    }
    starts
}

/// Rows of a block read, converted and multiplied at a time: at 81 columns a panel is 4 MB of
/// floats, where a 512 x 512 light slice whole would be 255 MB.
const PANEL_ROWS: usize = 3 * 4096;

/// The row panels of a matrix of `rows` rows.
fn panels(rows: usize) -> Vec<Range<usize>> {
    (0..rows)
        .step_by(PANEL_ROWS)
        .map(|first| first..(first + PANEL_ROWS).min(rows))
        .collect()
}

/// The groups `panel` meets, with the rows of each inside it (`starts` from [`group_starts`]).
fn pieces(starts: &[usize], panel: &Range<usize>) -> impl Iterator<Item = (usize, Range<usize>)> {
    starts.windows(2).enumerate().filter_map(move |(g, w)| {
        let rows = w[0].max(panel.start)..w[1].min(panel.end);
        (!rows.is_empty()).then_some((g, rows))
    })
}

/// Values (block rows x columns) loaded at once, at most, but never fewer than one block: at
/// 512 x 512 a light slice is 64 M values, so at most four load together whatever the thread
/// count, while small slices load one per thread.
const VALUES_LOADED_AT_ONCE: usize = 256 << 20;

/// `f(b, block)` for every block in order: blocks load in parallel, a few at a time (loading is
/// mostly one thread's work per block: decoding files, or generating the slice), then `f` runs
/// on each in turn (its own work is parallel over row panels).
fn for_each_block<S: ColumnBlocks>(
    src: &S,
    mut f: impl FnMut(usize, &S::Block),
) -> Result<(), S::Error> {
    let columns = src.block_columns();
    let values = src.rows() * columns.iter().copied().max().unwrap_or(1);
    let at_once = (VALUES_LOADED_AT_ONCE / values.max(1)).clamp(1, rayon::current_num_threads());
    for first in (0..columns.len()).step_by(at_once) {
        let batch = first..(first + at_once).min(columns.len());
        let blocks = batch
            .clone()
            .into_par_iter()
            .map(|b| src.load(b))
            .collect::<Result<Vec<_>, _>>()?;
        for (b, block) in batch.zip(&blocks) {
            f(b, block);
        }
    }
    Ok(())
}

/// Rows `rows` of `block` read into `panel`, resized to fit.
fn read_panel<S: ColumnBlocks>(
    src: &S,
    block: &S::Block,
    rows: Range<usize>,
    columns: usize,
    panel: &mut DMatrix<f32>,
) {
    if panel.shape() != (rows.len(), columns) {
        *panel = DMatrix::zeros(rows.len(), columns);
    }
    src.read_rows(block, rows, panel);
}

/// Per row group `g`: `Σ_b X_b[rows of g] · right[g][columns of block b]`: one pass.
fn times<S: ColumnBlocks>(
    src: &S,
    right: &[DMatrix<f32>],
    offsets: &[usize],
    starts: &[usize],
    on_block: &(dyn Fn() + Sync),
) -> Result<Vec<DMatrix<f32>>, S::Error> {
    let panels = panels(src.rows());
    // Each panel's rows of each group's product: panels own disjoint rows, so threads add into
    // them without sharing.
    let mut sums: Vec<Vec<DMatrix<f32>>> = panels
        .iter()
        .map(|panel| {
            pieces(starts, panel)
                .map(|(g, rows)| DMatrix::zeros(rows.len(), right[g].ncols()))
                .collect()
        })
        .collect();
    for_each_block(src, |b, block| {
        let columns = offsets[b + 1] - offsets[b];
        sums.par_iter_mut().zip(&panels).for_each_init(
            || DMatrix::zeros(0, 0),
            |values, (sums, panel)| {
                read_panel(src, block, panel.clone(), columns, values);
                for ((g, rows), sum) in pieces(starts, panel).zip(sums) {
                    let x = values.rows(rows.start - panel.start, rows.len());
                    sum.gemm(1.0, &x, &right[g].rows(offsets[b], columns), 1.0);
                }
            },
        );
        on_block();
    })?;
    let mut out: Vec<DMatrix<f32>> = right
        .iter()
        .enumerate()
        .map(|(g, r)| DMatrix::zeros(starts[g + 1] - starts[g], r.ncols()))
        .collect();
    for (panel, sums) in panels.iter().zip(sums) {
        for ((g, rows), sum) in pieces(starts, panel).zip(sums) {
            out[g]
                .rows_mut(rows.start - starts[g], rows.len())
                .copy_from(&sum);
        }
    }
    Ok(out)
}

/// Per row group `g`: `X[rows of g]ᵀ · left[g]`, block by block: one pass.
fn transpose_times<S: ColumnBlocks>(
    src: &S,
    left: &[DMatrix<f32>],
    offsets: &[usize],
    starts: &[usize],
    on_block: &(dyn Fn() + Sync),
) -> Result<Vec<DMatrix<f32>>, S::Error> {
    let panels = panels(src.rows());
    let columns = *offsets.last().unwrap_or(&0);
    let mut out: Vec<DMatrix<f32>> = left
        .iter()
        .map(|l| DMatrix::zeros(columns, l.ncols()))
        .collect();
    for_each_block(src, |b, block| {
        let block_columns = offsets[b + 1] - offsets[b];
        // Each panel's share of each group's product, summed below in panel order.
        let shares: Vec<Vec<(usize, DMatrix<f32>)>> = panels
            .par_iter()
            .map_init(
                || DMatrix::zeros(0, 0),
                |values, panel| {
                    read_panel(src, block, panel.clone(), block_columns, values);
                    pieces(starts, panel)
                        .map(|(g, rows)| {
                            let x = values.rows(rows.start - panel.start, rows.len());
                            let l = left[g].rows(rows.start - starts[g], rows.len());
                            (g, x.transpose() * l)
                        })
                        .collect()
                },
            )
            .collect();
        for (g, share) in shares.into_iter().flatten() {
            let mut part = out[g].rows_mut(offsets[b], block_columns);
            part += share;
        }
        on_block();
    })?;
    Ok(out)
}

/// Passes over the blocks [`randomized_svd`] makes with these options.
pub fn passes(options: &SvdOptions) -> usize {
    2 + 2 * options.power_iterations
}

/// The rank-`options.rank` truncated SVD of the matrix `src`. `on_block` is called after each
/// block product (there are [`passes`] x blocks of them).
///
/// # Errors
///
/// The first error [`ColumnBlocks::load`] returns for a block of `src`.
pub fn randomized_svd<S: ColumnBlocks>(
    src: &S,
    options: &SvdOptions,
    on_block: &(dyn Fn() + Sync),
) -> Result<TruncatedSvd, S::Error> {
    let mut one = randomized_svd_grouped(src, &[src.rows()], options, on_block)?;
    Ok(one.remove(0))
}

/// The rank-`options.rank` truncated SVD of each group of consecutive rows of `src`
/// (`groups[g]` rows each, summing to `src.rows()`), in the same [`passes`] over the blocks as
/// one SVD: the local factorisations of clustered terms. A group with fewer rows or columns
/// than the rank has fewer triplets (as many as it has rows; none when empty).
///
/// # Panics
/// When `groups` does not sum to `src.rows()`.
///
/// # Errors
///
/// The first error [`ColumnBlocks::load`] returns for a block of `src`.
pub fn randomized_svd_grouped<S: ColumnBlocks>(
    src: &S,
    groups: &[usize],
    options: &SvdOptions,
    on_block: &(dyn Fn() + Sync),
) -> Result<Vec<TruncatedSvd>, S::Error> {
    // On one of the pool's threads from the start: called from outside the pool (the viewer's
    // background thread), each block's parallel step would otherwise queue behind whatever else
    // the pool is running, hundreds of times a factorisation.
    rayon::scope(|_| grouped_on_the_pool(src, groups, options, on_block))
}

fn grouped_on_the_pool<S: ColumnBlocks>(
    src: &S,
    groups: &[usize],
    options: &SvdOptions,
    on_block: &(dyn Fn() + Sync),
) -> Result<Vec<TruncatedSvd>, S::Error> {
    let offsets = offsets(src);
    let starts = group_starts(groups);
    assert_eq!(
        starts.last(),
        Some(&src.rows()),
        "row groups must cover the matrix's rows"
    );
    let columns = *offsets.last().unwrap_or(&0);
    let width = |rows: usize| (options.rank + options.oversample).min(columns).min(rows);
    let omega: Vec<DMatrix<f32>> = groups
        .iter()
        .map(|&rows| {
            DMatrix::<f32>::from_fn(columns, width(rows), |c, j| rademacher(c, j, options.seed))
        })
        .collect();
    let orthonormal = |m: Vec<DMatrix<f32>>| m.into_iter().map(orthonormalize).collect::<Vec<_>>();
    let mut q = orthonormal(times(src, &omega, &offsets, &starts, on_block)?);
    for _ in 0..options.power_iterations {
        let z = orthonormal(transpose_times(src, &q, &offsets, &starts, on_block)?);
        q = orthonormal(times(src, &z, &offsets, &starts, on_block)?);
    }
    // Bᵀ = Xᵀ Q (columns x width); B Bᵀ = W Λ Wᵀ gives X ≈ (Q W)(Wᵀ B).
    let bts = transpose_times(src, &q, &offsets, &starts, on_block)?;
    Ok(q.into_iter()
        .zip(bts)
        .map(|(q, bt)| {
            let width = q.ncols();
            if width == 0 {
                return TruncatedSvd {
                    left: DMatrix::zeros(q.nrows(), 0),
                    right: DMatrix::zeros(0, columns),
                    singular_values: Vec::new(),
                };
            }
            let bt = bt.cast::<f64>();
            let gram = bt.transpose() * &bt;
            let eigen = SymmetricEigen::new(gram);
            let mut order: Vec<usize> = (0..width).collect();
            order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
            let rank = options.rank.min(width);
            let w = DMatrix::<f64>::from_fn(width, rank, |i, k| eigen.eigenvectors[(i, order[k])]);
            TruncatedSvd {
                left: (q.cast::<f64>() * &w).cast::<f32>(),
                right: (bt * &w).transpose().cast::<f32>(),
                singular_values: order[..rank]
                    .iter()
                    .map(|&i| eigen.eigenvalues[i].max(0.0).sqrt())
                    .collect(),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    struct InMemory {
        matrix: DMatrix<f32>,
        blocks: Vec<usize>,
    }

    impl ColumnBlocks for InMemory {
        type Error = Infallible;
        fn rows(&self) -> usize {
            self.matrix.nrows()
        }
        fn block_columns(&self) -> &[usize] {
            &self.blocks
        }
        type Block = DMatrix<f32>;
        fn load(&self, index: usize) -> Result<DMatrix<f32>, Infallible> {
            let start: usize = self.blocks[..index].iter().sum();
            Ok(self.matrix.columns(start, self.blocks[index]).into_owned())
        }
        fn read_rows(&self, block: &DMatrix<f32>, rows: Range<usize>, panel: &mut DMatrix<f32>) {
            panel.copy_from(&block.rows(rows.start, rows.len()));
        }
    }

    fn pseudo_random(rows: usize, cols: usize, seed: u64) -> DMatrix<f32> {
        DMatrix::from_fn(rows, cols, |i, j| {
            let h =
                (i as u64 * 7919 + j as u64 * 104_729 + seed).wrapping_mul(0x2545_f491_4f6c_dd1d);
            ((h >> 40) as f32 / (1u64 << 24) as f32) - 0.5
        })
    }

    #[test]
    fn an_exactly_low_rank_matrix_is_recovered() {
        let a = pseudo_random(300, 5, 1);
        let b = pseudo_random(5, 90, 2);
        let src = InMemory {
            matrix: &a * &b,
            blocks: vec![30, 30, 30],
        };
        let svd = randomized_svd(
            &src,
            &SvdOptions {
                rank: 5,
                ..SvdOptions::default()
            },
            &|| {},
        )
        .unwrap();
        let err = (&svd.left * &svd.right - &src.matrix).norm() / src.matrix.norm();
        assert!(err < 1e-5, "relative error {err}");
        let gram = svd.left.transpose() * &svd.left;
        assert!((gram - DMatrix::identity(5, 5)).amax() < 1e-4);
    }

    /// Two groups of rows, each exactly rank 3 in its own basis: grouped at rank 3 each is
    /// recovered, while one SVD of the whole at rank 3 cannot be (the whole is rank 6).
    #[test]
    fn each_group_of_rows_gets_its_own_basis() {
        let top = pseudo_random(120, 3, 5) * pseudo_random(3, 60, 6);
        let bottom = pseudo_random(80, 3, 7) * pseudo_random(60, 3, 8).transpose();
        let mut matrix = DMatrix::<f32>::zeros(200, 60);
        matrix.rows_mut(0, 120).copy_from(&top);
        matrix.rows_mut(120, 80).copy_from(&bottom);
        let src = InMemory {
            matrix,
            blocks: vec![20, 20, 20],
        };
        let options = SvdOptions {
            rank: 3,
            ..SvdOptions::default()
        };
        let grouped = randomized_svd_grouped(&src, &[120, 80, 0], &options, &|| {}).unwrap();
        assert_eq!(grouped.len(), 3);
        for (g, (start, rows)) in [(0, 120), (120, 80)].into_iter().enumerate() {
            let want = src.matrix.rows(start, rows);
            let got = &grouped[g].left * &grouped[g].right;
            let err = (got - want).norm() / want.norm();
            assert!(err < 1e-4, "group {g}: relative error {err}");
        }
        assert_eq!(grouped[2].left.shape(), (0, 0));
        let whole = randomized_svd(&src, &options, &|| {}).unwrap();
        let err = (&whole.left * &whole.right - &src.matrix).norm() / src.matrix.norm();
        assert!(
            err > 0.01,
            "one basis of rank 3 fits a rank-6 matrix: {err}"
        );
    }

    /// Groups whose rows cross the panels a block is read in (and a panel shorter than the
    /// rest at the end) give what they give read whole: each is recovered exactly, and the same
    /// factors come out on one thread as on several.
    #[test]
    fn groups_across_row_panels_are_recovered_on_any_thread_count() {
        let (top, bottom) = (PANEL_ROWS + 700, PANEL_ROWS + 11);
        let mut matrix = DMatrix::<f32>::zeros(top + bottom, 24);
        matrix
            .rows_mut(0, top)
            .copy_from(&(pseudo_random(top, 2, 11) * pseudo_random(2, 24, 12)));
        matrix
            .rows_mut(top, bottom)
            .copy_from(&(pseudo_random(bottom, 2, 13) * pseudo_random(2, 24, 14)));
        assert_eq!(panels(matrix.nrows()).len(), 3);
        let src = InMemory {
            matrix,
            blocks: vec![8, 8, 8],
        };
        let options = SvdOptions {
            rank: 2,
            ..SvdOptions::default()
        };
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| randomized_svd_grouped(&src, &[top, bottom], &options, &|| {}))
                .unwrap()
        };
        let grouped = run(3);
        for (g, (start, rows)) in [(0, top), (top, bottom)].into_iter().enumerate() {
            let want = src.matrix.rows(start, rows);
            let err = (&grouped[g].left * &grouped[g].right - want).norm() / want.norm();
            assert!(err < 1e-4, "group {g}: relative error {err}");
        }
        for (one, several) in run(1).iter().zip(&grouped) {
            assert_eq!(one.left, several.left);
            assert_eq!(one.right, several.right);
        }
    }

    #[test]
    fn singular_values_match_a_dense_svd() {
        // A decaying spectrum, as a BTF has.
        let u = pseudo_random(200, 40, 3).qr().q();
        let v = pseudo_random(120, 40, 4).qr().q();
        let s = DMatrix::from_diagonal(&nalgebra::DVector::from_fn(40, |i, _| {
            0.7f32.powi(i as i32)
        }));
        let matrix = &u * s * v.transpose();
        let dense = matrix
            .clone()
            .cast::<f64>()
            .svd(false, false)
            .singular_values;
        let mut dense: Vec<f64> = dense.iter().copied().collect();
        dense.sort_by(|a, b| b.total_cmp(a));
        let src = InMemory {
            matrix,
            blocks: vec![40, 40, 40],
        };
        let svd = randomized_svd(
            &src,
            &SvdOptions {
                rank: 8,
                power_iterations: 2,
                ..SvdOptions::default()
            },
            &|| {},
        )
        .unwrap();
        for (k, (got, want)) in svd.singular_values.iter().zip(&dense).enumerate() {
            assert!(
                (got - want).abs() < 1e-3 * want.max(1e-3),
                "σ{k}: {got} vs {want}"
            );
        }
        // The rank-8 error is the first dropped singular value (Eckart–Young), up to a little.
        let err = (&svd.left * &svd.right - &src.matrix).cast::<f64>();
        let spectral_bound = dense[8..].iter().map(|s| s * s).sum::<f64>().sqrt();
        assert!(
            err.norm() < 1.05 * spectral_bound,
            "{} vs {spectral_bound}",
            err.norm()
        );
    }
}
