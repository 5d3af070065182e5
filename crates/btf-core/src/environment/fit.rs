//! The fitted environment, the CPU twin of the shaders' fitted mode: an environment as its sun
//! (one directional light) and a quadratic in the direction for the rest (its SH projection,
//! bands 0 to 2), and the moments a light layout's quadrature takes of the quadratic's
//! monomials (nine of its ten: `z²` folds into the others on the sphere).
//!
//! Why: the exact sum `Σ_i E_i B(x, l_i, v)` costs a fragment one "light" per quadrature
//! direction. Against a quadratic `P`, `E_i = w_i P(l_i)` (tangent frame), so the sum is
//! `Σ_m P_m Σ_i w_i m(l_i) B(x, l_i, v)` over the monomials `m`, and the inner sum is linear in the
//! angular coefficients: it is precomputed per view ([`crate::factor::FactorisedBtf::
//! environment_moments`]), and a fragment pays for nine monomials per view tap instead of every
//! direction. The sun, which no quadratic holds, goes through the punctual path (interpolated
//! light taps). In the sRGB factor space the decode is not linear, so the fitted sum decodes the
//! energy-weighted mean once: `W · decode(Σ_i E_i x_i / W)` with `W = Σ_i E_i` (Jensen's gap: it
//! reads darker than the exact sum; measured in docs/environment.md).
//!
//! Coordinates: the fit is in map coordinates (the unrotated world); a fragment turns its frame
//! into them with [`crate::pbr::rotate_azimuth`], as the lookup does.

use super::{Environment, texel_direction};
use crate::frame::TangentFrame;
use crate::pbr::{rotate_azimuth, sh_basis};
use glam::Vec3;
use std::f32::consts::PI;

/// Monomials of a direction the quadratic is written on: `1, x, y, z, x², y², z², xy, xz, yz`.
pub const MONOMIALS: usize = 10;

/// A texel is the sun's when its luminance is at least this many times the map's mean.
pub const SUN_CONTRAST: f32 = 20.0;
/// The sun is looked for within this angle of the brightest texel, degrees.
pub const SUN_CONE_DEG: f32 = 10.0;

/// Monomials the BTF's moments are taken of ([`moment_monomials`]): all but `z²`. On the unit
/// sphere `z² = 1 - x² - y²`, so its coefficient folds into those of `1`, `x²` and `y²`
/// ([`Quadratic::folded`]) and the shaders load a tenth fewer moments.
pub const MOMENTS: usize = 9;

/// `d`'s monomials but `z²`: `1, x, y, z, x², y², xy, xz, yz`, the order of
/// [`Quadratic::folded`].
pub fn moment_monomials(d: Vec3) -> [f32; MOMENTS] {
    let (x, y, z) = (d.x, d.y, d.z);
    [1.0, x, y, z, x * x, y * y, x * y, x * z, y * z]
}

/// `d`'s monomials, in the order of [`Quadratic::coefficients`].
pub fn monomials(d: Vec3) -> [f32; MONOMIALS] {
    let (x, y, z) = (d.x, d.y, d.z);
    [1.0, x, y, z, x * x, y * y, z * z, x * y, x * z, y * z]
}

/// An RGB quadratic in a unit direction: `P(d) = Σ_m coefficients[m] · monomials(d)[m]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Quadratic {
    /// On the monomials `1, x, y, z, x², y², z², xy, xz, yz`.
    pub coefficients: [Vec3; MONOMIALS],
}

impl Quadratic {
    /// `P(d)`.
    pub fn eval(&self, d: Vec3) -> Vec3 {
        self.coefficients
            .iter()
            .zip(monomials(d))
            .map(|(c, m)| *c * m)
            .sum()
    }

    /// The coefficients on [`moment_monomials`], the same function on unit directions: `z²`'s
    /// added to `1`'s and taken from `x²`'s and `y²`'s. The shaders' fold in `sample_fitted`.
    pub fn folded(&self) -> [Vec3; MOMENTS] {
        let c = &self.coefficients;
        [
            c[0] + c[6],
            c[1],
            c[2],
            c[3],
            c[4] - c[6],
            c[5] - c[6],
            c[7],
            c[8],
            c[9],
        ]
    }

