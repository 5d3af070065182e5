//! The reference material: GGX metallic-roughness (Lambert diffuse, Smith height-correlated
//! masking-shadowing, Schlick Fresnel), in the tangent frame (normal = +z). The CPU twin of
//! `crates/render/shaders/pbr.wgsl`; lit with the same convention as the BTF (a white Lambert surface facing a
//! light of intensity 1 reads 1), so the two compare side by side.

use crate::direction::Dir;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Spherical;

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
