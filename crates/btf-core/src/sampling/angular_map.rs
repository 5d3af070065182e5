//! Angular lookup maps: how the GPU finds the measured directions around a query direction, and
//! their weights, with one texel fetch instead of a search.
//!
//! Per layout and angular mode, a square map over the hemisphere holds in every texel the
//! weights of that mode ([`crate::sampler::axis_weights`]) at the texel's centre, past-the-last-
//! ring clamping included, and the horizon fade ([`Layout::horizon_fade`]). The shader reads the
//! texel that contains its direction; so does [`AngularMap::lookup`], the CPU twin, so GPU = CPU
//! stays exact. The map's error against the exact weights is a matter of resolution only: it is
//! measured by [`weight_error`] and priced in the trade study.
//!
//! Parameterisation: hemi-octahedral. A direction `p` (z clamped to 0 from below) is projected
//! onto the octahedron, `a = p.xy / (|x| + |y| + z)`, a diamond `|a.x| + |a.y| <= 1`, and turned
//! by 45° onto the square: `s = (a.x + a.y, a.x - a.y)` in `[-1, 1]²`, map uv `(s + 1) / 2`. The
//! pole is the centre and the horizon the border; it is continuous everywhere inside the
//! hemisphere (the folds of the octahedron are lines, not seams), has no azimuth wrap, and needs
//! no trigonometry. Texel solid angles stay within a factor of 5 of each other (an equal-area map
//! would need trigonometry per lookup; the resolution pays for the difference instead). The
//! projection is scale-invariant, so clamping a direction below the horizon onto it
//! ([`Dir::clamped_to_hemisphere`]) is just `z = max(z, 0)`; straight down (no azimuth) maps to
//! the tangent, as there.
//!
//! Texel format, `Rgba32Uint` (16 bytes), taps sorted by weight (largest first) and unused taps
//! last with weight 0:
//! - x: index 0 | index 1 << 16,
//! - y: index 2 | index 3 << 16,
//! - z: weight 0 | weight 1 << 16, in units of 1 / [`WEIGHT_ONE`],
//! - w: weight 2 | fade << 16; weight 3 is `WEIGHT_ONE` minus weights 0 to 2, so the weights of
//!   a texel sum to exactly 1.
//!
//! Keep in sync with `crates/render/shaders/angular.wgsl`.

use crate::direction::Dir;
use crate::layout::{AngularWeights, Layout, MAX_DIRECTIONS};
use crate::sampler::{
    AngularMode, HorizonPolicy, SampleOptions, SampleWeights, axis_weights, with_stand_in,
};
use glam::{Vec2, Vec3};
use std::sync::Arc;

/// The weight 1 in a texel's 16-bit weights.
pub const WEIGHT_ONE: u32 = 0xffff;
/// The most (light, view) pairs one direction pair blends: four taps on each axis (`MAX_PAIRS`).
pub const MAX_PAIRS: u32 = 16;

/// Texels per side of the maps the renderer bakes: the smallest resolution whose ΔE2000 against
/// ground truth the trade study cannot tell from the exact weights (`docs/tradeoff`).
pub const DEFAULT_RESOLUTION: u32 = 256;

/// How a map is baked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapSpec {
    /// Texels per side.
    pub resolution: u32,
    /// Bits per stored weight: 16 (the renderer's), or 8 to measure what a smaller encoding
    /// would cost. Either way the texel format is the same.
    pub weight_bits: u32,
    /// The tap threshold τ in `[0, 0.25)`, an approximation for speed: every interpolated
    /// weight is lowered by τ and the rest renormalised, `w' = max(w - τ, 0) / Σ max(w - τ, 0)`,
    /// so taps whose weight is below τ drop out (fewer texture fetches) while the weights stay
    /// continuous over the hemisphere and exact at measured directions. 0 is the exact
    /// interpolation; its cost in error is measured in the trade study.
    pub tap_threshold: f32,
}

impl Default for MapSpec {
    fn default() -> Self {
        MapSpec {
            resolution: DEFAULT_RESOLUTION,
            weight_bits: 16,
            tap_threshold: 0.0,
        }
    }
}

