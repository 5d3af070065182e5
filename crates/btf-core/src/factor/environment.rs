//! The factorised material under an environment, the CPU twin of the shader's environment sum:
//! the exact sum over the material's light directions, the moments a quadrature's cells give
//! them, and the fitted mode (the sun as a light, a quadratic against the moments).

use super::sample::{filtered_terms, non_negative};
use super::{FactorSpace, FactorisedBtf, Terms};
use crate::direction::Dir;
use crate::environment::{MOMENTS, Quadratic, Quadrature, moment_monomials};
use crate::layout::AngularWeights;
use crate::sampler::{AngularMode, SampleWeights, SpatialFilter};
use glam::{Vec2, Vec3};
use half::f16;

impl FactorisedBtf {
    /// The material at `uv` under an environment: `view_scale · Σ E · B(uv, l, view)` over
    /// `lights` (light index and the energy its quadrature cell receives, in the order given),
    /// with view weights `view` (the environment's radiance convention is in
    /// [`crate::environment`]). The CPU twin of the factorised shader's environment sum: the
    /// spatial terms are filtered once, and the loop over lights runs on the angular
    /// coefficients alone (the view taps' blend, dotted with the filtered terms). Each light's
    /// value is decoded and clamped at zero by itself, as [`Self::sample_weighted`] does: summing
    /// the energy-weighted coefficients first costs the same, but lets a partial sum go negative,
    /// and a progressive frame's clamp of it then biases the mean (by up to 25/255 in
    /// tests/integration/gpu_cpu.rs's linear-space case). Clustered and per-channel terms (no GPU path yet)
    /// sum [`Self::sample_weighted`] light by light.
    pub fn sample_environment(
        &self,
        uv: Vec2,
        view: &AngularWeights,
        view_scale: f32,
        lights: &[(u32, Vec3)],
        spatial: SpatialFilter,
    ) -> [f32; 3] {
        let (w, h) = (self.info.image_width, self.info.image_height);
        let Terms::Shared {
            rank,
            space,
            spatial: maps,
            angular,
            clusters: 1,
            ..
        } = &self.terms
        else {
            let mut acc = Vec3::ZERO;
            for &(light, energy) in lights {
                let weights = SampleWeights {
                    light: AngularWeights::single(light),
                    view: *view,
                    scale: view_scale,
                };
                acc += energy * Vec3::from(self.sample_weighted(uv, &weights, spatial));
            }
            return acc.to_array().map(non_negative);
        };
        let k = *rank as usize;
        let filtered = filtered_terms(maps, k, uv, w, h, spatial);
        // The view taps' blend of light `light`'s coefficients.
        let mut blended = vec![0.0f32; k];
        let blend = |light: u32, blended: &mut [f32]| {
            blended.fill(0.0);
            for (v, wv) in view.iter() {
                let pair = self.pair(light, v);
                for (b, c) in blended.iter_mut().zip(&angular[pair * k..(pair + 1) * k]) {
                    *b += wv * c.to_f32();
                }
            }
        };
        let mut acc = Vec3::ZERO;
        for &(light, energy) in lights {
            blend(light, &mut blended);
            let encoded: Vec3 = blended.iter().zip(&filtered).map(|(b, f)| *b * *f).sum();
            let value = encoded.to_array().map(|x| non_negative(space.decode(x)));
            acc += energy * Vec3::from(value);
        }
        let rgb = acc.to_array();
        rgb.map(|x| non_negative(x * view_scale))
    }

    /// The fitted mode's table (global shared terms only, else `None`): for view `v`, monomial
    /// `m` of [`moment_monomials`] and term `k`, `Σ_i w_i m(l_i) a_k(i, v)` over `quadrature`'s
    /// directions, at `[(v * MOMENTS + m) * rank + k]`, rounded to half floats (as the GPU
    /// holds them, among the coefficients). Linear in the angular coefficients, so made once
    /// per material, whatever the environment.
    pub fn environment_moments(&self, quadrature: &Quadrature) -> Option<Vec<f32>> {
        let Terms::Shared {
            rank,
            angular,
            clusters: 1,
            ..
        } = &self.terms
        else {
            return None;
        };
        let k = *rank as usize;
        let views = self.view_layout.len();
        let mut out = vec![0.0f32; views * MOMENTS * k];
        for (light, (d, w)) in quadrature
            .directions
            .iter()
            .zip(&quadrature.weights)
            .enumerate()
        {
            let m = moment_monomials(*d);
            for v in 0..views {
                let pair = self.pair(light as u32, v as u32);
                let a = &angular[pair * k..(pair + 1) * k];
                for (mm, mv) in m.iter().enumerate() {
                    let row = &mut out[(v * MOMENTS + mm) * k..][..k];
                    for (o, c) in row.iter_mut().zip(a) {
                        *o += w * mv * c.to_f32();
                    }
                }
            }
        }
        Some(out.into_iter().map(|x| f16::from_f32(x).to_f32()).collect())
    }

