//! GPU frame times of each sampling mode against the GGX shader, same adapter and run: a sphere
//! covering a 1280x720 frame under one directional light, the synthetic fabric at 128 x 128.

use super::study::{Mode, Spatial};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::{Encoding, LayoutSpec};
use glam::{Mat4, Vec3};
use render::{
    BtfMaterial, Camera, Light, Material, Mesh, Object, OutputMode, RenderOptions, RenderTarget,
    Renderer, Scene,
};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 720;
const FRAMES: usize = 3;

/// Frame times: `(layout, mode label) -> (ms, multiple of the GGX shader)`, the GGX time, and the
/// adapter's description.
pub struct GpuTimes {
    /// Per layout and mode.
    pub by_mode: HashMap<(String, String), (f64, f64)>,
    /// The GGX shader's frame time, ms.
    pub pbr_ms: f64,
    /// Adapter and clock.
    pub adapter: String,
}

fn median_ms(renderer: &mut Renderer, scene: &Scene, target: &RenderTarget) -> anyhow::Result<f64> {
    renderer.prepare(scene, true);
    let mut times = Vec::new();
    for _ in 0..FRAMES + 1 {
        let start = Instant::now();
        let stats = renderer.render(scene, target, OutputMode::Display)?;
        renderer.context().wait()?;
        times.push(stats.gpu_ms.unwrap_or(start.elapsed().as_secs_f64() * 1e3));
    }
    times.remove(0);
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

/// Measures every layout x mode.
pub fn measure(layouts: &[LayoutSpec], progress: &dyn Fn()) -> anyhow::Result<GpuTimes> {
    let mut renderer = Renderer::headless()?;
    renderer.measure_gpu_time = renderer.context().timestamps;
    let clock = if renderer.context().timestamps {
        "GPU timestamps"
    } else {
        "CPU wall time"
    };
    let adapter = format!("{} ({clock})", renderer.context().describe());
    let texture = renderer
        .context()
        .device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("tradeoff target"),
            size: wgpu::Extent3d {
                width: WIDTH,
                height: HEIGHT,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: render::renderer::DISPLAY_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
    let view = texture.create_view(&Default::default());
    let target = RenderTarget {
        view: &view,
        format: render::renderer::DISPLAY_FORMAT,
        width: WIDTH,
        height: HEIGHT,
    };
    let sphere = Arc::new(Mesh::uv_sphere(1.0, 96, 48));
    let scene = |material: Material, options: RenderOptions| Scene {
        objects: vec![Object {
            mesh: sphere.clone(),
            transform: Mat4::IDENTITY,
            material,
        }],
        lights: vec![Light::directional_from(35.0, 50.0, 1.0)],
        camera: Camera {
            position: Vec3::new(0.0, 0.0, 2.6),
            ..Default::default()
        },
        options,
    };
    let pbr = Material::Pbr {
        base_color: Vec3::new(0.6, 0.1, 0.05),
        metallic: 0.0,
        roughness: 0.4,
    };
    let pbr_ms = median_ms(
        &mut renderer,
        &scene(pbr, RenderOptions::default()),
        &target,
    )?;
    let mut by_mode = HashMap::new();
    for layout in layouts {
        let source = SynthSource::new(
            MaterialKind::Fabric,
            1,
            layout.clone(),
            layout.clone(),
            128,
            Encoding::Srgb8,
        )?;
        let material = BtfMaterial::new("fabric", Arc::new(source), 2.0);
        for mode in Mode::all() {
            let options = RenderOptions {
                view_mode: mode.view,
                light_mode: mode.light,
                spatial: match mode.spatial {
                    Spatial::Nearest => render::Spatial::Nearest,
                    Spatial::Bilinear => render::Spatial::Bilinear,
                    Spatial::Mip => render::Spatial::Trilinear,
                },
                ..Default::default()
            };
            let ms = median_ms(
                &mut renderer,
                &scene(Material::Btf(material.clone()), options),
                &target,
            )?;
            by_mode.insert((layout.to_string(), mode.label()), (ms, ms / pbr_ms));
            progress();
        }
    }
    Ok(GpuTimes {
        by_mode,
        pbr_ms,
        adapter,
    })
}
