//! The reference material: GGX metallic-roughness (Lambert diffuse, Smith height-correlated
//! masking-shadowing, Schlick Fresnel), in the tangent frame (normal = +z). The CPU twin of
//! `crates/render/shaders/pbr.wgsl`; lit with the same convention as the BTF (a white Lambert
//! surface facing a light of intensity 1 reads 1), so the two compare side by side.
//!
//! Under an environment it is lit as glTF viewers light it, by the split-sum approximation
//! ([`SplitSum`]): the environment prefiltered with the GGX lobe at a roughness per mip level,
//! its irradiance as 9 spherical-harmonic coefficients, and a table of the specular lobe's
//! directional albedo (scale and bias on F0).

use crate::direction::Dir;
use crate::environment::{Environment, Level};
use crate::frame::TangentFrame;
use glam::Vec3;
use half::f16;
use std::f32::consts::PI;

/// Parameters of the GGX material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PbrParams {
    /// Linear base colour.
    pub base_color: [f32; 3],
    /// 0 dielectric .. 1 metal.
    pub metallic: f32,
    /// Perceptual roughness (alpha = roughness², at least 0.002).
    pub roughness: f32,
}

/// Radiance towards `view` for unit radiance arriving from `light` (both in the tangent frame),
/// cosine included. Zero when either is at or below the horizon.
pub fn ggx(p: &PbrParams, light: Dir, view: Dir) -> [f32; 3] {
    let (l, v) = (light.vec(), view.vec());
    let (n_dot_l, n_dot_v) = (l.z, v.z);
    if n_dot_l <= 0.0 || n_dot_v <= 0.0 {
        return [0.0; 3];
    }
    let alpha = (p.roughness * p.roughness).max(0.002);
    let a2 = alpha * alpha;
    let h = (l + v).normalize();
    let n_dot_h = h.z.max(0.0);
    let d_denom = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    let d = a2 / (std::f32::consts::PI * d_denom * d_denom);
    let lambda = |c: f32| 0.5 * (-1.0 + (1.0 + a2 * (1.0 - c * c) / (c * c)).sqrt());
    let g = 1.0 / (1.0 + lambda(n_dot_l) + lambda(n_dot_v));
    let schlick = (1.0 - v.dot(h).clamp(0.0, 1.0)).powi(5);
    let pi = std::f32::consts::PI;
    [0, 1, 2].map(|k| {
        let base = p.base_color[k];
        let f0 = 0.04 + (base - 0.04) * p.metallic;
        let f = f0 + (1.0 - f0) * schlick;
        let specular = d * g * f / (4.0 * n_dot_l * n_dot_v);
        let diffuse = (1.0 - f) * (1.0 - p.metallic) * base / pi;
        (diffuse + specular) * pi * n_dot_l
    })
}

/// Prefiltered levels of the specular map (roughness `level / (LEVELS - 1)`).
pub const SPECULAR_LEVELS: u32 = 6;
/// Width of the specular map's level 0 (twice its height).
pub const SPECULAR_WIDTH: u32 = 256;
/// Texels per side of the directional albedo table (`n·v` across, roughness down).
pub const LUT_SIZE: u32 = 32;
/// GGX samples per texel when prefiltering, and per entry of the albedo table.
pub const PREFILTER_SAMPLES: u32 = 64;

/// An environment prepared for the split-sum approximation: what the GPU holds, and the lookups
/// of `pbr.wgsl`'s `ggx_environment`.
#[derive(Clone, Debug, PartialEq)]
pub struct SplitSum {
    /// Level `l` prefiltered with the GGX lobe of roughness `l / (SPECULAR_LEVELS - 1)`
    /// (`normal = view = reflection`, Karis 2013), [`SPECULAR_WIDTH`] wide at level 0.
    pub specular: Environment,
    /// Irradiance `E(n) = ∫ L max(n·ω, 0) dω` as SH coefficients (bands 0 to 2, already
    /// convolved with the cosine lobe), RGB in xyz.
    pub irradiance_sh: [[f32; 4]; 9],
    /// `(A, B, 0, 1)` at (`n·v`, roughness): the specular lobe's directional albedo is
    /// `F0 A + B` (half floats, as uploaded).
    pub lut: Level,
}

/// Point `i` of `n` of the Hammersley set.
fn hammersley(i: u32, n: u32) -> (f32, f32) {
    (
        (i as f32 + 0.5) / n as f32,
        i.reverse_bits() as f32 / 4_294_967_296.0,
    )
}

