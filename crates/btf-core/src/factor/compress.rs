//! Factorising a material ([`compress`]): the randomised SVD of [`super::svd`] over its light
//! slices, in a [`FactorSpace`], and the PSNR of the result against the source. Needs the
//! `compress` feature.

use super::quantised::{MapFormat, QuantisedParts, QuantisedTerms};
use super::svd::{self, SvdOptions};
use super::{
    ChannelTerms, ColorBasis, ColorModel, FactorSpace, FactorisedBtf, MAX_CLUSTERS, MAX_RANK, Terms,
};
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
    /// The colour axes of the rows.
    pub basis: ColorBasis,
}

impl Default for CompressOptions {
    fn default() -> Self {
        CompressOptions {
            rank: 16,
            space: None,
            oversample: 8,
            power_iterations: 1,
            clusters: 1,
            basis: ColorBasis::Rgb,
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
    /// Every colour channel in a factor space, on colour axes: one row per (pixel, axis).
    Space(FactorSpace, ColorBasis),
    /// One channel of a colour model: one row per pixel.
    Channel(ColorModel, usize),
}

/// The light slices of a source as the column blocks of the BTF matrix (one column per view).
struct SliceColumns<'a> {
    source: &'a (dyn SliceSource + Sync),
    entries: Entries,
    rows: usize,
    blocks: Vec<usize>,
    /// The slice's row (texel x channel, or texel for a channel model's rows) of each matrix
    /// row, when they are reordered (texels grouped by cluster).
    order: Option<Vec<usize>>,
    /// Each sRGB byte in the factor space (`Entries::Space`): `space.encode(linear)` without two
    /// powers per value.
    srgb8_encoded: [f32; 256],
}

impl<'a> SliceColumns<'a> {
    fn new(
        source: &'a (dyn SliceSource + Sync),
        entries: Entries,
        rows: usize,
        blocks: Vec<usize>,
    ) -> SliceColumns<'a> {
        let linear = crate::tonemap::srgb8_to_linear_table();
        let srgb8_encoded = std::array::from_fn(|b| match entries {
            Entries::Space(space, _) => space.encode(linear[b]),
            Entries::Channel(..) => linear[b],
        });
        SliceColumns {
            source,
            entries,
            rows,
            blocks,
            order: None,
            srgb8_encoded,
        }
    }
}

