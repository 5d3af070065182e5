//! Tangent frames: the orthonormal local frame (tangent, bitangent, normal) at a surface point,
//! built from mesh data with the glTF / MikkTSpace convention, and the transform of world
//! directions into it.
//!
//! glTF convention: `bitangent = cross(normal, tangent.xyz) * tangent.w`, with `w = ±1` (−1 for
//! mirrored uvs). The tangent is Gram-Schmidt orthogonalised against the normal.
//!
//! Degenerate input gets a deterministic fallback, so every input gives an orthonormal frame:
//! - a zero or non-finite normal becomes +z;
//! - a zero, non-finite or (nearly) parallel tangent is replaced by the branchless basis of
//!   Duff et al. 2017 ("Building an Orthonormal Basis, Revisited"), which is exact for
//!   `n = +z` (tangent +x) and for `n = -z`;
//! - `w` of 0 or NaN counts as +1.
//!
//! (The thesis rotated with Rodrigues' formula about the unnormalised axis `cross(n, up)`, which
//! is wrong for large angles, degenerate at `n = -up` and fixes no tangent direction.)

use glam::Vec3;

/// An orthonormal frame; `to_tangent` maps world vectors into (tangent, bitangent, normal)
/// coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TangentFrame {
    /// World-space tangent (local +x).
    pub tangent: Vec3,
    /// World-space bitangent (local +y).
    pub bitangent: Vec3,
    /// World-space normal (local +z).
    pub normal: Vec3,
}

/// Normalises `v`, or `None` when it is zero, too small to normalise reliably, or not finite.
fn try_normalize(v: Vec3) -> Option<Vec3> {
    let scale = v.abs().max_element();
    if !scale.is_finite() || scale == 0.0 {
        return None;
    }
    let scaled = v / scale;
    Some(scaled / scaled.length())
}

/// A unit tangent perpendicular to unit `n` (Duff et al. 2017).
pub fn fallback_tangent(n: Vec3) -> Vec3 {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x)
}

impl TangentFrame {
    /// The frame from a vertex's normal and glTF tangent (`tangent.xyz`, `bitangent_sign = w`).
    pub fn from_normal_tangent(normal: Vec3, tangent: Vec3, bitangent_sign: f32) -> TangentFrame {
        let n = try_normalize(normal).unwrap_or(Vec3::Z);
        // Relative threshold: a tangent within ~0.06° of the normal carries no direction.
        let t = try_normalize(tangent)
            .map(|t| t - n * n.dot(t))
            .filter(|t| t.length_squared() > 1e-6)
            .and_then(try_normalize)
            .unwrap_or_else(|| fallback_tangent(n));
        let sign = if bitangent_sign < 0.0 { -1.0 } else { 1.0 };
        TangentFrame {
            tangent: t,
            bitangent: n.cross(t) * sign,
            normal: n,
        }
    }

    /// A frame with only a normal known (the tangent comes from [`fallback_tangent`]).
    pub fn from_normal(normal: Vec3) -> TangentFrame {
        TangentFrame::from_normal_tangent(normal, Vec3::ZERO, 1.0)
    }

    /// The identity frame: tangent +x, bitangent +y, normal +z.
    pub const IDENTITY: TangentFrame = TangentFrame {
        tangent: Vec3::X,
        bitangent: Vec3::Y,
        normal: Vec3::Z,
    };

    /// A world vector in tangent coordinates (`tangent_from_world`).
    pub fn to_tangent(&self, world: Vec3) -> Vec3 {
        Vec3::new(
            world.dot(self.tangent),
            world.dot(self.bitangent),
            world.dot(self.normal),
        )
    }

    /// A tangent-space vector in world coordinates (`world_from_tangent`).
    pub fn to_world(&self, local: Vec3) -> Vec3 {
        self.tangent * local.x + self.bitangent * local.y + self.normal * local.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn assert_orthonormal(f: &TangentFrame) {
        for v in [f.tangent, f.bitangent, f.normal] {
            assert!(v.is_finite(), "{f:?}");
            assert!((v.length() - 1.0).abs() < 1e-4, "{f:?}");
        }
        assert!(f.tangent.dot(f.normal).abs() < 1e-4, "{f:?}");
        assert!(f.bitangent.dot(f.normal).abs() < 1e-4, "{f:?}");
        assert!(f.tangent.dot(f.bitangent).abs() < 1e-4, "{f:?}");
    }

    #[test]
    fn up_down_and_degenerate_inputs_give_orthonormal_frames() {
        let cases = [
            (Vec3::Z, Vec3::X, 1.0),
            (-Vec3::Z, Vec3::X, 1.0),
            (Vec3::Y, Vec3::Y, 1.0), // tangent parallel to the normal
            (-Vec3::Y, Vec3::ZERO, -1.0),
            (Vec3::ZERO, Vec3::ZERO, 0.0),
            (Vec3::new(f32::NAN, 0.0, 0.0), Vec3::X, f32::NAN),
            (
                Vec3::new(1e-30, 0.0, 1e-30),
                Vec3::new(1e30, 1e30, 0.0),
                1.0,
            ),
        ];
        for (n, t, w) in cases {
            assert_orthonormal(&TangentFrame::from_normal_tangent(n, t, w));
        }
        assert_eq!(TangentFrame::from_normal(Vec3::Z), TangentFrame::IDENTITY);
    }

    #[test]
    fn gltf_bitangent_sign_and_round_trip() {
        let f = TangentFrame::from_normal_tangent(Vec3::Z, Vec3::X, -1.0);
        assert!((f.bitangent + Vec3::Y).length() < 1e-6);
        let f = TangentFrame::from_normal_tangent(Vec3::Y, Vec3::new(1.0, 0.3, 0.0), 1.0);
        let w = Vec3::new(0.2, 0.9, -0.4);
        assert!((f.to_world(f.to_tangent(w)) - w).length() < 1e-5);
        // The world normal maps to the local pole.
        assert!((f.to_tangent(Vec3::Y) - Vec3::Z).length() < 1e-5);
    }

    fn component() -> impl Strategy<Value = f32> {
        prop_oneof![
            -1e3f32..1e3,
            Just(0.0),
            Just(1e-20),
            Just(-1e-20),
            Just(1e20)
        ]
    }

    proptest! {
        #[test]
        fn every_input_gives_an_orthonormal_frame(
            nx in component(), ny in component(), nz in component(),
            tx in component(), ty in component(), tz in component(),
            w in prop_oneof![Just(1.0f32), Just(-1.0), Just(0.0), -2.0f32..2.0],
        ) {
            let f = TangentFrame::from_normal_tangent(Vec3::new(nx, ny, nz), Vec3::new(tx, ty, tz), w);
            assert_orthonormal(&f);
        }

        #[test]
        fn fallback_is_perpendicular(x in -1.0f32..1.0, y in -1.0f32..1.0, z in -1.0f32..1.0) {
            let n = try_normalize(Vec3::new(x, y, z)).unwrap_or(Vec3::Z);
            let t = fallback_tangent(n);
            prop_assert!((t.length() - 1.0).abs() < 1e-4 && t.dot(n).abs() < 1e-4);
        }
    }
}
