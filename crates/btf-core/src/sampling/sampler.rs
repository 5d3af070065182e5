//! The reference CPU sampler: the value of a BTF at a texture coordinate for a light and a view
//! direction in the tangent frame, with the exact angular weights of the layouts ([`sample`]).
//!
//! The GPU reads its weights from lookup maps instead ([`crate::angular_map`]); its CPU twin is
//! [`crate::angular_map::available_weights`] (the maps' weights and the streaming rule,
//! [`with_stand_in`]) followed
//! by the same [`blend`], and every GPU sampling path is checked against that. The maps' distance
//! from the exact weights here is measured, not assumed (the trade study).
//!
//! It is written so that a WGSL port can follow it line by line: fixed-size weight arrays, no
//! allocation, no hash maps; the layout tables it reads are flat arrays.
//!
//! Order of operations:
//! 1. Angular weights on the light axis and on the view axis, each nearest (1 image) or
//!    interpolated (barycentric: 3, bilinear on a uniform grid: 4), chosen independently.
//! 2. Past the last ring each axis either clamps to it or fades smoothly to black at the horizon
//!    ([`HorizonPolicy`]). A light at or below the horizon illuminates nothing: black. A view
//!    below the horizon (interpolated normals do that) is clamped onto it.
//! 3. For each (light, view) pair with weight, a spatial lookup in that image (nearest or
//!    bilinear, repeat wrapping, texel centres at +0.5), in linear RGB; the results are blended
//!    with the product of the two weights (up to 3 x 3 = 9 or 4 x 4 = 16 images).
//!
//! The thesis's modes are special cases: its "simple" mode is light nearest + view nearest, its
//! "bilinear" mode light nearest + view interpolated, both with the thesis's hard black cut
//! replaced by a [`HorizonPolicy`].

use crate::atlas::{bilinear_texels, nearest_texel};
use crate::direction::Dir;
use crate::error::BtfError;
use crate::layout::{AngularWeights, Layout};
use crate::material::{Btf, LightSlice};
use crate::mip::fetch_trilinear;
use glam::Vec2;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// Angular lookup on one axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AngularMode {
    /// The nearest measured direction.
    Nearest,
    /// The layout's interpolation: bilinear on a uniform grid, barycentric otherwise.
    Interpolated,
}

/// Lookup inside one image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpatialFilter {
    /// The texel containing the uv.
    Nearest,
    /// Bilinear between the four nearest texel centres.
    Bilinear,
    /// Bilinear on the two mip levels nearest a level of detail, blended ([`fetch_at_lod`]; the
    /// GPU takes the level from the uv derivatives). Without a level of detail ([`fetch`],
    /// [`sample`]) it reads level 0, which is bilinear.
    Trilinear,
}

/// What happens past the last measured ring.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HorizonPolicy {
    /// Use the last ring's images up to the horizon.
    Clamp,
    /// Use the last ring's images, faded by a smoothstep from 1 at the last ring to 0 at the
    /// horizon ([`Layout::horizon_fade`]).
    Fade,
}

macro_rules! parse_enum {
    ($ty:ty, $($name:literal => $value:expr),+) => {
        impl FromStr for $ty {
            type Err = crate::UnknownName;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($name => Ok($value),)+
                    _ => Err(crate::UnknownName::new(
                        "value",
                        s,
                        format!("one of {}", [$($name),+].join(", ")),
                    )),
                }
            }
        }
    };
}
parse_enum!(AngularMode, "nearest" => AngularMode::Nearest, "interpolated" => AngularMode::Interpolated);
parse_enum!(SpatialFilter, "nearest" => SpatialFilter::Nearest, "bilinear" => SpatialFilter::Bilinear, "trilinear" => SpatialFilter::Trilinear);
parse_enum!(HorizonPolicy, "clamp" => HorizonPolicy::Clamp, "fade" => HorizonPolicy::Fade);

/// Sampling choices, each independent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct SampleOptions {
    /// View axis.
    pub view: AngularMode,
    /// Light axis.
    pub light: AngularMode,
    /// Inside an image.
    pub spatial: SpatialFilter,
    /// View directions past the last ring.
    pub view_horizon: HorizonPolicy,
    /// Light directions past the last ring.
    pub light_horizon: HorizonPolicy,
}

