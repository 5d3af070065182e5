//! Image-based lighting, and the CPU twin of the shaders' environment: equirectangular
//! environments (a Radiance `.hdr` or OpenEXR file, or the built-in sky), the half-float mip
//! chain the GPU samples (packed here) and its trilinear lookup, the quadrature of a light
//! layout (each direction's spherical Voronoi cell on the hemisphere), the light each of a
//! fragment's quadrature directions receives, and which directions a progressive frame takes.
//!
//! Conventions: world y is up. World direction `d` is at azimuth `φ = atan2(-d.z, d.x)` (the
//! azimuth of the renderer's `Light::directional_from`) and polar angle `acos(d.y)` from +y; it
//! reads the map at `u = φ / 2π + rotation`, `v = polar / π`, row 0 at the top (the zenith), so
//! turning the environment by `rotation_deg` moves what was at azimuth `φ` to `φ - rotation`.
//!
//! Radiance convention. A BTF value includes the cosine of the light's polar angle and reads 1
//! for a white diffuser facing a light of irradiance 1 (UTIA's photographs, and every material
//! here): `B = π f_r cos θ_l`. Under an environment of radiance `L` the reflected radiance is
//! `∫ f_r L cos θ dω = (1/π) ∫ B L dω`: the cosine is in the data and is not applied again. The
//! quadrature takes `B` as constant over each direction's cell:
//! `≈ Σ_i B(l_i, v) L̄_i w_i` with `w_i = Ω_i / π` and `L̄_i` the environment's mean radiance
//! over the cell. [`Quadrature::cosine_corrected`] instead takes `B / cos θ` (the BRDF) as
//! constant, `w_i = ∫_{cell i} cos θ dω / (π cos θ_i)`: exact for a white diffuser under a
//! uniform environment, but measured further from the ground truth for the synthetic fabric and
//! grass, at both views (docs/environment-study: mean ΔE2000 4.1 against 3.3 for fabric seen
//! from above), whose reflectance does not fall with the cosine towards grazing light.

mod fit;
pub mod pbr;
pub mod pbr_texture;

pub use fit::{
    EnvironmentFit, FitInFrame, MOMENTS, MONOMIALS, Quadratic, SUN_CONE_DEG, SUN_CONTRAST, Sun,
    moment_monomials, monomials,
};

use crate::codec::{self, RgbImage};
use crate::error::{BtfError, Problem};
use crate::frame::TangentFrame;
use crate::layout::Layout;
use crate::texels::SliceData;
use glam::Vec3;
use half::f16;
use std::f32::consts::{PI, TAU};
use std::path::Path;

/// Widest base level kept: a larger map is averaged down on load (a 4k map would cost 64 MiB of
/// GPU memory for detail no quadrature cell and few backgrounds resolve).
pub const MAX_WIDTH: u32 = 1024;
/// Narrowest base level (the mip chain needs something to filter).
pub const MIN_WIDTH: u32 = 8;
/// The largest radiance kept (half float's largest finite value); brighter texels are clamped.
pub const MAX_RADIANCE: f32 = 65504.0;
/// Size of the built-in sky.
pub const SKY_SIZE: (u32, u32) = (512, 256);

/// One level of the mip chain: RGBA half floats (alpha 1), rows from the top, as uploaded.
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    /// Texels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `[row_from_top][column][rgba]`.
    pub texels: Vec<[f16; 4]>,
}

impl Level {
    fn rgb(&self, column: u32, row: u32) -> Vec3 {
        let t = self.texels[(row * self.width + column) as usize];
        Vec3::new(t[0].to_f32(), t[1].to_f32(), t[2].to_f32())
    }

    /// The solid angle of a texel in row `row` (from the top), steradians: its polar band's
    /// share, `2π / width · π / height · sin(polar)` at the row's centre.
    pub fn row_solid_angle_sr(&self, row: u32) -> f32 {
        let polar = (row as f32 + 0.5) / self.height as f32 * PI;
        TAU / self.width as f32 * (PI / self.height as f32) * polar.sin()
    }

