//! Benchmark (not a test): frame time at 1280x720 of each BTF sampling mode against the GGX PBR
//! shader, same mesh, camera and adapter, in one run; factorised fabric (all 81 light slices
//! resident) at ranks 8, 16 and 32; and the resident BTF bytes of each demo scene.
//! `cargo bench --bench frame_time` (`BTF_BENCH_FRAMES` frames per row, default 30;
//! `BTF_BENCH_ROWS=images|factored` runs only those rows after the PBR one).
//!
//! GPU time comes from timestamp queries when the adapter has them; otherwise it is the wall
//! time of submitting the frame and waiting for it (on lavapipe the GPU is the CPU).

use btf_core::AngularMode;
use btf_core::synth::MaterialKind;
use glam::{Mat4, Vec3};
use render::demo::{DemoScene, builtin_material, scene};
use render::{
    Camera, Light, Material, Mesh, Object, OutputMode, RenderOptions, RenderTarget, Renderer,
    Scene, Spatial,
};
use std::sync::Arc;
use std::time::Instant;

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 720;

fn frame_ms(
    renderer: &mut Renderer,
    scene: &Scene,
    target: &RenderTarget,
    frames: usize,
) -> (f64, &'static str) {
    renderer.prepare(scene, true);
    renderer.measure_gpu_time = renderer.context().timestamps;
    let mut times = Vec::with_capacity(frames);
    for _ in 0..frames + 2 {
        let start = Instant::now();
        let stats = renderer
            .render(scene, target, OutputMode::Display)
            .expect("frame");
        renderer.context().wait().expect("wait");
        times.push(stats.gpu_ms.unwrap_or(start.elapsed().as_secs_f64() * 1e3));
    }
    times.drain(..2); // warm-up
    times.sort_by(f64::total_cmp);
    (
        times[times.len() / 2],
        if renderer.context().timestamps {
            "GPU timestamps"
        } else {
            "CPU wall time"
        },
    )
}

fn main() {
    let frames: usize = std::env::var("BTF_BENCH_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let mut renderer = Renderer::headless()
        .expect("a GPU adapter (lavapipe: apt-get install mesa-vulkan-drivers)");
    let texture = renderer
        .context()
        .device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("bench target"),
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

    // One sphere filling most of the frame: every pixel shaded once.
    let sphere = Arc::new(Mesh::uv_sphere(1.0, 96, 48));
    let make = |material: Material, options: RenderOptions| Scene {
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
    let (pbr_ms, clock) = frame_ms(
        &mut renderer,
        &make(pbr, RenderOptions::default()),
        &target,
        frames,
    );
    println!(
        "frame time at {WIDTH}x{HEIGHT}, {} ({clock}), median of {frames} frames, sphere covering the frame",
        renderer.context().describe()
    );
    println!("| material | view | light | spatial | ms | x PBR |");
    println!("|---|---|---|---|---:|---:|");
    println!("| GGX PBR | - | - | - | {pbr_ms:.2} | 1.00 |");
    let rows = std::env::var("BTF_BENCH_ROWS").unwrap_or_default();
    if rows != "factored" {
        image_rows(&mut renderer, &make, &target, frames, pbr_ms);
    }
    if rows != "images" {
        factored_rows(&mut renderer, &make, &target, frames, pbr_ms);
    }
    if rows.is_empty() {
        residency_rows(&mut renderer);
    }
}

fn image_rows(
    renderer: &mut Renderer,
    make: &dyn Fn(Material, RenderOptions) -> Scene,
    target: &RenderTarget,
    frames: usize,
    pbr_ms: f64,
) {
    let fabric = builtin_material(MaterialKind::Fabric, 128).expect("built-in");
    for spatial in [Spatial::Nearest, Spatial::Bilinear, Spatial::Trilinear] {
        for (view_mode, light_mode) in [
            (AngularMode::Nearest, AngularMode::Nearest),
            (AngularMode::Interpolated, AngularMode::Nearest),
            (AngularMode::Nearest, AngularMode::Interpolated),
            (AngularMode::Interpolated, AngularMode::Interpolated),
        ] {
            let options = RenderOptions {
                view_mode,
                light_mode,
                spatial,
                ..Default::default()
            };
            let (ms, _) = frame_ms(
                renderer,
                &make(Material::Btf(fabric.clone()), options),
                target,
                frames,
            );
            println!(
                "| BTF fabric 128 | {view_mode:?} | {light_mode:?} | {spatial:?} | {ms:.2} | {:.2} |",
                ms / pbr_ms
            );
        }
    }
}

/// Fabric at 128 x 128 on UTIA 81 x 81, captured whole and factorised: every light resident.
fn factored_rows(
    renderer: &mut Renderer,
    make: &dyn Fn(Material, RenderOptions) -> Scene,
    target: &RenderTarget,
    frames: usize,
    pbr_ms: f64,
) {
    use btf_core::factor::{CompressOptions, compress};
    use btf_core::layout::LayoutSpec;
    use btf_core::synth::{SynthSource, capture};
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        LayoutSpec::Utia81,
        LayoutSpec::Utia81,
        128,
        btf_core::Encoding::Srgb8,
    )
    .expect("synthetic fabric");
    let all: Vec<u32> = (0..81).collect();
    let btf = capture(&source, &all).expect("capture");
    for rank in [8, 16, 32] {
        let options = CompressOptions {
            rank,
            ..CompressOptions::default()
        };
        let factors = Arc::new(compress(&btf, &options, &|| {}).expect("compress"));
        let material = render::FactoredMaterial::new(format!("fabric k{rank}"), factors, 2.0);
        for (view_mode, light_mode, spatial) in [
            (AngularMode::Nearest, AngularMode::Nearest, Spatial::Nearest),
            (
                AngularMode::Interpolated,
                AngularMode::Interpolated,
                Spatial::Bilinear,
            ),
        ] {
            let options = RenderOptions {
                view_mode,
                light_mode,
                spatial,
                ..Default::default()
            };
            let scene = make(Material::Factored(material.clone()), options);
            let (ms, _) = frame_ms(renderer, &scene, target, frames);
            let mib = renderer.factored_bytes(material.id()).expect("uploaded") as f64 / 1048576.0;
            println!(
                "| factorised fabric 128, rank {rank}, 81/81 lights resident ({mib:.1} MiB) | {view_mode:?} | {light_mode:?} | {spatial:?} | {ms:.2} | {:.2} |",
                ms / pbr_ms
            );
        }
    }
}

fn residency_rows(renderer: &mut Renderer) {
    println!();
    println!(
        "resident BTF bytes per demo scene (fabric, UTIA 81 x 81, 128 x 128, RGBA8 with mips on the GPU):"
    );
    println!("| scene | slices resident | resident MiB | full material MiB | share |");
    println!("|---|---:|---:|---:|---:|");
    for which in [DemoScene::Plane, DemoScene::Object] {
        let material = builtin_material(MaterialKind::Fabric, 128).expect("built-in");
        let (s, _) = scene(
            &which,
            Material::Btf(material.clone()),
            RenderOptions::default(),
        );
        renderer.prepare(&s, true);
        let r = renderer.residency(material.id()).expect("seen");
        let mib = |b: u64| b as f64 / 1048576.0;
        println!(
            "| {} | {} of 81 | {:.1} | {:.1} | {:.1} % |",
            which.name(),
            r.resident_lights.len(),
            mib(r.resident_bytes),
            mib(r.full_bytes),
            100.0 * r.resident_bytes as f64 / r.full_bytes as f64
        );
    }
}
