//! The orbit camera: yaw and pitch around a target at a distance, driven by the right mouse
//! button (orbit), the wheel (zoom) and W/A/S/D (rotate), as in the thesis's visualizer.

use glam::Vec3;

/// An orbit camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// Around +y, radians.
    pub yaw: f32,
    /// Above the horizontal plane, radians (kept inside ±89°).
    pub pitch: f32,
    /// From the target.
    pub distance: f32,
    /// Point looked at.
    pub target: Vec3,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        OrbitCamera {
            yaw: 0.0,
            pitch: 0.62,
            distance: 2.7,
            target: Vec3::new(0.0, 0.1, 0.0),
        }
    }
}

impl OrbitCamera {
    const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;

    /// The orbit camera at `position` looking at `target` (a scene's own camera, from which the
    /// user orbits on); a position at the target looks from the default direction.
    pub fn looking(position: Vec3, target: Vec3) -> OrbitCamera {
        let offset = position - target;
        let distance = offset.length();
        if !(distance.is_finite() && distance > 1e-6 && target.is_finite()) {
            return OrbitCamera {
                target: if target.is_finite() {
                    target
                } else {
                    Vec3::ZERO
                },
                ..Default::default()
            };
        }
        let d = offset / distance;
        OrbitCamera {
            yaw: d.x.atan2(d.z),
            pitch: d
                .y
                .clamp(-1.0, 1.0)
                .asin()
                .clamp(-Self::MAX_PITCH, Self::MAX_PITCH),
            distance,
            target,
        }
    }

    /// Rotates by mouse motion (pixels).
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.008;
        self.pitch = (self.pitch + dy * 0.008).clamp(-Self::MAX_PITCH, Self::MAX_PITCH);
    }

    /// Zooms by wheel steps (positive: closer).
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * (1.0 - steps * 0.1).clamp(0.5, 1.5)).clamp(0.3, 500.0);
    }

    /// The renderer's camera.
    pub fn camera(&self) -> render::Camera {
        let dir = Vec3::new(
            self.pitch.cos() * self.yaw.sin(),
            self.pitch.sin(),
            self.pitch.cos() * self.yaw.cos(),
        );
        render::Camera {
            position: self.target + dir * self.distance,
            target: self.target,
            ..Default::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbit_and_zoom_stay_in_range() {
        let mut c = OrbitCamera::default();
        c.orbit(0.0, 1e6);
        assert!(c.pitch <= OrbitCamera::MAX_PITCH);
        for _ in 0..1000 {
            c.zoom(10.0);
        }
        assert!(c.distance >= 0.3);
        let cam = c.camera();
        assert!(cam.position.is_finite() && cam.view_proj(1.5).is_finite());
    }

    #[test]
    fn a_scene_camera_becomes_the_same_orbit() {
        let (position, target) = (Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.5, 0.2, -0.1));
        let c = OrbitCamera::looking(position, target).camera();
        assert!(
            c.position.abs_diff_eq(position, 1e-5) && c.target == target,
            "{c:?}"
        );
        let degenerate = OrbitCamera::looking(target, target);
        assert!(degenerate.camera().view_proj(1.0).is_finite());
    }
}