    /// Bilinear at (u, v): u wraps (azimuth), v clamps at the poles, texel centres at halves
    /// (the GPU sampler's repeat / clamp-to-edge addressing).
    pub fn bilinear(&self, u: f32, v: f32) -> Vec3 {
        let (w, h) = (self.width as i64, self.height as i64);
        let x = u * w as f32 - 0.5;
        let y = v * h as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let c0 = (x0 as i64).rem_euclid(w) as u32;
        let c1 = (c0 + 1) % w as u32;
        let r0 = (y0 as i64).clamp(0, h - 1) as u32;
        let r1 = (y0 as i64 + 1).clamp(0, h - 1) as u32;
        let top = self.rgb(c0, r0) * (1.0 - fx) + self.rgb(c1, r0) * fx;
        let bottom = self.rgb(c0, r1) * (1.0 - fx) + self.rgb(c1, r1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// An equirectangular environment as the GPU holds it: a base level [`MIN_WIDTH`] to
/// [`MAX_WIDTH`] texels wide (a power of two, twice as wide as high) and its box-filtered mips.
#[derive(Clone, Debug, PartialEq)]
pub struct Environment {
    /// A name for logs and the UI (the file, or "sky").
    pub name: String,
    levels: Vec<Level>,
}

/// Wraps into `[0, 1)`.
fn wrap_unit(x: f32) -> f32 {
    let f = x - x.floor();
    if f >= 1.0 || !f.is_finite() { 0.0 } else { f }
}

/// Map coordinates of world direction `world` (need not be unit) for `rotation_deg`.
pub fn direction_to_uv(world: Vec3, rotation_deg: f32) -> (f32, f32) {
    let d = world.normalize_or(Vec3::Y);
    let azimuth = (-d.z).atan2(d.x);
    let u = wrap_unit(azimuth / TAU + rotation_deg / 360.0);
    let v = d.y.clamp(-1.0, 1.0).acos() / PI;
    (u, v)
}

/// The world direction at the centre of texel `(column, row)` of a `width x height` map, with
/// no rotation.
pub(crate) fn texel_direction(column: u32, row: u32, width: u32, height: u32) -> Vec3 {
    let azimuth = (column as f32 + 0.5) / width as f32 * TAU;
    let polar = (row as f32 + 0.5) / height as f32 * PI;
    Vec3::new(
        polar.sin() * azimuth.cos(),
        polar.cos(),
        -polar.sin() * azimuth.sin(),
    )
}

/// Finite, non-negative and at most [`MAX_RADIANCE`].
fn clamp_radiance(x: f32) -> f32 {
    if x > 0.0 { x.min(MAX_RADIANCE) } else { 0.0 }
}

impl Environment {
    /// An environment from linear RGB, `[row_from_top][column][rgb]`, any size: resampled (box
    /// filter) to a power-of-two base level twice as wide as high, at most [`MAX_WIDTH`] wide.
    /// Values are clamped to `0..=MAX_RADIANCE` (NaN to 0).
    ///
    /// # Errors
    ///
    /// [`BtfError::ShapeMismatch`] when `width` or `height` is 0 or `rgb` does not hold
    /// `width * height * 3` values.
    ///
    /// # Panics
    ///
    /// Never: the `expect` takes the last level of the mip chain, which the loop condition has
    /// just found to exist.
    pub fn from_rgb(
        name: impl Into<String>,
        width: u32,
        height: u32,
        rgb: &[f32],
    ) -> Result<Environment, BtfError> {
        let name = name.into();
        if width == 0 || height == 0 || rgb.len() != width as usize * height as usize * 3 {
            return Err(BtfError::ShapeMismatch {
                expected: format!("{width} x {height} RGB values"),
                found: format!("{} values", rgb.len()),
            });
        }
        let base_width = width.clamp(MIN_WIDTH, MAX_WIDTH).next_power_of_two();
        let base_height = base_width / 2;
        // Each base texel averages the source texels whose centres fall in it (at least the
        // nearest one): exact for integer ratios, and never a lost sun.
        let mut texels = Vec::with_capacity((base_width * base_height) as usize);
        for row in 0..base_height {
            let y0 = (row as u64 * height as u64 / base_height as u64) as u32;
            let y1 = (((row + 1) as u64 * height as u64).div_ceil(base_height as u64) as u32)
                .clamp(y0 + 1, height);
            for column in 0..base_width {
                let x0 = (column as u64 * width as u64 / base_width as u64) as u32;
                let x1 = (((column + 1) as u64 * width as u64).div_ceil(base_width as u64) as u32)
                    .clamp(x0 + 1, width);
                let mut sum = [0.0f64; 3];
                for y in y0..y1 {
                    for x in x0..x1 {
                        let o = (y as usize * width as usize + x as usize) * 3;
                        for c in 0..3 {
                            sum[c] += clamp_radiance(rgb[o + c]) as f64;
                        }
                    }
                }
                let n = ((y1 - y0) * (x1 - x0)) as f64;
                let rgb = sum.map(|s| f16::from_f32(clamp_radiance((s / n) as f32)));
                texels.push([rgb[0], rgb[1], rgb[2], f16::ONE]);
            }
        }
        let mut levels = vec![Level {
            width: base_width,
            height: base_height,
            texels,
        }];
        while let Some(next) = levels.last().filter(|l| l.width > 1).map(downsample) {
            levels.push(next);
        }
        Ok(Environment { name, levels })
    }

    /// An environment of given levels (a prefiltered chain: [`crate::pbr::SplitSum`]).
    pub(crate) fn from_levels(name: String, levels: Vec<Level>) -> Environment {
        Environment { name, levels }
    }

    /// The built-in environment: a procedural sky (a blue gradient over a brighter horizon) with
    /// a sun 35° above the horizon, over a grey-brown ground. Not a physical sky model
    /// (Preetham and Hosek-Wilkie are not built); it needs no download and has the dynamic range
    /// that tests HDR paths: the sun's disc is 2.5° in radius at radiance 250 (fading out by 3°),
    /// bringing about 1.8 of irradiance at normal incidence; the dome brings about 0.4 (red;
    /// twice that in blue) to a surface facing up.
    ///
    /// # Panics
    ///
    /// Never: the `expect` is on [`Environment::from_rgb`] of a [`SKY_SIZE`] map with exactly
    /// its `width * height * 3` values, which it always accepts.
    #[expect(
        clippy::expect_used,
        reason = "the sky's pixels are made at its size just above"
    )]
    pub fn sky() -> Environment {
        let (w, h) = SKY_SIZE;
        let sun = sun_direction();
        let cos_sun = 2.5f32.to_radians().cos();
        let cos_edge = 3.0f32.to_radians().cos();
        let mut rgb = Vec::with_capacity((w * h * 3) as usize);
        for row in 0..h {
            for column in 0..w {
                let d = texel_direction(column, row, w, h);
                let mut c = sky_radiance(d);
                let cos = d.dot(sun);
                if cos > cos_edge {
                    let t = ((cos - cos_edge) / (cos_sun - cos_edge)).clamp(0.0, 1.0);
                    c += Vec3::new(250.0, 235.0, 210.0) * (t * t * (3.0 - 2.0 * t));
                }
                rgb.extend_from_slice(&c.to_array());
            }
        }
        Environment::from_rgb("sky", w, h, &rgb).expect("the sky's size is right")
    }

    /// Reads an equirectangular Radiance `.hdr` or OpenEXR file (or an 8-bit PNG, as sRGB).
    /// Errors name the file.
    ///
    /// # Errors
    ///
    /// [`BtfError::Io`] when `path` cannot be read; otherwise the errors of
    /// [`Environment::from_bytes`] for its contents.
    pub fn open(path: &Path) -> Result<Environment, BtfError> {
        let bytes = std::fs::read(path).map_err(|e| BtfError::io(path, e))?;
        Environment::from_bytes(path, &bytes)
    }

    /// Decodes an equirectangular `.hdr` or OpenEXR file held in `bytes` (a file dropped on the
    /// web page); errors name `path`.
    ///
    /// # Errors
    ///
    /// [`BtfError::BadInput`] naming `path` when [`codec::decode_image`] rejects `bytes`
    /// (not a readable image, too large, or a non-finite or negative value), or with
    /// [`Problem::CorruptImage`] when the decoded image is empty.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Environment, BtfError> {
        let image = codec::decode_image(path, bytes, None)?;
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let rgb = to_f32(&image);
        Environment::from_rgb(name, image.width, image.height, &rgb)
            .map_err(|e| BtfError::bad(path, Problem::CorruptImage(e.to_string())))
    }

