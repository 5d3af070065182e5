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
use render::demo::{DemoScene, builtin_material, scene};
use render::timing::{FrameTimer, reference_pbr, sphere_scene};
use render::{Material, RenderOptions, Renderer, Spatial};
use std::sync::Arc;

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 720;

fn main() {
    let frames: usize = std::env::var("BTF_BENCH_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let mut renderer = Renderer::headless()
        .expect("a GPU adapter (lavapipe: apt-get install mesa-vulkan-drivers)");
    let timer = FrameTimer::new(&mut renderer, WIDTH, HEIGHT);
    let pbr_scene = sphere_scene(reference_pbr(), RenderOptions::default());
    let pbr_ms = timer
        .median_ms(&mut renderer, &pbr_scene, frames)
        .expect("frame");
    println!(
        "frame time at {WIDTH}x{HEIGHT}, {} ({}), median of {frames} frames, sphere covering the frame",
        renderer.context().describe(),
        FrameTimer::clock(&renderer)
    );
    println!("| material | view | light | spatial | ms | x PBR |");
    println!("|---|---|---|---|---:|---:|");
    println!("| GGX PBR | - | - | - | {pbr_ms:.2} | 1.00 |");
    let rows = std::env::var("BTF_BENCH_ROWS").unwrap_or_default();
    if rows != "factored" {
        image_rows(&mut renderer, &timer, frames, pbr_ms);
    }
    if rows != "images" {
        factored_rows(&mut renderer, &timer, frames, pbr_ms);
    }
    if rows.is_empty() {
        residency_rows(&mut renderer);
    }
}

fn image_rows(renderer: &mut Renderer, timer: &FrameTimer, frames: usize, pbr_ms: f64) {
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
            let scene = sphere_scene(Material::Btf(fabric.clone()), options);
            let ms = timer.median_ms(renderer, &scene, frames).expect("frame");
            println!(
                "| BTF fabric 128 | {view_mode:?} | {light_mode:?} | {spatial:?} | {ms:.2} | {:.2} |",
                ms / pbr_ms
            );
        }
    }
}

/// Fabric at 128 x 128 on UTIA 81 x 81, captured whole and factorised: every light resident.
fn factored_rows(renderer: &mut Renderer, timer: &FrameTimer, frames: usize, pbr_ms: f64) {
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
            let scene = sphere_scene(Material::Factored(material.clone()), options);
            let ms = timer.median_ms(renderer, &scene, frames).expect("frame");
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