/// The largest tap threshold: with four taps the largest weight is at least 1/4, so a lower
/// threshold always leaves one.
pub const MAX_TAP_THRESHOLD: f32 = 0.24;

/// `weights` with the tap threshold `tau` applied ([`MapSpec::tap_threshold`]).
pub fn threshold_taps(weights: &AngularWeights, tau: f32) -> AngularWeights {
    let tau = if tau.is_finite() {
        tau.clamp(0.0, MAX_TAP_THRESHOLD)
    } else {
        0.0
    };
    if tau == 0.0 || weights.len() < 2 {
        return *weights;
    }
    let total: f32 = weights.iter().map(|(_, w)| (w - tau).max(0.0)).sum();
    if total <= 0.0 {
        return *weights;
    }
    let mut out = AngularWeights::default();
    for (i, w) in weights.iter() {
        out.push(i, (w - tau).max(0.0) / total);
    }
    out
}

/// The map uv in `[0, 1]²` of a direction (tangent frame; any length, any sign of z).
pub fn hemi_oct_uv(dir: Vec3) -> Vec2 {
    let p = Vec3::new(dir.x, dir.y, dir.z.max(0.0));
    let n = p.x.abs() + p.y.abs() + p.z;
    // Not `n > 0` alone: NaN components fail it too and go to the tangent. (One reciprocal, as
    // the shader computes it, so both pick the same texel.)
    let a = if n > 0.0 && n.is_finite() {
        Vec2::new(p.x, p.y) * (1.0 / n)
    } else {
        Vec2::X
    };
    Vec2::new(a.x + a.y, a.x - a.y) * 0.5 + Vec2::splat(0.5)
}

/// The unit direction at map uv `uv` (the inverse of [`hemi_oct_uv`] on the hemisphere).
pub fn hemi_oct_dir(uv: Vec2) -> Vec3 {
    let s = (uv.clamp(Vec2::ZERO, Vec2::ONE) * 2.0) - Vec2::ONE;
    let a = Vec2::new(s.x + s.y, s.x - s.y) * 0.5;
    let z = (1.0 - a.x.abs() - a.y.abs()).max(0.0);
    Vec3::new(a.x, a.y, z).normalize()
}

/// What one texel says: the weights and the horizon fade.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MapLookup {
    /// Weights, largest first; they sum to 1.
    pub weights: AngularWeights,
    /// The horizon fade at the texel (1 up to the last ring).
    pub fade: f32,
}

/// One layout's map for one angular mode.
#[derive(Clone, Debug, PartialEq)]
pub struct AngularMap {
    resolution: u32,
    /// Row-major, row `y` holding map v in `[y / resolution, (y + 1) / resolution)`.
    texels: Vec<[u32; 4]>,
}

impl AngularMap {
    /// Bakes the map of `layout` for `mode`. Resolutions are clamped to 1..=4096 and weight bits
    /// to 8 or 16.
    pub fn bake(layout: &Layout, mode: AngularMode, spec: MapSpec) -> AngularMap {
        debug_assert!(layout.len() <= MAX_DIRECTIONS && MAX_DIRECTIONS <= 1 << 16);
        let resolution = spec.resolution.clamp(1, 4096);
        let levels = if spec.weight_bits <= 8 {
            0xff
        } else {
            WEIGHT_ONE
        };
        let texels = crate::parallel::map_range(resolution * resolution, |i| {
            let (x, y) = (i % resolution, i / resolution);
            let uv = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) / resolution as f32;
            let dir = Dir::new(hemi_oct_dir(uv));
            let weights = threshold_taps(&axis_weights(layout, dir, mode), spec.tap_threshold);
            encode(&weights, layout.horizon_fade(dir), levels)
        });
        AngularMap { resolution, texels }
    }

    /// Texels per side.
    pub fn resolution(&self) -> u32 {
        self.resolution
    }

    /// The texels, row-major (the GPU texture's rows in order).
    pub fn texels(&self) -> &[[u32; 4]] {
        &self.texels
    }

    /// Bytes on the GPU.
    pub fn byte_len(&self) -> usize {
        self.texels.len() * 16
    }

    /// The texel (column, row) containing `dir`.
    pub fn texel_of(&self, dir: Vec3) -> (u32, u32) {
        let uv = hemi_oct_uv(dir) * self.resolution as f32;
        let last = self.resolution - 1;
        // `as` saturates (NaN to 0), like the shader's clamp.
        ((uv.x as u32).min(last), (uv.y as u32).min(last))
    }

    /// The weights and fade for `dir`: the texel containing it, as the GPU reads it.
    pub fn lookup(&self, dir: Dir) -> MapLookup {
        let (x, y) = self.texel_of(dir.vec());
        decode(self.texels[(y * self.resolution + x) as usize])
    }
}

