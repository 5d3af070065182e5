//! Factorised BTFs: every light and view direction of a material in bounded memory.
//!
//! The BTF is a matrix `X` with one row per (pixel, colour channel) and one column per (light,
//! view) pair; it is approximated by a few terms, `X ≈ Σ_k s_k a_kᵀ`: *spatial maps* `s_k`
//! (images the size of the material's) and *angular coefficients* per (light, view) pair `a_k`.
//! Two forms ([`Terms`]): btf-core's own, where the three channels share one set of coefficients
//! (so a map's colour stays with its pixels), made by a randomised SVD that streams the light
//! slices (`svd`) so the full matrix is never in memory; and Bonn's DFMF form, one
//! factorisation per channel in a colour model (log-luminance YUV), read from a `.btf` file
//! without expanding it ([`crate::dfmf::import`]).
//!
//! Shared terms decode linearly in the angular coefficients, which is what makes full light x
//! view interpolation cheap: the sampler blends the coefficients of the (up to 16) (light, view)
//! pairs the layouts choose, with exactly the weights of [`crate::sampler`], and then evaluates
//! one sum per texel. Per-channel terms are decoded per pair and the colours blended. The
//! factorisation happens in a [`FactorSpace`]; in the sRGB space the blend and the spatial filter
//! act on display-encoded values, and the result is decoded to linear after them. Both factors
//! are stored as half floats.
//!
//! Shared terms may be *clustered* (local PCA, Müller et al. 2003): texels are grouped by their
//! apparent BRDF and each cluster has its own angular coefficients, so `rank` terms fit each
//! cluster's few kinds of reflectance instead of the whole material's. A texel's value is
//! `Σ_k s_k(x) a_{c(x),k}`; the spatial filter blends decoded texels (neighbours may be in
//! different clusters), not map values.

pub mod color_model;
#[cfg(feature = "compress")]
mod compress;
pub mod dfmf;
mod environment;
pub mod file;
pub mod quantised;
#[cfg(feature = "compress")]
mod rate;
mod resample;
mod sample;
#[cfg(feature = "compress")]
pub mod svd;

#[cfg(feature = "compress")]
pub use compress::{
    ClusteredSvd, CompressOptions, TexelFeatures, clustered_svd, clustered_svd_with, compress,
    compress_per_channel, psnr_against, texel_features,
};
#[cfg(feature = "compress")]
pub use rate::{
    Candidate, Choice, DELTA_E_RATIOS, MIN_CLUSTERS_AT_RANK_8, QuantiseOptions, RANK_STEP, Target,
    delta_e_against, quantise, quantise_for,
};

use crate::error::{BtfError, Problem};
use crate::layout::Layout;
use crate::material::{Encoding, LightSlice, MaterialInfo, SliceSource};
use crate::tonemap::{srgb_decode, srgb_encode};
pub use color_model::ColorModel;
pub use environment::FittedMoments;
use half::f16;
pub use quantised::{MapFormat, QuantisedParts, QuantisedTerms};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;
#[cfg(feature = "compress")]
pub use svd::SvdOptions;

pub use crate::package::FACTORISED_KIND;
/// The largest rank accepted.
pub const MAX_RANK: u32 = 256;
/// The most clusters of clustered terms (a texel's cluster is one byte).
pub const MAX_CLUSTERS: u32 = 256;

/// The value space the factorisation approximates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FactorSpace {
    /// Display-encoded sRGB (clamped to `[0, 1]`): errors spread as the eye sees them; for 8-bit
    /// materials.
    Srgb,
    /// Linear radiance: for HDR materials.
    Linear,
}

impl FactorSpace {
    /// The space suited to a storage encoding: sRGB for 8-bit data, linear for HDR.
    pub fn for_encoding(encoding: Encoding) -> FactorSpace {
        match encoding {
            Encoding::Srgb8 => FactorSpace::Srgb,
            Encoding::LinearF16 | Encoding::LinearF32 => FactorSpace::Linear,
        }
    }

    /// Linear value to this space.
    #[inline]
    pub fn encode(self, linear: f32) -> f32 {
        match self {
            FactorSpace::Srgb => srgb_encode(linear),
            FactorSpace::Linear => linear,
        }
    }

    /// This space to linear; never negative, never NaN.
    #[inline]
    pub fn decode(self, value: f32) -> f32 {
        match self {
            FactorSpace::Srgb => srgb_decode(value),
            FactorSpace::Linear => {
                if value > 0.0 {
                    value.min(f32::MAX)
                } else {
                    0.0
                }
            }
        }
    }
}

impl fmt::Display for FactorSpace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FactorSpace::Srgb => "srgb",
            FactorSpace::Linear => "linear",
        })
    }
}

impl std::str::FromStr for FactorSpace {
    type Err = crate::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "srgb" => Ok(FactorSpace::Srgb),
            "linear" => Ok(FactorSpace::Linear),
            _ => Err(crate::UnknownName::new("factor space", s, "srgb or linear")),
        }
    }
}

