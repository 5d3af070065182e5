//! Mip-maps of light slices and trilinear lookups: the CPU twin of the GPU's trilinear filter.
//! The renderer uploads exactly these levels, so a lookup at an explicit level of detail gives
//! the same value on both sides.
//!
//! Level k + 1 is the 2 x 2 box filter of level k in linear light, stored in the slice's encoding
//! (sizes halve and round down, never below 1; an odd last row or column is averaged with
//! itself).

use crate::atlas::bilinear_texels;
use crate::texels::LightSlice;
use glam::Vec2;

/// Number of levels of a `width x height` image (down to 1 x 1).
pub fn level_count(width: u32, height: u32) -> u32 {
    32 - width.max(height).max(1).leading_zeros()
}

/// The next level of every view image of `slice`.
pub fn downsample(slice: &LightSlice) -> LightSlice {
    let all: Vec<u32> = (0..slice.views()).collect();
    downsample_views(slice, &all)
}

/// The next level of the listed view images of `slice` (the others stay black).
pub fn downsample_views(slice: &LightSlice, views: &[u32]) -> LightSlice {
    let (w, h) = (slice.width(), slice.height());
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let mut out = LightSlice::zeroed(slice.data().encoding(), slice.views(), nw, nh);
    for &view in views {
        for y in 0..nh {
            for x in 0..nw {
                let mut acc = [0.0f32; 3];
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let t = slice.texel(view, (2 * x + dx).min(w - 1), (2 * y + dy).min(h - 1));
                    for k in 0..3 {
                        acc[k] += 0.25 * t[k];
                    }
                }
                out.set_texel(view, x, y, acc);
            }
        }
    }
    out
}

/// The finest mip level that any pixel of a view can sample, from below: the coarsest level
/// the view needs resident. A surface with at least `texels_per_world_unit` texels per world
/// unit in every direction, nowhere nearer than `distance` to a perspective camera of vertical
/// field of view `fov_y_deg` over a `viewport` of (width, height) pixels, and seen no farther
/// than `off_axis_deg` from the view axis (the frame's corners at most), is seen with at least
/// `distance * 2 tan(fov / 2) / height * cos²(off-axis angle)` world units per pixel however it
/// is turned (foreshortening only widens a pixel's footprint; rays off the axis are more closely
/// spaced), so no pixel's level of detail (log2 of texels per pixel) is below log2 of that
/// times the density. Clamped to `0..levels`; 0 for degenerate or non-finite input.
pub fn finest_level_needed(
    distance: f32,
    fov_y_deg: f32,
    viewport: (u32, u32),
    off_axis_deg: f32,
    texels_per_world_unit: f32,
    levels: u32,
) -> u32 {
    let (w, h) = (viewport.0.max(1) as f64, viewport.1.max(1) as f64);
    let tan_half = ((fov_y_deg as f64).to_radians() * 0.5).tan();
    let tan_corner = tan_half * (1.0 + (w / h) * (w / h)).sqrt();
    let tan_off = (off_axis_deg as f64).to_radians().tan();
    let tan_off = if (0.0..=tan_corner).contains(&tan_off) {
        tan_off
    } else {
        tan_corner
    };
    let per_pixel = distance as f64 * 2.0 * tan_half / h / (1.0 + tan_off * tan_off);
    let lod = (per_pixel * texels_per_world_unit as f64).log2();
    if !lod.is_finite() || lod < 0.0 || !(0.0..180.0).contains(&(fov_y_deg as f64)) {
        return 0;
    }
    (lod.floor() as u64).min(levels.saturating_sub(1) as u64) as u32
}

/// Levels 1.. of `slice` (level 0 is the slice itself).
pub fn build_mips(slice: &LightSlice) -> Vec<LightSlice> {
    let all: Vec<u32> = (0..slice.views()).collect();
    build_mips_for_views(slice, &all)
}

/// Levels 1.. of the listed view images of `slice` (the others stay black).
pub fn build_mips_for_views(slice: &LightSlice, views: &[u32]) -> Vec<LightSlice> {
    let count = level_count(slice.width(), slice.height());
    let mut levels: Vec<LightSlice> = Vec::with_capacity(count as usize - 1);
    for _ in 1..count {
        let next = downsample_views(levels.last().unwrap_or(slice), views);
        levels.push(next);
    }
    levels
}

fn bilinear(level: &LightSlice, view: u32, uv: Vec2) -> [f32; 3] {
    let mut acc = [0.0f32; 3];
    for (c, r, w) in bilinear_texels(uv, level.width(), level.height()) {
        let t = level.texel(view, c, r);
        for k in 0..3 {
            acc[k] += w * t[k];
        }
    }
    acc
}

