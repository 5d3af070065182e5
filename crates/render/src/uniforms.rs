//! The per-frame and per-object uniforms, as pure functions of the scene: the camera (optionally
//! cropped to one pixel, for the inspector), the lights, an object's transforms.

use crate::gpu_data::{self, Frame, Lights, MAX_LIGHTS, Object, codes};
use crate::scene::Scene;
use btf_core::environment::EnvironmentMode;
use btf_core::light::{Emitter, spot_cosines, unit_or_up};
use glam::{Mat3, Mat4, Vec3};

/// One pixel of a `width x height` image: a crop makes a 1 x 1 target show exactly what that
/// pixel of the full image shows (same position, same derivatives).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelCrop {
    /// Column, from the left.
    pub x: u32,
    /// Row, from the top.
    pub y: u32,
    /// Full image width.
    pub width: u32,
    /// Full image height.
    pub height: u32,
}

impl PixelCrop {
    /// The clip-space transform that maps the pixel's square onto the whole clip square: scale
    /// by the image size about the pixel's centre.
    pub fn matrix(&self) -> Mat4 {
        let (w, h) = (self.width.max(1) as f32, self.height.max(1) as f32);
        // Clip y points up, image rows down.
        let cx = -1.0 + (2.0 * self.x as f32 + 1.0) / w;
        let cy = 1.0 - (2.0 * self.y as f32 + 1.0) / h;
        Mat4::from_scale(Vec3::new(w, h, 1.0)) * Mat4::from_translation(Vec3::new(-cx, -cy, 0.0))
    }
}

/// `Frame` for `scene` drawn at `aspect` (width / height), optionally cropped to one pixel,
/// `progressive_frame` frames into the progressive mode's accumulation.
pub fn frame(scene: &Scene, aspect: f32, crop: Option<PixelCrop>, progressive_frame: u32) -> Frame {
    let mut view_proj = scene.camera.view_proj(aspect);
    if let Some(c) = crop {
        view_proj = c.matrix() * view_proj;
    }
    let options = &scene.options;
    let (environment, per_frame) = match &scene.environment {
        Some(e) => {
            let intensity = if e.light.intensity.is_finite() {
                e.light.intensity.max(0.0)
            } else {
                0.0
            };
            let turns = if e.light.rotation_deg.is_finite() {
                e.light.rotation_deg / 360.0
            } else {
                0.0
            };
            let lod = if e.background_lod.is_finite() {
                e.background_lod.max(0.0)
            } else {
                0.0
            };
            let per_frame = match e.light.mode {
                EnvironmentMode::Exact | EnvironmentMode::Fitted => 0,
                EnvironmentMode::Progressive { per_frame } => per_frame.max(1),
            };
            (
                [turns, intensity, e.map.texel_solid_angle_sr(), lod],
                per_frame,
            )
        }
        None => ([0.0, 0.0, 1.0, 0.0], 0),
    };
    Frame {
        view_proj: view_proj.to_cols_array_2d(),
        inverse_view_proj: view_proj.inverse().to_cols_array_2d(),
        camera_position: scene.camera.position.extend(1.0).to_array(),
        simple_view_origin: [
            0.0,
            0.0,
            0.0,
            f32::from(u8::from(options.simple_view_vector)),
        ],
        environment,
        exposure: options.exposure,
        light_count: scene.lights.len().min(MAX_LIGHTS) as u32,
        progressive_frame,
        progressive_per_frame: per_frame,
    }
}

