//! A randomised truncated SVD (Halko, Martinsson & Tropp 2011) of a matrix that is never held in
//! memory: the matrix is a row of column blocks that are loaded one at a time (for a BTF, one
//! light slice each), and every step touches it only through block products, one pass over the
//! blocks per product. Memory is a few `rows x (rank + oversample)` panels plus the blocks being
//! multiplied.

use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;

/// A matrix given as column blocks, loaded on demand.
pub trait ColumnBlocks: Sync {
    /// The error loading a block can give.
    type Error: Send;
    /// Rows of the matrix (and of every block).
    fn rows(&self) -> usize;
    /// Columns of each block, in order.
    fn block_columns(&self) -> &[usize];
    /// Block `index` as a `rows x block_columns()[index]` matrix.
    ///
    /// # Errors
    ///
    /// [`ColumnBlocks::Error`] when block `index` cannot be loaded (for a BTF, when its light
    /// slice cannot be read or made).
    fn load(&self, index: usize) -> Result<DMatrix<f32>, Self::Error>;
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

/// Per row group `g`: `Σ_b X_b[rows of g] · right[g][columns of block b]`: one pass.
fn times<S: ColumnBlocks>(
    src: &S,
    right: &[DMatrix<f32>],
    offsets: &[usize],
    starts: &[usize],
    on_block: &(dyn Fn() + Sync),
) -> Result<Vec<DMatrix<f32>>, S::Error> {
    let zeros = || {
        right
            .iter()
            .enumerate()
            .map(|(g, r)| DMatrix::<f32>::zeros(starts[g + 1] - starts[g], r.ncols()))
            .collect::<Vec<_>>()
    };
    (0..src.block_columns().len())
        .into_par_iter()
        .try_fold(zeros, |mut acc, b| {
            let block = src.load(b)?;
            for (g, (acc, right)) in acc.iter_mut().zip(right).enumerate() {
                let rows = block.rows(starts[g], starts[g + 1] - starts[g]);
                let part = right.rows(offsets[b], offsets[b + 1] - offsets[b]);
                acc.gemm(1.0, &rows, &part, 1.0);
            }
            on_block();
            Ok(acc)
        })
        .try_reduce(zeros, |a, b| {
            Ok(a.into_iter().zip(b).map(|(a, b)| a + b).collect())
        })
}

/// Per row group `g`: `X[rows of g]ᵀ · left[g]`, block by block: one pass.
fn transpose_times<S: ColumnBlocks>(
    src: &S,
    left: &[DMatrix<f32>],
    offsets: &[usize],
    starts: &[usize],
    on_block: &(dyn Fn() + Sync),
) -> Result<Vec<DMatrix<f32>>, S::Error> {
    let parts: Vec<Vec<DMatrix<f32>>> = (0..src.block_columns().len())
        .into_par_iter()
        .map(|b| {
            let block = src.load(b)?;
            on_block();
            Ok(left
                .iter()
                .enumerate()
                .map(|(g, l)| block.rows(starts[g], starts[g + 1] - starts[g]).transpose() * l)
                .collect())
        })
        .collect::<Result<_, _>>()?;
    let columns = *offsets.last().unwrap_or(&0);
    Ok(left
        .iter()
        .enumerate()
        .map(|(g, l)| {
            let mut out = DMatrix::<f32>::zeros(columns, l.ncols());
            for (b, part) in parts.iter().enumerate() {
                out.rows_mut(offsets[b], part[g].nrows())
                    .copy_from(&part[g]);
            }
            out
        })
        .collect())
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
        fn load(&self, index: usize) -> Result<DMatrix<f32>, Infallible> {
            let start: usize = self.blocks[..index].iter().sum();
            Ok(self.matrix.columns(start, self.blocks[index]).into_owned())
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