/// GGX half vector around +z for `alpha` at sample `(u1, u2)`.
fn ggx_half(alpha: f32, u1: f32, u2: f32) -> Vec3 {
    let a2 = alpha * alpha;
    let cos = ((1.0 - u1) / (1.0 + (a2 - 1.0) * u1)).max(0.0).sqrt();
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * u2;
    Vec3::new(sin * phi.cos(), sin * phi.sin(), cos)
}

/// The Smith height-correlated visibility term's `G` of [`ggx`].
fn smith_g(a2: f32, n_dot_l: f32, n_dot_v: f32) -> f32 {
    let lambda = |c: f32| 0.5 * (-1.0 + (1.0 + a2 * (1.0 - c * c) / (c * c)).sqrt());
    1.0 / (1.0 + lambda(n_dot_l) + lambda(n_dot_v))
}

/// The 9 real SH basis functions at unit `d`.
pub(crate) fn sh_basis(d: Vec3) -> [f32; 9] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        0.282_095,
        0.488_603 * y,
        0.488_603 * z,
        0.488_603 * x,
        1.092_548 * x * y,
        1.092_548 * y * z,
        0.315_392 * (3.0 * z * z - 1.0),
        1.092_548 * x * z,
        0.546_274 * (x * x - y * y),
    ]
}

/// `d` turned as the environment's lookup turns it (its azimuth plus `rotation_deg`): the
/// direction whose unrotated irradiance is the rotated environment's at `d`.
pub fn rotate_azimuth(d: Vec3, rotation_deg: f32) -> Vec3 {
    let (s, c) = rotation_deg.to_radians().sin_cos();
    Vec3::new(d.x * c + d.z * s, d.y, d.z * c - d.x * s)
}

impl SplitSum {
    /// Prefilters `env` (a few hundred thousand lookups: tens of milliseconds).
    pub fn new(env: &Environment) -> SplitSum {
        let texel_sr = env.texel_solid_angle_sr();
        let mut levels = Vec::with_capacity(SPECULAR_LEVELS as usize);
        for level in 0..SPECULAR_LEVELS {
            let (w, h) = (
                (SPECULAR_WIDTH >> level).max(2),
                (SPECULAR_WIDTH >> (level + 1)).max(1),
            );
            let roughness = level as f32 / (SPECULAR_LEVELS - 1) as f32;
            let alpha = (roughness * roughness).max(0.002);
            // The level of `env` whose texels are this level's.
            let own_lod = (env.size().0 as f32 / w as f32).log2().max(0.0);
            // Texel by texel in parallel: the viewer's first frame under an environment waits
            // for this.
            let texels = crate::parallel::map_range(w * h, |i| {
                let n = crate::environment::texel_direction(i % w, i / w, w, h);
                let c = if level == 0 {
                    env.radiance(n, 0.0, own_lod)
                } else {
                    prefiltered(env, n, alpha, texel_sr)
                };
                let c = c.to_array().map(f16::from_f32);
                [c[0], c[1], c[2], f16::ONE]
            });
            levels.push(Level {
                width: w,
                height: h,
                texels,
            });
        }
        SplitSum {
            specular: Environment::from_levels(format!("{} (GGX prefiltered)", env.name), levels),
            irradiance_sh: irradiance_sh(env),
            lut: albedo_table(),
        }
    }

    /// Irradiance at world normal `n` for the environment turned by `rotation_deg`.
    pub fn irradiance(&self, n: Vec3, rotation_deg: f32) -> Vec3 {
        let basis = sh_basis(rotate_azimuth(n.normalize_or(Vec3::Y), rotation_deg));
        let mut e = Vec3::ZERO;
        for (b, c) in basis.iter().zip(&self.irradiance_sh) {
            e += *b * Vec3::new(c[0], c[1], c[2]);
        }
        e.max(Vec3::ZERO)
    }

    /// `(A, B)` at (`n·v`, roughness), bilinear between the table's texel centres.
    pub fn albedo(&self, n_dot_v: f32, roughness: f32) -> (f32, f32) {
        let size = LUT_SIZE as f32;
        let half = 0.5 / size;
        // Kept inside the centres: no edge addressing to agree on.
        let u = n_dot_v.clamp(half, 1.0 - half);
        let v = roughness.clamp(half, 1.0 - half);
        let t = self.lut.bilinear(u, v);
        (t.x, t.y)
    }
}