    /// The mip chain, base level first.
    pub fn levels(&self) -> &[Level] {
        &self.levels
    }

    /// The base level's size.
    pub fn size(&self) -> (u32, u32) {
        (self.levels[0].width, self.levels[0].height)
    }

    /// Solid angle of a base texel at the equator, steradians: where [`lod_for`] measures from.
    pub fn texel_solid_angle_sr(&self) -> f32 {
        let (w, h) = self.size();
        TAU / w as f32 * (PI / h as f32)
    }

    /// Radiance towards world direction `world` (the map's own units), read at `lod` with
    /// trilinear filtering (clamped to the chain): the CPU twin of the shaders'
    /// `environment_radiance`.
    pub fn radiance(&self, world: Vec3, rotation_deg: f32, lod: f32) -> Vec3 {
        let (u, v) = direction_to_uv(world, rotation_deg);
        let (l0, l1, t) = crate::mip::level_pair(lod, self.levels.len());
        let a = self.levels[l0].bilinear(u, v);
        if t == 0.0 {
            return a;
        }
        let b = self.levels[l1].bilinear(u, v);
        a * (1.0 - t) + b * t
    }
}

/// `0.5 log2(cell / texel)`: the level whose texels have the cell's area.
pub fn lod_for(solid_angle_sr: f32, texel_solid_angle_sr: f32) -> f32 {
    let ratio = solid_angle_sr / texel_solid_angle_sr;
    if ratio > 0.0 && ratio.is_finite() {
        0.5 * ratio.log2()
    } else {
        0.0
    }
}

