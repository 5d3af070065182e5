//! Benchmark (not a test): a UBO2003-layout archive as Bonn distributes it (a zip of 6 561 JPEGs,
//! UTIA's 81 x 81 directions, 256 x 256, named `UBO2003/MANYFILES/tv…_pv…/n tl… pl… tv… pv….jpg`;
//! the synthetic fabric, made once by `btf_core::bonn_archive` and kept in
//! `target/bench-data/`), read in place: seconds and peak memory of opening it as `inspect` does,
//! of decoding one light slice, and of the viewer's first frame of the plane scene under one
//! light from a cold start (opening, the GPU, the slices the light needs, the frame).
//!
//! `cargo bench --bench bonn_archive`. Each step runs in a child process of this binary, so its
//! time is a cold start and its peak memory (VmHWM) is its own.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a benchmark stops at its first failure"
)]

#[path = "common/memory.rs"]
mod memory;
#[path = "common/steps.rs"]
mod steps;

use btf_core::bonn_archive::{ImageFormat, write_bonn_archive};
use btf_core::layout::LayoutSpec;
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::utia_dir::UtiaReadOptions;
use btf_core::{AnyMaterial, Encoding, open_material};
use render::demo::{DemoScene, scene};
use render::{BtfMaterial, Material, OutputMode, RenderOptions, Renderer};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

const SIZE: u32 = 256;

fn archive() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data");
    let path = dir.join(format!("UBO2003-synthetic-fabric-{SIZE}.zip"));
    if !path.is_file() {
        std::fs::create_dir_all(&dir).expect("bench data folder");
        let start = Instant::now();
        let source = SynthSource::new(
            MaterialKind::Fabric,
            1,
            LayoutSpec::Utia81,
            LayoutSpec::Utia81,
            SIZE,
            Encoding::Srgb8,
        )
        .expect("synthetic fabric")
        .with_rays_per_pixel_side(1);
        let n = write_bonn_archive(&path, &source, ImageFormat::Jpeg { quality: 90 })
            .expect("write the archive");
        println!(
            "made {} ({n} JPEGs) in {:.0} s",
            path.display(),
            start.elapsed().as_secs_f64()
        );
    }
    path
}

fn open(path: &Path) -> AnyMaterial {
    open_material(path, &UtiaReadOptions::default()).expect("open")
}

/// One step in this (child) process; prints `seconds peak_mib note`.
fn step(name: &str, path: &Path) {
    let start = Instant::now();
    let note = match name {
        "inspect" => {
            let m = open(path);
            let info = m.info();
            format!(
                "{}: {} x {}, {}x{} {}",
                m.kind(),
                info.light_layout,
                info.view_layout,
                info.image_width,
                info.image_height,
                info.encoding
            )
        }
        "slice" => {
            let m = open(path);
            let opened = start.elapsed().as_secs_f64();
            let slice = m.source().load_slice(40).expect("a slice");
            format!(
                "light 40: {} views decoded, {:.2} s after opening",
                slice.views(),
                start.elapsed().as_secs_f64() - opened
            )
        }
        "first-frame" => {
            let AnyMaterial::Images(dir) = open(path) else {
                panic!("an archive opens as images");
            };
            let material = BtfMaterial::new("ubo2003", Arc::new(dir), 1.0);
            let mut renderer = Renderer::headless().expect("a GPU adapter");
            let (s, _) = scene(
                &DemoScene::Plane,
                Material::Btf(material.clone()),
                RenderOptions::default(),
            );
            let image = renderer
                .render_image(&s, 1280, 720, OutputMode::Display, true)
                .expect("a frame");
            assert_eq!(image.width, 1280);
            let r = renderer.residency(material.id()).expect("seen");
            format!(
                "plane 1280x720, {} light(s), {} slices resident ({:.1} MiB on the GPU, images at {}x{}), {}",
                s.lights.len(),
                r.resident_lights.len(),
                r.resident_bytes as f64 / 1048576.0,
                r.resident_image_size.0,
                r.resident_image_size.1,
                renderer.context().describe()
            )
        }
        other => panic!("unknown step {other}"),
    };
    println!(
        "{} {} {note}",
        start.elapsed().as_secs_f64(),
        memory::peak_mib()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--step") {
        step(&args[i + 1], Path::new(&args[i + 2]));
        return;
    }
    let path = archive();
    let bytes = std::fs::metadata(&path).expect("archive").len();
    println!(
        "UBO2003-layout archive: {} ({:.1} MiB)",
        path.display(),
        bytes as f64 / 1048576.0
    );
    println!("| step | seconds | peak memory MiB | |");
    println!("|---|---:|---:|---|");
    for name in ["inspect", "slice", "first-frame"] {
        let line = steps::run_step(name, &[&path]);
        let mut fields = line.trim().splitn(3, ' ');
        let seconds: f64 = fields.next().unwrap().parse().unwrap();
        let peak: f64 = fields.next().unwrap().parse().unwrap();
        println!(
            "| {name} | {seconds:.2} | {peak:.0} | {} |",
            fields.next().unwrap_or("")
        );
    }
}
