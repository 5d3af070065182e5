//! Factorising a material ([`compress`]): the randomised SVD of [`super::svd`] over its light
//! slices, in a [`FactorSpace`], and the PSNR of the result against the source. Needs the
//! `compress` feature.

use super::svd::{self, SvdOptions};
use super::{ChannelTerms, ColorModel, FactorSpace, FactorisedBtf, MAX_CLUSTERS, MAX_RANK, Terms};
use crate::error::BtfError;
use crate::layout::Layout;
use crate::material::SliceSource;
use crate::tonemap::srgb_encode;
use half::f16;
use nalgebra::DMatrix;

/// What [`compress`] does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CompressOptions {
    /// Terms kept.
    pub rank: u32,
    /// The space to approximate; `None` picks [`FactorSpace::for_encoding`].
    pub space: Option<FactorSpace>,
    /// Randomised SVD parameters other than the rank.
    pub oversample: u32,
    /// Power iterations (each costs two more passes over the slices).
    pub power_iterations: u32,
    /// Clusters of texels with their own `rank` terms (local PCA); 1 is one global basis.
    pub clusters: u32,
}

impl Default for CompressOptions {
    fn default() -> Self {
        CompressOptions {
            rank: 16,
            space: None,
            oversample: 8,
            power_iterations: 1,
            clusters: 1,
        }
    }
}

impl CompressOptions {
    /// Passes over every light slice [`compress`] makes: one per SVD product, twice that for
    /// clustered terms (the global SVD the texels are clustered by, then the clusters' own).
    pub fn svd_passes(&self) -> usize {
        svd::passes(&self.svd(0)) * if self.clusters > 1 { 2 } else { 1 }
    }

    fn svd(&self, seed: u64) -> SvdOptions {
        SvdOptions {
            rank: self.rank as usize,
            oversample: self.oversample as usize,
            power_iterations: self.power_iterations as usize,
            seed,
        }
    }
}

/// What the BTF matrix's entries are.
#[derive(Clone, Copy)]
enum Entries {
    /// Every colour channel in a factor space: one row per (pixel, channel).
    Space(FactorSpace),
    /// One channel of a colour model: one row per pixel.
    Channel(ColorModel, usize),
}

/// The light slices of a source as the column blocks of the BTF matrix (one column per view).
struct SliceColumns<'a> {
    source: &'a (dyn SliceSource + Sync),
    entries: Entries,
    rows: usize,
    blocks: Vec<usize>,
    /// The slice's row (texel x channel) of each matrix row, when they are reordered (texels
    /// grouped by cluster).
    order: Option<Vec<usize>>,
}

impl svd::ColumnBlocks for SliceColumns<'_> {
    type Error = BtfError;
    fn rows(&self) -> usize {
        self.rows
    }
    fn block_columns(&self) -> &[usize] {
        &self.blocks
    }
    fn load(&self, index: usize) -> Result<DMatrix<f32>, BtfError> {
        let slice = self.source.load_slice(index as u32)?;
        let data = slice.data();
        // The slice is `[view][row][column][rgb]`: column-major with one column per view. A
        // non-finite value (an HDR file may hold one) is 0: one NaN would make every factor NaN,
        // and the eigensolver never converge.
        Ok(DMatrix::from_fn(self.rows, self.blocks[index], |i, v| {
            let i = self.order.as_ref().map_or(i, |order| order[i]);
            let value = match self.entries {
                Entries::Space(space) => space.encode(data.linear(v * self.rows + i)),
                Entries::Channel(model, channel) => {
                    let o = (v * self.rows + i) * 3;
                    let rgb = [data.linear(o), data.linear(o + 1), data.linear(o + 2)];
                    model.from_rgb(rgb)[channel]
                }
            };
            if value.is_finite() { value } else { 0.0 }
        }))
    }
}