/// The sun of the built-in sky (world, unit): 35° above the horizon, azimuth 30°.
pub fn sun_direction() -> Vec3 {
    let (elevation, azimuth) = (35.0f32.to_radians(), 30.0f32.to_radians());
    Vec3::new(
        elevation.cos() * azimuth.cos(),
        elevation.sin(),
        -elevation.cos() * azimuth.sin(),
    )
}

/// The built-in sky without its sun.
fn sky_radiance(d: Vec3) -> Vec3 {
    let zenith = Vec3::new(0.09, 0.18, 0.42);
    let horizon = Vec3::new(0.42, 0.45, 0.5);
    let ground = Vec3::new(0.16, 0.14, 0.12);
    if d.y >= 0.0 {
        let t = (1.0 - d.y).powi(3);
        zenith * (1.0 - t) + horizon * t
    } else {
        // A short blend below the horizon, so the seam is not a hard line.
        let t = (-d.y / 0.05).min(1.0);
        horizon * (1.0 - t) + ground * t
    }
}

/// Whether `path` names an environment file (`.hdr`, `.exr`).
pub fn is_environment_file(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("hdr") || e.eq_ignore_ascii_case("exr"))
}

fn to_f32(image: &RgbImage) -> Vec<f32> {
    match &image.data {
        SliceData::Srgb8(d) => d
            .iter()
            .map(|&b| crate::tonemap::srgb_decode(b as f32 / 255.0))
            .collect(),
        SliceData::LinearF16(d) => d.iter().map(|v| v.to_f32()).collect(),
        SliceData::LinearF32(d) => d.clone(),
    }
}

/// The next level: 2 x 2 box filter (1 x 2 once a single row is left).
fn downsample(l: &Level) -> Level {
    let (w, h) = ((l.width / 2).max(1), (l.height / 2).max(1));
    let rows = if l.height > 1 { 2 } else { 1 };
    let mut texels = Vec::with_capacity((w * h) as usize);
    for row in 0..h {
        for column in 0..w {
            let mut sum = Vec3::ZERO;
            for dy in 0..rows {
                for dx in 0..2 {
                    sum += l.rgb(column * 2 + dx, row * rows + dy);
                }
            }
            let c = (sum / (2 * rows) as f32).to_array().map(f16::from_f32);
            texels.push([c[0], c[1], c[2], f16::ONE]);
        }
    }
    Level {
        width: w,
        height: h,
        texels,
    }
}

