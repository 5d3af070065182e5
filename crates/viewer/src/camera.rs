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

    /// Rotates by mouse motion (pixels).
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.008;
        self.pitch = (self.pitch + dy * 0.008).clamp(-Self::MAX_PITCH, Self::MAX_PITCH);
    }

    /// Zooms by wheel steps (positive: closer).
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * (1.0 - steps * 0.1).clamp(0.5, 1.5)).clamp(0.3, 50.0);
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
}
