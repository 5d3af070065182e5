//! The CPU twin of the factorised shader's sampling (`btf_factorised.wgsl`): a factorised
//! material's value at a texture coordinate for given angular weights, and whole decoded slices.
//! Shared terms are linear in the coefficients, so the (light, view) pairs' coefficients are
//! blended first and one sum per texel follows; per-channel terms decode per pair.

use super::{FactorisedBtf, MAX_RANK, Terms, cluster_at};
use crate::atlas::{bilinear_texels, nearest_texel};
use crate::direction::Dir;
use crate::material::{Encoding, LightSlice};
use crate::sampler::{SampleOptions, SampleWeights, SpatialFilter, layout_weights};
use glam::{Vec2, Vec3};
use half::f16;

impl FactorisedBtf {
    /// The decoded images of light `light` (every view), in linear RGB, as `LinearF32`, and how
    /// many texel channels reconstructed below zero (clamped to zero).
    ///
    /// # Panics
    /// When `light` is outside the light layout.
    pub fn reconstruct_slice(&self, light: u32) -> (LightSlice, u64) {
        let (w, h) = (self.info.image_width, self.info.image_height);
        let views = self.view_layout.len() as u32;
        let mut slice = LightSlice::zeroed(Encoding::LinearF32, views, w, h);
        let mut clamped = 0u64;
        let mut count = |v: [f32; 3]| {
            clamped += v.iter().filter(|x| **x < 0.0).count() as u64;
        };
        for view in 0..views {
            let pair = self.pair(light, view);
            match &self.terms {
                Terms::Shared {
                    rank,
                    space,
                    spatial,
                    angular,
                    clusters,
                    cluster_of,
                } => {
                    let k = *rank as usize;
                    let pairs = self.light_layout.len() * self.view_layout.len();
                    let a: Vec<Vec<f32>> = (0..*clusters as usize)
                        .map(|c| {
                            let at = (c * pairs + pair) * k;
                            angular[at..at + k].iter().map(|x| x.to_f32()).collect()
                        })
                        .collect();
                    for row in 0..h {
                        for column in 0..w {
                            let texel = (row * w + column) as usize;
                            let a = &a[cluster_at(cluster_of, texel)];
                            let v = combine_shared(spatial, (w * h) as usize, a, texel);
                            count(v);
                            slice.set_texel(view, column, row, v.map(|x| space.decode(x)));
                        }
                    }
                }
                Terms::PerChannel {
                    color_model,
                    channels,
                } => {
                    let a: [Vec<f32>; 3] = std::array::from_fn(|c| {
                        channels[c]
                            .coefficients(pair)
                            .iter()
                            .map(|x| x.to_f32())
                            .collect()
                    });
                    for row in 0..h {
                        for column in 0..w {
                            let texel = (row * w + column) as usize;
                            let value = std::array::from_fn(|c| {
                                dot(&a[c], channels[c].texel(texel).iter().map(|x| x.to_f32()))
                            });
                            let rgb = color_model.to_rgb(value);
                            count(rgb);
                            slice.set_texel(view, column, row, rgb.map(non_negative));
                        }
                    }
                }
                Terms::Quantised(q) => {
                    for row in 0..h {
                        for column in 0..w {
                            let texel = (row * w + column) as usize;
                            let v = q.encoded(&[(texel, 1.0)], &[(pair, 1.0)]);
                            count(v);
                            slice.set_texel(view, column, row, v.map(|x| q.space().decode(x)));
                        }
                    }
                }
            }
        }
        (slice, clamped)
    }

    /// The material's linear RGB at `uv` for `light` and `view` in the tangent frame, with the
    /// exact angular weights of [`crate::sampler`] (every light is resident, so nothing is
    /// renormalised).
    pub fn sample(&self, uv: Vec2, light: Dir, view: Dir, options: &SampleOptions) -> [f32; 3] {
        let weights = layout_weights(&self.light_layout, &self.view_layout, light, view, options);
        self.sample_weighted(uv, &weights, options.spatial)
    }