impl svd::ColumnBlocks for SliceColumns<'_> {
    type Error = BtfError;
    type Block = crate::material::LightSlice;
    fn rows(&self) -> usize {
        self.rows
    }
    fn block_columns(&self) -> &[usize] {
        &self.blocks
    }
    fn load(&self, index: usize) -> Result<crate::material::LightSlice, BtfError> {
        self.source.load_slice(index as u32)
    }
    fn read_rows(
        &self,
        slice: &crate::material::LightSlice,
        rows: std::ops::Range<usize>,
        panel: &mut DMatrix<f32>,
    ) {
        use crate::material::SliceData;
        let data = slice.data();
        // Channel value `i` of the slice, `[view][row][column][rgb]`, in the factor space (or
        // linear, for a colour model).
        let value = |i: usize| match (data, self.entries) {
            (SliceData::Srgb8(bytes), _) => self.srgb8_encoded[bytes[i] as usize],
            (_, Entries::Space(space, _)) => space.encode(data.linear(i)),
            (_, Entries::Channel(..)) => data.linear(i),
        };
        let rgb = |i: usize| [value(i), value(i + 1), value(i + 2)];
        // A non-finite value (an HDR file may hold one) is 0: one NaN would make every factor
        // NaN, and the eigensolver never converge.
        let finite = |x: f32| if x.is_finite() { x } else { 0.0 };
        let view_values = match self.entries {
            Entries::Space(..) => self.rows,
            Entries::Channel(..) => 3 * self.rows,
        };
        for (v, mut column) in panel.column_iter_mut().enumerate() {
            let view = v * view_values;
            // The common case (8-bit RGB rows in slice order) is a table lookup per byte.
            if let (SliceData::Srgb8(bytes), Entries::Space(_, ColorBasis::Rgb), None) =
                (data, self.entries, &self.order)
            {
                let bytes = &bytes[view + rows.start..view + rows.end];
                for (out, &b) in column.iter_mut().zip(bytes) {
                    *out = self.srgb8_encoded[b as usize];
                }
                continue;
            }
            for (out, row) in column.iter_mut().zip(rows.clone()) {
                let row = self.order.as_ref().map_or(row, |order| order[row]);
                *out = finite(match self.entries {
                    Entries::Space(_, ColorBasis::Rgb) => value(view + row),
                    Entries::Space(_, basis) => basis.forward(rgb(view + row - row % 3))[row % 3],
                    Entries::Channel(model, channel) => {
                        model.from_rgb(rgb(view + 3 * row))[channel]
                    }
                });
            }
        }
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
///
/// # Errors
///
/// [`BtfError::RankOutOfRange`] when `options.rank` is outside `1..=MAX_RANK`;
/// [`BtfError::ShapeMismatch`] when `options.clusters` is outside `1..=MAX_CLUSTERS`;
/// [`BtfError::BadInput`] naming the material ([`crate::Problem::Layout`]) when one of its
/// layouts cannot be built; and any error `source.load_slice` returns for a light. Also
/// [`BtfError::BadInput`] with [`crate::Problem::AbsurdDimensions`] when the material's image
/// size is 0 or over [`crate::material::MAX_IMAGE_SIZE`].
pub fn compress(
    source: &(dyn SliceSource + Sync),
    options: &CompressOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<FactorisedBtf, BtfError> {
    let factors = clustered_svd(source, options, on_slice)?;
    let ranks = vec![options.rank; factors.svds.len()];
    factors.shared(&ranks, options.rank)
}

/// A clustered factorisation at full precision, before its terms are chosen and stored: each
/// cluster's truncated SVD of its rows (one cluster: the global factorisation).
#[derive(Clone, Debug)]
pub struct ClusteredSvd {
    /// The material factorised.
    pub info: crate::material::MaterialInfo,
    /// The space factorised.
    pub space: FactorSpace,
    /// The colour axes of the rows.
    pub basis: ColorBasis,
    /// Each texel's cluster (`[row_from_top][column]`; empty for one cluster).
    pub cluster_of: Vec<u8>,
    /// Each cluster's texels, ascending.
    pub members: Vec<Vec<usize>>,
    /// Each cluster's SVD: `left` rows are its texels' (texel, colour axis) rows in `members`
    /// order, `right` is `σ vᵀ` over the (light, view) pairs.
    pub svds: Vec<svd::TruncatedSvd>,
}

/// Clusters the texels of `source` (when `options.clusters > 1`) and factorises each cluster to
/// `options.rank` terms at full precision. `on_slice` as for [`compress`].
///
/// # Errors
///
/// [`BtfError::RankOutOfRange`] when `options.rank` is outside `1..=MAX_RANK`;
/// [`BtfError::ShapeMismatch`] when `options.clusters` is outside `1..=MAX_CLUSTERS`;
/// [`BtfError::BadInput`] naming the material ([`crate::Problem::Layout`]) when one of its
/// layouts cannot be built; and any error `source.load_slice` returns for a light.
pub fn clustered_svd(
    source: &(dyn SliceSource + Sync),
    options: &CompressOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<ClusteredSvd, BtfError> {
    let features = if options.clusters > 1 {
        Some(texel_features(source, options, on_slice)?)
    } else {
        None
    };
    clustered_svd_with(source, options, features.as_ref(), on_slice)
}

/// The matrix of `source`'s slices in `options`' space and basis, and the space.
fn slice_columns<'a>(
    source: &'a (dyn SliceSource + Sync),
    options: &CompressOptions,
) -> Result<(SliceColumns<'a>, FactorSpace), BtfError> {
    let info = source.info();
    if !(1..=MAX_RANK).contains(&options.rank) {
        return Err(BtfError::RankOutOfRange {
            rank: options.rank,
            max: MAX_RANK,
        });
    }
    if !(1..=MAX_CLUSTERS).contains(&options.clusters) {
        return Err(BtfError::ShapeMismatch {
            expected: format!("1 to {MAX_CLUSTERS} clusters"),
            found: format!("{} clusters", options.clusters),
        });
    }
    let (light_layout, view_layout) = layouts(info)?;
    let space = options
        .space
        .unwrap_or(FactorSpace::for_encoding(info.encoding));
    let pixels = info.image_width as usize * info.image_height as usize;
    let columns = SliceColumns::new(
        source,
        Entries::Space(space, options.basis),
        pixels * 3,
        vec![view_layout.len(); light_layout.len()],
    );
    Ok((columns, space))
}

/// [`clustered_svd`] from texel features made already ([`texel_features`] with the same space
/// and basis; `None` makes them when `options.clusters > 1`).
///
/// # Errors
///
/// [`BtfError::RankOutOfRange`] when `options.rank` is outside `1..=MAX_RANK`;
/// [`BtfError::ShapeMismatch`] when `options.clusters` is outside `1..=MAX_CLUSTERS`;
/// [`BtfError::BadInput`] naming the material ([`crate::Problem::Layout`]) when one of its
/// layouts cannot be built; and any error `source.load_slice` returns for a light.
pub fn clustered_svd_with(
    source: &(dyn SliceSource + Sync),
    options: &CompressOptions,
    features: Option<&TexelFeatures>,
    on_slice: &(dyn Fn() + Sync),
) -> Result<ClusteredSvd, BtfError> {
    let info = source.info().clone();
    let (mut columns, space) = slice_columns(source, options)?;
    let pixels = columns.rows / 3;
    if options.clusters == 1 {
        let svd = svd::randomized_svd(&columns, &options.svd(0x5eed), on_slice)?;
        return Ok(ClusteredSvd {
            info,
            space,
            basis: options.basis,
            cluster_of: Vec::new(),
            members: vec![(0..pixels).collect()],
            svds: vec![svd],
        });
    }
    let made;
    let features = match features {
        Some(f)
            if f.made_in == (space, options.basis) && f.points.len() == columns.rows * f.terms =>
        {
            f
        }
        _ => {
            made = texel_features(source, options, on_slice)?;
            &made
        }
    };
    let cluster_of = cluster_texels(features, options);
    let clusters = cluster_of
        .iter()
        .map(|&c| c as usize + 1)
        .max()
        .unwrap_or(1);
    // Rows reordered so each cluster's are consecutive; one grouped SVD factorises them all.
    let mut members = vec![Vec::new(); clusters];
    for (t, &c) in cluster_of.iter().enumerate() {
        members[c as usize].push(t);
    }
    let groups: Vec<usize> = members.iter().map(|m| 3 * m.len()).collect();
    columns.order = Some(
        members
            .iter()
            .flatten()
            .flat_map(|&t| (0..3).map(move |c| t * 3 + c))
            .collect(),
    );
    let svds = svd::randomized_svd_grouped(&columns, &groups, &options.svd(0x5eed), on_slice)?;
    Ok(ClusteredSvd {
        info,
        space,
        basis: options.basis,
        cluster_of: if clusters > 1 { cluster_of } else { Vec::new() },
        members,
        svds,
    })
}

impl ClusteredSvd {
    /// Clusters.
    pub fn clusters(&self) -> usize {
        self.svds.len()
    }

    /// Ranks per cluster that keep `terms` terms in all: every cluster starts with `step` (or
    /// what its SVD has), and `step` more go, while they fit, to the cluster whose next `step`
    /// take the most energy (`Σ σ²`, the squared error they remove in the factor space).
    pub fn allocate_ranks(&self, terms: usize, step: usize) -> Vec<u32> {
        let step = step.max(1);
        let available: Vec<usize> = self.svds.iter().map(|s| s.singular_values.len()).collect();
        let mut ranks: Vec<usize> = available.iter().map(|&a| a.min(step).max(1)).collect();
        let mut used: usize = ranks.iter().sum();
        while used + step <= terms {
            let gain = |c: usize| -> f64 {
                let sv = &self.svds[c].singular_values;
                sv[ranks[c]..(ranks[c] + step).min(sv.len())]
                    .iter()
                    .map(|s| s * s)
                    .sum()
            };
            let best = (0..ranks.len())
                .filter(|&c| ranks[c] + step <= available[c])
                .max_by(|&a, &b| gain(a).total_cmp(&gain(b)));
            let Some(c) = best else { break };
            ranks[c] += step;
            used += step;
        }
        ranks.into_iter().map(|r| r as u32).collect()
    }

    /// Light x view pairs.
    fn pairs(&self) -> usize {
        self.svds.first().map_or(0, |s| s.right.ncols())
    }

    /// The factors as shared terms in half floats (btf-core's format versions 2 and 4): cluster
    /// `c` keeps its first `ranks[c]` terms (the rest of its coefficients are zero), chroma the
    /// first `chroma_rank` (a [`ColorBasis::Ycc`] material's maps are turned back into RGB).
    ///
    /// # Errors
    ///
    /// [`BtfError::RankOutOfRange`] when the largest of `ranks` exceeds `MAX_RANK`; the errors
    /// of [`FactorisedBtf::from_terms`] ([`BtfError::BadInput`] naming the material) when its
    /// layouts cannot be built or its image size is out of range.
    pub fn shared(&self, ranks: &[u32], chroma_rank: u32) -> Result<FactorisedBtf, BtfError> {
        let rank = ranks.iter().copied().max().unwrap_or(1).max(1);
        if rank > MAX_RANK {
            return Err(BtfError::RankOutOfRange {
                rank,
                max: MAX_RANK,
            });
        }
        let k = rank as usize;
        let pixels = self.info.image_width as usize * self.info.image_height as usize;
        let pairs = self.pairs();
        let mut spatial = vec![f16::ZERO; k * pixels * 3];
        let mut angular = vec![f16::ZERO; self.clusters() * pairs * k];
        for (c, svd) in self.svds.iter().enumerate() {
            let keep = (ranks[c] as usize).min(svd.left.ncols());
            let texels = &self.members[c];
            let mut left = svd.left.columns(0, keep).into_owned();
            for j in 0..keep {
                for i in 0..texels.len() {
                    let rows = [3 * i, 3 * i + 1, 3 * i + 2];
                    if j >= chroma_rank as usize {
                        left[(rows[1], j)] = 0.0;
                        left[(rows[2], j)] = 0.0;
                    }
                    let rgb = self.basis.inverse(rows.map(|r| left[(r, j)]));
                    for (ch, v) in rgb.into_iter().enumerate() {
                        left[(rows[ch], j)] = v;
                    }
                }
            }
            let truncated = svd::TruncatedSvd {
                left,
                right: svd.right.rows(0, keep).into_owned(),
                singular_values: svd.singular_values[..keep].to_vec(),
            };
            scaled_halves(
                &truncated,
                k,
                &mut spatial,
                &mut angular[c * pairs * k..(c + 1) * pairs * k],
                |r, j| (j * pixels + texels[r / 3]) * 3 + r % 3,
            );
        }
        let clusters = self.clusters() as u32;
        FactorisedBtf::from_terms(
            self.info.clone(),
            Terms::Shared {
                rank,
                space: self.space,
                spatial,
                angular,
                clusters,
                cluster_of: self.cluster_of.clone(),
            },
        )
    }

    /// The factors quantised as the GPU reads them ([`Terms::Quantised`], format version 5):
    /// cluster `c` keeps its first `ranks[c]` terms (at most its SVD's), maps stored in
    /// `map_format`.
    ///
    /// Each cluster's maps are scaled to a peak of 1 (their coefficients inversely); each (axis,
    /// term) map is quantised to 8 bits over its own range (and block-compressed for BC5, two
    /// maps to a layer); each (cluster, term)'s coefficients to 8 bits over their largest
    /// magnitude. A texel whose cluster has fewer terms than a map holds 0 there (clamped into
    /// the range), which its zero coefficients never read.
    ///
    /// # Errors
    ///
    /// [`BtfError::ShapeMismatch`] when `map_format` is [`MapFormat::Bc5`] and the factors are
    /// linear, or BC5 maps' sides are not multiples of 4; [`BtfError::RankOutOfRange`] when the
    /// largest kept rank exceeds [`super::quantised::MAX_QUANTISED_RANK`]; and the errors of
    /// [`FactorisedBtf::from_terms`] when the material's layouts or image size are bad.
    pub fn quantised(
        &self,
        ranks: &[u32],
        map_format: MapFormat,
    ) -> Result<FactorisedBtf, BtfError> {
        let (w, h) = (self.info.image_width, self.info.image_height);
        if map_format == MapFormat::Bc5 && self.space == FactorSpace::Linear {
            return Err(BtfError::ShapeMismatch {
                expected: "sRGB factors for BC5 maps (decoders differ by up to an 8-bit step, \
                           which linear factors show in the darks: use unorm8 maps)"
                    .into(),
                found: "linear factors".into(),
            });
        }
        let texels = w as usize * h as usize;
        let pairs = self.pairs();
        let ranks: Vec<u32> = self
            .svds
            .iter()
            .zip(ranks)
            .map(|(svd, &r)| r.min(svd.left.ncols() as u32).max(1))
            .collect();
        let rank = ranks.iter().copied().max().unwrap_or(1);
        let k = rank as usize;
        // Each cluster's kept terms, maps scaled to a peak of 1.
        let kept: Vec<(DMatrix<f32>, DMatrix<f32>)> = self
            .svds
            .iter()
            .zip(&ranks)
            .map(|(svd, &r)| {
                let keep = (r as usize).min(svd.left.ncols());
                let mut left = svd.left.columns(0, keep).into_owned();
                let mut right = svd.right.rows(0, keep).into_owned();
                for j in 0..keep {
                    let peak = left.column(j).amax();
                    if peak > 0.0 && peak.is_finite() {
                        left.column_mut(j).scale_mut(1.0 / peak);
                        right.row_mut(j).scale_mut(peak);
                    }
                }
                (left, right)
            })
            .collect();
        // Maps: `[axis][term][texel]` values, then their ranges and bytes.
        let mut values = vec![0.0f32; 3 * k * texels];
        let mut used = vec![false; 3 * k * texels];
        for (c, (left, _)) in kept.iter().enumerate() {
            for j in 0..left.ncols() {
                for (i, &t) in self.members[c].iter().enumerate() {
                    for axis in 0..3 {
                        let at = (axis * k + j) * texels + t;
                        values[at] = left[(3 * i + axis, j)];
                        used[at] = true;
                    }
                }
            }
        }
        let mut map_ranges = Vec::with_capacity(3 * k);
        let mut bytes = vec![0u8; 3 * k * texels];
        for m in 0..3 * k {
            let range = m * texels..(m + 1) * texels;
            let (lo, hi) = values[range.clone()]
                .iter()
                .zip(&used[range.clone()])
                .filter(|(_, u)| **u)
                .fold((f32::MAX, f32::MIN), |(lo, hi), (v, _)| {
                    (lo.min(*v), hi.max(*v))
                });
            let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 0.0) };
            let scale = hi - lo;
            for (b, v) in bytes[range.clone()].iter_mut().zip(&values[range]) {
                *b = if scale > 0.0 {
                    ((v - lo) / scale * 255.0).round().clamp(0.0, 255.0) as u8
                } else {
                    0
                };
            }
            map_ranges.push([lo, scale]);
        }
        let map_bytes = match map_format {
            MapFormat::Unorm8 => bytes,
            MapFormat::Bc5 => {
                let mut blocks = Vec::with_capacity(map_format.stored_bytes(rank, w, h));
                for axis in 0..3 {
                    for pair in 0..k.div_ceil(2) {
                        let map = |j: usize| {
                            let term = 2 * pair + j;
                            (term < k).then(|| &bytes[(axis * k + term) * texels..][..texels])
                        };
                        let (r, g) = (map(0), map(1));
                        let rg: Vec<u8> = (0..texels)
                            .flat_map(|t| [r.map_or(0, |m| m[t]), g.map_or(0, |m| m[t])])
                            .collect();
                        blocks.extend(crate::bc::encode_bc5(w, h, &rg)?);
                    }
                }
                blocks
            }
        };
        // Coefficients: each (cluster, term) over its largest magnitude.
        let mut coefficients = Vec::with_capacity(ranks.iter().sum::<u32>() as usize * pairs);
        let mut coefficient_scales = Vec::new();
        for (_, right) in &kept {
            let r = right.nrows();
            let scales: Vec<f32> = (0..r)
                .map(|j| {
                    let m = right.row(j).amax();
                    if m.is_finite() { m } else { 0.0 }
                })
                .collect();
            for pair in 0..pairs {
                for (j, &scale) in scales.iter().enumerate() {
                    let q = if scale > 0.0 {
                        (right[(j, pair)] / scale * 127.0)
                            .round()
                            .clamp(-127.0, 127.0)
                    } else {
                        0.0
                    };
                    coefficients.push(q as i8);
                }
            }
            coefficient_scales.extend(scales);
        }
        let parts = QuantisedParts {
            rank,
            space: self.space,
            basis: self.basis,
            map_format,
            cluster_of: self.cluster_of.clone(),
            cluster_ranks: kept.iter().map(|(l, _)| l.ncols().max(1) as u32).collect(),
            map_bytes,
            map_ranges,
            coefficients,
            coefficient_scales,
        };
        let terms = QuantisedTerms::new(parts, w, h, pairs)?;
        FactorisedBtf::from_terms(self.info.clone(), Terms::Quantised(terms))
    }
}

