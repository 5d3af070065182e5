//! Directions in the local (tangent) frame and their spherical form.
//!
//! Convention (used everywhere in the project): x = tangent, y = bitangent, z = surface normal.
//! A direction points *away* from the surface (towards the light or the camera). Its spherical
//! form is the polar angle from the normal (0 at the zenith, π/2 on the horizon) and the azimuth
//! from the tangent, counter-clockwise seen from above (from +z), in `[0, 2π)`.
//!
//! Every conversion here is total: any finite input gives a finite, documented result.
//! - A zero (or non-finite) vector becomes the normal, `Dir::NORMAL`.
//! - At the pole the azimuth is undefined; it is reported as 0.
//! - Directions below the horizon are kept as they are by [`Dir::new`]; the *horizon policy*
//!   [`Dir::clamped_to_hemisphere`] moves them onto the horizon (straight down becomes the tangent
//!   direction), and callers that need "is it visible" ask [`Dir::is_above_horizon`].

use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::f32::consts::TAU;

/// A unit vector in the tangent frame (x = tangent, y = bitangent, z = normal).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dir(Vec3);

impl Dir {
    /// The surface normal, +z: the pole of the hemisphere.
    pub const NORMAL: Dir = Dir(Vec3::Z);
    /// The tangent, +x: azimuth 0 on the horizon.
    pub const TANGENT: Dir = Dir(Vec3::X);

    /// Normalises `v`. Zero and non-finite vectors become [`Dir::NORMAL`]. Huge finite components
    /// (up to `f32::MAX`) are rescaled before normalising, so they cannot overflow.
    pub fn new(v: Vec3) -> Dir {
        if !v.is_finite() {
            return Dir::NORMAL;
        }
        let scale = v.abs().max_element();
        if scale == 0.0 {
            return Dir::NORMAL;
        }
        // The largest component becomes ±1, so the length lies in [1, √3]: no overflow or underflow.
        let scaled = v / scale;
        Dir(scaled / scaled.length())
    }

    /// The unit vector.
    pub fn vec(self) -> Vec3 {
        self.0
    }

    /// Whether the direction lies strictly above the horizon (z > 0).
    pub fn is_above_horizon(self) -> bool {
        self.0.z > 0.0
    }

    /// The horizon policy: directions above or on the horizon are unchanged; a direction below it
    /// is moved straight up onto the horizon (same azimuth). Straight down has no azimuth and maps
    /// to [`Dir::TANGENT`].
    pub fn clamped_to_hemisphere(self) -> Dir {
        if self.0.z >= 0.0 {
            return self;
        }
        let horizontal = Vec3::new(self.0.x, self.0.y, 0.0);
        if horizontal.x == 0.0 && horizontal.y == 0.0 {
            Dir::TANGENT
        } else {
            Dir::new(horizontal)
        }
    }

    /// Spherical form: polar in `[0, π]` (from `atan2`, so no `acos` of `1 + ε`), azimuth wrapped
    /// to `[0, 2π)` and 0 at the poles.
    pub fn spherical(self) -> Spherical {
        let horizontal = self.0.x.hypot(self.0.y);
        let polar_rad = horizontal.atan2(self.0.z);
        let azimuth_rad = if horizontal == 0.0 {
            0.0
        } else {
            wrap_rad(self.0.y.atan2(self.0.x))
        };
        Spherical {
            polar_rad,
            azimuth_rad,
        }
    }

    /// Great-circle angle to another direction, in radians, in `[0, π]`.
    pub fn angle_to(self, other: Dir) -> f32 {
        self.0.cross(other.0).length().atan2(self.0.dot(other.0))
    }
}

/// Spherical coordinates of a direction: polar angle from the normal and azimuth from the
/// tangent (counter-clockwise seen from above), both in radians.
///
/// Serialised as `{"polar_deg": .., "azimuth_deg": ..}` since material files are written in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "SphericalDeg", into = "SphericalDeg")]
pub struct Spherical {
    /// Angle from the surface normal, radians.
    pub polar_rad: f32,
    /// Angle from the tangent, counter-clockwise seen from above, radians.
    pub azimuth_rad: f32,
}

impl Spherical {
    /// From degrees, stored as given (see [`Spherical::canonical`]).
    pub fn from_deg(polar_deg: f32, azimuth_deg: f32) -> Spherical {
        Spherical {
            polar_rad: polar_deg.to_radians(),
            azimuth_rad: azimuth_deg.to_radians(),
        }
    }

    /// Polar angle in degrees.
    pub fn polar_deg(self) -> f32 {
        self.polar_rad.to_degrees()
    }

    /// Azimuth in degrees.
    pub fn azimuth_deg(self) -> f32 {
        self.azimuth_rad.to_degrees()
    }

    /// The unit vector. Total: any finite angles give a unit vector (non-finite angles give the
    /// normal).
    pub fn to_dir(self) -> Dir {
        let (sin_p, cos_p) = self.polar_rad.sin_cos();
        let (sin_a, cos_a) = self.azimuth_rad.sin_cos();
        Dir::new(Vec3::new(sin_p * cos_a, sin_p * sin_a, cos_p))
    }

    /// The same direction with polar in `[0, π]` and azimuth in `[0, 2π)` (0 at the poles).
    pub fn canonical(self) -> Spherical {
        self.to_dir().spherical()
    }
}

#[derive(Serialize, Deserialize)]
struct SphericalDeg {
    polar_deg: f32,
    azimuth_deg: f32,
}