    /// The value at `uv` for given angular weights (exact, or from the lookup maps as the GPU
    /// reads them: then this is the CPU twin of the factorised WGSL path). The spatial filter
    /// acts on the spatial maps (they have no mip chain: trilinear is bilinear). Shared terms are
    /// linear in the coefficients: the pairs' coefficients are blended first, and the value is
    /// decoded from the factor space after. Per-channel terms are decoded per (light, view) pair
    /// (the colour model is not linear) and the decoded colours are blended, as the images would
    /// be. The horizon scale comes last.
    pub fn sample_weighted(
        &self,
        uv: Vec2,
        weights: &SampleWeights,
        spatial: SpatialFilter,
    ) -> [f32; 3] {
        if weights.scale == 0.0 {
            return [0.0; 3];
        }
        let (w, h) = (self.info.image_width, self.info.image_height);
        let texels = spatial_texels(uv, w, h, spatial);
        let pairs = || {
            weights.light.iter().flat_map(move |(l, wl)| {
                weights
                    .view
                    .iter()
                    .map(move |(v, wv)| (self.pair(l, v), wl * wv))
            })
        };
        let rgb = match &self.terms {
            Terms::Shared {
                rank,
                space,
                spatial,
                angular,
                cluster_of,
                ..
            } => {
                let k = *rank as usize;
                let set = self.light_layout.len() * self.view_layout.len() * k;
                let mut coefficients = [0.0f32; MAX_RANK as usize];
                let coefficients = &mut coefficients[..k];
                // The blend of the texel's cluster's coefficients, made again only when the
                // cluster changes (the GPU visits the texels in the same order).
                let mut blended_for = None;
                let mut acc = [0.0f32; 3];
                for &(texel, weight) in &texels {
                    let cluster = cluster_at(cluster_of, texel);
                    if blended_for != Some(cluster) {
                        coefficients.fill(0.0);
                        let angular = &angular[cluster * set..];
                        for (pair, weight) in pairs() {
                            for (acc, c) in coefficients.iter_mut().zip(&angular[pair * k..]) {
                                *acc += weight * c.to_f32();
                            }
                        }
                        blended_for = Some(cluster);
                    }
                    let t = combine_shared(spatial, (w * h) as usize, coefficients, texel);
                    for c in 0..3 {
                        acc[c] += weight * t[c];
                    }
                }
                acc.map(|x| space.decode(x))
            }
            Terms::PerChannel {
                color_model,
                channels,
            } => {
                // Each channel's maps filtered once; then one decode per pair.
                let mut filtered = [[0.0f32; MAX_RANK as usize]; 3];
                for (c, channel) in channels.iter().enumerate() {
                    for &(texel, weight) in &texels {
                        for (acc, s) in filtered[c].iter_mut().zip(channel.texel(texel)) {
                            *acc += weight * s.to_f32();
                        }
                    }
                }
                let mut acc = [0.0f32; 3];
                for (pair, weight) in pairs() {
                    let value = std::array::from_fn(|c| {
                        let k = channels[c].rank as usize;
                        dot(
                            &filtered[c][..k],
                            channels[c].coefficients(pair).iter().map(|x| x.to_f32()),
                        )
                    });
                    let rgb = color_model.to_rgb(value).map(non_negative);
                    for c in 0..3 {
                        acc[c] += weight * rgb[c];
                    }
                }
                acc
            }
            Terms::Quantised(q) => {
                let pairs: Vec<(usize, f32)> = pairs().collect();
                q.encoded(&texels, &pairs).map(|x| q.space().decode(x))
            }
        };
        rgb.map(|x| non_negative(x) * weights.scale)
    }
}

/// Shared terms' spatial maps at `uv`, filtered: `s_k(uv)` for each of the `k` terms.
pub(super) fn filtered_terms(
    maps: &[f16],
    k: usize,
    uv: Vec2,
    w: u32,
    h: u32,
    spatial: SpatialFilter,
) -> Vec<Vec3> {
    let mut filtered = vec![Vec3::ZERO; k];
    for (texel, weight) in spatial_texels(uv, w, h, spatial) {
        for (kk, f) in filtered.iter_mut().enumerate() {
            let o = (kk * (w * h) as usize + texel) * 3;
            *f += weight * Vec3::new(maps[o].to_f32(), maps[o + 1].to_f32(), maps[o + 2].to_f32());
        }
    }
    filtered
}

/// The texels a spatial filter reads at `uv` (`row_from_top * width + column`) and their
/// weights: the nearest, or btf-core's four bilinear taps (the maps have no mips).
pub(super) fn spatial_texels(
    uv: Vec2,
    w: u32,
    h: u32,
    spatial: SpatialFilter,
) -> Vec<(usize, f32)> {
    match spatial {
        SpatialFilter::Nearest => {
            let (c, r) = nearest_texel(uv, w, h);
            vec![((r * w + c) as usize, 1.0)]
        }
        SpatialFilter::Bilinear | SpatialFilter::Trilinear => bilinear_texels(uv, w, h)
            .into_iter()
            .map(|(c, r, weight)| ((r * w + c) as usize, weight))
            .collect(),
    }
}

/// `Σ_k coefficients[k] s_k(texel)` of shared terms (`spatial` `[k][texel][rgb]`, `texels` per
/// map), in the factor space.
#[inline]
pub(super) fn combine_shared(
    spatial: &[f16],
    texels: usize,
    coefficients: &[f32],
    texel: usize,
) -> [f32; 3] {
    let mut acc = [0.0f32; 3];
    for (k, &a) in coefficients.iter().enumerate() {
        let o = (k * texels + texel) * 3;
        for (c, value) in acc.iter_mut().enumerate() {
            *value += a * spatial[o + c].to_f32();
        }
    }
    acc
}

#[inline]
pub(super) fn dot(a: &[f32], b: impl Iterator<Item = f32>) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Negative and NaN to zero, infinity to the largest float.
#[inline]
pub(super) fn non_negative(x: f32) -> f32 {
    if x > 0.0 { x.min(f32::MAX) } else { 0.0 }
}
