//! Factorised BTFs: every light and view direction of a material in bounded memory.
//!
//! The BTF is a matrix `X` with one row per (pixel, colour channel) and one column per (light,
//! view) pair; it is approximated by `rank` terms, `X ≈ Σ_k s_k a_kᵀ`: `rank` RGB *spatial maps*
//! `s_k` (images the size of the material's) and `rank` *angular coefficients* per (light, view)
//! pair `a_k` (one shared set for all three channels, so a map's colour stays with its pixels).
//! The factors come from a randomised SVD that streams the light slices ([`svd`]), so the full
//! matrix is never in memory.
//!
//! Decoding is linear in the angular coefficients, which is what makes full light x view
//! interpolation cheap: the sampler blends the coefficients of the (up to 16) (light, view)
//! pairs the layouts choose, with exactly the weights of [`crate::sampler`], and then evaluates
//! one `rank`-term sum per texel. The factorisation happens in a [`FactorSpace`]; in the sRGB
//! space the blend and the spatial filter act on display-encoded values, and the result is
//! decoded to linear after them. Both factors are stored as half floats.

#[cfg(feature = "compress")]
mod compress;
pub mod file;
#[cfg(feature = "compress")]
pub mod svd;

#[cfg(feature = "compress")]
pub use compress::{CompressOptions, compress, psnr_against};

use crate::atlas::{bilinear_texels, nearest_texel};
use crate::direction::Dir;
use crate::error::{BtfError, Problem};
use crate::layout::Layout;
use crate::material::{Encoding, LightSlice, MaterialInfo};
use crate::sampler::{SampleOptions, SampleWeights, SpatialFilter, layout_weights};
use crate::tonemap::{srgb_decode, srgb_encode};
use glam::Vec2;
use half::f16;
use serde::{Deserialize, Serialize};
use std::fmt;
#[cfg(feature = "compress")]
pub use svd::SvdOptions;

/// The `kind` a factorised package's `material.json` declares.
pub const FACTORISED_KIND: &str = "factorised";
/// The largest rank accepted.
pub const MAX_RANK: u32 = 256;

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
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "srgb" => Ok(FactorSpace::Srgb),
            "linear" => Ok(FactorSpace::Linear),
            _ => Err(format!(
                "unknown factor space '{s}': expected srgb or linear"
            )),
        }
    }
}

/// A material as `rank` spatial maps and angular coefficients, every light resident.
#[derive(Clone, Debug, PartialEq)]
pub struct FactorisedBtf {
    info: MaterialInfo,
    light_layout: Layout,
    view_layout: Layout,
    rank: u32,
    space: FactorSpace,
    /// `[k][row_from_top][column][rgb]`.
    spatial: Vec<f16>,
    /// `[light][view][k]`.
    angular: Vec<f16>,
}

impl FactorisedBtf {
    /// Assembles a factorised material from its factors, checking their sizes and values.
    pub fn new(
        info: MaterialInfo,
        rank: u32,
        space: FactorSpace,
        spatial: Vec<f16>,
        angular: Vec<f16>,
    ) -> Result<FactorisedBtf, BtfError> {
        let name = || std::path::PathBuf::from(&info.name);
        let light_layout = Layout::new(info.light_layout.clone())
            .map_err(|e| BtfError::bad(name(), Problem::Layout(e)))?;
        let view_layout = Layout::new(info.view_layout.clone())
            .map_err(|e| BtfError::bad(name(), Problem::Layout(e)))?;
        info.check_dimensions()
            .map_err(|p| BtfError::bad(name(), p))?;
        if !(1..=MAX_RANK).contains(&rank) {
            return Err(BtfError::RankOutOfRange {
                rank,
                max: MAX_RANK,
            });
        }
        let pixels = info.image_width as usize * info.image_height as usize;
        let pairs = light_layout.len() * view_layout.len();
        let (want_spatial, want_angular) = (rank as usize * pixels * 3, pairs * rank as usize);
        if spatial.len() != want_spatial || angular.len() != want_angular {
            return Err(BtfError::ShapeMismatch {
                expected: format!(
                    "rank {rank}'s {want_spatial} spatial and {want_angular} angular values"
                ),
                found: format!(
                    "{} spatial and {} angular values",
                    spatial.len(),
                    angular.len()
                ),
            });
        }
        Ok(FactorisedBtf {
            info,
            light_layout,
            view_layout,
            rank,
            space,
            spatial,
            angular,
        })
    }

    /// Name, layouts, image size, and the encoding of the material it was made from.
    pub fn info(&self) -> &MaterialInfo {
        &self.info
    }
    /// The light layout.
    pub fn light_layout(&self) -> &Layout {
        &self.light_layout
    }
    /// The view layout.
    pub fn view_layout(&self) -> &Layout {
        &self.view_layout
    }
    /// Terms kept.
    pub fn rank(&self) -> u32 {
        self.rank
    }
    /// The space the factors approximate.
    pub fn space(&self) -> FactorSpace {
        self.space
    }
    /// All spatial maps, `[k][row_from_top][column][rgb]`.
    pub fn spatial(&self) -> &[f16] {
        &self.spatial
    }
    /// All angular coefficients, `[light][view][k]`.
    pub fn angular(&self) -> &[f16] {
        &self.angular
    }