/// The colour axes of a factorisation's rows: the factor space's RGB, or a luma and two chroma
/// axes of it (BT.709 Y'CbCr of the factor-space values, the chroma scaled by
/// [`ColorBasis::CHROMA_WEIGHT`]), so that the least squares weigh colour as ΔE2000 does (a
/// perceptual space, after Guthe et al.; giving chroma fewer terms than luma, as Bonn's files
/// do, cost more than it saved: docs/compression.md). Linear in the factor-space values, so the
/// coefficients still blend before the decode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorBasis {
    /// The factor space's R, G and B.
    #[default]
    Rgb,
    /// Luma and two weighted chroma axes.
    Ycc,
}

impl ColorBasis {
    /// The weight of each chroma axis against luma in the factorisation's least squares: ΔE2000
    /// weighs chroma more than the sRGB values' distance does (on the fabric of the encodings
    /// study at 128 x 128, 16 clusters of rank 8: +1.37 ΔE2000 against raw at weight 1, +1.04
    /// at 2, +1.02 at 3, +1.11 at 4; RGB +1.59).
    pub const CHROMA_WEIGHT: f32 = 2.5;

    /// The basis's three values of factor-space `rgb`.
    #[inline]
    pub fn forward(self, rgb: [f32; 3]) -> [f32; 3] {
        match self {
            ColorBasis::Rgb => rgb,
            ColorBasis::Ycc => {
                let [r, g, b] = rgb;
                let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
                let w = Self::CHROMA_WEIGHT;
                [y, w * (b - y) / 1.8556, w * (r - y) / 1.5748]
            }
        }
    }

    /// Factor-space RGB of the basis's three values (the inverse of [`Self::forward`]).
    #[inline]
    pub fn inverse(self, c: [f32; 3]) -> [f32; 3] {
        match self {
            ColorBasis::Rgb => c,
            ColorBasis::Ycc => {
                let w = Self::CHROMA_WEIGHT;
                let (y, cb, cr) = (c[0], c[1] * 1.8556 / w, c[2] * 1.5748 / w);
                let (r, b) = (y + cr, y + cb);
                [r, (y - 0.2126 * r - 0.0722 * b) / 0.7152, b]
            }
        }
    }
}

impl fmt::Display for ColorBasis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ColorBasis::Rgb => "rgb",
            ColorBasis::Ycc => "ycc",
        })
    }
}

impl std::str::FromStr for ColorBasis {
    type Err = crate::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "rgb" => Ok(ColorBasis::Rgb),
            "ycc" => Ok(ColorBasis::Ycc),
            _ => Err(crate::UnknownName::new("colour basis", s, "ycc or rgb")),
        }
    }
}

/// How a factorised material's terms make a colour.
#[derive(Clone, Debug, PartialEq)]
pub enum Terms {
    /// btf-core's own factorisation: `rank` angular coefficients per (light, view) pair shared by
    /// the three channels (one set per cluster of texels), and `rank` RGB spatial maps, in a
    /// [`FactorSpace`].
    Shared {
        /// Terms kept.
        rank: u32,
        /// The space the factors approximate.
        space: FactorSpace,
        /// `[k][row_from_top][column][rgb]`.
        spatial: Vec<f16>,
        /// `[cluster][light][view][k]`.
        angular: Vec<f16>,
        /// Clusters of texels, each with its own angular coefficients (1: one global basis).
        clusters: u32,
        /// Each texel's cluster, `[row_from_top][column]`; empty when `clusters` is 1.
        cluster_of: Vec<u8>,
    },
    /// Bonn's DFMF factorisation, kept as it is distributed: each channel its own terms, the three
    /// channels combined in a colour model (so decoding is not linear in the coefficients).
    PerChannel {
        /// How the three channels encode colour.
        color_model: ColorModel,
        /// The channels' factors, in the colour model's order.
        channels: [ChannelTerms; 3],
    },
    /// Clustered terms in a [`ColorBasis`] with a rank per cluster, quantised to 8 bits as the
    /// GPU reads them ([`quantised`]).
    Quantised(QuantisedTerms),
}

/// One channel's factors (of [`Terms::PerChannel`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelTerms {
    /// Terms of this channel.
    pub rank: u32,
    /// `[row_from_top][column][k]` (each texel's terms together, as DFMF stores them).
    pub spatial: Vec<f16>,
    /// `[light][view][k]`.
    pub angular: Vec<f16>,
}

impl ChannelTerms {
    /// The `rank` coefficients of pair `pair` (`light * views + view`).
    fn coefficients(&self, pair: usize) -> &[f16] {
        let k = self.rank as usize;
        &self.angular[pair * k..(pair + 1) * k]
    }

    /// The terms of texel `texel` (`row_from_top * width + column`).
    fn texel(&self, texel: usize) -> &[f16] {
        let k = self.rank as usize;
        &self.spatial[texel * k..(texel + 1) * k]
    }
}

