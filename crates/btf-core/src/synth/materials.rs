//! The procedural samples: woven fabric, grass, leather, and the labelled test pattern. Each is
//! a periodic function of the patch coordinates (period 1), deterministic for a seed.

use super::surface::SurfacePoint;
use std::f32::consts::{PI, TAU};

/// A hash of lattice coordinates and a seed to `[0, 1)`.
pub fn hash(ix: i32, iy: i32, seed: u32) -> f32 {
    let mut h = (ix as u32).wrapping_mul(0x8da6_b343)
        ^ (iy as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Smooth value noise with period 1 (lattice of `freq x freq` cells), in `[0, 1)`.
pub fn value_noise(x: f32, y: f32, freq: i32, seed: u32) -> f32 {
    let (fx, fy) = (x * freq as f32, y * freq as f32);
    let (x0, y0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - x0, fy - y0);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(tx), s(ty));
    let at = |i: f32, j: f32| {
        hash(
            (i as i32).rem_euclid(freq),
            (j as i32).rem_euclid(freq),
            seed,
        )
    };
    let top = at(x0, y0) * (1.0 - sx) + at(x0 + 1.0, y0) * sx;
    let bottom = at(x0, y0 + 1.0) * (1.0 - sx) + at(x0 + 1.0, y0 + 1.0) * sx;
    top * (1.0 - sy) + bottom * sy
}

/// Fractal sum of `octaves` value noises from `freq` up, normalised to `[0, 1)`.
pub fn fbm(x: f32, y: f32, freq: i32, octaves: u32, seed: u32) -> f32 {
    let (mut sum, mut amp, mut norm, mut f) = (0.0, 1.0, 0.0, freq);
    for o in 0..octaves {
        sum += amp * value_noise(x, y, f, seed.wrapping_add(o * 101));
        norm += amp;
        amp *= 0.5;
        f *= 2;
    }
    sum / norm
}

/// Distances to the nearest and second-nearest feature point of a periodic Worley pattern with
/// `cells x cells` cells (one jittered point per cell), in cell units.
pub fn worley(x: f32, y: f32, cells: i32, seed: u32) -> (f32, f32) {
    let (fx, fy) = (
        x.rem_euclid(1.0) * cells as f32,
        y.rem_euclid(1.0) * cells as f32,
    );
    let (cx, cy) = (fx.floor() as i32, fy.floor() as i32);
    let (mut f1, mut f2) = (f32::MAX, f32::MAX);
    for dj in -1..=1 {
        for di in -1..=1 {
            let (i, j) = (cx + di, cy + dj);
            let (wi, wj) = (i.rem_euclid(cells), j.rem_euclid(cells));
            let px = i as f32 + hash(wi, wj, seed);
            let py = j as f32 + hash(wi, wj, seed ^ 0x9e37);
            let d = ((px - fx).powi(2) + (py - fy).powi(2)).sqrt();
            if d < f1 {
                f2 = f1;
                f1 = d;
            } else if d < f2 {
                f2 = d;
            }
        }
    }
    (f1, f2)
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * t)
}

fn scale(a: [f32; 3], s: f32) -> [f32; 3] {
    a.map(|c| c * s)
}

/// Threads per patch side of the fabric.
const FABRIC_THREADS: f32 = 6.0;

