//! Benchmark (not a test): what the renderer keeps resident of an image BTF at a real size
//! under the default slice budget (512 MiB), and what that choice costs. For the plane scene at
//! 1280x720, as it opens and seen from 8 times as far, in the default mode (full interpolation,
//! bilinear) and trilinear:
//! the slices needed and resident, the encoding and the mip level the layers start at, the
//! bytes on the GPU; the ΔE2000 of that frame against the same frame with everything it needs
//! resident (a budget as large as the whole material); and the frame time against the same
//! scene with the 128 x 128 fabric, in the same mode, interleaved.
//!
//! `scripts/real-size.sh` makes the package (synthetic fabric, UTIA 81 x 81 at 512 x 512, through
//! a Bonn archive and `pack`) and runs this on it: `cargo bench --bench real_size -- PACKAGE`.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a benchmark stops at its first failure, and its table reads as one list"
)]

use btf_core::metrics::{ImageRef, delta_e2000_stats};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::utia_dir::UtiaReadOptions;
use btf_core::{AngularMode, AnyMaterial, Encoding, LayoutSpec, SampleOptions, SpatialFilter};
use render::demo::{DemoScene, scene};
use render::timing::FrameTimer;
use render::{BtfMaterial, Material, OutputMode, Pixels, RenderOptions, Renderer, Scene};
use std::path::PathBuf;
use std::sync::Arc;

fn display_pixels(p: &Pixels) -> Vec<[f32; 3]> {
    (0..p.height)
        .flat_map(|y| (0..p.width).map(move |x| (x, y)))
        .map(|(x, y)| {
            let c = p.get(x, y);
            [c[0], c[1], c[2]]
        })
        .collect()
}

fn image_material(name: &str, path: &std::path::Path) -> Arc<BtfMaterial> {
    match btf_core::open_material(path, &UtiaReadOptions::default()).expect("open the package") {
        AnyMaterial::Package(p) => {
            let format = p.block_format();
            BtfMaterial::encoded(name, Arc::new(p), 1.0, format)
        }
        AnyMaterial::Images(d) => BtfMaterial::new(name, Arc::new(d), 1.0),
        other => panic!(
            "{} is a {}, not an image material",
            path.display(),
            other.kind()
        ),
    }
}

fn main() {
    let package: PathBuf = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .map_or_else(
            || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/real-size-512/packed"),
            PathBuf::from,
        );
    let big = image_material("fabric (real size)", &package);
    let info = big.info().clone();
    let small = BtfMaterial::new(
        "fabric 128",
        Arc::new(
            SynthSource::new(
                MaterialKind::Fabric,
                1,
                LayoutSpec::Utia81,
                LayoutSpec::Utia81,
                128,
                Encoding::Srgb8,
            )
            .expect("synthetic fabric"),
        ),
        1.0,
    );
    let mut renderer = Renderer::headless().expect("a GPU adapter");
    let (width, height) = (1280, 720);
    let timer = FrameTimer::new(&mut renderer, width, height);
    println!(
        "{}: {}x{} {}, {} x {} directions; {}, {}",
        package.display(),
        info.image_width,
        info.image_height,
        info.encoding,
        info.light_layout,
        info.view_layout,
        renderer.context().describe(),
        FrameTimer::clock(&renderer)
    );
    println!(
        "| scene, mode | slices needed / resident | GPU encoding | layers start at | resident MiB (budget 512) | ΔE2000 against all resident (mean, p95) | ms | ms with fabric 128 | ratio |"
    );
    println!("|---|---:|---|---|---:|---:|---:|---:|---:|");
    for distance in [1.0f32, 8.0] {
        for spatial in [SpatialFilter::Bilinear, SpatialFilter::Trilinear] {
            let options = RenderOptions {
                sampling: SampleOptions {
                    light: AngularMode::Interpolated,
                    view: AngularMode::Interpolated,
                    spatial,
                    ..SampleOptions::default()
                },
                ..RenderOptions::default()
            };
            let make = |m: &Arc<BtfMaterial>, options: RenderOptions| -> Scene {
                let mut s = scene(&DemoScene::Plane, Material::Btf(m.clone()), options).0;
                s.camera.position =
                    s.camera.target + (s.camera.position - s.camera.target) * distance;
                s
            };
            let chosen = make(&big, options);
            let frame = renderer
                .render_image(&chosen, width, height, OutputMode::Display, true)
                .expect("a frame");
            let r = renderer.residency(big.id()).expect("seen");
            let needed = r.resident_lights.len() + r.pending + r.over_budget;
            // Everything it needs resident: a renderer of its own (dropped after: on a software
            // adapter GPU memory is this process's) under a budget that holds every needed
            // slice at full resolution (at most 12 GiB).
            let per_slice = r.full_bytes / info.light_layout.direction_count().unwrap() as u64;
            let unlimited = RenderOptions {
                slice_budget_bytes: (per_slice * needed as u64 + per_slice / 2).min(12 << 30),
                ..options
            };
            let all = image_material("fabric (everything resident)", &package);
            let (mean, p95, all_resident) = {
                let mut everything = Renderer::headless().expect("a GPU adapter");
                let reference = everything
                    .render_image(
                        &make(&all, unlimited),
                        width,
                        height,
                        OutputMode::Display,
                        true,
                    )
                    .expect("a frame");
                let resident = everything
                    .residency(all.id())
                    .expect("seen")
                    .resident_lights
                    .len();
                let (a, b) = (display_pixels(&reference), display_pixels(&frame));
                let (w, h) = (width as usize, height as usize);
                let (mean, p95) = delta_e2000_stats(
                    ImageRef {
                        width: w,
                        height: h,
                        pixels: &a,
                    },
                    ImageRef {
                        width: w,
                        height: h,
                        pixels: &b,
                    },
                );
                (mean, p95, resident)
            };
            let small_scene = make(&small, options);
            let (ms, small_ms) = timer
                .interleaved_ms(&mut renderer, &chosen, &small_scene, 5)
                .expect("frames");
            let r = renderer.residency(big.id()).expect("seen");
            println!(
                "| plane at {distance}x, interpolated, {spatial:?} | {needed} / {} | {:?} | level {} ({}x{}) | {:.1} | {mean:.3}, {p95:.3} ({all_resident} resident) | {ms:.1} | {small_ms:.1} | {:.2} |",
                r.resident_lights.len(),
                r.gpu_encoding,
                r.base_level,
                r.resident_image_size.0,
                r.resident_image_size.1,
                r.resident_bytes as f64 / 1048576.0,
                ms / small_ms
            );
        }
    }
}