/// The hemisphere's share of each direction of a light layout: the solid angle of its
/// spherical Voronoi cell (the points of the hemisphere nearer to it than to any other
/// direction), measured on an equal-area grid of [`Quadrature::GRID`] cells, and its weight
/// (the module's radiance convention). Coincident directions share one cell (the first of them
/// holds it).
#[derive(Clone, Debug, PartialEq)]
pub struct Quadrature {
    /// Directions in the tangent frame, in the layout's storage order.
    pub directions: Vec<Vec3>,
    /// Each direction's cell, steradians (sum 2π).
    pub solid_angles_sr: Vec<f32>,
    /// Each cell's projected solid angle `∫_cell cos θ dω`, steradians (sum π).
    pub projected_sr: Vec<f32>,
    /// Each direction's weight in `Σ_i B_i L̄_i w_i`: `Ω_i / π`, or with
    /// [`Quadrature::cosine_corrected`] `∫_cell cos θ dω / (π cos θ_i)`.
    pub weights: Vec<f32>,
}

impl Quadrature {
    /// Equal-area cells the hemisphere is measured with: rings of equal `cos θ`, by sectors.
    pub const GRID: (u32, u32) = (256, 1024);
    /// The smallest `cos θ_i` a cosine-corrected weight divides by (87°): a direction on the
    /// horizon gets a finite weight.
    pub const MIN_COS: f32 = 0.052_335_955;

    /// The Voronoi quadrature of `layout`.
    pub fn voronoi(layout: &Layout) -> Quadrature {
        let directions: Vec<Vec3> = (0..layout.len() as u32).map(|i| layout.vector(i)).collect();
        let (rings, sectors) = Self::GRID;
        let cell_sr = TAU / (rings * sectors) as f32;
        let mut counts = vec![0u64; directions.len()];
        let mut cosines = vec![0.0f64; directions.len()];
        for ring in 0..rings {
            let z = (ring as f32 + 0.5) / rings as f32;
            let r = (1.0 - z * z).max(0.0).sqrt();
            for sector in 0..sectors {
                let phi = (sector as f32 + 0.5) / sectors as f32 * TAU;
                let p = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                // First of the nearest: a coincident direction's cell goes to the first one.
                let mut best = (0usize, f32::NEG_INFINITY);
                for (i, d) in directions.iter().enumerate() {
                    let c = d.dot(p);
                    if c > best.1 {
                        best = (i, c);
                    }
                }
                counts[best.0] += 1;
                cosines[best.0] += z as f64;
            }
        }
        let solid_angles_sr: Vec<f32> = counts.iter().map(|&n| n as f32 * cell_sr).collect();
        Quadrature {
            weights: solid_angles_sr.iter().map(|s| s / PI).collect(),
            projected_sr: cosines
                .iter()
                .map(|&c| (c * cell_sr as f64) as f32)
                .collect(),
            solid_angles_sr,
            directions,
        }
    }

    /// The same cells with weights that take `B / cos θ` as constant over each:
    /// `∫_cell cos θ dω / (π cos θ_i)` (`cos θ_i` at least [`Quadrature::MIN_COS`]).
    pub fn cosine_corrected(&self) -> Quadrature {
        Quadrature {
            weights: self
                .projected_sr
                .iter()
                .zip(&self.directions)
                .map(|(c, d)| c / (PI * d.z.max(Self::MIN_COS)))
                .collect(),
            ..self.clone()
        }
    }

    /// Directions.
    pub fn len(&self) -> usize {
        self.directions.len()
    }

    /// Never true: a layout has a direction.
    pub fn is_empty(&self) -> bool {
        self.directions.is_empty()
    }

    /// `Σ_i w_i m(l_i)` for each monomial `m` of [`monomials`]: the quadrature of the fitted
    /// mode's quadratic alone (its `W = Σ_i E_i`).
    pub fn moments(&self) -> [f32; MONOMIALS] {
        let mut acc = [0.0f32; MONOMIALS];
        for (d, w) in self.directions.iter().zip(&self.weights) {
            for (a, m) in acc.iter_mut().zip(monomials(*d)) {
                *a += w * m;
            }
        }
        acc
    }