/// A plain weave: warp threads along x (red), weft threads along y (gold), each passing over and
/// under the other alternately; fibres are anisotropic (smooth along the thread).
pub fn fabric(x: f32, y: f32, seed: u32) -> SurfacePoint {
    let t = FABRIC_THREADS;
    let half_width = 0.46 / t;
    let radius = 0.22 / t;
    let undulation = 0.12 / t;
    let base = 0.16 / t;
    // Thread indices and offsets from the centre lines.
    let (warp, weft) = ((y * t).floor(), (x * t).floor());
    let dy = y - (warp + 0.5) / t;
    let dx = x - (weft + 0.5) / t;
    let profile = |d: f32| (1.0 - (d / half_width).powi(2)).max(0.0).sqrt();
    // The warp is over the weft where (weft + warp) is even.
    let warp_z = base + undulation * (PI * (x * t - 0.5 - warp)).cos();
    let weft_z = base + undulation * (PI * (y * t - 0.5 - weft) + PI).cos();
    let twist = |along: f32, across: f32| {
        0.08 * radius * (TAU * (along * t * 5.0 + across / half_width)).sin()
    };
    let warp_h = if profile(dy) > 0.0 {
        warp_z + radius * profile(dy) + twist(x, dy)
    } else {
        0.0
    };
    let weft_h = if profile(dx) > 0.0 {
        weft_z + radius * profile(dx) + twist(y, dx)
    } else {
        0.0
    };
    let fibre_noise = fbm(x, y, 48, 3, seed);
    let (height, albedo, angle) = if warp_h >= weft_h {
        let shade = 0.8 + 0.35 * hash(warp as i32, 0, seed) + 0.2 * fibre_noise;
        (warp_h, scale([0.50, 0.06, 0.05], shade), 0.0)
    } else {
        let shade = 0.8 + 0.35 * hash(0, weft as i32, seed ^ 7) + 0.2 * fibre_noise;
        (weft_h, scale([0.62, 0.47, 0.16], shade), PI / 2.0)
    };
    SurfacePoint {
        height: height.max(0.0),
        albedo,
        roughness_along: 0.12,
        roughness_across: 0.45,
        fibre_angle_rad: angle,
        f0: 0.05,
    }
}

/// One grass blade seen from above: a tapering sliver that rises from its base to its tip.
#[derive(Clone, Copy, Debug)]
struct Blade {
    centre: (f32, f32),
    direction: (f32, f32),
    half_length: f32,
    half_width: f32,
    height: f32,
    color: [f32; 3],
}

/// Bins per side of the grass blade index.
const BLADE_BINS: usize = 32;

/// The blades of the grass sample, indexed by bin so a point checks only nearby blades.
pub struct Meadow {
    blades: Vec<Blade>,
    /// Blade indices per bin (row-major).
    bins: Vec<Vec<u32>>,
}

/// The blades of the grass sample for `seed`.
pub fn meadow(seed: u32) -> Meadow {
    let blades: Vec<Blade> = (0..1600)
        .map(|i| {
            let r = |k: u32| hash(i, k as i32, seed);
            let angle = r(2) * TAU;
            Blade {
                centre: (r(0), r(1)),
                direction: (angle.cos(), angle.sin()),
                half_length: 0.025 + 0.035 * r(3),
                half_width: 0.003 + 0.004 * r(4),
                height: 0.10 + 0.22 * r(5),
                color: mix([0.07, 0.26, 0.03], [0.28, 0.44, 0.07], r(6)),
            }
        })
        .collect();
    let n = BLADE_BINS as i32;
    let mut bins = vec![Vec::new(); BLADE_BINS * BLADE_BINS];
    for (i, b) in blades.iter().enumerate() {
        let reach = (b.half_length * n as f32).ceil() as i32 + 1;
        let (cx, cy) = (
            (b.centre.0 * n as f32) as i32,
            (b.centre.1 * n as f32) as i32,
        );
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (bx, by) = ((cx + dx).rem_euclid(n), (cy + dy).rem_euclid(n));
                let list: &mut Vec<u32> = &mut bins[(by * n + bx) as usize];
                if list.last() != Some(&(i as u32)) && !list.contains(&(i as u32)) {
                    list.push(i as u32);
                }
            }
        }
    }
    Meadow { blades, bins }
}