/// `Lights` for the scene's first [`MAX_LIGHTS`] lights.
pub fn lights(scene: &Scene) -> Lights {
    let mut out = Lights {
        items: [gpu_data::Light::default(); MAX_LIGHTS],
    };
    for (slot, l) in out.items.iter_mut().zip(&scene.lights) {
        let radiance = (l.color * l.intensity).extend(1.0).to_array();
        *slot = match l.kind {
            // Unit directions, with the CPU twin's fallback for degenerate ones.
            Emitter::Directional { direction } => gpu_data::Light {
                position_or_direction: (-unit_or_up(-direction)).extend(0.0).to_array(),
                radiance,
                kind: codes::LIGHT_DIRECTIONAL,
                ..Default::default()
            },
            Emitter::Point { position } => gpu_data::Light {
                position_or_direction: position.extend(1.0).to_array(),
                radiance,
                kind: codes::LIGHT_POINT,
                ..Default::default()
            },
            Emitter::Spot {
                position,
                direction,
                inner_deg,
                outer_deg,
            } => {
                let (cos_inner, cos_outer) = spot_cosines(inner_deg, outer_deg);
                gpu_data::Light {
                    position_or_direction: position.extend(1.0).to_array(),
                    spot_direction: unit_or_up(direction).extend(0.0).to_array(),
                    radiance,
                    kind: codes::LIGHT_SPOT,
                    cos_inner,
                    cos_outer,
                    _pad: 0,
                }
            }
        };
    }
    out
}

/// `Object` for a transform: the model matrix and the inverse transpose of its upper 3x3
/// (identity when the transform is singular, so normals stay finite).
pub fn object(transform: Mat4) -> Object {
    let normal_matrix = Mat4::from_mat3(Mat3::from_mat4(transform).inverse().transpose());
    Object {
        model: transform.to_cols_array_2d(),
        normal_matrix: if normal_matrix.is_finite() {
            normal_matrix
        } else {
            Mat4::IDENTITY
        }
        .to_cols_array_2d(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Camera, Emitter, Light, RenderOptions};
    use glam::Vec4;

    fn scene() -> Scene {
        Scene {
            lights: vec![
                Light::directional_from(30.0, 0.0, 2.0),
                Light {
                    kind: Emitter::Spot {
                        position: Vec3::Y,
                        direction: -Vec3::Y,
                        inner_deg: 20.0,
                        outer_deg: 20.0,
                    },
                    color: Vec3::new(1.0, 0.5, 0.25),
                    intensity: 4.0,
                },
            ],
            camera: Camera::default(),
            options: RenderOptions {
                exposure: 1.5,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn lights_carry_kind_radiance_and_cone() {
        let l = lights(&scene());
        assert_eq!(l.items[0].kind, codes::LIGHT_DIRECTIONAL);
        assert_eq!(l.items[0].radiance, [2.0, 2.0, 2.0, 1.0]);
        assert_eq!(l.items[1].kind, codes::LIGHT_SPOT);
        assert_eq!(l.items[1].radiance, [4.0, 2.0, 1.0, 1.0]);
        assert!(l.items[1].cos_outer < l.items[1].cos_inner);
        assert_eq!(l.items[2], gpu_data::Light::default());
        let f = frame(&scene(), 1.5, None, 0);
        assert_eq!((f.light_count, f.exposure), (2, 1.5));
    }

    #[test]
    fn a_crop_shows_its_pixel_centre_at_the_centre() {
        let s = scene();
        let full = Mat4::from_cols_array_2d(&frame(&s, 2.0, None, 0).view_proj);
        let crop = PixelCrop {
            x: 150,
            y: 20,
            width: 200,
            height: 100,
        };
        let cropped = Mat4::from_cols_array_2d(&frame(&s, 2.0, Some(crop), 0).view_proj);
        let p = Vec4::new(0.2, -0.1, 0.3, 1.0);
        let (a, b) = (full * p, cropped * p);
        let ndc = |c: Vec4| c.truncate().truncate() / c.w;
        // Pixel coordinates of the point in the full image, and in the 1 x 1 crop.
        let pixel = (ndc(a) * glam::Vec2::new(0.5, -0.5) + 0.5) * glam::Vec2::new(200.0, 100.0);
        let inside = ndc(b) * glam::Vec2::new(0.5, -0.5) + 0.5;
        let expected = pixel - glam::Vec2::new(150.0, 20.0);
        assert!(
            (inside - expected).length() < 1e-3,
            "{inside} vs {expected}"
        );
        assert_eq!(a.z / a.w, b.z / b.w, "depth unchanged");
    }

    #[test]
    fn singular_transforms_give_finite_normal_matrices() {
        let o = object(Mat4::from_scale(Vec3::new(1.0, 0.0, 1.0)));
        assert!(o.normal_matrix.iter().flatten().all(|x| x.is_finite()));
    }
}