    /// The order progressive frames visit the directions in: index `k` of the order is
    /// direction `(k * stride) mod n`, with a stride near `n / φ` and coprime to `n`, so
    /// consecutive picks fall far apart on the hemisphere and any `n` consecutive picks are
    /// every direction once.
    pub fn progressive_order(&self) -> Vec<u32> {
        let n = self.len() as u64;
        let stride = progressive_stride(n);
        (0..n).map(|k| ((k * stride) % n) as u32).collect()
    }
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// The stride of [`Quadrature::progressive_order`].
fn progressive_stride(n: u64) -> u64 {
    if n <= 2 {
        return 1;
    }
    let target = (n as f64 * 0.618_034).round() as u64;
    (0..n)
        .flat_map(|d| [target + d, target.saturating_sub(d)])
        .find(|&s| s > 0 && s < n && gcd(s, n) == 1)
        .unwrap_or(1)
}

/// How the environment lights a scene: its placement and the mode of the BTF's sum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentLight {
    /// Turns the environment about +y, degrees.
    pub rotation_deg: f32,
    /// Radiance multiplier.
    pub intensity: f32,
    /// Every quadrature direction per frame, or a few, accumulated.
    pub mode: EnvironmentMode,
}

impl Default for EnvironmentLight {
    fn default() -> Self {
        EnvironmentLight {
            rotation_deg: 0.0,
            intensity: 1.0,
            mode: EnvironmentMode::Exact,
        }
    }
}

/// How many quadrature directions a BTF fragment sums each frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EnvironmentMode {
    /// Every direction of the material's light layout, every frame.
    Exact,
    /// `per_frame` directions per pixel per frame, `n / per_frame` times their sum (an unbiased
    /// estimate of the exact sum); frames are averaged while nothing changes, and the average
    /// is the exact sum once every direction has been visited equally often.
    Progressive {
        /// Directions per pixel per frame.
        per_frame: u32,
    },
    /// Every direction against the environment's [`EnvironmentFit`]: its sun as a directional
    /// light, and the rest as a quadratic whose sum over the directions is precomputed per
    /// view, so a fragment costs about one light plus nine monomials per view tap (the module
    /// `fit` says what it approximates).
    Fitted,
}

impl EnvironmentMode {
    /// The quadrature slots (indices into [`Quadrature::progressive_order`]) pixel `pixel`
    /// sums in frame `frame` (0 after a reset), and the factor on their sum.
    pub fn slots(self, n: u32, frame: u32, pixel: (u32, u32)) -> (Vec<u32>, f32) {
        match self {
            EnvironmentMode::Exact | EnvironmentMode::Fitted => ((0..n).collect(), 1.0),
            EnvironmentMode::Progressive { per_frame } => {
                let m = per_frame.clamp(1, n.max(1));
                let start = pixel_offset(pixel) % n.max(1);
                let first = (frame as u64 * m as u64 + start as u64) % n as u64;
                let slots = (0..m as u64).map(|j| ((first + j) % n as u64) as u32);
                (slots.collect(), n as f32 / m as f32)
            }
        }
    }
}

/// A hash of a pixel's position: where in the order its progressive frames start (so that
/// neighbours take different directions in the same frame). The shaders' `pixel_offset`.
pub fn pixel_offset(pixel: (u32, u32)) -> u32 {
    let mut h = pixel.0.wrapping_mul(0x8da6_b343) ^ pixel.1.wrapping_mul(0xd816_3841);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h
}

/// What a fragment's quadrature directions receive from the environment: `E_i` (RGB) of each
/// direction, in storage order, for the fragment's tangent frame. Direction `i` reads the map at
/// its world direction, at the level whose texels have its cell's area, times its weight and the
/// intensity. The CPU twin of the shaders' `environment_energy`.
pub fn light_energies(
    env: &Environment,
    light: &EnvironmentLight,
    quadrature: &Quadrature,
    frame: &TangentFrame,
) -> Vec<Vec3> {
    let texel_sr = env.texel_solid_angle_sr();
    (0..quadrature.len())
        .map(|i| energy(env, light, quadrature, frame, i, texel_sr))
        .collect()
}