/// Packs weights (any order) and a fade into a texel, quantising weights to `levels` steps
/// (cumulatively, so the quantised weights still sum to 1).
fn encode(weights: &AngularWeights, fade: f32, levels: u32) -> [u32; 4] {
    let mut taps: Vec<(u32, f32)> = weights.iter().collect();
    if taps.is_empty() {
        taps.push((0, 1.0));
    }
    taps.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let total: f32 = taps.iter().map(|t| t.1).sum();
    let mut quantised: Vec<(u32, u32)> = Vec::with_capacity(4);
    let (mut cumulative, mut previous) = (0.0f64, 0u32);
    for &(index, w) in &taps {
        cumulative += (w / total) as f64;
        let step = ((cumulative * levels as f64).round() as u32).min(levels);
        let q = (step - previous) * (WEIGHT_ONE / levels);
        previous = step;
        if q > 0 {
            quantised.push((index, q));
        }
    }
    // Rounding can reorder near-equal weights; the shader relies on zeros coming last.
    quantised.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut idx = [0u32; 4];
    let mut q = [0u32; 4];
    for (k, &(i, w)) in quantised.iter().enumerate() {
        idx[k] = i;
        q[k] = w;
    }
    let fade_q = (fade.clamp(0.0, 1.0) * WEIGHT_ONE as f32).round() as u32;
    [
        idx[0] | idx[1] << 16,
        idx[2] | idx[3] << 16,
        q[0] | q[1] << 16,
        q[2] | fade_q << 16,
    ]
}

/// Unpacks a texel.
pub fn decode(texel: [u32; 4]) -> MapLookup {
    let lo = |w: u32| w & 0xffff;
    let hi = |w: u32| w >> 16;
    let q = [lo(texel[2]), hi(texel[2]), lo(texel[3])];
    let q3 = WEIGHT_ONE.saturating_sub(q[0] + q[1] + q[2]);
    let indices = [lo(texel[0]), hi(texel[0]), lo(texel[1]), hi(texel[1])];
    let mut weights = AngularWeights::default();
    for (k, w) in q.into_iter().chain([q3]).enumerate() {
        weights.push(indices[k], w as f32 / WEIGHT_ONE as f32);
    }
    MapLookup {
        weights,
        fade: hi(texel[3]) as f32 / WEIGHT_ONE as f32,
    }
}

/// Both modes' maps of one layout: what one axis of a material needs.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisMaps {
    /// [`AngularMode::Nearest`].
    pub nearest: AngularMap,
    /// [`AngularMode::Interpolated`].
    pub interpolated: AngularMap,
}

impl AxisMaps {
    /// Bakes both maps of `layout`.
    pub fn bake(layout: &Layout, spec: MapSpec) -> AxisMaps {
        AxisMaps {
            nearest: AngularMap::bake(layout, AngularMode::Nearest, spec),
            interpolated: AngularMap::bake(layout, AngularMode::Interpolated, spec),
        }
    }

    /// The map of `mode`.
    pub fn get(&self, mode: AngularMode) -> &AngularMap {
        match mode {
            AngularMode::Nearest => &self.nearest,
            AngularMode::Interpolated => &self.interpolated,
        }
    }
}

