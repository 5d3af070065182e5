//! The virtual sample: a tileable height field with per-point albedo and BRDF parameters, and the
//! optics of the capture rig (the primary ray from the camera, the shadow ray to the light, and a
//! Lambert + anisotropic GGX BRDF).
//!
//! Units: the patch is the unit square in x (tangent) and y (bitangent); heights are in the same
//! units, in `[0, max_height]`. The rectification plane (what pixel (x, y) refers to) is at half
//! the maximum height, so parallax moves features both ways, as in measured data.

use glam::Vec3;

/// Which texels of a [`Surface`] a light reaches.
pub struct ShadowMap {
    lit: Vec<f32>,
}

/// Per-texel appearance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Height above the base plane.
    pub height: f32,
    /// Diffuse albedo, linear RGB.
    pub albedo: [f32; 3],
    /// GGX roughness along the fibre direction.
    pub roughness_along: f32,
    /// GGX roughness across the fibre direction.
    pub roughness_across: f32,
    /// Fibre direction in the patch plane, radians from +x (irrelevant when isotropic).
    pub fibre_angle_rad: f32,
    /// Specular reflectance at normal incidence.
    pub f0: f32,
}

impl Default for SurfacePoint {
    fn default() -> Self {
        SurfacePoint {
            height: 0.0,
            albedo: [0.5; 3],
            roughness_along: 0.5,
            roughness_across: 0.5,
            fibre_angle_rad: 0.0,
            f0: 0.04,
        }
    }
}

/// A tileable surface sampled on an `n x n` grid (texel centres at `(i + 0.5) / n`).
pub struct Surface {
    n: usize,
    max_height: f32,
    points: Vec<SurfacePoint>,
    normals: Vec<Vec3>,
}

impl Surface {
    /// Tabulates `f(x, y)` on an `n x n` grid; `f` must be periodic with period 1.
    pub fn tabulate(n: usize, f: impl Fn(f32, f32) -> SurfacePoint + Sync) -> Surface {
        use rayon::prelude::*;
        let points: Vec<SurfacePoint> = (0..n * n)
            .into_par_iter()
            .map(|i| {
                f(
                    ((i % n) as f32 + 0.5) / n as f32,
                    ((i / n) as f32 + 0.5) / n as f32,
                )
            })
            .collect();
        let max_height = points.iter().map(|p| p.height).fold(0.0f32, f32::max);
        let h = |i: isize, j: isize| {
            let (i, j) = (
                i.rem_euclid(n as isize) as usize,
                j.rem_euclid(n as isize) as usize,
            );
            points[j * n + i].height
        };
        let texel = 1.0 / n as f32;
        let normals = (0..n * n)
            .map(|k| {
                let (i, j) = ((k % n) as isize, (k / n) as isize);
                let dx = (h(i + 1, j) - h(i - 1, j)) / (2.0 * texel);
                let dy = (h(i, j + 1) - h(i, j - 1)) / (2.0 * texel);
                Vec3::new(-dx, -dy, 1.0).normalize()
            })
            .collect();
        Surface {
            n,
            max_height,
            points,
            normals,
        }
    }

    /// The highest point.
    pub fn max_height(&self) -> f32 {
        self.max_height
    }

    /// Bilinear weights of the four texels around `(x, y)` (periodic).
    #[inline]
    fn corners(&self, x: f32, y: f32) -> [(usize, f32); 4] {
        let n = self.n;
        let fx = x * n as f32 - 0.5;
        let fy = y * n as f32 - 0.5;
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = (fx - x0, fy - y0);
        let wrap = |v: f32| (v as i64).rem_euclid(n as i64) as usize;
        let (i0, i1, j0, j1) = (wrap(x0), wrap(x0 + 1.0), wrap(y0), wrap(y0 + 1.0));
        [
            (j0 * n + i0, (1.0 - tx) * (1.0 - ty)),
            (j0 * n + i1, tx * (1.0 - ty)),
            (j1 * n + i0, (1.0 - tx) * ty),
            (j1 * n + i1, tx * ty),
        ]
    }

    /// Height at `(x, y)`, bilinear.
    #[inline]
    pub fn height(&self, x: f32, y: f32) -> f32 {
        self.corners(x, y)
            .iter()
            .map(|&(k, w)| w * self.points[k].height)
            .sum()
    }

    /// Per-texel visibility of the light (1 lit, 0 in shadow) from each texel centre's surface
    /// point: one shadow ray per texel, shared by every view of that light.
    pub fn shadow_map(&self, light: Vec3) -> ShadowMap {
        use rayon::prelude::*;
        let n = self.n;
        let lit: Vec<f32> = (0..n * n)
            .into_par_iter()
            .map(|k| {
                let (x, y) = (
                    ((k % n) as f32 + 0.5) / n as f32,
                    ((k / n) as f32 + 0.5) / n as f32,
                );
                let p = Vec3::new(x, y, self.points[k].height);
                if self.lit(p, light) { 1.0 } else { 0.0 }
            })
            .collect();
        ShadowMap { lit }
    }

    /// Visibility at `(x, y)`: the shadow map, bilinear (soft shadow edges, no aliasing).
    #[inline]
    pub fn visibility(&self, map: &ShadowMap, x: f32, y: f32) -> f32 {
        self.corners(x, y)
            .iter()
            .map(|&(k, w)| w * map.lit[k])
            .sum()
    }