    /// The SH expansion (bands 0 to 2, the basis of [`crate::pbr`]) as a quadratic.
    fn from_sh(sh: &[Vec3; 9]) -> Quadratic {
        let mut c = [Vec3::ZERO; MONOMIALS];
        c[0] = 0.282_095 * sh[0] - 0.315_392 * sh[6];
        c[2] = 0.488_603 * sh[1];
        c[3] = 0.488_603 * sh[2];
        c[1] = 0.488_603 * sh[3];
        c[7] = 1.092_548 * sh[4];
        c[9] = 1.092_548 * sh[5];
        c[6] = 3.0 * 0.315_392 * sh[6];
        c[8] = 1.092_548 * sh[7];
        c[4] = 0.546_274 * sh[8];
        c[5] = -0.546_274 * sh[8];
        Quadratic { coefficients: c }
    }

    /// The same function of `q`, the coordinates in the frame with unit columns `columns`:
    /// `P(x q.x + y q.y + z q.z)` for `columns = [x, y, z]`. The shaders' `quadratic_in_frame`.
    pub fn in_frame(&self, columns: [Vec3; 3]) -> Quadratic {
        let c = &self.coefficients;
        let linear = [c[1], c[2], c[3]];
        // The symmetric matrix M of dᵀ M d: the cross terms' coefficients are 2 M_ij.
        let m = [
            [c[4], c[7] * 0.5, c[8] * 0.5],
            [c[7] * 0.5, c[5], c[9] * 0.5],
            [c[8] * 0.5, c[9] * 0.5, c[6]],
        ];
        let lin = |j: usize| -> Vec3 { (0..3).map(|i| linear[i] * columns[j][i]).sum() };
        let quad = |j: usize, k: usize| -> Vec3 {
            let mut acc = Vec3::ZERO;
            for (i, row) in m.iter().enumerate() {
                for (l, entry) in row.iter().enumerate() {
                    acc += *entry * (columns[j][i] * columns[k][l]);
                }
            }
            acc
        };
        Quadratic {
            coefficients: [
                c[0],
                lin(0),
                lin(1),
                lin(2),
                quad(0, 0),
                quad(1, 1),
                quad(2, 2),
                quad(0, 1) * 2.0,
                quad(0, 2) * 2.0,
                quad(1, 2) * 2.0,
            ],
        }
    }
}

/// The environment's sun: what the fit takes out of the map as one directional light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sun {
    /// Towards the sun, map coordinates (unit).
    pub direction: Vec3,
    /// The directional light's radiance in the renderer's convention (the BTF value times it
    /// is the reflected radiance): `∫_sun (L - fill) dω / π`, RGB.
    pub radiance: Vec3,
}

/// An environment as its sun and a quadratic for the rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentFit {
    /// The brightest small source, if one stands [`SUN_CONTRAST`] times above the mean.
    pub sun: Option<Sun>,
    /// The radiance without the sun, map coordinates.
    pub quadratic: Quadratic,
}

/// A fragment's view of the fit: the quadratic and the sun in its tangent frame, intensity
/// included.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitInFrame {
    /// The radiance without the sun, as a quadratic of the tangent-frame direction.
    pub quadratic: Quadratic,
    /// Towards the sun in the tangent frame, and its radiance (zero without a sun).
    pub sun: (Vec3, Vec3),
}