impl Default for SampleOptions {
    /// Full light x view interpolation, bilinear texels, views clamped and lights faded past the
    /// last ring (a grazing light dims to nothing at the horizon instead of cutting off).
    fn default() -> Self {
        SampleOptions {
            view: AngularMode::Interpolated,
            light: AngularMode::Interpolated,
            spatial: SpatialFilter::Bilinear,
            view_horizon: HorizonPolicy::Clamp,
            light_horizon: HorizonPolicy::Fade,
        }
    }
}

impl SampleOptions {
    /// Nearest on both axes and nearest texels: the cheapest mode.
    pub fn nearest() -> Self {
        SampleOptions {
            view: AngularMode::Nearest,
            light: AngularMode::Nearest,
            spatial: SpatialFilter::Nearest,
            ..SampleOptions::default()
        }
    }
}

/// Weights on one axis.
pub fn axis_weights(layout: &Layout, dir: Dir, mode: AngularMode) -> AngularWeights {
    match mode {
        AngularMode::Nearest => AngularWeights::single(layout.nearest(dir)),
        AngularMode::Interpolated => layout.interpolated(dir),
    }
}

/// Everything the sampler decides before touching texels: which images, with what weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleWeights {
    /// Light-axis weights (storage indices of light slices).
    pub light: AngularWeights,
    /// View-axis weights (storage indices of view images).
    pub view: AngularWeights,
    /// Product of the horizon fades of both axes, and 0 for a light at or below the horizon.
    pub scale: f32,
}

/// The angular part of [`sample`].
pub fn sample_weights(btf: &Btf, light: Dir, view: Dir, options: &SampleOptions) -> SampleWeights {
    layout_weights(btf.light_layout(), btf.view_layout(), light, view, options)
}

/// [`sample_weights`] for any material with these light and view layouts (a factorised one too).
pub fn layout_weights(
    light_layout: &Layout,
    view_layout: &Layout,
    light: Dir,
    view: Dir,
    options: &SampleOptions,
) -> SampleWeights {
    let fade = |layout: &Layout, dir: Dir, policy: HorizonPolicy| match policy {
        HorizonPolicy::Clamp => 1.0,
        HorizonPolicy::Fade => layout.horizon_fade(dir),
    };
    let lit = if light.is_above_horizon() { 1.0 } else { 0.0 };
    SampleWeights {
        light: axis_weights(light_layout, light, options.light),
        view: axis_weights(view_layout, view, options.view),
        scale: lit
            * fade(light_layout, light, options.light_horizon)
            * fade(view_layout, view, options.view_horizon),
    }
}

/// Linear RGB of view image `view` of `slice` at `uv`, at level 0 (trilinear reads as bilinear).
///
/// # Panics
/// When `view >= slice.views()` (any `uv` is fine: it wraps).
pub fn fetch(slice: &LightSlice, view: u32, uv: Vec2, filter: SpatialFilter) -> [f32; 3] {
    let (w, h) = (slice.width(), slice.height());
    match filter {
        SpatialFilter::Nearest => {
            let (c, r) = nearest_texel(uv, w, h);
            slice.texel(view, c, r)
        }
        SpatialFilter::Bilinear | SpatialFilter::Trilinear => {
            let mut acc = [0.0f32; 3];
            for (c, r, weight) in bilinear_texels(uv, w, h) {
                let t = slice.texel(view, c, r);
                for k in 0..3 {
                    acc[k] += weight * t[k];
                }
            }
            acc
        }
    }
}

/// Linear RGB of view image `view` at `uv` and level of detail `lod` (log2 of texels per
/// pixel), the GPU's spatial filter: `levels` is a slice's mip chain from its base
/// ([`crate::mip::build_mips`], as far as the GPU holds it). Trilinear blends the two levels
/// nearest `lod` ([`fetch_trilinear`]); nearest and bilinear read the base level, as the GPU's
/// single-level view does.
///
/// # Panics
/// When `levels` is empty.
pub fn fetch_at_lod(
    levels: &[&LightSlice],
    view: u32,
    uv: Vec2,
    lod: f32,
    filter: SpatialFilter,
) -> [f32; 3] {
    match filter {
        SpatialFilter::Trilinear => fetch_trilinear(levels, view, uv, lod),
        SpatialFilter::Nearest | SpatialFilter::Bilinear => fetch(levels[0], view, uv, filter),
    }
}