/// The lookup maps of a material's light and view axes (baked once when both use one layout).
#[derive(Clone, Debug)]
pub struct LookupMaps {
    /// Light axis.
    pub light: Arc<AxisMaps>,
    /// View axis.
    pub view: Arc<AxisMaps>,
}

impl LookupMaps {
    /// Bakes the maps of both axes.
    pub fn bake(light_layout: &Layout, view_layout: &Layout, spec: MapSpec) -> LookupMaps {
        let light = Arc::new(AxisMaps::bake(light_layout, spec));
        let view = if view_layout == light_layout {
            light.clone()
        } else {
            Arc::new(AxisMaps::bake(view_layout, spec))
        };
        LookupMaps { light, view }
    }

    /// What the GPU's lookup decides before touching texels: the weights of both axes from the
    /// maps, and the scale (0 for a light at or below the horizon, times the baked fade of each
    /// axis whose policy is [`HorizonPolicy::Fade`]). The twin of
    /// [`crate::sampler::sample_weights`].
    pub fn weights(&self, light: Dir, view: Dir, options: &SampleOptions) -> SampleWeights {
        let l = self.light.get(options.light).lookup(light);
        let v = self.view.get(options.view).lookup(view);
        let fade = |m: MapLookup, policy| match policy {
            HorizonPolicy::Clamp => 1.0,
            HorizonPolicy::Fade => m.fade,
        };
        let lit = if light.is_above_horizon() { 1.0 } else { 0.0 };
        SampleWeights {
            light: l.weights,
            view: v.weights,
            scale: lit * fade(l, options.light_horizon) * fade(v, options.view_horizon),
        }
    }
}

/// The largest difference between the map's weight and the exact weight of any direction, at
/// `dir`: how far the lookup is from [`axis_weights`].
pub fn weight_error(map: &AngularMap, layout: &Layout, mode: AngularMode, dir: Dir) -> f32 {
    let exact = axis_weights(layout, dir, mode);
    let mapped = map.lookup(dir).weights;
    exact
        .iter()
        .chain(mapped.iter())
        .map(|(i, _)| (exact.weight_of(i) - mapped.weight_of(i)).abs())
        .fold(0.0, f32::max)
}

