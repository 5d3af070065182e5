//! Frame timing for benchmarks and the trade study: the benchmark scene (a sphere covering the
//! frame under one directional light, so every pixel is shaded once), the GGX material it is
//! compared with, and the median frame time on an offscreen target of a given size.

use crate::error::RenderError;
use crate::mesh::Mesh;
use crate::renderer::{DISPLAY_FORMAT, OutputMode, RenderTarget, Renderer};
use crate::scene::{Camera, Light, Material, Object, RenderOptions, Scene};
use glam::{Mat4, Vec3};
use std::sync::{Arc, OnceLock};
// std's Instant panics in a browser; web-time is std's own on native targets.
use web_time::Instant;

/// The benchmark scene: `material` on a sphere covering most of a 16:9 frame.
pub fn sphere_scene(material: Material, options: RenderOptions) -> Scene {
    static SPHERE: OnceLock<Arc<Mesh>> = OnceLock::new();
    let mesh = SPHERE
        .get_or_init(|| Arc::new(Mesh::uv_sphere(1.0, 96, 48)))
        .clone();
    Scene {
        objects: vec![Object {
            mesh,
            transform: Mat4::IDENTITY,
            material,
        }],
        lights: vec![Light::directional_from(35.0, 50.0, 1.0)],
        environment: None,
        camera: Camera {
            position: Vec3::new(0.0, 0.0, 2.6),
            ..Default::default()
        },
        options,
    }
}

/// The GGX material BTF frame times are divided by.
pub fn reference_pbr() -> Material {
    Material::Pbr {
        base_color: Vec3::new(0.6, 0.1, 0.05),
        metallic: 0.0,
        roughness: 0.4,
    }
}

/// An offscreen display-format target to time frames on.
pub struct FrameTimer {
    _texture: wgpu::Texture,
    view: wgpu::TextureView,
    width: u32,
    height: u32,
}

impl FrameTimer {
    /// A `width x height` target on `renderer`'s device; GPU timestamps are switched on when the
    /// adapter has them.
    pub fn new(renderer: &mut Renderer, width: u32, height: u32) -> FrameTimer {
        renderer.gpu_timing = crate::GpuTiming::Blocking;
        let texture = crate::readback::readable_target(
            &renderer.context().device,
            "frame timer target",
            width,
            height,
            DISPLAY_FORMAT,
        );
        let view = texture.create_view(&Default::default());
        FrameTimer {
            _texture: texture,
            view,
            width,
            height,
        }
    }

    /// What the times measure: "GPU timestamps" or "CPU wall time" (submit and wait; on a
    /// software adapter the GPU is the CPU).
    pub fn clock(renderer: &Renderer) -> &'static str {
        if renderer.context().timestamps {
            "GPU timestamps"
        } else {
            "CPU wall time"
        }
    }

    /// The fastest of `frames` frame times of `scene` and of `reference`, ms, measured in turn
    /// (one frame of each per round, after a warm-up frame of each), so that drift in the
    /// machine's speed reaches both alike: what a ratio between the two needs. The minimum, not
    /// the median: on a shared machine other work only ever adds time, and the minimum is the
    /// frame's own cost (medians of the same rows moved by 20 % between runs on the 2-core build
    /// box; minima by a few percent).
    ///
    /// # Errors
    ///
    /// The first error of a frame: those of [`Renderer::render`] (e.g.
    /// [`RenderError::DeviceLost`]), or [`RenderError::Readback`] when waiting for the GPU fails.
    pub fn interleaved_ms(
        &self,
        renderer: &mut Renderer,
        scene: &Scene,
        reference: &Scene,
        frames: usize,
    ) -> Result<(f64, f64), RenderError> {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        self.warm_up(renderer, scene)?;
        self.warm_up(renderer, reference)?;
        for _ in 0..frames.max(1) {
            a.push(self.frame_ms(renderer, scene)?);
            b.push(self.frame_ms(renderer, reference)?);
        }
        let fastest = |v: Vec<f64>| v.into_iter().fold(f64::INFINITY, f64::min);
        Ok((fastest(a), fastest(b)))
    }

    fn frame_ms(&self, renderer: &mut Renderer, scene: &Scene) -> Result<f64, RenderError> {
        let target = RenderTarget {
            view: &self.view,
            format: DISPLAY_FORMAT,
            width: self.width,
            height: self.height,
        };
        let start = Instant::now();
        let stats = renderer.render(scene, &target, OutputMode::Display)?;
        renderer.context().wait()?;
        Ok(stats.gpu_ms.unwrap_or(start.elapsed().as_secs_f64() * 1e3))
    }

    /// The median of `frames` frame times of `scene`, ms, after every slice it needs is resident
    /// and one warm-up frame.
    ///
    /// # Errors
    ///
    /// As [`FrameTimer::interleaved_ms`]: the first error of [`Renderer::render`] or of waiting
    /// for the GPU in any frame.
    pub fn median_ms(
        &self,
        renderer: &mut Renderer,
        scene: &Scene,
        frames: usize,
    ) -> Result<f64, RenderError> {
        self.warm_up(renderer, scene)?;
        let times = (0..frames.max(1))
            .map(|_| self.frame_ms(renderer, scene))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(median(times))
    }

    /// Makes every slice `scene` needs resident and draws it once (pipelines compiled).
    fn warm_up(&self, renderer: &mut Renderer, scene: &Scene) -> Result<(), RenderError> {
        renderer.prepare(scene, true);
        self.frame_ms(renderer, scene).map(|_| ())
    }
}

/// The median (0 for no values).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(0.0)
}