/// Grass: many tall thin blades over dark soil, with deep self-shadowing between them.
pub fn grass(x: f32, y: f32, meadow: &Meadow, seed: u32) -> SurfacePoint {
    let soil = fbm(x, y, 16, 3, seed);
    let mut best = SurfacePoint {
        height: 0.01 * soil,
        albedo: scale([0.10, 0.07, 0.04], 0.7 + 0.6 * soil),
        roughness_along: 0.7,
        roughness_across: 0.7,
        fibre_angle_rad: 0.0,
        f0: 0.03,
    };
    let n = BLADE_BINS as f32;
    let bin = ((y.rem_euclid(1.0) * n) as usize).min(BLADE_BINS - 1) * BLADE_BINS
        + ((x.rem_euclid(1.0) * n) as usize).min(BLADE_BINS - 1);
    for &i in &meadow.bins[bin] {
        let b = &meadow.blades[i as usize];
        // Nearest periodic image of the blade centre.
        let wrap = |d: f32| d - d.round();
        let (px, py) = (wrap(x - b.centre.0), wrap(y - b.centre.1));
        let along = px * b.direction.0 + py * b.direction.1;
        let across = -px * b.direction.1 + py * b.direction.0;
        if along.abs() >= b.half_length {
            continue;
        }
        let rise = (along + b.half_length) / (2.0 * b.half_length);
        let width = b.half_width * (1.0 - 0.85 * rise * rise);
        if across.abs() >= width {
            continue;
        }
        let h = b.height * rise.powf(0.7) * (1.0 - 0.5 * across.abs() / width);
        if h > best.height {
            best = SurfacePoint {
                height: h,
                albedo: mix(
                    scale(b.color, 0.55),
                    mix(b.color, [0.55, 0.55, 0.2], 0.25),
                    rise,
                ),
                roughness_along: 0.25,
                roughness_across: 0.5,
                fibre_angle_rad: b.direction.1.atan2(b.direction.0),
                f0: 0.04,
            };
        }
    }
    best
}

/// Leather: cells of grain separated by creases (Worley F2 - F1), with fine pores.
pub fn leather(x: f32, y: f32, seed: u32) -> SurfacePoint {
    let (f1, f2) = worley(x, y, 14, seed);
    let crease = ((f2 - f1) / 0.35).clamp(0.0, 1.0);
    let plateau = crease * crease * (3.0 - 2.0 * crease);
    let pores = fbm(x, y, 64, 2, seed ^ 0x55);
    let height = 0.012 * plateau + 0.002 * pores;
    let tone = 0.7 + 0.3 * fbm(x, y, 8, 3, seed ^ 0x77);
    SurfacePoint {
        height,
        albedo: scale(mix([0.12, 0.05, 0.02], [0.36, 0.18, 0.08], plateau), tone),
        roughness_along: 0.38,
        roughness_across: 0.38,
        fibre_angle_rad: 0.0,
        f0: 0.045,
    }
}

/// 3 x 5 glyphs, rows top to bottom, 3 bits a row (most significant = left).
fn glyph(c: char) -> [u8; 5] {
    match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        'L' => [4, 4, 4, 4, 7],
        'V' => [5, 5, 5, 5, 2],
        _ => [0; 5],
    }
}

/// Whether `(u, v)` (bottom-left origin) falls on the text "L{light}" over "V{view}", on the
/// cell border, or on the background: 1 for text, -1 for the border, 0 otherwise.
pub fn test_label(u: f32, v: f32, light: u32, view: u32) -> i32 {
    let (u, v) = (u.rem_euclid(1.0), v.rem_euclid(1.0));
    let border = 0.03;
    if u < border || u > 1.0 - border || v < border || v > 1.0 - border {
        return -1;
    }
    // 16 x 16 font pixels over the central 80 % of the image: two lines of 5 rows.
    let px = 0.8 / 16.0;
    let fx = ((u - 0.1) / px).floor() as i32;
    let row_from_top = ((0.9 - v) / px).floor() as i32;
    let (letter, number, row) = match row_from_top {
        0..=4 => ('L', light, row_from_top),
        8..=12 => ('V', view, row_from_top - 8),
        _ => return 0,
    };
    if fx < 0 {
        return 0;
    }
    let (char_index, col) = ((fx / 4) as usize, fx % 4);
    // The line's characters, the letter then the number's digits (no string per call: the test
    // pattern evaluates this for every ray).
    let c = match char_index {
        0 => Some(letter),
        k => decimal_digit(number, k - 1),
    };
    match c {
        Some(c) if col < 3 && glyph(c)[row as usize] & (4 >> col) != 0 => 1,
        _ => 0,
    }
}

/// The `k`-th decimal digit of `n` from the left, as `n.to_string()` writes it.
pub(super) fn decimal_digit(n: u32, k: usize) -> Option<char> {
    let digits = n.checked_ilog10().unwrap_or(0) as usize + 1;
    let place = 10u32.pow(u32::try_from(digits.checked_sub(k + 1)?).ok()?);
    char::from_digit(n / place % 10, 10)
}