/// What texels are clustered by: each texel's three rows of a global factorisation at rank
/// 32 (`CLUSTER_FEATURE_RANK`), scaled by the singular values (the distance between two texels'
/// features is that between their apparent BRDFs, up to what the rank drops). The same for
/// every cluster count and rank, so [`clustered_svd_with`] can cluster several ways from one.
#[derive(Clone, Debug)]
pub struct TexelFeatures {
    /// `[texel][channel][term]`.
    points: Vec<f32>,
    /// Terms per row.
    terms: usize,
    /// The space and basis they were made in.
    made_in: (FactorSpace, ColorBasis),
}

/// The features of `source`'s texels in `options`' space and basis (`svd::passes` per light
/// of `on_slice` calls).
///
/// # Errors
///
/// [`BtfError::RankOutOfRange`] when `options.rank` is outside `1..=MAX_RANK`;
/// [`BtfError::ShapeMismatch`] when `options.clusters` is outside `1..=MAX_CLUSTERS`;
/// [`BtfError::BadInput`] naming the material ([`crate::Problem::Layout`]) when one of its
/// layouts cannot be built; and any error `source.load_slice` returns for a light.
pub fn texel_features(
    source: &(dyn SliceSource + Sync),
    options: &CompressOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<TexelFeatures, BtfError> {
    let (columns, space) = slice_columns(source, options)?;
    let features = CompressOptions {
        rank: CLUSTER_FEATURE_RANK,
        ..*options
    };
    let global = svd::randomized_svd(&columns, &features.svd(0x5eed), on_slice)?;
    let terms = global.left.ncols();
    let points = (0..columns.rows)
        .flat_map(|row| {
            let global = &global;
            (0..terms).map(move |j| global.left[(row, j)] * global.singular_values[j] as f32)
        })
        .collect();
    Ok(TexelFeatures {
        points,
        terms,
        made_in: (space, options.basis),
    })
}

/// Each texel's cluster (numbered without gaps): texels clustered by their `features`, by
/// k-means, then reassigned by subspace to suit `options.rank` terms per cluster.
fn cluster_texels(features: &TexelFeatures, options: &CompressOptions) -> Vec<u8> {
    let TexelFeatures { points, terms, .. } = features;
    let mut assignment = kmeans(
        points,
        3 * terms,
        options.clusters as usize,
        KMEANS_ITERATIONS,
    );
    refine_by_subspace(
        points,
        *terms,
        options.rank as usize,
        &mut assignment,
        REFINE_ITERATIONS,
    );
    numbered(&assignment)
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
    let texels = assignment.len();
    // One row per (texel, channel): `[texel * 3 + channel][dim]`.
    let rows =
        DMatrix::<f32>::from_row_slice(3 * texels, row_dims, &points[..3 * texels * row_dims]);
    let clusters = assignment.iter().max().map_or(0, |m| m + 1);
    for _ in 0..iterations {
        // Each cluster's best subspace: the leading eigenvectors of its rows' Gram matrix.
        let mut grams = vec![DMatrix::<f64>::zeros(row_dims, row_dims); clusters];
        let mut members = vec![Vec::new(); clusters];
        for (t, &c) in assignment.iter().enumerate() {
            members[c].extend([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        grams.par_iter_mut().zip(&members).for_each(|(gram, m)| {
            let x = rows.select_rows(m);
            *gram = (x.transpose() * &x).cast::<f64>();
        });
        // The bases as one matrix, `[cluster * rank + k][dim]`.
        let mut bases = DMatrix::<f32>::zeros(clusters * rank, row_dims);
        for (c, gram) in grams.into_iter().enumerate() {
            let eigen = SymmetricEigen::new(gram);
            let mut order: Vec<usize> = (0..row_dims).collect();
            order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
            for k in 0..rank {
                for i in 0..row_dims {
                    bases[(c * rank + k, i)] = eigen.eigenvectors[(i, order[k])] as f32;
                }
            }
        }
        // What each subspace explains of each texel: Σ over its rows of |Vᵀ x|², from one
        // product of every row with every basis.
        let projections = &rows * bases.transpose();
        let next: Vec<usize> = (0..texels)
            .into_par_iter()
            .map(|t| {
                let explained = |c: usize| -> f64 {
                    (3 * t..3 * t + 3)
                        .map(|r| {
                            (c * rank..(c + 1) * rank)
                                .map(|j| (projections[(r, j)] as f64).powi(2))
                                .sum::<f64>()
                        })
                        .sum()
                };
                let current = explained(assignment[t]);
                // Near-ties keep the texel where it is, so the iteration settles.
                let mut best = (assignment[t], current);
                for c in 0..clusters {
                    let e = explained(c);
                    if e > best.1 * (1.0 + 1e-5) + 1e-30 {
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
    let x = DMatrix::<f32>::from_row_slice(n, dims, &points[..n * dims]);
    let mut assignment = vec![0usize; n];
    for _ in 0..iterations {
        let count = centres.len() / dims;
        // |x - μ|² = |x|² - 2 x·μ + |μ|²: the nearest centre minimises |μ|² - 2 x·μ, and
        // every x·μ comes from one product.
        let m = DMatrix::<f32>::from_row_slice(count, dims, &centres);
        let dots = &x * m.transpose();
        let norms: Vec<f32> = (0..count)
            .map(|c| {
                centres[c * dims..(c + 1) * dims]
                    .iter()
                    .map(|v| v * v)
                    .sum()
            })
            .collect();
        let next: Vec<usize> = (0..n)
            .into_par_iter()
            .map(|i| {
                (0..count)
                    .map(|c| (c, norms[c] - 2.0 * dots[(i, c)]))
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
///
/// # Errors
///
/// [`BtfError::RankOutOfRange`] when one of `ranks` is outside `1..=MAX_RANK`;
/// [`BtfError::BadInput`] naming the material when one of its layouts cannot be built
/// ([`crate::Problem::Layout`]) or its image size is out of range; and any error
/// `source.load_slice` returns for a light.
///
/// # Panics
///
/// Never: the `expect` turns the channels' terms into an array of three, and exactly one is
/// made for each of the three `ranks`.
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
    let factorise = |channel: usize| -> Result<ChannelTerms, BtfError> {
        let rank = ranks[channel];
        let columns = SliceColumns::new(
            source,
            Entries::Channel(model, channel),
            pixels,
            vec![view_layout.len(); light_layout.len()],
        );
        let svd_options = CompressOptions { rank, ..*options }.svd(0x5eed + channel as u64);
        let svd = svd::randomized_svd(&columns, &svd_options, on_slice)?;
        let k = rank as usize;
        let mut spatial = vec![f16::ZERO; k * pixels];
        let mut angular = vec![f16::ZERO; pairs * k];
        scaled_halves(&svd, k, &mut spatial, &mut angular, |t, j| t * k + j);
        Ok(ChannelTerms {
            rank,
            spatial,
            angular,
        })
    };
    let channels = [factorise(0)?, factorise(1)?, factorise(2)?];
    FactorisedBtf::from_terms(
        info,
        Terms::PerChannel {
            color_model: model,
            channels,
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
///
/// # Errors
///
/// [`BtfError::Layout`] when `decoded`'s light layout cannot be built; and any error
/// `source.load_slice` or `decoded.load_slice` returns for one of its lights.
pub fn psnr_against(
    source: &(dyn SliceSource + Sync),
    decoded: &(dyn SliceSource + Sync),
    on_slice: &(dyn Fn() + Sync),
) -> Result<f64, BtfError> {
    use rayon::prelude::*;
    let lights = decoded.info().light_layout.direction_count()? as u32;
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