impl From<SphericalDeg> for Spherical {
    fn from(d: SphericalDeg) -> Self {
        Spherical::from_deg(d.polar_deg, d.azimuth_deg)
    }
}

impl From<Spherical> for SphericalDeg {
    fn from(s: Spherical) -> Self {
        SphericalDeg {
            polar_deg: s.polar_deg(),
            azimuth_deg: s.azimuth_deg(),
        }
    }
}

/// Wraps an angle in radians to `[0, 2π)`. Non-finite input gives 0.
///
/// `rem_euclid` alone can return exactly 2π for tiny negative inputs (-1e-9 rounds up), which
/// is folded back to 0 here.
pub fn wrap_rad(angle_rad: f32) -> f32 {
    if !angle_rad.is_finite() {
        return 0.0;
    }
    let r = angle_rad.rem_euclid(TAU);
    if r >= TAU { 0.0 } else { r }
}

/// Wraps an angle in degrees to `[0, 360)`. Non-finite input gives 0.
pub fn wrap_deg(angle_deg: f32) -> f32 {
    if !angle_deg.is_finite() {
        return 0.0;
    }
    let r = angle_deg.rem_euclid(360.0);
    if r >= 360.0 { 0.0 } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn zero_and_non_finite_vectors_become_the_normal() {
        assert_eq!(Dir::new(Vec3::ZERO), Dir::NORMAL);
        assert_eq!(Dir::new(Vec3::new(f32::NAN, 0.0, 1.0)), Dir::NORMAL);
        assert_eq!(Dir::new(Vec3::splat(f32::INFINITY)), Dir::NORMAL);
    }

    #[test]
    fn tiny_and_huge_vectors_normalise() {
        for v in [
            Vec3::new(1e-45, 0.0, 0.0),
            Vec3::new(f32::MAX, f32::MAX, -f32::MAX),
            Vec3::new(1e-30, 1e-30, 1e-30),
        ] {
            let d = Dir::new(v).vec();
            assert!((d.length() - 1.0).abs() < 1e-6, "{v:?} -> {d:?}");
        }
    }

    #[test]
    fn pole_has_azimuth_zero_and_wrap_is_half_open() {
        assert_eq!(Dir::NORMAL.spherical().azimuth_rad, 0.0);
        assert_eq!(Dir::new(-Vec3::Z).spherical().azimuth_rad, 0.0);
        assert_eq!(wrap_rad(-1e-9), 0.0);
        assert_eq!(wrap_rad(TAU), 0.0);
        assert_eq!(wrap_deg(360.0), 0.0);
        assert_eq!(wrap_deg(-1e-9), 0.0);
        assert!(wrap_deg(359.9999) < 360.0);
    }

    #[test]
    fn azimuth_is_counter_clockwise_from_the_tangent() {
        let s = Dir::new(Vec3::new(0.0, 1.0, 1.0)).spherical();
        assert!((s.azimuth_deg() - 90.0).abs() < 1e-4);
        assert!((s.polar_deg() - 45.0).abs() < 1e-4);
    }

    #[test]
    fn horizon_policy() {
        let below = Dir::new(Vec3::new(1.0, 1.0, -0.5));
        let clamped = below.clamped_to_hemisphere();
        assert_eq!(clamped.vec().z, 0.0);
        assert!((clamped.spherical().azimuth_deg() - 45.0).abs() < 1e-4);
        assert_eq!(Dir::new(-Vec3::Z).clamped_to_hemisphere(), Dir::TANGENT);
        assert!(!clamped.is_above_horizon());
    }

    fn finite() -> impl Strategy<Value = f32> {
        prop_oneof![
            -1e6f32..1e6,
            Just(0.0),
            Just(-0.0),
            Just(1e-9),
            Just(-1e-9),
            Just(f32::MAX),
            Just(f32::MIN),
            Just(f32::MIN_POSITIVE),
            Just(359.9999),
            Just(360.0),
        ]
    }

    proptest! {
        #[test]
        fn any_finite_vector_gives_a_unit_dir_and_finite_angles(x in finite(), y in finite(), z in finite()) {
            let d = Dir::new(Vec3::new(x, y, z));
            prop_assert!((d.vec().length() - 1.0).abs() < 1e-5);
            let s = d.spherical();
            prop_assert!(s.polar_rad.is_finite() && (0.0..=std::f32::consts::PI).contains(&s.polar_rad));
            prop_assert!(s.azimuth_rad.is_finite() && (0.0..TAU).contains(&s.azimuth_rad));
            let c = d.clamped_to_hemisphere();
            prop_assert!(c.vec().z >= 0.0 && (c.vec().length() - 1.0).abs() < 1e-5);
        }

        #[test]
        fn any_finite_angles_give_a_unit_dir(p in finite(), a in finite()) {
            let s = Spherical::from_deg(p, a);
            let d = s.to_dir();
            prop_assert!(d.vec().is_finite() && (d.vec().length() - 1.0).abs() < 1e-5);
            let c = s.canonical();
            prop_assert!((0.0..TAU).contains(&c.azimuth_rad));
            prop_assert!(wrap_deg(a) < 360.0 && wrap_deg(a) >= 0.0);
        }

        #[test]
        fn spherical_round_trips(p in 0.0f32..180.0, a in 0.0f32..360.0) {
            let d = Spherical::from_deg(p, a).to_dir();
            let back = d.spherical().to_dir();
            prop_assert!(d.angle_to(back) < 1e-3, "{:?} vs {:?}", d, back);
        }
    }
}