/// `E_i` of direction `i` (see [`light_energies`]).
pub fn energy(
    env: &Environment,
    light: &EnvironmentLight,
    quadrature: &Quadrature,
    frame: &TangentFrame,
    i: usize,
    texel_sr: f32,
) -> Vec3 {
    let weight = quadrature.weights[i];
    if weight == 0.0 {
        return Vec3::ZERO;
    }
    let world = frame.to_world(quadrature.directions[i]);
    let lod = lod_for(quadrature.solid_angles_sr[i], texel_sr);
    let intensity = if light.intensity.is_finite() {
        light.intensity.max(0.0)
    } else {
        0.0
    };
    env.radiance(world, light.rotation_deg, lod) * (weight * intensity)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::LayoutSpec;
    use proptest::prelude::*;

    fn uniform(value: f32) -> Environment {
        Environment::from_rgb("grey", 64, 32, &vec![value; 64 * 32 * 3]).unwrap()
    }

    #[test]
    fn voronoi_cells_cover_the_hemisphere_once() {
        let layout = Layout::new(LayoutSpec::Utia81).unwrap();
        let q = Quadrature::voronoi(&layout);
        let total: f32 = q.solid_angles_sr.iter().sum();
        assert!((total - TAU).abs() < 1e-3, "{total}");
        // Every UTIA direction is its own: no empty cell, the pole's cell is the 15° ring's
        // share of the cap (about 2π(1 - cos 7.5°) = 0.054 sr).
        assert!(q.solid_angles_sr.iter().all(|&s| s > 0.01), "{q:?}");
        assert!(
            (q.solid_angles_sr[0] - 0.054).abs() < 0.01,
            "{}",
            q.solid_angles_sr[0]
        );
        // The order visits each direction once.
        let mut order = q.progressive_order();
        order.sort_unstable();
        assert_eq!(order, (0..81).collect::<Vec<u32>>());
    }

    #[test]
    fn a_white_diffuser_under_a_uniform_environment() {
        // B = cos θ for a white diffuser (the radiance convention): Σ_i cos θ_i E_i against L.
        let layout = Layout::new(LayoutSpec::Utia81).unwrap();
        let q = Quadrature::voronoi(&layout);
        let env = uniform(0.7);
        let frame = TangentFrame::from_normal_tangent(Vec3::Y, Vec3::X, 1.0);
        let reflected = |q: &Quadrature| -> f32 {
            let e = light_energies(&env, &EnvironmentLight::default(), q, &frame);
            e.iter()
                .zip(&q.directions)
                .map(|(e, d)| e.x * d.z.max(0.0))
                .sum()
        };
        // Cosine-corrected: exact up to the grid's measurement of the cells.
        let corrected = reflected(&q.cosine_corrected());
        assert!((corrected - 0.7).abs() < 0.7 * 1e-3, "{corrected}");
        // Ω / π: UTIA's last ring (75°) stands for light down to the horizon at cos 75°, where
        // the cell's mean cosine is 0.19: 5.7 % too bright.
        let plain = reflected(&q);
        assert!(plain > 0.7 * 1.02 && plain < 0.7 * 1.08, "{plain}");
        let total: f32 = q.projected_sr.iter().sum();
        assert!((total - PI).abs() < 1e-3, "{total}");
    }

    #[test]
    fn trilinear_lookup_wraps_and_clamps() {
        let mut rgb = vec![0.0f32; 16 * 8 * 3];
        // One bright texel at the seam (column 0) of row 3.
        rgb[(3 * 16) * 3] = 16.0;
        let env = Environment::from_rgb("dot", 16, 8, &rgb).unwrap();
        // On the seam, half of it comes through from the other side (u wraps).
        let polar = 3.5 / 8.0 * PI;
        let at = |azimuth: f32| {
            Vec3::new(
                polar.sin() * azimuth.cos(),
                polar.cos(),
                -polar.sin() * azimuth.sin(),
            )
        };
        let right = env.radiance(at(0.5 / 16.0 * TAU), 0.0, 0.0).x;
        let seam = env.radiance(at(0.0), 0.0, 0.0).x;
        assert!(
            (right - 16.0).abs() < 1e-3 && (seam - 8.0).abs() < 1e-3,
            "{right} {seam}"
        );
        // The pole and the whole chain stay finite; the coarsest level is the mean.
        let mean = env.levels().last().unwrap().rgb(0, 0).x;
        assert!((mean - 16.0 / 128.0).abs() < 1e-3, "{mean}");
        for lod in [-3.0, 0.5, 2.5, 100.0, f32::NAN] {
            let r = env.radiance(Vec3::Y, 0.0, lod);
            assert!(r.is_finite(), "{lod}: {r}");
        }
    }

    #[test]
    fn sky_has_a_sun_and_a_finite_range() {
        let sky = Environment::sky();
        let sun = sky.radiance(sun_direction(), 0.0, 0.0);
        let zenith = sky.radiance(Vec3::Y, 0.0, 0.0);
        assert!(sun.x > 100.0 && zenith.z < 0.5, "{sun} {zenith}");
        // What the docs say: the sun's disc brings about 1.8 of irradiance at normal incidence,
        // the dome about 0.4 (red; blue about twice that) to a surface facing up.
        let l = &sky.levels()[0];
        let (mut sun_e, mut dome_e) = (0.0, 0.0);
        for row in 0..l.height {
            for column in 0..l.width {
                let d = texel_direction(column, row, l.width, l.height);
                let sr = l.row_solid_angle_sr(row);
                let r = l.rgb(column, row).x;
                if d.dot(sun_direction()) > 3.5f32.to_radians().cos() {
                    sun_e += (r - sky_radiance(d).x) * sr;
                } else if d.y > 0.0 {
                    dome_e += r * d.y * sr;
                }
            }
        }
        assert!((1.6..2.0).contains(&sun_e), "sun {sun_e}");
        assert!((0.3..0.5).contains(&dome_e), "dome {dome_e}");
        // Rotating by 90° moves the sun by 90° in azimuth (to φ - 90°).
        let s = sun_direction();
        let back = Vec3::new(-s.z, s.y, s.x).normalize();
        let turned = Vec3::new(s.z, s.y, -s.x).normalize();
        let rotated = |d| sky.radiance(d, 90.0, 0.0).x;
        assert!(
            rotated(back) > 100.0 && rotated(turned) < 10.0,
            "{}",
            rotated(back)
        );
        assert!(sky.levels().iter().all(|l| {
            l.texels
                .iter()
                .all(|t| t.iter().all(|c| c.to_f32().is_finite()))
        }));
    }

    #[test]
    fn bad_values_are_clamped_and_shapes_checked() {
        let env =
            Environment::from_rgb("bad", 2, 1, &[f32::NAN, -1.0, f32::INFINITY, 1.0, 1.0, 1.0])
                .unwrap();
        assert!(env.levels().iter().all(|l| l.texels.iter().all(|t| {
            t.iter()
                .all(|c| c.to_f32().is_finite() && c.to_f32() >= 0.0)
        })));
        assert!(Environment::from_rgb("short", 4, 4, &[0.0; 5]).is_err());
        assert!(Environment::from_rgb("empty", 0, 4, &[]).is_err());
    }

    #[test]
    fn progressive_frames_visit_every_direction_equally() {
        let n = 81;
        for per_frame in [1, 4, 16] {
            let mode = EnvironmentMode::Progressive { per_frame };
            let mut visits = vec![0u32; n as usize];
            for frame in 0..n {
                let (slots, scale) = mode.slots(n, frame, (17, 5));
                assert_eq!(scale, n as f32 / per_frame as f32);
                for s in slots {
                    visits[s as usize] += 1;
                }
            }
            assert!(visits.iter().all(|&v| v == per_frame), "{visits:?}");
        }
        let (all, scale) = EnvironmentMode::Exact.slots(n, 7, (0, 0));
        assert_eq!((all.len(), scale), (81, 1.0));
    }

    proptest! {
        #[test]
        fn lookups_are_finite_for_any_direction(
            x in -1e30f32..1e30, y in -1e30f32..1e30, z in -1e30f32..1e30,
            rotation in -1e6f32..1e6, lod in -100f32..100.0,
        ) {
            let env = uniform(2.0);
            let r = env.radiance(Vec3::new(x, y, z), rotation, lod);
            prop_assert!((r - Vec3::splat(2.0)).abs().max_element() < 1e-3, "{r}");
        }
    }
}