/// The blend every sampling path shares: `fetch(light, view)` gives that image's value at the
/// point (any spatial filter), or `None` for a light slice that is not resident, which is skipped
/// with the remaining light weights renormalised (black when none is left).
pub fn blend(
    weights: &SampleWeights,
    mut fetch: impl FnMut(u32, u32) -> Option<[f32; 3]>,
) -> [f32; 3] {
    let mut acc = [0.0f32; 3];
    if weights.scale == 0.0 {
        return acc;
    }
    let mut resident = 0.0;
    for (light_index, light_weight) in weights.light.iter() {
        let mut present = false;
        for (view_index, view_weight) in weights.view.iter() {
            let Some(texel) = fetch(light_index, view_index) else {
                break;
            };
            present = true;
            let w = light_weight * view_weight;
            for k in 0..3 {
                acc[k] += w * texel[k];
            }
        }
        if present {
            resident += light_weight;
        }
    }
    if resident <= 0.0 {
        return [0.0; 3];
    }
    acc.map(|c| c * (weights.scale / resident))
}

/// The BTF's linear RGB at `uv` (bottom-left origin, wrapping) for `light` and `view` in the
/// tangent frame. Fails only when a needed light slice is not resident.
///
/// # Errors
///
/// [`BtfError::NotResident`] naming the first light with non-zero weight for `light` whose
/// slice is not resident in `btf`.
pub fn sample(
    btf: &Btf,
    uv: Vec2,
    light: Dir,
    view: Dir,
    options: &SampleOptions,
) -> Result<[f32; 3], BtfError> {
    let weights = sample_weights(btf, light, view, options);
    if weights.scale != 0.0
        && let Some((missing, _)) = weights.light.iter().find(|(l, _)| btf.slice(*l).is_none())
    {
        return Err(BtfError::NotResident { light: missing });
    }
    Ok(blend(&weights, |l, v| {
        btf.slice(l).map(|s| fetch(s, v, uv, options.spatial))
    }))
}

/// The nearest light direction among those `resident` accepts (ties: lowest index), or `None`
/// when none is.
pub fn nearest_resident(
    layout: &Layout,
    light: Dir,
    resident: impl Fn(u32) -> bool,
) -> Option<u32> {
    let p = light.clamped_to_hemisphere().vec();
    let mut best: Option<(u32, f32)> = None;
    for i in 0..layout.len() as u32 {
        let c = layout.vector(i).dot(p);
        if resident(i) && best.is_none_or(|(_, b)| c > b) {
            best = Some((i, c));
        }
    }
    best.map(|(i, _)| i)
}

/// For every light slice, the resident slice that stands in for it while slices stream in:
/// itself when resident, else the resident direction nearest to its own ([`nearest_resident`]),
/// `None` when nothing is resident. The renderer uploads this table; [`with_stand_in`] applies
/// the same rule on the CPU.
pub fn stand_ins(layout: &Layout, resident: impl Fn(u32) -> bool) -> Vec<Option<u32>> {
    (0..layout.len() as u32)
        .map(|l| {
            if resident(l) {
                Some(l)
            } else {
                nearest_resident(layout, Dir::new(layout.vector(l)), &resident)
            }
        })
        .collect()
}