impl fmt::Display for Terms {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Terms::Shared {
                rank,
                space,
                clusters: 1,
                ..
            } => write!(f, "rank {rank} in {space}"),
            Terms::Shared {
                rank,
                space,
                clusters,
                ..
            } => write!(f, "{clusters} clusters of rank {rank} in {space}"),
            Terms::PerChannel {
                color_model,
                channels,
            } => write!(
                f,
                "ranks {}/{}/{} per channel, colour model {color_model}",
                channels[0].rank, channels[1].rank, channels[2].rank
            ),
            Terms::Quantised(q) => {
                let ranks = q.cluster_ranks();
                let (lo, hi) = (
                    ranks.iter().min().copied().unwrap_or(0),
                    ranks.iter().max().copied().unwrap_or(0),
                );
                let rank = if lo == hi {
                    format!("rank {hi}")
                } else {
                    format!("ranks {lo} to {hi}")
                };
                write!(
                    f,
                    "{} clusters of {rank}, quantised ({} maps, {} basis) in {}",
                    q.clusters(),
                    q.map_format(),
                    q.basis(),
                    q.space()
                )
            }
        }
    }
}

/// A material as spatial maps and angular coefficients ([`Terms`]), every light resident.
#[derive(Clone, Debug, PartialEq)]
pub struct FactorisedBtf {
    info: MaterialInfo,
    light_layout: Arc<Layout>,
    view_layout: Arc<Layout>,
    terms: Terms,
}

impl FactorisedBtf {
    /// Assembles a material from shared terms ([`Terms::Shared`]), checking their sizes.
    ///
    /// # Errors
    ///
    /// As [`FactorisedBtf::from_terms`].
    pub fn new(
        info: MaterialInfo,
        rank: u32,
        space: FactorSpace,
        spatial: Vec<f16>,
        angular: Vec<f16>,
    ) -> Result<FactorisedBtf, BtfError> {
        FactorisedBtf::from_terms(
            info,
            Terms::Shared {
                rank,
                space,
                spatial,
                angular,
                clusters: 1,
                cluster_of: Vec::new(),
            },
        )
    }

    /// Assembles a material from its terms, checking ranks and sizes.
    ///
    /// # Errors
    ///
    /// `BtfError::BadInput` for layouts or dimensions of `info` that are invalid,
    /// `BtfError::RankOutOfRange` for a rank outside 1..=[`MAX_RANK`], and
    /// `BtfError::ShapeMismatch` for terms whose sizes do not match `info`.
    pub fn from_terms(info: MaterialInfo, terms: Terms) -> Result<FactorisedBtf, BtfError> {
        let name = || std::path::PathBuf::from(&info.name);
        let light_layout = Layout::shared(&info.light_layout)
            .map_err(|e| BtfError::bad(name(), Problem::Layout(e)))?;
        let view_layout = Layout::shared(&info.view_layout)
            .map_err(|e| BtfError::bad(name(), Problem::Layout(e)))?;
        info.check_dimensions()
            .map_err(|p| BtfError::bad(name(), p))?;
        let pixels = info.image_width as usize * info.image_height as usize;
        let pairs = light_layout.len() * view_layout.len();
        let check =
            |rank: u32, spatial: usize, want_spatial: usize, angular: usize, sets: usize| {
                if !(1..=MAX_RANK).contains(&rank) {
                    return Err(BtfError::RankOutOfRange {
                        rank,
                        max: MAX_RANK,
                    });
                }
                let want_angular = sets * pairs * rank as usize;
                if spatial != want_spatial || angular != want_angular {
                    return Err(BtfError::ShapeMismatch {
                        expected: format!(
                            "rank {rank}'s {want_spatial} spatial and {want_angular} angular values"
                        ),
                        found: format!("{spatial} spatial and {angular} angular values"),
                    });
                }
                Ok(())
            };
        match &terms {
            Terms::Shared {
                rank,
                spatial,
                angular,
                clusters,
                cluster_of,
                ..
            } => {
                check_clusters(*clusters, cluster_of, pixels)?;
                check(
                    *rank,
                    spatial.len(),
                    *rank as usize * pixels * 3,
                    angular.len(),
                    *clusters as usize,
                )?
            }
            Terms::PerChannel { channels, .. } => {
                for c in channels {
                    check(
                        c.rank,
                        c.spatial.len(),
                        c.rank as usize * pixels,
                        c.angular.len(),
                        1,
                    )?;
                }
            }
            Terms::Quantised(q) => {
                if q.size() != (info.image_width, info.image_height, pairs) {
                    return Err(BtfError::ShapeMismatch {
                        expected: format!(
                            "quantised terms of {}x{} maps and {pairs} pairs",
                            info.image_width, info.image_height
                        ),
                        found: format!("{:?} (width, height, pairs)", q.size()),
                    });
                }
            }
        }
        Ok(FactorisedBtf {
            info,
            light_layout,
            view_layout,
            terms,
        })
    }

    /// Name, layouts, image size, and the encoding of the material it was made from.
    pub fn info(&self) -> &MaterialInfo {
        &self.info
    }
    /// The light layout.
    pub fn light_layout(&self) -> &Arc<Layout> {
        &self.light_layout
    }
    /// The view layout.
    pub fn view_layout(&self) -> &Arc<Layout> {
        &self.view_layout
    }
    /// The factors.
    pub fn terms(&self) -> &Terms {
        &self.terms
    }
    /// Terms kept (summed over the channels of per-channel terms).
    pub fn rank(&self) -> u32 {
        match &self.terms {
            Terms::Shared { rank, .. } => *rank,
            Terms::PerChannel { channels, .. } => channels.iter().map(|c| c.rank).sum(),
            Terms::Quantised(q) => q.rank(),
        }
    }