    /// The `rank` coefficients of one (light, view) pair.
    ///
    /// # Panics
    /// When `light` or `view` is outside its layout.
    pub fn coefficients(&self, light: u32, view: u32) -> &[f16] {
        let pair = light as usize * self.view_layout.len() + view as usize;
        let k = self.rank as usize;
        &self.angular[pair * k..(pair + 1) * k]
    }

    /// Bytes of both factors as stored (half floats).
    pub fn compressed_bytes(&self) -> usize {
        (self.spatial.len() + self.angular.len()) * 2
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

    fn map_offset(&self, k: usize, column: u32, row_from_top: u32) -> usize {
        let (w, h) = (
            self.info.image_width as usize,
            self.info.image_height as usize,
        );
        ((k * h + row_from_top as usize) * w + column as usize) * 3
    }

    /// `Σ_k coefficients[k] s_k(texel)`, in the factor space.
    #[inline]
    fn combine_texel(&self, coefficients: &[f32], column: u32, row_from_top: u32) -> [f32; 3] {
        let mut acc = [0.0f32; 3];
        for (k, &a) in coefficients.iter().enumerate() {
            let o = self.map_offset(k, column, row_from_top);
            for (c, value) in acc.iter_mut().enumerate() {
                *value += a * self.spatial[o + c].to_f32();
            }
        }
        acc
    }

    /// The decoded image (light, view), in linear RGB, as a one-view slice of `LinearF32`.
    ///
    /// # Panics
    /// When `light` is outside the light layout.
    pub fn reconstruct_slice(&self, light: u32) -> LightSlice {
        let (w, h) = (self.info.image_width, self.info.image_height);
        let views = self.view_layout.len() as u32;
        let mut slice = LightSlice::zeroed(Encoding::LinearF32, views, w, h);
        for view in 0..views {
            let a: Vec<f32> = self
                .coefficients(light, view)
                .iter()
                .map(|c| c.to_f32())
                .collect();
            for row in 0..h {
                for column in 0..w {
                    let v = self.combine_texel(&a, column, row);
                    slice.set_texel(view, column, row, v.map(|x| self.space.decode(x)));
                }
            }
        }
        slice
    }

    /// The material's linear RGB at `uv` for `light` and `view` in the tangent frame, with the
    /// exact angular weights of [`crate::sampler`] (every light is resident, so nothing is
    /// renormalised).
    pub fn sample(&self, uv: Vec2, light: Dir, view: Dir, options: &SampleOptions) -> [f32; 3] {
        let weights = layout_weights(&self.light_layout, &self.view_layout, light, view, options);
        self.sample_weighted(uv, &weights, options.spatial)
    }

    /// The value at `uv` for given angular weights (exact, or from the lookup maps as the GPU
    /// reads them: then this is the CPU twin of the factorised WGSL path). The blend of
    /// coefficients and the spatial filter act in the factor space, then the value is decoded and
    /// the horizon scale applied.
    pub fn sample_weighted(
        &self,
        uv: Vec2,
        weights: &SampleWeights,
        spatial: SpatialFilter,
    ) -> [f32; 3] {
        if weights.scale == 0.0 {
            return [0.0; 3];
        }
        let mut coefficients = [0.0f32; MAX_RANK as usize];
        let coefficients = &mut coefficients[..self.rank as usize];
        for (l, wl) in weights.light.iter() {
            for (v, wv) in weights.view.iter() {
                let w = wl * wv;
                for (acc, c) in coefficients.iter_mut().zip(self.coefficients(l, v)) {
                    *acc += w * c.to_f32();
                }
            }
        }
        let (w, h) = (self.info.image_width, self.info.image_height);
        let encoded = match spatial {
            SpatialFilter::Nearest => {
                let (c, r) = nearest_texel(uv, w, h);
                self.combine_texel(coefficients, c, r)
            }
            // The spatial maps have no mip chain: trilinear is bilinear on them.
            SpatialFilter::Bilinear | SpatialFilter::Trilinear => {
                let mut acc = [0.0f32; 3];
                for (c, r, weight) in bilinear_texels(uv, w, h) {
                    let t = self.combine_texel(coefficients, c, r);
                    for k in 0..3 {
                        acc[k] += weight * t[k];
                    }
                }
                acc
            }
        };
        encoded.map(|x| self.space.decode(x) * weights.scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Spherical;
    use crate::layout::{LayoutSpec, UniformGrid};
    use crate::material::Btf;
    use crate::sampler::{AngularMode, HorizonPolicy, sample};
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
        assert_eq!(f.space(), FactorSpace::Linear);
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