/// The GGX-weighted mean of `env` around `n` (= view = reflection), filtered importance
/// sampling: each sample reads the level whose texels match its share of the lobe.
fn prefiltered(env: &Environment, n: Vec3, alpha: f32, texel_sr: f32) -> Vec3 {
    let frame = TangentFrame::from_normal(n);
    let a2 = alpha * alpha;
    let (mut sum, mut weight) = (Vec3::ZERO, 0.0);
    for i in 0..PREFILTER_SAMPLES {
        let (u1, u2) = hammersley(i, PREFILTER_SAMPLES);
        let h = ggx_half(alpha, u1, u2);
        let l = 2.0 * h.z * h - Vec3::Z;
        if l.z <= 0.0 {
            continue;
        }
        let d_denom = h.z * h.z * (a2 - 1.0) + 1.0;
        let d = a2 / (PI * d_denom * d_denom);
        // pdf(l) = D n·h / (4 v·h), and n = v: D / 4.
        let sample_sr = 4.0 / (PREFILTER_SAMPLES as f32 * d.max(1e-8));
        let lod = crate::environment::lod_for(sample_sr, texel_sr) + 1.0;
        sum += env.radiance(frame.to_world(l), 0.0, lod) * l.z;
        weight += l.z;
    }
    if weight > 0.0 {
        sum / weight
    } else {
        Vec3::ZERO
    }
}

/// SH projection of `env`'s base level, convolved with the clamped cosine (Ramamoorthi and
/// Hanrahan 2001: π, 2π/3, π/4 per band).
fn irradiance_sh(env: &Environment) -> [[f32; 4]; 9] {
    let l = &env.levels()[0];
    let mut sh = [[0.0f64; 3]; 9];
    for row in 0..l.height {
        let texel_sr = l.row_solid_angle_sr(row);
        for column in 0..l.width {
            let d = crate::environment::texel_direction(column, row, l.width, l.height);
            let t = l.texels[(row * l.width + column) as usize];
            let c = [t[0].to_f32(), t[1].to_f32(), t[2].to_f32()];
            for (k, b) in sh_basis(d).iter().enumerate() {
                for ch in 0..3 {
                    sh[k][ch] += (c[ch] * b * texel_sr) as f64;
                }
            }
        }
    }
    let band = [PI, 2.0 * PI / 3.0, PI / 4.0];
    std::array::from_fn(|k| {
        let a = band[match k {
            0 => 0,
            1..=3 => 1,
            _ => 2,
        }];
        [
            sh[k][0] as f32 * a,
            sh[k][1] as f32 * a,
            sh[k][2] as f32 * a,
            0.0,
        ]
    })
}

/// The table of `(A, B)`: `∫ f_spec cos = F0 A + B` for the GGX lobe of [`ggx`] (Karis 2013).
fn albedo_table() -> Level {
    let mut texels = Vec::with_capacity((LUT_SIZE * LUT_SIZE) as usize);
    for row in 0..LUT_SIZE {
        let roughness = (row as f32 + 0.5) / LUT_SIZE as f32;
        let alpha = (roughness * roughness).max(0.002);
        let a2 = alpha * alpha;
        for column in 0..LUT_SIZE {
            let n_dot_v = (column as f32 + 0.5) / LUT_SIZE as f32;
            let v = Vec3::new((1.0 - n_dot_v * n_dot_v).sqrt(), 0.0, n_dot_v);
            let (mut a, mut b) = (0.0, 0.0);
            for i in 0..PREFILTER_SAMPLES {
                let (u1, u2) = hammersley(i, PREFILTER_SAMPLES);
                let h = ggx_half(alpha, u1, u2);
                let v_dot_h = v.dot(h);
                let l = 2.0 * v_dot_h * h - v;
                if l.z <= 0.0 || v_dot_h <= 0.0 {
                    continue;
                }
                // f cos / pdf with pdf = D n·h / (4 v·h).
                let g_vis = smith_g(a2, l.z, n_dot_v) * v_dot_h / (h.z * n_dot_v);
                let fc = (1.0 - v_dot_h).powi(5);
                a += (1.0 - fc) * g_vis;
                b += fc * g_vis;
            }
            let n = PREFILTER_SAMPLES as f32;
            texels.push([
                f16::from_f32(a / n),
                f16::from_f32(b / n),
                f16::ZERO,
                f16::ONE,
            ]);
        }
    }
    Level {
        width: LUT_SIZE,
        height: LUT_SIZE,
        texels,
    }
}