    /// Bytes of the factors as stored (half floats, and a byte per texel for its cluster).
    pub fn compressed_bytes(&self) -> usize {
        match &self.terms {
            Terms::Shared {
                spatial,
                angular,
                cluster_of,
                ..
            } => (spatial.len() + angular.len()) * 2 + cluster_of.len(),
            Terms::PerChannel { channels, .. } => {
                channels
                    .iter()
                    .map(|c| c.spatial.len() + c.angular.len())
                    .sum::<usize>()
                    * 2
            }
            Terms::Quantised(q) => q.stored_bytes(),
        }
    }

    /// Clusters of texels with their own angular coefficients (1 for a global basis and for
    /// per-channel terms).
    pub fn clusters(&self) -> u32 {
        match &self.terms {
            Terms::Shared { clusters, .. } => *clusters,
            Terms::PerChannel { .. } => 1,
            Terms::Quantised(q) => q.clusters(),
        }
    }

    /// Bytes of the same material stored raw at 8 bits per channel, every light and view.
    pub fn raw_8bit_bytes(&self) -> usize {
        self.light_layout.len()
            * self.view_layout.len()
            * self.info.image_width as usize
            * self.info.image_height as usize
            * 3
    }

    /// `raw_8bit_bytes / compressed_bytes`.
    pub fn compression_ratio(&self) -> f64 {
        self.raw_8bit_bytes() as f64 / self.compressed_bytes().max(1) as f64
    }

    fn pair(&self, light: u32, view: u32) -> usize {
        light as usize * self.view_layout.len() + view as usize
    }
}

/// The cluster of `texel` (0 without clusters).
#[inline]
pub(super) fn cluster_at(cluster_of: &[u8], texel: usize) -> usize {
    cluster_of.get(texel).map_or(0, |&c| c as usize)
}

/// Checks a cluster count and map: `1..=MAX_CLUSTERS` clusters, a map of every texel (none for
/// one cluster), each entry a cluster.
pub(super) fn check_clusters(
    clusters: u32,
    cluster_of: &[u8],
    pixels: usize,
) -> Result<(), BtfError> {
    let mismatch =
        |expected: String, found: String| Err(BtfError::ShapeMismatch { expected, found });
    if !(1..=MAX_CLUSTERS).contains(&clusters) {
        return mismatch(
            format!("1 to {MAX_CLUSTERS} clusters"),
            format!("{clusters} clusters"),
        );
    }
    let want = if clusters == 1 { 0 } else { pixels };
    if cluster_of.len() != want {
        return mismatch(
            format!("a cluster for each of {want} texels"),
            format!("{} texels' clusters", cluster_of.len()),
        );
    }
    if let Some(c) = cluster_of.iter().find(|&&c| c as u32 >= clusters) {
        return mismatch(
            format!("clusters below {clusters}"),
            format!("a texel in cluster {c}"),
        );
    }
    Ok(())
}

impl FactorisedBtf {
    /// Light `light`'s decoded slice in the encoding of [`Self::info`] (that of the material the
    /// factors were made from), and how many texel channels reconstructed below zero and were
    /// clamped to zero.
    ///
    /// # Errors
    ///
    /// `BtfError::BadInput` (`Problem::LightOutOfRange`) for a `light` the material does not have.
    pub fn decode_slice(&self, light: u32) -> Result<(LightSlice, u64), BtfError> {
        if light as usize >= self.light_layout.len() {
            return Err(BtfError::bad(
                &self.info.name,
                Problem::LightOutOfRange {
                    light,
                    count: self.light_layout.len(),
                },
            ));
        }
        let (linear, clamped) = self.reconstruct_slice(light);
        if self.info.encoding == Encoding::LinearF32 {
            return Ok((linear, clamped));
        }
        let (views, w, h) = (linear.views(), linear.width(), linear.height());
        let mut slice = LightSlice::zeroed(self.info.encoding, views, w, h);
        for i in 0..linear.data().len() {
            slice.data_mut().set_linear(i, linear.data().linear(i));
        }
        Ok((slice, clamped))
    }
}