/// The light and view layouts of `info` (errors name the material).
fn layouts(info: &crate::material::MaterialInfo) -> Result<(Layout, Layout), BtfError> {
    let name = || std::path::PathBuf::from(&info.name);
    let layout = |spec: &crate::layout::LayoutSpec| {
        Layout::new(spec.clone()).map_err(|e| BtfError::bad(name(), e.into()))
    };
    Ok((layout(&info.light_layout)?, layout(&info.view_layout)?))
}

/// Factorises every light slice of `source` to `options.rank` terms. `on_slice` is called after
/// each slice is processed (`options.svd_passes()` x lights calls in all).
pub fn compress(
    source: &(dyn SliceSource + Sync),
    options: &CompressOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<FactorisedBtf, BtfError> {
    let info = source.info().clone();
    if !(1..=MAX_RANK).contains(&options.rank) {
        return Err(BtfError::RankOutOfRange {
            rank: options.rank,
            max: MAX_RANK,
        });
    }
    let (light_layout, view_layout) = layouts(&info)?;
    let space = options
        .space
        .unwrap_or(FactorSpace::for_encoding(info.encoding));
    if !(1..=MAX_CLUSTERS).contains(&options.clusters) {
        return Err(BtfError::ShapeMismatch {
            expected: format!("1 to {MAX_CLUSTERS} clusters"),
            found: format!("{} clusters", options.clusters),
        });
    }
    let pixels = info.image_width as usize * info.image_height as usize;
    let pairs = light_layout.len() * view_layout.len();
    let mut columns = SliceColumns {
        source,
        entries: Entries::Space(space),
        rows: pixels * 3,
        blocks: vec![view_layout.len(); light_layout.len()],
        order: None,
    };
    let rank = options.rank as usize;
    let mut spatial = vec![f16::ZERO; rank * pixels * 3];
    if options.clusters == 1 {
        let svd = svd::randomized_svd(&columns, &options.svd(0x5eed), on_slice)?;
        let mut angular = vec![f16::ZERO; pairs * rank];
        scaled_halves(&svd, rank, &mut spatial, &mut angular, |r, j| {
            j * pixels * 3 + r
        });
        return FactorisedBtf::new(info, options.rank, space, spatial, angular);
    }
    let cluster_of = cluster_texels(&columns, options, on_slice)?;
    let clusters = cluster_of
        .iter()
        .map(|&c| c as usize + 1)
        .max()
        .unwrap_or(1);
    // Rows reordered so each cluster's are consecutive; one grouped SVD factorises them all.
    let mut texels: Vec<usize> = (0..pixels).collect();
    texels.sort_by_key(|&t| cluster_of[t]);
    let mut groups = vec![0usize; clusters];
    for &c in &cluster_of {
        groups[c as usize] += 3;
    }
    columns.order = Some(
        texels
            .iter()
            .flat_map(|&t| (0..3).map(move |c| t * 3 + c))
            .collect(),
    );
    let local = svd::randomized_svd_grouped(&columns, &groups, &options.svd(0x5eed), on_slice)?;
    let mut angular = vec![f16::ZERO; clusters * pairs * rank];
    let mut first = 0;
    for (c, svd) in local.iter().enumerate() {
        let rows = &texels[first / 3..(first + groups[c]) / 3];
        scaled_halves(
            svd,
            rank,
            &mut spatial,
            &mut angular[c * pairs * rank..(c + 1) * pairs * rank],
            |r, j| (j * pixels + rows[r / 3]) * 3 + r % 3,
        );
        first += groups[c];
    }
    FactorisedBtf::from_terms(
        info,
        Terms::Shared {
            rank: options.rank,
            space,
            spatial,
            angular,
            clusters: clusters as u32,
            cluster_of: if clusters > 1 { cluster_of } else { Vec::new() },
        },
    )
}

/// Each texel's cluster (numbered without gaps): texels clustered by their apparent BRDFs,
/// compared through a global factorisation of `columns` (the distance between two texels' rows
/// is that between their left singular vectors scaled by the singular values), by k-means, then
/// reassigned by subspace to suit `options.rank` terms per cluster.
fn cluster_texels(
    columns: &SliceColumns<'_>,
    options: &CompressOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<Vec<u8>, BtfError> {
    let features = CompressOptions {
        rank: CLUSTER_FEATURE_RANK,
        ..*options
    };
    let global = svd::randomized_svd(columns, &features.svd(0x5eed), on_slice)?;
    let (pixels, terms) = (columns.rows / 3, global.left.ncols());
    let points: Vec<f32> = (0..pixels * 3)
        .flat_map(|row| {
            let global = &global;
            (0..terms).map(move |j| global.left[(row, j)] * global.singular_values[j] as f32)
        })
        .collect();
    let mut assignment = kmeans(
        &points,
        3 * terms,
        options.clusters as usize,
        KMEANS_ITERATIONS,
    );
    refine_by_subspace(
        &points,
        terms,
        options.rank as usize,
        &mut assignment,
        REFINE_ITERATIONS,
    );
    Ok(numbered(&assignment))
}

/// Terms of the global factorisation whose coefficients clustered terms cluster texels by.
const CLUSTER_FEATURE_RANK: u32 = 32;
/// The most Lloyd iterations of the first clustering.
const KMEANS_ITERATIONS: usize = 30;
/// The most reassignments by subspace.
const REFINE_ITERATIONS: usize = 12;

/// Cluster numbers without gaps, in order of first use.
fn numbered(assignment: &[usize]) -> Vec<u8> {
    let mut number = vec![u8::MAX; assignment.iter().max().map_or(0, |m| m + 1)];
    let mut used = 0u8;
    assignment
        .iter()
        .map(|&c| {
            if number[c] == u8::MAX {
                number[c] = used;
                used = used.saturating_add(1);
            }
            number[c]
        })
        .collect()
}

/// Iterative clustered PCA (Kambhatla & Leen 1997; Müller et al. 2003) in the space of the
/// global coefficients: each cluster's best `rank`-dimensional subspace (of its texels' three
/// `row_dims`-value rows), then each texel moved to the cluster whose subspace leaves the
/// least of it unexplained, until nothing moves. k-means groups texels by how bright they are
/// as well as by how they reflect; this groups them by what the local basis can represent.
fn refine_by_subspace(
    points: &[f32],
    row_dims: usize,
    rank: usize,
    assignment: &mut [usize],
    iterations: usize,
) {
    use nalgebra::SymmetricEigen;
    use rayon::prelude::*;
    if rank >= row_dims || row_dims == 0 {
        return; // every texel is explained whole: nothing to refine
    }
    let dims = 3 * row_dims;
    let clusters = assignment.iter().max().map_or(0, |m| m + 1);
    for _ in 0..iterations {
        let bases: Vec<DMatrix<f64>> = (0..clusters)
            .map(|c| {
                let mut gram = DMatrix::<f64>::zeros(row_dims, row_dims);
                for (t, _) in assignment.iter().enumerate().filter(|(_, a)| **a == c) {
                    for row in points[t * dims..(t + 1) * dims].chunks_exact(row_dims) {
                        let x = nalgebra::DVector::from_iterator(
                            row_dims,
                            row.iter().map(|&v| v as f64),
                        );
                        gram.ger(1.0, &x, &x, 1.0);
                    }
                }
                let eigen = SymmetricEigen::new(gram);
                let mut order: Vec<usize> = (0..row_dims).collect();
                order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
                DMatrix::from_fn(rank, row_dims, |k, i| eigen.eigenvectors[(i, order[k])])
            })
            .collect();
        // What the subspace explains of a texel: Σ over its rows of |Vᵀ x|².
        let next: Vec<usize> = (0..assignment.len())
            .into_par_iter()
            .map(|t| {
                let rows = &points[t * dims..(t + 1) * dims];
                let explained = |basis: &DMatrix<f64>| -> f64 {
                    rows.chunks_exact(row_dims)
                        .map(|x| {
                            (0..rank)
                                .map(|k| {
                                    let p: f64 =
                                        (0..row_dims).map(|i| basis[(k, i)] * x[i] as f64).sum();
                                    p * p
                                })
                                .sum::<f64>()
                        })
                        .sum()
                };
                let current = explained(&bases[assignment[t]]);
                // Ties keep the texel where it is, so the iteration settles.
                let mut best = (assignment[t], current);
                for (c, basis) in bases.iter().enumerate() {
                    let e = explained(basis);
                    if e > best.1 * (1.0 + 1e-9) + 1e-30 {
                        best = (c, e);
                    }
                }
                best.0
            })
            .collect();
        if next == assignment {
            break;
        }
        assignment.copy_from_slice(&next);
    }
}

/// k-means (Lloyd's, seeded by k-means++ with a fixed sequence, so results repeat) of `points`
/// (`dims` values each) into at most `k` clusters.
fn kmeans(points: &[f32], dims: usize, k: usize, iterations: usize) -> Vec<usize> {
    use rayon::prelude::*;
    let n = points.len() / dims.max(1);
    let point = |i: usize| &points[i * dims..(i + 1) * dims];
    let distance =
        |a: &[f32], b: &[f32]| -> f32 { a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum() };
    if n == 0 || dims == 0 {
        return vec![0; n];
    }
    // k-means++: each next centre drawn with probability proportional to the squared distance
    // to the nearest centre so far (a fixed hash sequence stands in for the random draws).
    let mut centres: Vec<f32> = point(0).to_vec();
    let mut nearest: Vec<f32> = (0..n).map(|i| distance(point(i), point(0))).collect();
    for draw in 1..k.min(n) {
        let total: f64 = nearest.iter().map(|&d| d as f64).sum();
        if total <= 0.0 {
            break;
        }
        let mut h = (draw as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5eed;
        h ^= h >> 31;
        h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        let target = (h >> 11) as f64 / (1u64 << 53) as f64 * total;
        let mut acc = 0.0;
        let chosen = nearest
            .iter()
            .position(|&d| {
                acc += d as f64;
                acc >= target
            })
            .unwrap_or(n - 1);
        centres.extend_from_slice(point(chosen));
        let c = centres.len() / dims - 1;
        nearest.par_iter_mut().enumerate().for_each(|(i, d)| {
            *d = d.min(distance(point(i), &centres[c * dims..(c + 1) * dims]));
        });
    }
    let mut assignment = vec![0usize; n];
    for _ in 0..iterations {
        let count = centres.len() / dims;
        let next: Vec<usize> = (0..n)
            .into_par_iter()
            .map(|i| {
                (0..count)
                    .map(|c| (c, distance(point(i), &centres[c * dims..(c + 1) * dims])))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map_or(0, |(c, _)| c)
            })
            .collect();
        let changed = next != assignment;
        assignment = next;
        let mut sums = vec![0.0f64; count * dims];
        let mut sizes = vec![0usize; count];
        for (i, &c) in assignment.iter().enumerate() {
            sizes[c] += 1;
            for (s, &x) in sums[c * dims..(c + 1) * dims].iter_mut().zip(point(i)) {
                *s += x as f64;
            }
        }
        for c in 0..count {
            if sizes[c] > 0 {
                for j in 0..dims {
                    centres[c * dims + j] = (sums[c * dims + j] / sizes[c] as f64) as f32;
                }
            }
        }
        if !changed {
            break;
        }
    }
    assignment
}

/// Factorises every light slice of `source` per colour channel in `model`, `ranks[c]` terms for
/// channel `c`: the form of Bonn's DFMF files ([`Terms::PerChannel`]), so a material made here can
/// be written as one (`Dfmf::from_factorised`). `options.rank` and `options.space` are unused.
/// `on_slice` is called after each slice is processed (3 x `options.svd_passes()` x lights).
pub fn compress_per_channel(
    source: &(dyn SliceSource + Sync),
    model: ColorModel,
    ranks: [u32; 3],
    options: &CompressOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<FactorisedBtf, BtfError> {
    let info = source.info().clone();
    if let Some(&rank) = ranks.iter().find(|r| !(1..=MAX_RANK).contains(*r)) {
        return Err(BtfError::RankOutOfRange {
            rank,
            max: MAX_RANK,
        });
    }
    let (light_layout, view_layout) = layouts(&info)?;
    let pixels = info.image_width as usize * info.image_height as usize;
    let pairs = light_layout.len() * view_layout.len();
    let mut channels = Vec::with_capacity(3);
    for (channel, &rank) in ranks.iter().enumerate() {
        let columns = SliceColumns {
            source,
            entries: Entries::Channel(model, channel),
            rows: pixels,
            blocks: vec![view_layout.len(); light_layout.len()],
            order: None,
        };
        let svd_options = CompressOptions { rank, ..*options }.svd(0x5eed + channel as u64);
        let svd = svd::randomized_svd(&columns, &svd_options, on_slice)?;
        let k = rank as usize;
        let mut spatial = vec![f16::ZERO; k * pixels];
        let mut angular = vec![f16::ZERO; pairs * k];
        scaled_halves(&svd, k, &mut spatial, &mut angular, |t, j| t * k + j);
        channels.push(ChannelTerms {
            rank,
            spatial,
            angular,
        });
    }
    FactorisedBtf::from_terms(
        info,
        Terms::PerChannel {
            color_model: model,
            channels: channels.try_into().expect("three channels"),
        },
    )
}

/// Writes the factors of `svd` as half floats, `k` terms (missing ones stay zero): each spatial
/// column scaled to a peak of 1 and its coefficients inversely, so both fit half floats well.
/// Spatial row `r` of term `j` goes to `spatial[at(r, j)]`; `angular` is `[pair][k]`.
fn scaled_halves(
    svd: &svd::TruncatedSvd,
    k: usize,
    spatial: &mut [f16],
    angular: &mut [f16],
    at: impl Fn(usize, usize) -> usize,
) {
    for j in 0..svd.left.ncols().min(k) {
        let column = svd.left.column(j);
        let peak = column.amax();
        let scale = if peak > 0.0 && peak.is_finite() {
            peak
        } else {
            1.0
        };
        for (r, &x) in column.iter().enumerate() {
            spatial[at(r, j)] = f16::from_f32(x / scale);
        }
        for (pair, &x) in svd.right.row(j).iter().enumerate() {
            let value = (x * scale).clamp(-65504.0, 65504.0);
            angular[pair * k + j] = f16::from_f32(if value.is_finite() { value } else { 0.0 });
        }
    }
}

/// PSNR (dB) of `decoded` (a factorised material, a block-compressed package, any encoding read
/// back) against every image of `source`, display-encoded (sRGB in `[0, 1]`, as
/// [`crate::metrics::psnr_db`]), over all lights of `decoded`'s layout, views, pixels and
/// channels.
pub fn psnr_against(
    source: &(dyn SliceSource + Sync),
    decoded: &(dyn SliceSource + Sync),
    on_slice: &(dyn Fn() + Sync),
) -> Result<f64, BtfError> {
    use rayon::prelude::*;
    let lights = crate::Layout::new(decoded.info().light_layout.clone())?.len() as u32;
    let (sum, count) = (0..lights)
        .into_par_iter()
        .map(|light| {
            let original = source.load_slice(light)?;
            let decoded = decoded.load_slice(light)?;
            let (a, b) = (original.data(), decoded.data());
            let sum: f64 = (0..a.len())
                .map(|i| {
                    let d = srgb_encode(a.linear(i)) as f64 - srgb_encode(b.linear(i)) as f64;
                    d * d
                })
                .sum();
            on_slice();
            Ok::<_, BtfError>((sum, a.len()))
        })
        .try_reduce(|| (0.0, 0), |x, y| Ok((x.0 + y.0, x.1 + y.1)))?;
    let mse = sum / count.max(1) as f64;
    Ok(if mse <= 1e-12 {
        120.0
    } else {
        (10.0 * (1.0 / mse).log10()).min(120.0)
    })
}