/// Radiance towards `view` (tangent frame) of the GGX material under the environment
/// (`rotation_deg`, `intensity`), at a fragment with tangent frame `frame`: the diffuse part
/// `(1 - m) base (1 - (F0 A + B)) E(n) / π` and the specular part
/// `prefiltered(reflect(v), roughness) (F0 A + B)`. The CPU twin of `pbr.wgsl`'s
/// `ggx_environment`.
pub fn ggx_environment(
    p: &PbrParams,
    split: &SplitSum,
    rotation_deg: f32,
    intensity: f32,
    frame: &TangentFrame,
    view: Dir,
) -> [f32; 3] {
    let v = view.vec();
    let n_dot_v = v.z;
    if n_dot_v <= 0.0 || intensity.is_nan() || intensity <= 0.0 {
        return [0.0; 3];
    }
    let reflected = Vec3::new(-v.x, -v.y, v.z);
    let roughness = p.roughness.clamp(0.0, 1.0);
    let lod = roughness * (SPECULAR_LEVELS - 1) as f32;
    let prefiltered = split
        .specular
        .radiance(frame.to_world(reflected), rotation_deg, lod);
    let irradiance = split.irradiance(frame.normal, rotation_deg);
    let (a, b) = split.albedo(n_dot_v, roughness);
    let intensity = intensity.min(f32::MAX);
    [0, 1, 2].map(|k| {
        let base = p.base_color[k];
        let f0 = 0.04 + (base - 0.04) * p.metallic;
        let specular_albedo = f0 * a + b;
        let diffuse = (1.0 - p.metallic) * base * (1.0 - specular_albedo) * irradiance[k] / PI;
        let value = (diffuse + prefiltered[k] * specular_albedo) * intensity;
        if value > 0.0 {
            value.min(f32::MAX)
        } else {
            0.0
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Spherical;

    #[test]
    fn split_sum_of_a_uniform_environment_is_its_albedo() {
        // Under uniform radiance L a white rough dielectric reflects about L (diffuse plus the
        // specular lobe's share), the irradiance is π L, and the table is GGX's known albedo.
        let env = Environment::from_rgb("grey", 64, 32, &vec![0.5; 64 * 32 * 3]).unwrap();
        let split = SplitSum::new(&env);
        let e = split.irradiance(Vec3::Y, 30.0);
        assert!((e.x - PI * 0.5).abs() < 0.01, "{e}");
        let (a, b) = split.albedo(1.0, 0.0);
        assert!(
            (a + b - 1.0).abs() < 0.05,
            "smooth, normal incidence: {a} + {b}"
        );
        let (a, _) = split.albedo(0.1, 1.0);
        assert!(a < 0.8, "rough and grazing loses energy: {a}");
        let frame = TangentFrame::from_normal(Vec3::Y);
        let white = PbrParams {
            base_color: [1.0; 3],
            metallic: 0.0,
            roughness: 0.6,
        };
        let view = Spherical::from_deg(30.0, 0.0).to_dir();
        let lit = ggx_environment(&white, &split, 0.0, 1.0, &frame, view);
        assert!((lit[0] - 0.5).abs() < 0.5 * 0.05, "{lit:?}");
        // A metal reflects the environment: the prefiltered value at every roughness is L.
        for lod in [0.0, 2.5, 5.0] {
            let r = split.specular.radiance(Vec3::X, 0.0, lod);
            assert!((r.x - 0.5).abs() < 0.01, "{lod}: {r}");
        }
        assert_eq!(
            ggx_environment(&white, &split, 0.0, 1.0, &frame, Dir::new(-Vec3::Z)),
            [0.0; 3]
        );
    }

    #[test]
    fn split_sum_sees_the_sun_where_it_is() {
        let split = SplitSum::new(&Environment::sky());
        let sun = crate::environment::sun_direction();
        let towards = split.irradiance(sun, 0.0);
        let away = split.irradiance(-sun, 0.0);
        assert!(towards.x > 3.0 * away.x, "{towards} {away}");
        // Turning the environment turns its irradiance.
        let turned = rotate_azimuth(sun, -90.0);
        assert!((split.irradiance(turned, 90.0) - towards).length() < 1e-3);
    }

    #[test]
    fn lambert_limit_and_energy() {
        let rough_white = PbrParams {
            base_color: [1.0; 3],
            metallic: 0.0,
            roughness: 1.0,
        };
        let top = ggx(
            &rough_white,
            Dir::NORMAL,
            Spherical::from_deg(30.0, 0.0).to_dir(),
        );
        // Mostly diffuse: close to 1 (the Fresnel term takes a few percent).
        assert!((0.85..1.05).contains(&top[0]), "{top:?}");
        let below = ggx(
            &rough_white,
            Spherical::from_deg(95.0, 0.0).to_dir(),
            Dir::NORMAL,
        );
        assert_eq!(below, [0.0; 3]);
        // A shiny metal peaks in the mirror direction.
        let metal = PbrParams {
            base_color: [0.9; 3],
            metallic: 1.0,
            roughness: 0.2,
        };
        let l = Spherical::from_deg(40.0, 0.0).to_dir();
        let mirror = ggx(&metal, l, Spherical::from_deg(40.0, 180.0).to_dir())[0];
        let off = ggx(&metal, l, Spherical::from_deg(10.0, 90.0).to_dir())[0];
        assert!(mirror > 10.0 * off, "{mirror} vs {off}");
    }
}