/// A factorised material is a source of its decoded light slices ([`FactorisedBtf::decode_slice`]),
/// so every command that reads images reads it too.
impl SliceSource for FactorisedBtf {
    fn info(&self) -> &MaterialInfo {
        &self.info
    }

    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError> {
        Ok(self.decode_slice(light)?.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Spherical;
    use crate::direction::Dir;
    use crate::environment::{MOMENTS, Quadratic, Quadrature};
    use crate::layout::{AngularWeights, LayoutSpec, UniformGrid};
    use crate::material::Btf;
    use crate::sampler::{AngularMode, HorizonPolicy, SampleOptions, SpatialFilter, sample};
    use glam::{Vec2, Vec3};
    use proptest::prelude::*;

    /// A material that is exactly rank 2 in linear space: image (l, v) at pixel p is
    /// `albedo(p) * diffuse(l) + gloss(p) * spec(l, v)`.
    fn rank_two(encoding: Encoding) -> Btf {
        let info = MaterialInfo {
            name: "rank-two".into(),
            light_layout: LayoutSpec::Uniform(UniformGrid {
                azimuth_steps: 8,
                polar_steps: 3,
                max_polar_deg: 60.0,
            }),
            view_layout: LayoutSpec::Utia81,
            image_width: 6,
            image_height: 4,
            encoding,
        };
        let mut btf = Btf::new(info).unwrap();
        let views = btf.view_layout().len() as u32;
        for l in 0..btf.light_layout().len() as u32 {
            let mut s = LightSlice::zeroed(encoding, views, 6, 4);
            for v in 0..views {
                let diffuse = 0.2 + 0.05 * (l % 5) as f32;
                let spec = 0.1 * ((l * 7 + v * 3) % 11) as f32 / 11.0;
                for r in 0..4 {
                    for c in 0..6 {
                        let albedo = [0.2 + 0.1 * c as f32, 0.3, 0.1 + 0.15 * r as f32];
                        let gloss = if (r + c) % 2 == 0 { 1.0 } else { 0.25 };
                        s.set_texel(v, c, r, albedo.map(|a| a * diffuse + gloss * spec));
                    }
                }
            }
            btf.insert_slice(l, s).unwrap();
        }
        btf
    }

    #[test]
    fn the_fitted_sum_is_the_quadrature_of_the_quadratic() {
        // A quadratic that stays positive on the hemisphere, in a tilted frame.
        let fit = crate::environment::EnvironmentFit {
            sun: None,
            quadratic: Quadratic {
                coefficients: [
                    Vec3::new(1.0, 0.8, 0.6),
                    Vec3::new(0.2, 0.0, -0.1),
                    Vec3::new(0.0, 0.3, 0.1),
                    Vec3::new(0.4, 0.2, 0.0),
                    Vec3::new(0.1, 0.0, 0.0),
                    Vec3::ZERO,
                    Vec3::new(0.0, 0.1, 0.2),
                    Vec3::new(0.05, 0.0, 0.0),
                    Vec3::ZERO,
                    Vec3::new(0.0, 0.0, 0.1),
                ],
            },
        };
        let frame = crate::frame::TangentFrame::from_normal(Vec3::new(0.2, 0.9, 0.3));
        let p = fit.in_frame(&frame, 25.0, 0.7).quadratic;
        for encoding in [Encoding::LinearF32, Encoding::Srgb8] {
            let f = rank_four(encoding);
            let q = Quadrature::voronoi(f.light_layout());
            let moments = f.environment_moments(&q).unwrap();
            let view = AngularWeights::single(7);
            let row = MOMENTS * 4;
            let at_view = &moments[7 * row..][..row];
            let lights: Vec<(u32, Vec3)> = (0..q.len())
                .map(|i| (i as u32, p.eval(q.directions[i]) * q.weights[i]))
                .collect();
            for uv in [Vec2::new(0.3, 0.6), Vec2::new(0.91, 0.05)] {
                let spatial = SpatialFilter::Bilinear;
                let exact = Vec3::from(f.sample_environment(uv, &view, 0.8, &lights, spatial));
                let fitted = f.sample_fitted(uv, at_view, 0.8, &p, &q, spatial).unwrap();
                let fitted = Vec3::from(fitted);
                let ratio = fitted / exact;
                if encoding == Encoding::LinearF32 {
                    // Linear decoding: the same sum, in another order.
                    assert!(
                        (ratio - Vec3::ONE).abs().max_element() < 1e-3,
                        "{fitted} / {exact}"
                    );
                } else {
                    // sRGB: one decode of the mean reads darker (the decode is convex), not by
                    // much for a material this even.
                    assert!(
                        ratio.max_element() <= 1.0 + 1e-4 && ratio.min_element() > 0.8,
                        "{ratio}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_moment_map_holds_the_views_moments_blended_at_its_texels() {
        use crate::angular_map::{AxisMaps, MapSpec};
        let f = rank_four(Encoding::LinearF32);
        let q = Quadrature::voronoi(f.light_layout());
        let maps = AxisMaps::bake(f.view_layout(), MapSpec::default());
        let view_map = maps.get(AngularMode::Interpolated);
        let moments = f.fitted_moments(&q, view_map).unwrap();
        let row = MOMENTS * 4;
        let r = FittedMoments::MAP_RESOLUTION as usize;
        assert_eq!(moments.map().len(), r * r * row);
        assert_eq!(moments.per_view(), &f.environment_moments(&q).unwrap()[..]);
        let largest = moments
            .per_view()
            .iter()
            .fold(0.0f32, |m, x| m.max(x.abs()));
        for view in [
            Vec3::Z,
            Vec3::new(0.5, -0.3, 0.8).normalize(),
            Vec3::new(-0.2, 0.97, 0.1).normalize(),
            // Grazing, and below the horizon (the map's edge, as the shader's clamp).
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.3, 0.3, -0.9),
        ] {
            let taps = view_map.lookup(Dir::new(view)).weights;
            let mapped = moments.at(view, AngularMode::Interpolated, &taps);
            let exact = moments.at(view, AngularMode::Nearest, &taps);
            // The map's texel centre is within half a texel: its blend is close, not equal.
            let error = mapped
                .iter()
                .zip(&exact)
                .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
            assert!(error < 0.1 * largest, "at {view}: {error} of {largest}");
            assert!(mapped.iter().all(|x| x.is_finite()));
        }
        // Nearest reads the per-view row itself.
        let seven = moments.at(Vec3::Z, AngularMode::Nearest, &AngularWeights::single(7));
        assert_eq!(seven, moments.per_view()[7 * row..][..row]);
        // Other terms have none.
        let per_channel = compress_per_channel(
            &rank_two(Encoding::LinearF32),
            ColorModel::LogYuv,
            [4, 2, 2],
            &CompressOptions::default(),
            &|| {},
        )
        .unwrap();
        assert!(per_channel.fitted_moments(&q, view_map).is_none());
        let p = Quadratic::default();
        let uv = Vec2::splat(0.5);
        let sampled =
            per_channel.sample_fitted(uv, &vec![0.0; row], 1.0, &p, &q, SpatialFilter::Nearest);
        assert!(sampled.is_none());
    }

    /// [`rank_two`] factorised at rank 4 (one group of terms).
    fn rank_four(encoding: Encoding) -> FactorisedBtf {
        compress(
            &rank_two(encoding),
            &CompressOptions {
                rank: 4,
                ..CompressOptions::default()
            },
            &|| {},
        )
        .unwrap()
    }

    fn compressed(rank: u32) -> (Btf, FactorisedBtf) {
        let src = rank_two(Encoding::LinearF32);
        let f = compress(
            &src,
            &CompressOptions {
                rank,
                ..CompressOptions::default()
            },
            &|| {},
        )
        .unwrap();
        (src, f)
    }

    #[test]
    fn a_rank_two_material_is_reproduced_at_rank_two() {
        let (src, f) = compressed(2);
        assert!(matches!(
            f.terms(),
            Terms::Shared {
                space: FactorSpace::Linear,
                ..
            }
        ));
        let psnr = psnr_against(&src, &f, &|| {}).unwrap();
        // Half-float factors limit the precision to about 3 decimal digits.
        assert!(psnr > 55.0, "psnr {psnr}");
        let (_, f1) = compressed(1);
        let psnr1 = psnr_against(&src, &f1, &|| {}).unwrap();
        assert!(
            psnr1 < psnr - 10.0,
            "rank 1 {psnr1} should be clearly worse"
        );
    }

    #[test]
    fn sampling_matches_the_uncompressed_sampler() {
        let (src, f) = compressed(2);
        for (view, light, spatial) in [
            (
                AngularMode::Nearest,
                AngularMode::Nearest,
                SpatialFilter::Nearest,
            ),
            (
                AngularMode::Interpolated,
                AngularMode::Interpolated,
                SpatialFilter::Bilinear,
            ),
            (
                AngularMode::Interpolated,
                AngularMode::Nearest,
                SpatialFilter::Bilinear,
            ),
        ] {
            let options = SampleOptions {
                view,
                light,
                spatial,
                view_horizon: HorizonPolicy::Clamp,
                light_horizon: HorizonPolicy::Fade,
            };
            for (lp, la, vp, va) in [(10.0, 30.0, 20.0, 200.0), (57.0, 359.9, 80.0, 0.0)] {
                let (l, v) = (
                    Spherical::from_deg(lp, la).to_dir(),
                    Spherical::from_deg(vp, va).to_dir(),
                );
                let uv = Vec2::new(0.37, 0.81);
                let want = sample(&src, uv, l, v, &options).unwrap();
                let got = f.sample(uv, l, v, &options);
                for c in 0..3 {
                    assert!((want[c] - got[c]).abs() < 2e-3, "{got:?} vs {want:?}");
                }
            }
        }
    }

    /// Per-channel terms decode per (light, view) pair: in nearest spatial mode that is exactly
    /// the sampler on the decoded slices (with a spatial filter the maps are filtered before the
    /// colour model, which is what the GPU's hardware filter does).
    #[test]
    fn per_channel_sampling_blends_decoded_pairs() {
        let (src, shared) = compressed(2);
        let info = src.info().clone();
        let (pixels, pairs) = (6 * 4, 24 * 81);
        let channel = |rank: u32, seed: usize, offset: f32| ChannelTerms {
            rank,
            spatial: (0..pixels * rank as usize)
                .map(|i| f16::from_f32(((i * 5 + seed) % 9) as f32 / 9.0))
                .collect(),
            angular: (0..pairs * rank as usize)
                .map(|i| f16::from_f32(((i * 3 + seed) % 7) as f32 / 14.0 - offset))
                .collect(),
        };
        let f = FactorisedBtf::from_terms(
            info.clone(),
            Terms::PerChannel {
                color_model: ColorModel::LogYuv,
                channels: [channel(3, 0, 0.9), channel(1, 1, 0.2), channel(2, 2, 0.2)],
            },
        )
        .unwrap();
        let mut decoded = Btf::new(info).unwrap();
        for l in 0..24 {
            decoded.insert_slice(l, f.reconstruct_slice(l).0).unwrap();
        }
        let options = SampleOptions {
            spatial: SpatialFilter::Nearest,
            ..SampleOptions::default()
        };
        let mut differs_from_shared = false;
        for (lp, la, vp, va) in [(10.0, 30.0, 20.0, 200.0), (57.0, 359.9, 80.0, 0.0)] {
            let (l, v) = (
                Spherical::from_deg(lp, la).to_dir(),
                Spherical::from_deg(vp, va).to_dir(),
            );
            let uv = Vec2::new(0.37, 0.81);
            let want = sample(&decoded, uv, l, v, &options).unwrap();
            let got = f.sample(uv, l, v, &options);
            for c in 0..3 {
                assert!((want[c] - got[c]).abs() < 1e-5, "{got:?} vs {want:?}");
            }
            differs_from_shared |= got != shared.sample(uv, l, v, &options);
        }
        assert!(differs_from_shared);
    }

    #[test]
    fn per_channel_compression_reproduces_a_material_and_resamples() {
        let src = rank_two(Encoding::LinearF32);
        let f = compress_per_channel(
            &src,
            ColorModel::LogYuv,
            [4, 2, 2],
            &CompressOptions::default(),
            &|| {},
        )
        .unwrap();
        assert_eq!(f.rank(), 8);
        let psnr = psnr_against(&src, &f, &|| {}).unwrap();
        assert!(psnr > 30.0, "psnr {psnr}");
        // The same size is the identity (bilinear taps at texel centres); twice the size keeps
        // every map value within the range of the original's (a convex blend).
        assert_eq!(f.resampled(6, 4).unwrap(), f);
        let big = f.resampled(12, 8).unwrap();
        assert_eq!((big.info().image_width, big.info().image_height), (12, 8));
        let (
            Terms::PerChannel {
                channels: small, ..
            },
            Terms::PerChannel {
                channels: large, ..
            },
        ) = (f.terms(), big.terms())
        else {
            panic!("per-channel terms")
        };
        for (a, b) in small.iter().zip(large) {
            let range = |v: &[f16]| {
                v.iter().fold((f32::MAX, f32::MIN), |(lo, hi), x| {
                    (lo.min(x.to_f32()), hi.max(x.to_f32()))
                })
            };
            let ((lo, hi), (blo, bhi)) = (range(&a.spatial), range(&b.spatial));
            assert!(
                blo >= lo - 1e-3 && bhi <= hi + 1e-3 && bhi > blo,
                "{lo} {hi} {blo} {bhi}"
            );
            assert_eq!(a.angular, b.angular);
        }
        assert!(f.resampled(0, 8).is_err());
    }

    /// Two regions of different reflectance, each exactly rank 1 (a diffuse albedo; a grey
    /// gloss): rank 2 globally.
    fn two_regions() -> Btf {
        let mut btf = rank_two(Encoding::LinearF32);
        let views = btf.view_layout().len() as u32;
        for l in 0..btf.light_layout().len() as u32 {
            let mut s = LightSlice::zeroed(Encoding::LinearF32, views, 6, 4);
            for v in 0..views {
                let diffuse = 0.2 + 0.05 * (l % 5) as f32;
                let spec = 0.1 * ((l * 7 + v * 3) % 11) as f32 / 11.0;
                for r in 0..4 {
                    for c in 0..6 {
                        let value = if c < 3 {
                            [0.2 + 0.1 * c as f32, 0.3, 0.1 + 0.15 * r as f32].map(|a| a * diffuse)
                        } else {
                            [1.0 + 0.2 * r as f32; 3].map(|g| g * spec)
                        };
                        s.set_texel(v, c, r, value);
                    }
                }
            }
            btf.insert_slice(l, s).unwrap();
        }
        btf
    }

    #[test]
    fn clustered_terms_fit_each_region_its_own_basis() {
        let src = two_regions();
        let options = |clusters| CompressOptions {
            rank: 1,
            clusters,
            ..CompressOptions::default()
        };
        let clustered = compress(&src, &options(2), &|| {}).unwrap();
        let Terms::Shared {
            clusters,
            cluster_of,
            ..
        } = clustered.terms()
        else {
            panic!("shared terms")
        };
        assert_eq!(*clusters, 2);
        // The regions are the clusters (columns 0..3 and 3..6 of every row).
        for (t, &c) in cluster_of.iter().enumerate() {
            assert_eq!(c == cluster_of[0], t % 6 < 3, "texel {t}: {cluster_of:?}");
        }
        let psnr = psnr_against(&src, &clustered, &|| {}).unwrap();
        assert!(psnr > 55.0, "psnr {psnr}");
        let global = compress(&src, &options(1), &|| {}).unwrap();
        let psnr_global = psnr_against(&src, &global, &|| {}).unwrap();
        assert!(psnr_global < psnr - 15.0, "{psnr_global} vs {psnr}");
        // The sampler agrees with the uncompressed one, bilinear taps across the regions' border
        // included (u = 0.5 is there).
        let options = SampleOptions::default();
        for u in [0.5, 0.02, 0.37, 0.93] {
            let (l, v) = (
                Spherical::from_deg(30.0, 100.0).to_dir(),
                Spherical::from_deg(45.0, 10.0).to_dir(),
            );
            let uv = Vec2::new(u, 0.6);
            let want = sample(&src, uv, l, v, &options).unwrap();
            let got = clustered.sample(uv, l, v, &options);
            for c in 0..3 {
                assert!(
                    (want[c] - got[c]).abs() < 2e-3,
                    "u {u}: {got:?} vs {want:?}"
                );
            }
        }
        // Bytes: both halves' coefficients, and a byte per texel.
        assert_eq!(
            clustered.compressed_bytes(),
            (6 * 4 * 3 + 2 * 24 * 81) * 2 + 6 * 4
        );
        assert_eq!(clustered.resampled(6, 4).unwrap(), clustered);
        assert!(
            clustered
                .terms()
                .to_string()
                .contains("2 clusters of rank 1")
        );
    }

    /// A NaN or an infinity in an HDR slice is read as 0: the factors stay finite, globally and
    /// per cluster, and the rest of the material is still reproduced.
    #[test]
    fn non_finite_input_values_factorise_to_finite_terms() {
        let mut src = two_regions();
        let mut s = src.slice(3).unwrap().clone();
        s.set_texel(5, 1, 2, [f32::NAN, f32::INFINITY, f32::NEG_INFINITY]);
        src.insert_slice(3, s).unwrap();
        for clusters in [1, 2] {
            let options = CompressOptions {
                rank: 2,
                clusters,
                ..CompressOptions::default()
            };
            let f = compress(&src, &options, &|| {}).unwrap();
            let Terms::Shared {
                spatial, angular, ..
            } = f.terms()
            else {
                panic!("shared terms")
            };
            assert!(spatial.iter().chain(angular).all(|v| v.is_finite()));
            let (slice, _) = f.reconstruct_slice(0);
            assert!((0..slice.data().len()).all(|i| slice.data().linear(i).is_finite()));
        }
    }

    #[test]
    fn bad_clusters_are_refused() {
        let (_, f) = compressed(2);
        let Terms::Shared {
            spatial, angular, ..
        } = f.terms().clone()
        else {
            panic!("shared terms")
        };
        let with = |clusters: u32, cluster_of: Vec<u8>, sets: usize| {
            FactorisedBtf::from_terms(
                f.info().clone(),
                Terms::Shared {
                    rank: 2,
                    space: FactorSpace::Linear,
                    spatial: spatial.clone(),
                    angular: angular.repeat(sets),
                    clusters,
                    cluster_of,
                },
            )
        };
        assert!(with(2, vec![0; 24], 2).is_ok());
        assert!(
            with(2, vec![0; 23], 2).is_err(),
            "a texel without a cluster"
        );
        assert!(
            with(2, vec![2; 24], 2).is_err(),
            "a cluster that is not there"
        );
        assert!(
            with(2, vec![0; 24], 1).is_err(),
            "coefficients of one cluster"
        );
        assert!(with(0, Vec::new(), 0).is_err());
        assert!(with(300, vec![0; 24], 300).is_err());
        let src = rank_two(Encoding::Srgb8);
        for clusters in [0, MAX_CLUSTERS + 1] {
            let options = CompressOptions {
                clusters,
                ..CompressOptions::default()
            };
            assert!(compress(&src, &options, &|| {}).is_err());
        }
    }

    #[test]
    fn ratio_counts_half_float_factors_against_8_bit_raw() {
        let (_, f) = compressed(2);
        assert_eq!(f.raw_8bit_bytes(), 24 * 81 * 6 * 4 * 3);
        assert_eq!(f.compressed_bytes(), (2 * 6 * 4 * 3 + 24 * 81 * 2) * 2);
    }

    #[test]
    fn bad_ranks_are_refused() {
        let src = rank_two(Encoding::Srgb8);
        for rank in [0, MAX_RANK + 1] {
            let r = compress(
                &src,
                &CompressOptions {
                    rank,
                    ..CompressOptions::default()
                },
                &|| {},
            );
            assert!(matches!(r, Err(BtfError::RankOutOfRange { .. })));
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn samples_are_finite_and_non_negative(
            lx in -1e6f32..1e6, ly in -1e6f32..1e6, lz in -1e6f32..1e6,
            vx in -1e6f32..1e6, vy in -1e6f32..1e6, vz in -1e6f32..1e6,
            u in -1e6f32..1e6, v in -1e6f32..1e6,
        ) {
            static F: std::sync::OnceLock<FactorisedBtf> = std::sync::OnceLock::new();
            let f = F.get_or_init(|| compressed(2).1);
            let rgb = f.sample(
                Vec2::new(u, v),
                Dir::new(glam::Vec3::new(lx, ly, lz)),
                Dir::new(glam::Vec3::new(vx, vy, vz)),
                &SampleOptions::default(),
            );
            prop_assert!(rgb.iter().all(|c| c.is_finite() && *c >= 0.0), "{rgb:?}");
        }
    }
}