/// The streaming rule: when none of the chosen light slices is resident, the stand-in of the
/// heaviest one ([`stand_ins`]) takes all the light weight (rather than black). Otherwise the
/// weights are unchanged, and [`blend`] skips the missing slices.
pub fn with_stand_in(
    mut weights: SampleWeights,
    layout: &Layout,
    resident: impl Fn(u32) -> bool,
) -> SampleWeights {
    if weights.light.iter().all(|(l, _)| !resident(l)) {
        let heaviest = weights
            .light
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
        if let Some(s) = heaviest
            .and_then(|(l, _)| nearest_resident(layout, Dir::new(layout.vector(l)), &resident))
        {
            weights.light = AngularWeights::single(s);
        }
    }
    weights
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{LayoutSpec, UniformGrid};
    use crate::material::{Encoding, MaterialInfo};
    use crate::{Spherical, material::LightSlice};
    use glam::Vec3;
    use proptest::prelude::*;

    /// Image (light l, view v) holds red = l, green = v, blue = 1 everywhere, so a sample's red
    /// and green are the weighted mean light and view indices and blue the total weight.
    fn index_material(light: LayoutSpec, view: LayoutSpec) -> Btf {
        let info = MaterialInfo {
            name: "index".into(),
            light_layout: light,
            view_layout: view,
            image_width: 3,
            image_height: 2,
            encoding: Encoding::LinearF32,
        };
        let mut btf = Btf::new(info).unwrap();
        let views = btf.view_layout().len() as u32;
        for l in 0..btf.light_layout().len() as u32 {
            let mut s = LightSlice::zeroed(Encoding::LinearF32, views, 3, 2);
            for v in 0..views {
                for r in 0..2 {
                    for c in 0..3 {
                        s.set_texel(v, c, r, [l as f32, v as f32, 1.0]);
                    }
                }
            }
            btf.insert_slice(l, s).unwrap();
        }
        btf
    }

    fn deg(p: f32, a: f32) -> Dir {
        Spherical::from_deg(p, a).to_dir()
    }

    #[test]
    fn measured_directions_return_their_image() {
        let btf = index_material(LayoutSpec::Utia81, LayoutSpec::Utia81);
        for mode in [AngularMode::Nearest, AngularMode::Interpolated] {
            let opts = SampleOptions {
                light: mode,
                view: mode,
                ..SampleOptions::default()
            };
            let rgb = sample(
                &btf,
                Vec2::new(0.3, 0.7),
                deg(30.0, 90.0),
                deg(45.0, 20.0),
                &opts,
            )
            .unwrap();
            assert!(
                (rgb[0] - 10.0).abs() < 1e-3 && (rgb[1] - 20.0).abs() < 1e-3,
                "{mode:?}: {rgb:?}"
            );
            assert!((rgb[2] - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn full_interpolation_blends_nine_or_sixteen_images() {
        let btf = index_material(LayoutSpec::Utia81, LayoutSpec::Utia81);
        let w = sample_weights(
            &btf,
            deg(27.0, 110.0),
            deg(27.0, 110.0),
            &SampleOptions::default(),
        );
        assert_eq!((w.light.len(), w.view.len()), (3, 3));
        let rgb = sample(
            &btf,
            Vec2::ZERO,
            deg(27.0, 110.0),
            deg(27.0, 110.0),
            &SampleOptions::default(),
        )
        .unwrap();
        let mean: f32 = w.view.iter().map(|(i, x)| i as f32 * x).sum();
        assert!((rgb[1] - mean).abs() < 1e-4 && (rgb[2] - 1.0).abs() < 1e-5);
        let grid = LayoutSpec::Uniform(UniformGrid::THESIS_GRASS);
        let btf = index_material(grid.clone(), grid);
        let w = sample_weights(
            &btf,
            deg(20.0, 100.0),
            deg(30.0, 200.0),
            &SampleOptions::default(),
        );
        assert_eq!((w.light.len(), w.view.len()), (4, 4));
    }

    #[test]
    fn light_below_the_horizon_is_black_and_grazing_light_fades() {
        let btf = index_material(LayoutSpec::Utia81, LayoutSpec::Utia81);
        let opts = SampleOptions::default();
        let below = sample(&btf, Vec2::ZERO, deg(95.0, 0.0), deg(0.0, 0.0), &opts).unwrap();
        assert_eq!(below, [0.0; 3]);
        let grazing = sample(&btf, Vec2::ZERO, deg(82.5, 0.0), deg(0.0, 0.0), &opts).unwrap();
        assert!((grazing[2] - 0.5).abs() < 1e-3, "{grazing:?}");
        let clamp = SampleOptions {
            light_horizon: HorizonPolicy::Clamp,
            ..opts
        };
        let grazing = sample(&btf, Vec2::ZERO, deg(82.5, 0.0), deg(0.0, 0.0), &clamp).unwrap();
        assert!((grazing[2] - 1.0).abs() < 1e-5);
        // A view below the horizon is clamped onto it, not black.
        let view_below = sample(&btf, Vec2::ZERO, deg(0.0, 0.0), deg(100.0, 0.0), &opts).unwrap();
        assert!((view_below[2] - 1.0).abs() < 1e-5);
    }

    #[test]
    fn missing_slices_are_reported() {
        let mut btf = index_material(LayoutSpec::Utia81, LayoutSpec::Utia81);
        btf.evict(10);
        let err = sample(
            &btf,
            Vec2::ZERO,
            deg(30.0, 90.0),
            deg(0.0, 0.0),
            &SampleOptions::nearest(),
        )
        .unwrap_err();
        assert!(matches!(err, BtfError::NotResident { light: 10 }));
    }

    #[test]
    fn spatial_filters_wrap_and_hit_texel_centres() {
        let info = MaterialInfo {
            name: "ramp".into(),
            light_layout: LayoutSpec::Utia81,
            view_layout: LayoutSpec::Utia81,
            image_width: 4,
            image_height: 1,
            encoding: Encoding::LinearF32,
        };
        let mut btf = Btf::new(info).unwrap();
        let mut s = LightSlice::zeroed(Encoding::LinearF32, 81, 4, 1);
        for c in 0..4 {
            s.set_texel(0, c, 0, [c as f32; 3]);
        }
        btf.insert_slice(0, s).unwrap();
        let at = |u: f32, spatial| {
            let opts = SampleOptions {
                spatial,
                ..SampleOptions::nearest()
            };
            sample(&btf, Vec2::new(u, 0.5), Dir::NORMAL, Dir::NORMAL, &opts).unwrap()[0]
        };
        assert_eq!(at(2.5 / 4.0, SpatialFilter::Bilinear), 2.0);
        assert_eq!(at(0.3 / 4.0, SpatialFilter::Nearest), 0.0);
        // Halfway between the last and the first texel centre (u = 0 wraps).
        assert!((at(0.0, SpatialFilter::Bilinear) - 1.5).abs() < 1e-6);
        assert!((at(1e6 + 0.0, SpatialFilter::Bilinear) - 1.5).abs() < 1e-6);
        assert!((at(-3.0, SpatialFilter::Bilinear) - 1.5).abs() < 1e-6);
    }

    fn hdr() -> impl Strategy<Value = f32> {
        prop_oneof![Just(1e-6f32), Just(1e6), 1e-6f32..1e6]
    }

    fn any_vec() -> impl Strategy<Value = Vec3> {
        let c = || prop_oneof![-1.0f32..1.0, Just(0.0), Just(1e-30), Just(-1e30)];
        (c(), c(), c()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Samples are convex combinations of stored values times a fade in [0, 1]: finite and
        /// within the data's range, for any direction, uv and mode, with HDR data 1e-6..1e6.
        #[test]
        fn samples_are_finite_and_bounded(
            values in proptest::collection::vec(hdr(), 6),
            light in any_vec(), view in any_vec(),
            u in prop_oneof![-1e6f32..1e6, Just(1e6)], v in -1e6f32..1e6,
            modes in (0usize..2, 0usize..2, 0usize..2, 0usize..2),
        ) {
            let grid = LayoutSpec::Uniform(UniformGrid { azimuth_steps: 4, polar_steps: 3, max_polar_deg: 60.0 });
            let info = MaterialInfo { name: "hdr".into(), light_layout: grid.clone(), view_layout: LayoutSpec::Utia81, image_width: 2, image_height: 1, encoding: Encoding::LinearF32 };
            let mut btf = Btf::new(info).unwrap();
            for l in 0..12 {
                let mut s = LightSlice::zeroed(Encoding::LinearF32, 81, 2, 1);
                for view in 0..81 {
                    for c in 0..2 {
                        let k = (l as usize + view as usize + c as usize) % 6;
                        s.set_texel(view, c, 0, [values[k], values[(k + 1) % 6], values[(k + 2) % 6]]);
                    }
                }
                btf.insert_slice(l, s).unwrap();
            }
            let mode = |m| if m == 0 { AngularMode::Nearest } else { AngularMode::Interpolated };
            let opts = SampleOptions {
                light: mode(modes.0),
                view: mode(modes.1),
                spatial: if modes.2 == 0 { SpatialFilter::Nearest } else { SpatialFilter::Bilinear },
                light_horizon: if modes.3 == 0 { HorizonPolicy::Clamp } else { HorizonPolicy::Fade },
                view_horizon: HorizonPolicy::Fade,
            };
            let rgb = sample(&btf, Vec2::new(u, v), Dir::new(light), Dir::new(view), &opts).unwrap();
            let max = values.iter().copied().fold(0.0f32, f32::max);
            for c in rgb {
                prop_assert!(c.is_finite() && c >= 0.0 && c <= max * (1.0 + 1e-5), "{:?}", rgb);
            }
        }
    }
}