    /// The fitted mode's moments for both view modes (global shared terms only, else `None`):
    /// per view ([`Self::environment_moments`]), and blended over the view taps of `view_map`
    /// (the view layout's interpolated map) at each texel of a [`FittedMoments::MAP_RESOLUTION`]
    /// square map.
    pub fn fitted_moments(
        &self,
        quadrature: &Quadrature,
        view_map: &crate::angular_map::AngularMap,
    ) -> Option<FittedMoments> {
        let per_view = self.environment_moments(quadrature)?;
        let row = MOMENTS * self.rank() as usize;
        let r = FittedMoments::MAP_RESOLUTION;
        let map = (0..r * r)
            .flat_map(|i| {
                let uv = Vec2::new((i % r) as f32 + 0.5, (i / r) as f32 + 0.5) / r as f32;
                let taps = view_map.lookup(Dir::new(crate::angular_map::hemi_oct_dir(uv)));
                blend_rows(&per_view, row, &taps.weights)
                    .into_iter()
                    .map(|x| f16::from_f32(x).to_f32())
            })
            .collect();
        Some(FittedMoments { row, per_view, map })
    }

    /// The fitted mode's sum at `uv` without the sun (a directional light of its own):
    /// `view_scale · Σ_i E_i B(uv, l_i, view)` with `E_i = w_i P(l_i)` for the quadratic `P`
    /// (tangent frame, intensity in it), for global shared terms (else `None`). `moments` are
    /// the fragment's (`FittedMoments::at` its view): `Σ_m P_m Σ_k s_k(uv) C_mk` on the folded
    /// quadratic ([`Quadratic::folded`]), clamped at zero in the linear space, and in the sRGB
    /// space `W · decode(that / W)` with `W = Σ_m P_m Q_m`, `Q` the quadrature's own
    /// [`Quadrature::moments`] (environment::fit says why). The CPU twin of the shader's
    /// `sample_fitted`.
    pub fn sample_fitted(
        &self,
        uv: Vec2,
        moments: &[f32],
        view_scale: f32,
        quadratic: &Quadratic,
        quadrature: &Quadrature,
        spatial: SpatialFilter,
    ) -> Option<[f32; 3]> {
        let (w, h) = (self.info.image_width, self.info.image_height);
        let k = self.rank() as usize;
        let Terms::Shared {
            space,
            spatial: maps,
            clusters: 1,
            ..
        } = &self.terms
        else {
            return None;
        };
        if moments.len() != MOMENTS * k {
            return None;
        }
        let space = *space;
        let filtered = filtered_terms(maps, k, uv, w, h, spatial);
        let mut encoded = Vec3::ZERO;
        for (row, p) in moments.chunks_exact(k).zip(quadratic.folded()) {
            let term: Vec3 = row.iter().zip(&filtered).map(|(c, f)| *c * *f).sum();
            encoded += p * term;
        }
        let value = match space {
            FactorSpace::Linear => encoded,
            FactorSpace::Srgb => {
                let q = quadrature.moments();
                let total: Vec3 = quadratic
                    .coefficients
                    .iter()
                    .zip(q)
                    .map(|(p, q)| *p * q)
                    .sum();
                Vec3::from_array(std::array::from_fn(|c| {
                    if total[c] > 0.0 {
                        total[c] * space.decode(encoded[c] / total[c])
                    } else {
                        0.0
                    }
                }))
            }
        };
        Some(value.to_array().map(|x| non_negative(x * view_scale)))
    }
}

/// A factorised material's fitted-mode moments, as the GPU holds them (after the coefficient
/// pairs): per view, and blended over the interpolated view taps on a square hemi-octahedral
/// map, so that with interpolated views a fragment reads one blend instead of blending up to
/// four views' moments itself. The map's texels are coarser than the lookup map's: the view
/// weights are those at a texel's centre (the error is measured in docs/environment.md).
#[derive(Clone, Debug, PartialEq)]
pub struct FittedMoments {
    /// Values per view or texel: [`MOMENTS`] x rank.
    row: usize,
    /// `[view][m][k]`.
    per_view: Vec<f32>,
    /// `[texel][m][k]`, texels row-major (row `y` at map v in `[y / R, (y + 1) / R)`).
    map: Vec<f32>,
}

impl FittedMoments {
    /// Texels per side of the blended map (the shaders' `MOMENT_MAP_RESOLUTION`).
    pub const MAP_RESOLUTION: u32 = 64;

    /// The moments per view, `[view][m][k]`.
    pub fn per_view(&self) -> &[f32] {
        &self.per_view
    }

    /// The blended map, `[texel][m][k]`.
    pub fn map(&self) -> &[f32] {
        &self.map
    }

    /// The moments a fragment seeing `view` (tangent frame) reads, `[m][k]`: in
    /// [`AngularMode::Interpolated`] the map's texel containing it, else the per-view moments
    /// blended by `weights` (the view's lookup).
    pub fn at(&self, view: Vec3, mode: AngularMode, weights: &AngularWeights) -> Vec<f32> {
        match mode {
            AngularMode::Interpolated => {
                let r = Self::MAP_RESOLUTION;
                let t = crate::angular_map::hemi_oct_uv(view) * r as f32;
                // `as` saturates (NaN to 0), like the shader's clamp.
                let (x, y) = ((t.x as u32).min(r - 1), (t.y as u32).min(r - 1));
                self.map[(y * r + x) as usize * self.row..][..self.row].to_vec()
            }
            _ => blend_rows(&self.per_view, self.row, weights),
        }
    }
}

/// `Σ_t w_t rows[v_t]` over `weights`' taps, rows of `row` values.
pub(super) fn blend_rows(rows: &[f32], row: usize, weights: &AngularWeights) -> Vec<f32> {
    let mut out = vec![0.0f32; row];
    for (v, w) in weights.iter() {
        for (o, c) in out.iter_mut().zip(&rows[v as usize * row..][..row]) {
            *o += w * c;
        }
    }
    out
}