    /// Normal at `(x, y)`, bilinear then normalised.
    pub fn normal(&self, x: f32, y: f32) -> Vec3 {
        let n: Vec3 = self
            .corners(x, y)
            .iter()
            .map(|&(k, w)| w * self.normals[k])
            .sum();
        n.try_normalize().unwrap_or(Vec3::Z)
    }

    /// Appearance at `(x, y)`: the nearest texel's (material parameters do not blend).
    pub fn point(&self, x: f32, y: f32) -> SurfacePoint {
        let n = self.n as f32;
        let i = ((x.rem_euclid(1.0) * n) as usize).min(self.n - 1);
        let j = ((y.rem_euclid(1.0) * n) as usize).min(self.n - 1);
        self.points[j * self.n + i]
    }

    /// Step along a ray in parameter t: at most one texel sideways and 1/32 of the height range
    /// vertically (the primary ray refines its hit by bisection).
    fn step(&self, dir: Vec3) -> f32 {
        let texel = 1.0 / self.n as f32;
        let sideways = dir.truncate().length();
        let vertical = dir.z.abs();
        let by_side = if sideways > 1e-9 {
            texel / sideways
        } else {
            f32::MAX
        };
        let by_height = if vertical > 1e-9 {
            (self.max_height / 32.0).max(1e-6) / vertical
        } else {
            f32::MAX
        };
        by_side.min(by_height)
    }

    /// Where the camera ray through reference point `(x, y)` first meets the surface. `view` points
    /// from the surface to the camera (upper hemisphere, `z >= 0.03`).
    pub fn primary_hit(&self, x: f32, y: f32, view: Vec3) -> Vec3 {
        let reference = Vec3::new(x, y, 0.5 * self.max_height);
        if self.max_height == 0.0 {
            return Vec3::new(x, y, 0.0);
        }
        let at = |t: f32| reference + view * t;
        let above = |p: Vec3| p.z > self.height(p.x, p.y);
        let t_top = (self.max_height - reference.z) / view.z;
        let t_bottom = -reference.z / view.z;
        let step = self.step(view);
        let mut t_prev = t_top;
        let mut t = t_top;
        loop {
            t = (t - step).max(t_bottom);
            if !above(at(t)) || t <= t_bottom {
                break;
            }
            t_prev = t;
        }
        // Bisect between the last point above and the first at or below the surface.
        let (mut hi, mut lo) = (t_prev, t);
        for _ in 0..12 {
            let mid = 0.5 * (hi + lo);
            if above(at(mid)) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        at(lo)
    }

    /// Whether the path from `p` towards `light` leaves the height field unobstructed.
    pub fn lit(&self, p: Vec3, light: Vec3) -> bool {
        if light.z <= 0.0 {
            return false;
        }
        let start = p + Vec3::Z * (0.02 * self.max_height + 1e-5);
        let t_end = (self.max_height - start.z).max(0.0) / light.z;
        let step = self.step(light);
        let mut t = step;
        while t < t_end {
            let q = start + light * t;
            if q.z < self.height(q.x, q.y) {
                return false;
            }
            t += step;
        }
        true
    }
}

/// Lambert + anisotropic GGX (Smith height-correlated masking-shadowing, Schlick Fresnel) times
/// the cosine, for a directional light of irradiance π at normal incidence (so a white Lambert
/// surface facing the light reads 1).
pub fn reflected(point: &SurfacePoint, normal: Vec3, light: Vec3, view: Vec3) -> [f32; 3] {
    let n_dot_l = normal.dot(light);
    let n_dot_v = normal.dot(view);
    if n_dot_l <= 0.0 {
        return [0.0; 3];
    }
    // Fibre tangent in the plane of the normal.
    let fibre = Vec3::new(
        point.fibre_angle_rad.cos(),
        point.fibre_angle_rad.sin(),
        0.0,
    );
    let t = (fibre - normal * normal.dot(fibre))
        .try_normalize()
        .unwrap_or(Vec3::X);
    let b = normal.cross(t);
    let local = |w: Vec3| Vec3::new(w.dot(t), w.dot(b), w.dot(normal));
    let (ax, ay) = (
        point.roughness_along.max(0.02),
        point.roughness_across.max(0.02),
    );
    let mut specular = 0.0;
    if n_dot_v > 0.0 {
        let h = (light + view).normalize();
        let hl = local(h);
        let d_denom = hl.x * hl.x / (ax * ax) + hl.y * hl.y / (ay * ay) + hl.z * hl.z;
        let d = 1.0 / (std::f32::consts::PI * ax * ay * d_denom * d_denom);
        let lambda = |w: Vec3| {
            let wl = local(w);
            let tan2 = (ax * ax * wl.x * wl.x + ay * ay * wl.y * wl.y) / (wl.z * wl.z).max(1e-8);
            0.5 * (-1.0 + (1.0 + tan2).sqrt())
        };
        let g = 1.0 / (1.0 + lambda(light) + lambda(view));
        let f = point.f0 + (1.0 - point.f0) * (1.0 - view.dot(h).clamp(0.0, 1.0)).powi(5);
        specular = d * g * f / (4.0 * n_dot_l * n_dot_v);
    }
    let pi = std::f32::consts::PI;
    point.albedo.map(|a| (a / pi + specular) * pi * n_dot_l)
}