/// The weights the renderer uses, exactly: from the lookup maps ([`LookupMaps::weights`]), with
/// the streaming rule ([`with_stand_in`]) over the light slices `resident` accepts (a [`Btf`]'s
/// `|l| btf.slice(l).is_some()`, or the renderer's residency report).
///
/// [`Btf`]: crate::material::Btf
pub fn available_weights(
    maps: &LookupMaps,
    light_layout: &Layout,
    light: Dir,
    view: Dir,
    options: &SampleOptions,
    resident: impl Fn(u32) -> bool,
) -> SampleWeights {
    with_stand_in(maps.weights(light, view, options), light_layout, resident)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::direction::Spherical;
    use crate::layout::{LayoutSpec, UniformGrid};
    use proptest::prelude::*;

    fn deg(polar: f32, azimuth: f32) -> Dir {
        Spherical::from_deg(polar, azimuth).to_dir()
    }

    #[test]
    fn the_parameterisation_round_trips_and_is_bounded() {
        for i in 0..2000 {
            let d = deg((i % 91) as f32, (i * 37 % 360) as f32).vec();
            let uv = hemi_oct_uv(d);
            assert!(
                uv.cmpge(Vec2::ZERO).all() && uv.cmple(Vec2::ONE).all(),
                "{uv}"
            );
            assert!((hemi_oct_dir(uv) - d).length() < 1e-5, "{d} -> {uv}");
        }
        assert_eq!(hemi_oct_uv(Vec3::Z), Vec2::splat(0.5));
        // Below the horizon: straight up onto it; straight down and NaN to the tangent.
        let below = hemi_oct_uv(Vec3::new(0.3, -0.4, -0.8));
        assert!((below - hemi_oct_uv(Vec3::new(0.3, -0.4, 0.0))).length() < 1e-7);
        assert_eq!(hemi_oct_uv(-Vec3::Z), hemi_oct_uv(Vec3::X));
        assert_eq!(hemi_oct_uv(Vec3::NAN), hemi_oct_uv(Vec3::X));
    }

    #[test]
    fn texel_solid_angles_stay_within_a_small_factor() {
        // Solid angle of a texel ~ |∂dir/∂u × ∂dir/∂v| at its centre.
        let n = 64;
        let (mut lo, mut hi) = (f32::MAX, 0.0f32);
        for y in 0..n {
            for x in 0..n {
                let c = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) / n as f32;
                let h = 0.25 / n as f32;
                let du = hemi_oct_dir(c + Vec2::X * h) - hemi_oct_dir(c - Vec2::X * h);
                let dv = hemi_oct_dir(c + Vec2::Y * h) - hemi_oct_dir(c - Vec2::Y * h);
                let a = du.cross(dv).length();
                lo = lo.min(a);
                hi = hi.max(a);
            }
        }
        assert!(hi / lo < 5.0, "{}", hi / lo);
    }

    #[test]
    fn texels_round_trip_and_weights_sum_to_one() {
        let mut w = AngularWeights::default();
        w.push(7, 0.2);
        w.push(80, 0.5);
        w.push(3, 0.3);
        let t = decode(encode(&w, 0.25, WEIGHT_ONE));
        let taps: Vec<(u32, f32)> = t.weights.iter().collect();
        assert_eq!(taps.iter().map(|x| x.0).collect::<Vec<_>>(), [80, 3, 7]);
        assert!((taps.iter().map(|x| x.1).sum::<f32>() - 1.0).abs() < 1e-6);
        assert!((t.weights.weight_of(80) - 0.5).abs() < 1e-4);
        assert!((t.fade - 0.25).abs() < 1e-4);
        let one = decode(encode(&AngularWeights::single(16383), 1.0, WEIGHT_ONE));
        assert_eq!(one.weights.iter().collect::<Vec<_>>(), [(16383, 1.0)]);
        assert_eq!(one.fade, 1.0);
    }

    #[test]
    fn the_map_agrees_with_the_exact_weights_at_texel_centres_and_measured_directions() {
        for spec in [
            LayoutSpec::Utia81,
            LayoutSpec::Uniform(UniformGrid::THESIS_GRASS),
        ] {
            let layout = Layout::new(spec).unwrap();
            for mode in [AngularMode::Nearest, AngularMode::Interpolated] {
                let map = AngularMap::bake(&layout, mode, MapSpec::default());
                let r = map.resolution();
                for (x, y) in [(0, 0), (r / 2, r / 2), (r - 1, 3), (17, 200)] {
                    let uv = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) / r as f32;
                    let d = Dir::new(hemi_oct_dir(uv));
                    assert!(
                        weight_error(&map, &layout, mode, d) < 2e-4,
                        "{mode:?} {x} {y}"
                    );
                    let fade = map.lookup(d).fade;
                    assert!((fade - layout.horizon_fade(d)).abs() < 1e-4);
                }
                // The pole is a texel corner at even resolutions: its four texels all say "the
                // pole" up to a texel's angle.
                let pole = map.lookup(Dir::NORMAL).weights;
                assert!(pole.weight_of(0) > 0.9, "{mode:?} {pole:?}");
            }
        }
    }

    #[test]
    fn the_tap_threshold_drops_light_taps_continuously() {
        let mut w = AngularWeights::default();
        w.push(1, 0.6);
        w.push(2, 0.3);
        w.push(3, 0.1);
        let t = threshold_taps(&w, 0.1);
        assert_eq!(t.len(), 2, "{t:?}");
        assert!((t.weight_of(1) - 0.5 / 0.7).abs() < 1e-6);
        assert_eq!(threshold_taps(&w, 0.0), w);
        assert_eq!(threshold_taps(&AngularWeights::single(4), 0.2).len(), 1);
        // Along a path across a triangle the thresholded weights move by no more than the exact
        // ones allow (continuity), and taps drop out.
        let layout = Layout::new(LayoutSpec::Utia81).unwrap();
        let (mut taps, mut last) = (0usize, None::<AngularWeights>);
        for k in 0..=600 {
            let d = deg(20.0 + k as f32 * 0.02, 37.0);
            let t = threshold_taps(&axis_weights(&layout, d, AngularMode::Interpolated), 0.15);
            taps += t.len();
            if let Some(p) = last {
                let jump = p
                    .iter()
                    .chain(t.iter())
                    .map(|(i, _)| (p.weight_of(i) - t.weight_of(i)).abs())
                    .fold(0.0, f32::max);
                assert!(jump < 0.02, "step {k}: {p:?} -> {t:?}");
            }
            last = Some(t);
        }
        assert!(taps < 601 * 3 - 300, "{taps} taps");
    }

    #[test]
    fn the_map_error_shrinks_with_resolution() {
        let layout = Layout::new(LayoutSpec::Utia81).unwrap();
        let mut last = f32::MAX;
        for resolution in [64, 128, 256, 512] {
            let spec = MapSpec {
                resolution,
                ..MapSpec::default()
            };
            let map = AngularMap::bake(&layout, AngularMode::Interpolated, spec);
            let worst = (0..4000)
                .map(|i| {
                    let d = deg((i % 89) as f32 + 0.37, (i * 7919 % 3600) as f32 * 0.1);
                    weight_error(&map, &layout, AngularMode::Interpolated, d)
                })
                .fold(0.0, f32::max);
            assert!(worst < last, "{resolution}: {worst} vs {last}");
            last = worst;
        }
        assert!(last < 0.05, "{last}");
    }

    /// Across the folds of the octahedron (azimuth 0, 90, 180, 270°, where the azimuth wraps at
    /// 0°) two directions 0.05° apart get weights no further apart than the map's own error
    /// allows: no seam.
    #[test]
    fn weights_are_continuous_across_the_folds_and_the_azimuth_wrap() {
        for spec in [
            LayoutSpec::Utia81,
            LayoutSpec::Uniform(UniformGrid::THESIS_GRASS),
        ] {
            let layout = Layout::new(spec.clone()).unwrap();
            let map = AngularMap::bake(&layout, AngularMode::Interpolated, MapSpec::default());
            let tolerance = 0.12;
            for fold in [0.0f32, 90.0, 180.0, 270.0] {
                for k in 1..60 {
                    let polar = k as f32 * 1.5;
                    let (a, b) = (deg(polar, fold - 0.025), deg(polar, fold + 0.025));
                    let (wa, wb) = (map.lookup(a).weights, map.lookup(b).weights);
                    let jump = wa
                        .iter()
                        .chain(wb.iter())
                        .map(|(i, _)| (wa.weight_of(i) - wb.weight_of(i)).abs())
                        .fold(0.0, f32::max);
                    assert!(
                        jump < tolerance,
                        "{spec} at {polar}°, {fold}°: {wa:?} {wb:?}"
                    );
                }
            }
        }
    }

    proptest! {
        #[test]
        fn any_direction_finds_a_texel_with_unit_weights(
            x in prop_oneof![-1.0f32..1.0, Just(0.0), Just(f32::NAN), Just(1e30)],
            y in prop_oneof![-1.0f32..1.0, Just(0.0)],
            z in prop_oneof![-1.0f32..1.0, Just(0.0), Just(-1.0)],
        ) {
            let layout = Layout::new(LayoutSpec::Utia81).unwrap();
            let spec = MapSpec { resolution: 32, ..MapSpec::default() };
            let map = AngularMap::bake(&layout, AngularMode::Interpolated, spec);
            let (cx, cy) = map.texel_of(Vec3::new(x, y, z));
            prop_assert!(cx < 32 && cy < 32);
            let l = map.lookup(Dir::new(Vec3::new(x, y, z)));
            let sum: f32 = l.weights.iter().map(|w| w.1).sum();
            prop_assert!((sum - 1.0).abs() < 1e-5 && (0.0..=1.0).contains(&l.fade));
        }
    }
}