impl EnvironmentFit {
    /// Fits `env`'s base level: the sun is the texels within [`SUN_CONE_DEG`] of the brightest
    /// whose luminance is [`SUN_CONTRAST`] times the mean or more, less the mean radiance of the
    /// cone's other texels (which fills their place); the rest is projected on SH bands 0 to 2.
    pub fn of(env: &Environment) -> EnvironmentFit {
        let level = &env.levels()[0];
        let (w, h) = (level.width, level.height);
        let texel_sr = |row: u32| level.row_solid_angle_sr(row);
        let luminance = |c: Vec3| c.dot(Vec3::new(0.2126, 0.7152, 0.0722));
        let mut mean = 0.0f64;
        let mut brightest = (0u32, 0u32, f32::NEG_INFINITY);
        for row in 0..h {
            for column in 0..w {
                let y = luminance(level.rgb(column, row));
                mean += (y * texel_sr(row)) as f64;
                if y > brightest.2 {
                    brightest = (column, row, y);
                }
            }
        }
        let mean = (mean / (4.0 * std::f64::consts::PI)) as f32;
        let threshold = SUN_CONTRAST * mean;
        let centre = texel_direction(brightest.0, brightest.1, w, h);
        let cone_cos = SUN_CONE_DEG.to_radians().cos();
        let has_sun = mean > 0.0 && brightest.2 >= threshold;
        // The cone's texels below the threshold: the fill that takes the sun's place.
        let in_sun =
            |d: Vec3, c: Vec3| has_sun && d.dot(centre) >= cone_cos && luminance(c) >= threshold;
        let (mut fill, mut fill_sr) = (Vec3::ZERO, 0.0f32);
        if has_sun {
            for row in 0..h {
                for column in 0..w {
                    let d = texel_direction(column, row, w, h);
                    let c = level.rgb(column, row);
                    if d.dot(centre) >= cone_cos && !in_sun(d, c) {
                        fill += c * texel_sr(row);
                        fill_sr += texel_sr(row);
                    }
                }
            }
        }
        let fill = if fill_sr > 0.0 {
            fill / fill_sr
        } else {
            Vec3::ZERO
        };
        let mut sh = [Vec3::ZERO; 9];
        let (mut sun_power, mut sun_axis) = (Vec3::ZERO, Vec3::ZERO);
        for row in 0..h {
            let sr = texel_sr(row);
            for column in 0..w {
                let d = texel_direction(column, row, w, h);
                let mut c = level.rgb(column, row);
                if in_sun(d, c) {
                    let excess = (c - fill).max(Vec3::ZERO);
                    sun_power += excess * sr;
                    sun_axis += d * (luminance(excess) * sr);
                    c -= excess;
                }
                for (s, b) in sh.iter_mut().zip(sh_basis(d)) {
                    *s += c * (b * sr);
                }
            }
        }
        let sun = (sun_power.max_element() > 0.0).then(|| Sun {
            direction: sun_axis.normalize_or(centre),
            radiance: sun_power / PI,
        });
        EnvironmentFit {
            sun,
            quadratic: Quadratic::from_sh(&sh),
        }
    }

