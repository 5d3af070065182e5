//! Lights as the shaders evaluate them, the CPU twin of `incoming` in
//! `crates/render/shaders/common.wgsl`: the direction towards a light from a point and the
//! radiance arriving there. A BTF's images already hold the foreshortening of their light (the
//! UTIA convention), so the reflected radiance of a light is the BTF value times this radiance,
//! with no cosine.

use glam::Vec3;

/// A light's placement and shape (its colour and intensity are a separate radiance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Emitter {
    /// Parallel light travelling along `direction` (world, need not be unit).
    Directional {
        /// Direction the light travels.
        direction: Vec3,
    },
    /// A point light with inverse-square falloff.
    Point {
        /// Position (world).
        position: Vec3,
    },
    /// A point light limited to a cone, with a smoothstep edge between the half-angles
    /// ([`spot_cosines`]).
    Spot {
        /// Position (world).
        position: Vec3,
        /// Axis: the direction the light travels (need not be unit).
        direction: Vec3,
        /// Full intensity inside this half-angle, degrees.
        inner_deg: f32,
        /// Dark outside this half-angle, degrees.
        outer_deg: f32,
    },
}

/// A spot cone's cosines `(cos_inner, cos_outer)`, between which its edge falls off (as the
/// shader receives them). A cone with no soft edge (`outer_deg <= inner_deg`) still gets a
/// sliver of one, 0.01°, as smoothstep needs a range.
pub fn spot_cosines(inner_deg: f32, outer_deg: f32) -> (f32, f32) {
    (
        inner_deg.to_radians().cos(),
        outer_deg.max(inner_deg + 0.01).to_radians().cos(),
    )
}

/// What arrives at a point from one light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Incoming {
    /// Unit direction towards the light (world); zero at a point or spot light's own position,
    /// as in the shader.
    pub towards: Vec3,
    /// Radiance arriving, linear RGB.
    pub radiance: Vec3,
}

/// The light `emitter` of `radiance` (colour times intensity) as it arrives at `point`, with the
/// shader's arithmetic. Finite for finite input: the distance is floored (1e-4), and a
/// directional light with no direction comes from +z.
pub fn incoming(emitter: &Emitter, radiance: Vec3, point: Vec3) -> Incoming {
    let unit = unit_or_up;
    let (position, cone) = match *emitter {
        Emitter::Directional { direction } => {
            return Incoming {
                towards: unit(-direction),
                radiance,
            };
        }
        Emitter::Point { position } => (position, None),
        Emitter::Spot {
            position,
            direction,
            inner_deg,
            outer_deg,
        } => {
            let (cos_inner, cos_outer) = spot_cosines(inner_deg, outer_deg);
            (position, Some((unit(direction), cos_inner, cos_outer)))
        }
    };
    let to_light = position - point;
    let d2 = to_light.length_squared().max(1e-8);
    let towards = to_light / d2.sqrt();
    let mut falloff = 1.0 / d2;
    if let Some((axis, cos_inner, cos_outer)) = cone {
        falloff *= smoothstep(cos_outer, cos_inner, (-towards).dot(axis));
    }
    Incoming {
        towards,
        radiance: radiance * falloff,
    }
}

/// `v` normalised, or +z for a zero or non-finite `v`: how a light reads a direction it was not
/// really given. The renderer hands the shader directions made unit here, so that the GPU (whose
/// `normalize` of zero is NaN) agrees.
pub fn unit_or_up(v: Vec3) -> Vec3 {
    v.try_normalize().unwrap_or(Vec3::Z)
}

/// WGSL's `smoothstep(low, high, x)`.
fn smoothstep(low: f32, high: f32, x: f32) -> f32 {
    let t = ((x - low) / (high - low)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn lights_fall_off_and_cut_off_as_the_shader_does() {
        let white = Vec3::ONE;
        let sun = incoming(
            &Emitter::Directional {
                direction: Vec3::new(0.0, -2.0, 0.0),
            },
            white,
            Vec3::new(5.0, 0.0, 1.0),
        );
        assert_eq!(sun.towards, Vec3::Y);
        assert_eq!(sun.radiance, white);
        let bulb = Emitter::Point {
            position: Vec3::new(0.0, 2.0, 0.0),
        };
        let at = incoming(&bulb, white, Vec3::ZERO);
        assert_eq!(at.towards, Vec3::Y);
        assert!((at.radiance.x - 0.25).abs() < 1e-6);
        // A spot pointing down, 20° to 30°: full on its axis, dark at 40°, between at 25°.
        let spot = Emitter::Spot {
            position: Vec3::new(0.0, 1.0, 0.0),
            direction: -Vec3::Y,
            inner_deg: 20.0,
            outer_deg: 30.0,
        };
        let at_angle = |deg: f32| {
            let x = deg.to_radians().tan();
            incoming(&spot, white, Vec3::new(x, 0.0, 0.0)).radiance.x * (1.0 + x * x)
        };
        assert!((at_angle(0.0) - 1.0).abs() < 1e-6);
        assert!((at_angle(19.0) - 1.0).abs() < 1e-6);
        assert_eq!(at_angle(40.0), 0.0);
        let mid = at_angle(25.0);
        assert!(mid > 0.2 && mid < 0.8, "{mid}");
        // A hard cone still has an edge of 0.01°.
        let (cos_inner, cos_outer) = spot_cosines(10.0, 10.0);
        assert!(cos_outer < cos_inner);
    }

    proptest! {
        /// No NaN or infinity for finite input, at the light itself included.
        #[test]
        fn incoming_is_finite(
            p in prop::array::uniform3(-1e6f32..1e6),
            q in prop::array::uniform3(-1e6f32..1e6),
            d in prop::array::uniform3(-1.0f32..1.0),
            inner in 0.0f32..90.0,
            outer in 0.0f32..90.0,
        ) {
            let (p, q, d) = (Vec3::from(p), Vec3::from(q), Vec3::from(d));
            for e in [
                Emitter::Directional { direction: d },
                Emitter::Point { position: q },
                Emitter::Spot { position: q, direction: d, inner_deg: inner, outer_deg: outer },
            ] {
                for point in [p, q] {
                    let i = incoming(&e, Vec3::ONE, point);
                    prop_assert!(i.towards.is_finite() && i.radiance.is_finite(), "{e:?} {point}");
                }
            }
        }
    }
}