/// Trilinear lookup at level of detail `lod` (clamped to the chain): bilinear on the two nearest
/// levels, blended. `levels[0]` is the base slice.
///
/// # Panics
/// When `levels` is empty or `view` is outside the slices.
pub fn fetch_trilinear(levels: &[&LightSlice], view: u32, uv: Vec2, lod: f32) -> [f32; 3] {
    let (l0, l1, f) = level_pair(lod, levels.len());
    let a = bilinear(levels[l0], view, uv);
    if f == 0.0 {
        return a;
    }
    let b = bilinear(levels[l1], view, uv);
    [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * f)
}

/// The two levels of `levels` (at least one) that a trilinear lookup at `lod` blends, and the
/// second's weight: `lod` clamped to the chain (level 0 for NaN or an infinity), as a GPU's
/// explicit-level sample does.
pub fn level_pair(lod: f32, levels: usize) -> (usize, usize, f32) {
    let last = levels.saturating_sub(1);
    let lod = if lod.is_finite() {
        lod.clamp(0.0, last as f32)
    } else {
        0.0
    };
    let l0 = lod.floor();
    (l0 as usize, (l0 as usize + 1).min(last), lod - l0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_level_of_detail_is_clamped_to_the_chain_and_a_non_finite_one_reads_level_zero() {
        assert_eq!(level_pair(1.25, 4), (1, 2, 0.25));
        assert_eq!(level_pair(-3.0, 4), (0, 1, 0.0));
        assert_eq!(level_pair(9.0, 4), (3, 3, 0.0));
        assert_eq!(level_pair(f32::NAN, 4), (0, 1, 0.0));
        assert_eq!(level_pair(f32::INFINITY, 4), (0, 1, 0.0));
        assert_eq!(level_pair(f32::NEG_INFINITY, 4), (0, 1, 0.0));
        assert_eq!(level_pair(0.7, 1), (0, 0, 0.0));
    }

    #[test]
    fn the_level_a_view_needs_grows_by_one_per_doubling_of_distance() {
        let level = |d: f32| finest_level_needed(d, 45.0, (1280, 720), 90.0, 256.0, 8);
        // 1 world unit per 256 texels; at distance 1 a pixel spans ~1/1300 units: level 0.
        assert_eq!(level(1.0), 0);
        let far = level(64.0);
        assert!(far >= 2, "{far}");
        assert_eq!(level(128.0), far + 1);
        assert_eq!(level(1e9), 7, "clamped to the last level");
        // A wider window or field of view changes it the way pixels do.
        assert!(finest_level_needed(64.0, 45.0, (1280, 1440), 90.0, 256.0, 8) < far);
        // An object near the view axis is seen through rays spaced wider than the corners'.
        assert!(finest_level_needed(64.0, 45.0, (1280, 720), 1.0, 256.0, 8) > far);
        for (d, fov, density) in [
            (f32::NAN, 45.0, 1.0),
            (1.0, f32::INFINITY, 1.0),
            (1.0, 180.0, 1.0),
            (-5.0, 45.0, 1.0),
            (1.0, 45.0, 0.0),
            (f32::MAX, 179.0, f32::MAX),
        ] {
            let l = finest_level_needed(d, fov, (0, 0), f32::NAN, density, 8);
            assert!(l < 8, "{d} {fov} {density}: {l}");
        }
        assert_eq!(finest_level_needed(-5.0, 45.0, (10, 10), 0.0, 1.0, 8), 0);
    }
    use crate::texels::Encoding;

    #[test]
    fn levels_halve_and_average() {
        assert_eq!(level_count(128, 128), 8);
        assert_eq!(level_count(5, 3), 3);
        let mut s = LightSlice::zeroed(Encoding::LinearF32, 1, 4, 2);
        for x in 0..4 {
            s.set_texel(0, x, 0, [x as f32; 3]);
            s.set_texel(0, x, 1, [x as f32 + 4.0; 3]);
        }
        let mips = build_mips(&s);
        assert_eq!(mips.len(), 2);
        assert_eq!((mips[0].width(), mips[0].height()), (2, 1));
        assert_eq!(mips[0].texel(0, 0, 0), [2.5; 3]);
        assert!((mips[1].texel(0, 0, 0)[0] - 3.5).abs() < 1e-5);
        let levels: Vec<&LightSlice> = std::iter::once(&s).chain(mips.iter()).collect();
        // At lod 2 (and beyond) the 1 x 1 level; halfway between levels 1 and 2 their mean.
        assert!((fetch_trilinear(&levels, 0, Vec2::new(0.3, 0.3), 7.0)[0] - 3.5).abs() < 1e-5);
        let mid = fetch_trilinear(&levels, 0, Vec2::new(0.25, 0.5), 1.5);
        let l1 = fetch_trilinear(&levels, 0, Vec2::new(0.25, 0.5), 1.0);
        assert!((mid[0] - 0.5 * (l1[0] + 3.5)).abs() < 1e-6);
        assert_eq!(
            fetch_trilinear(&levels, 0, Vec2::ZERO, f32::NAN),
            fetch_trilinear(&levels, 0, Vec2::ZERO, 0.0)
        );
    }
}