    /// The fit as the fragment with tangent frame `frame` sees it, the environment turned by
    /// `rotation_deg` and scaled by `intensity` (non-finite or negative: 0).
    pub fn in_frame(&self, frame: &TangentFrame, rotation_deg: f32, intensity: f32) -> FitInFrame {
        let intensity = if intensity.is_finite() {
            intensity.max(0.0)
        } else {
            0.0
        };
        let turn = |v: Vec3| rotate_azimuth(v, rotation_deg);
        let columns = [
            turn(frame.tangent),
            turn(frame.bitangent),
            turn(frame.normal),
        ];
        let mut quadratic = self.quadratic.in_frame(columns);
        for c in &mut quadratic.coefficients {
            *c *= intensity;
        }
        let sun = self.sun.map_or((Vec3::Z, Vec3::ZERO), |s| {
            let local = Vec3::new(
                columns[0].dot(s.direction),
                columns[1].dot(s.direction),
                columns[2].dot(s.direction),
            );
            (local, s.radiance * intensity)
        });
        FitInFrame { quadratic, sun }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::{MAX_RADIANCE, Quadrature, sun_direction};
    use crate::layout::{Layout, LayoutSpec};

    use proptest::prelude::*;
    use std::f32::consts::TAU;

    #[test]
    fn the_skys_sun_is_found_where_and_as_bright_as_it_is() {
        let fit = EnvironmentFit::of(&Environment::sky());
        let sun = fit.sun.expect("the sky has a sun");
        let off_deg = sun
            .direction
            .dot(sun_direction())
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        assert!(off_deg < 0.5, "the sun is found {off_deg}° off");
        // Green radiance 235 over a disc of 2.5° radius with a soft edge out to 3°, over π.
        let disc = |radius_deg: f32| 235.0 * TAU * (1.0 - radius_deg.to_radians().cos()) / PI;
        let found = sun.radiance.y;
        assert!(
            found > disc(2.5) && found < disc(3.0),
            "sun {found}, expected {} to {}",
            disc(2.5),
            disc(3.0)
        );
        // Without its sun the sky is a dome of radiance 0.1 to 0.5: the quadratic stays in it
        // towards the zenith and the ground.
        let zenith = fit.quadratic.eval(Vec3::Y);
        let ground = fit.quadratic.eval(-Vec3::Y);
        assert!(zenith.z > 0.2 && zenith.z < 0.6, "zenith {zenith}");
        assert!(ground.x > 0.0 && ground.x < 0.4, "ground {ground}");
    }

    #[test]
    fn a_quadratic_environment_is_fitted_exactly_and_has_no_sun() {
        let truth = |d: Vec3| {
            Vec3::new(
                1.0 + 0.5 * d.y,
                0.8 + 0.3 * d.x * d.z,
                0.6 - 0.2 * d.z * d.z,
            )
        };
        let (w, h) = (256u32, 128u32);
        let mut rgb = Vec::new();
        for row in 0..h {
            for column in 0..w {
                rgb.extend(truth(texel_direction(column, row, w, h)).to_array());
            }
        }
        let env = Environment::from_rgb("quadratic", w, h, &rgb).unwrap();
        let fit = EnvironmentFit::of(&env);
        assert!(fit.sun.is_none());
        for d in [Vec3::X, Vec3::Y, -Vec3::Z, Vec3::new(0.6, -0.48, 0.64)] {
            let error = (fit.quadratic.eval(d) - truth(d)).abs().max_element();
            assert!(
                error < 0.01,
                "at {d}: {} against {}",
                fit.quadratic.eval(d),
                truth(d)
            );
        }
    }

    #[test]
    fn the_folded_quadratic_is_the_same_function_on_the_sphere() {
        let mut q = Quadratic::default();
        for (m, c) in q.coefficients.iter_mut().enumerate() {
            *c = Vec3::new(m as f32 - 4.0, 0.5 * m as f32, 2.0);
        }
        let folded = q.folded();
        for d in [Vec3::Z, -Vec3::Z, Vec3::X, Vec3::new(0.36, -0.48, 0.8)] {
            let on_nine: Vec3 = folded
                .iter()
                .zip(moment_monomials(d))
                .map(|(c, m)| *c * m)
                .sum();
            assert!((on_nine - q.eval(d)).abs().max_element() < 1e-5, "at {d}");
        }
        // Off the sphere they differ: the fold is what z² = 1 - x² - y² allows, no more.
        let off = Vec3::splat(2.0);
        let on_nine: Vec3 = folded
            .iter()
            .zip(moment_monomials(off))
            .map(|(c, m)| *c * m)
            .sum();
        assert!((on_nine - q.eval(off)).abs().max_element() > 1.0);
    }

    #[test]
    fn turning_the_fit_into_a_frame_is_evaluating_it_there() {
        let fit = EnvironmentFit::of(&Environment::sky());
        let frame = TangentFrame::from_normal_tangent(
            Vec3::new(0.3, 0.8, -0.5),
            Vec3::new(1.0, 0.2, 0.4),
            -1.0,
        );
        let seen = fit.in_frame(&frame, 40.0, 0.5);
        for q in [
            Vec3::Z,
            Vec3::new(0.6, 0.0, 0.8),
            Vec3::new(-0.36, 0.48, 0.8),
        ] {
            let world = frame.to_world(q);
            let expected = fit.quadratic.eval(rotate_azimuth(world, 40.0)) * 0.5;
            let found = seen.quadratic.eval(q);
            assert!(
                (found - expected).abs().max_element() < 1e-4,
                "{found} against {expected}"
            );
        }
        let sun_world = frame.to_world(seen.sun.0);
        let expected = rotate_azimuth(sun_world, 40.0);
        assert!((expected - fit.sun.unwrap().direction).length() < 1e-4);
        // The rotation is the lookup's: the map read at the turned sun is the sun.
        let (u, v) = crate::environment::direction_to_uv(sun_world, 40.0);
        let (u0, v0) = crate::environment::direction_to_uv(fit.sun.unwrap().direction, 0.0);
        assert!((u - u0).abs() < 1e-4 && (v - v0).abs() < 1e-4);
    }

    /// A uniform grey map with a small bright disc towards `sun` (radiance `bright`).
    fn with_sun(sun: Vec3, bright: f32) -> Environment {
        let (w, h) = (256u32, 128u32);
        let cos_edge = 3.0f32.to_radians().cos();
        let mut rgb = Vec::new();
        for row in 0..h {
            for column in 0..w {
                let d = texel_direction(column, row, w, h);
                let c = if d.dot(sun) > cos_edge { bright } else { 0.5 };
                rgb.extend([c, c, c]);
            }
        }
        Environment::from_rgb("disc", w, h, &rgb).unwrap()
    }

    #[test]
    fn the_sun_is_found_at_the_zenith_the_seam_and_the_nadir() {
        // The pole (where a texel's azimuth means nothing), the seam (u = 0 wraps to u = 1)
        // and below the horizon.
        for sun in [Vec3::Y, Vec3::X, Vec3::new(0.6, 0.0, 0.8), -Vec3::Y] {
            let fit = EnvironmentFit::of(&with_sun(sun, 500.0));
            let found = fit
                .sun
                .unwrap_or_else(|| panic!("no sun found towards {sun}"));
            let off_deg = found
                .direction
                .dot(sun)
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees();
            assert!(off_deg < 1.0, "towards {sun}: found {off_deg}° off");
            // What is left is the grey around it.
            for d in [Vec3::Z, -Vec3::Z, Vec3::new(0.0, 0.6, -0.8)] {
                let rest = fit.quadratic.eval(d);
                assert!(
                    (rest - Vec3::splat(0.5)).abs().max_element() < 0.05,
                    "{sun}: {rest}"
                );
            }
        }
    }

    #[test]
    fn black_and_even_maps_have_no_sun_and_stay_finite() {
        for value in [0.0, 1.0, MAX_RADIANCE] {
            let env = Environment::from_rgb("even", 64, 32, &vec![value; 64 * 32 * 3]).unwrap();
            let fit = EnvironmentFit::of(&env);
            assert!(fit.sun.is_none(), "{value}");
            let up = fit.quadratic.eval(Vec3::Y);
            assert!(
                up.is_finite() && (up - Vec3::splat(value)).abs().max_element() <= value * 0.01
            );
        }
    }

    #[test]
    fn quadrature_moments_sum_the_weights() {
        let layout = Layout::new(LayoutSpec::Utia81).unwrap();
        let q = Quadrature::voronoi(&layout);
        let m = q.moments();
        let total: f32 = q.weights.iter().sum();
        assert!((m[0] - total).abs() < 1e-4);
        // x² + y² + z² = 1 on every direction.
        assert!((m[4] + m[5] + m[6] - total).abs() < 1e-3);
    }

    proptest! {
        #[test]
        fn fits_in_any_frame_are_finite(
            n in prop::array::uniform3(-1e30f32..1e30),
            t in prop::array::uniform3(-1e30f32..1e30),
            rotation in -1e6f32..1e6,
            intensity in -1e6f32..1e6,
        ) {
            let fit = EnvironmentFit::of(&Environment::sky());
            let frame = TangentFrame::from_normal_tangent(Vec3::from(n), Vec3::from(t), 1.0);
            let seen = fit.in_frame(&frame, rotation, intensity);
            for c in seen.quadratic.coefficients {
                prop_assert!(c.is_finite());
            }
            prop_assert!(seen.sun.0.is_finite() && seen.sun.1.is_finite());
        }
    }
}
