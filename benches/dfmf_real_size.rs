//! Benchmark (not a test): a Bonn DFMF file at UBO2014's real size (151 x 151 directions,
//! 400 x 400 texels, log-luminance YUV with 32/16/16 components, half floats; made by
//! `common/ubo2014.rs`) through the tools: seconds and peak memory of opening it as `inspect`
//! does, importing it into a factorised package as `pack` does, and opening it as the viewer
//! does (upload and the first frame of the object scene); the package's size against the file's;
//! GPU bytes resident; and the object scene's frame time against the GGX shader at 1280x720.
//!
//! `cargo bench --bench dfmf_real_size`. Each step runs in a child process of this binary, so its
//! peak memory (VmHWM) is its own.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a benchmark stops at its first failure, and its table of rows reads as one list"
)]

#[path = "common/memory.rs"]
mod memory;
#[path = "common/steps.rs"]
mod steps;
#[path = "common/ubo2014.rs"]
mod ubo2014;

use memory::peak_mib;

use btf_core::utia_dir::UtiaReadOptions;
use btf_core::{AnyMaterial, open_material};
use render::demo::{DemoScene, scene};
use render::timing::{FrameTimer, reference_pbr};
use render::{FactorisedMaterial, Material, RenderOptions, Renderer};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

fn open(path: &Path) -> btf_core::factor::FactorisedBtf {
    match open_material(path, &UtiaReadOptions::default()).expect("open") {
        AnyMaterial::Dfmf(f) => f,
        other => panic!("{} opened as {}", path.display(), other.kind()),
    }
}

/// One step in this (child) process; prints `seconds peak_mib extra`.
fn step(name: &str, path: &Path, out: &Path) {
    let start = Instant::now();
    let extra = match name {
        "inspect" => open(path).compressed_bytes() as f64,
        "pack" => {
            let f = open(path);
            f.write(out, true).expect("write package");
            drop(f);
            let dir = std::fs::read_dir(out).expect("package");
            dir.flatten()
                .map(|e| e.metadata().map_or(0, |m| m.len()))
                .sum::<u64>() as f64
        }
        "viewer" | "viewer-pbr" => {
            let material = (name == "viewer")
                .then(|| FactorisedMaterial::new("ubo2014-shaped", Arc::new(open(path)), 1.0));
            let mut renderer = Renderer::headless().expect("a GPU adapter");
            let (s, _) = scene(
                &DemoScene::Object,
                material
                    .clone()
                    .map_or_else(reference_pbr, Material::Factorised),
                RenderOptions::default(),
            );
            let timer = FrameTimer::new(&mut renderer, 1280, 720);
            timer.median_ms(&mut renderer, &s, 1).expect("first frame");
            material.map_or(0.0, |m| {
                renderer.factorised_bytes(m.id()).expect("uploaded") as f64
            })
        }
        other => panic!("unknown step {other}"),
    };
    println!("{} {} {extra}", start.elapsed().as_secs_f64(), peak_mib());
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--step") {
        step(
            &args[i + 1],
            Path::new(&args[i + 2]),
            Path::new(&args[i + 3]),
        );
        return;
    }
    let tmp = tempfile::tempdir().expect("temporary directory");
    let start = Instant::now();
    let path = tmp.path().join("fabric-ubo2014-shaped.btf");
    btf_core::dfmf::Dfmf::from_factorised(&ubo2014::factors())
        .expect("a DFMF file")
        .write(&path, true)
        .expect("write");
    let file_bytes = std::fs::metadata(&path).expect("file").len() as f64;
    let mib = |b: f64| b / 1048576.0;
    println!(
        "UBO2014-shaped DFMF file: 151 x 151 directions, {0}x{0}, ranks {1:?} (Y, U, V), half \
         floats: {2:.1} MiB, made in {3:.0} s",
        ubo2014::SIZE,
        ubo2014::RANKS,
        mib(file_bytes),
        start.elapsed().as_secs_f64()
    );
    println!("| step | seconds | peak memory MiB | peak / file size | |");
    println!("|---|---:|---:|---:|---|");
    let out = tmp.path().join("package");
    for name in ["inspect", "pack", "viewer", "viewer-pbr"] {
        let line = steps::run_step(name, &[&path, &out]);
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().expect("a number"))
            .collect();
        let note = match name {
            "inspect" => format!("{:.1} MiB of factors in memory", mib(v[2])),
            "pack" => format!(
                "package {:.1} MiB = {:.3} x the file",
                mib(v[2]),
                v[2] / file_bytes
            ),
            "viewer" => format!("{:.1} MiB on the GPU, every light resident", mib(v[2])),
            _ => "the same without the file: the renderer's own baseline".into(),
        };
        println!(
            "| {name} | {:.2} | {:.0} | {:.2} | {note} |",
            v[0],
            v[1],
            v[1] / mib(file_bytes)
        );
    }
    // The object scene's frame time against the GGX shader's, interleaved.
    let material = FactorisedMaterial::new("ubo2014-shaped", Arc::new(open(&path)), 1.0);
    let mut renderer = Renderer::headless().expect("a GPU adapter");
    let timer = FrameTimer::new(&mut renderer, 1280, 720);
    println!();
    println!(
        "object scene at 1280x720, {}, fastest of 10 frames interleaved with GGX:",
        renderer.context().describe()
    );
    println!("| material | ms | x PBR |");
    println!("|---|---:|---:|");
    use btf_core::{AngularMode, SpatialFilter};
    for (label, mode, spatial, tap_threshold) in [
        ("nearest", AngularMode::Nearest, SpatialFilter::Nearest, 0.0),
        (
            "full interpolation, bilinear",
            AngularMode::Interpolated,
            SpatialFilter::Bilinear,
            0.0,
        ),
        (
            "full interpolation, bilinear, tap threshold 0.2",
            AngularMode::Interpolated,
            SpatialFilter::Bilinear,
            0.2,
        ),
    ] {
        let options = RenderOptions {
            sampling: btf_core::SampleOptions {
                view: mode,
                light: mode,
                spatial,
                ..Default::default()
            },
            tap_threshold,
            ..Default::default()
        };
        let (s, _) = scene(
            &DemoScene::Object,
            Material::Factorised(material.clone()),
            options,
        );
        let (reference, _) = scene(&DemoScene::Object, reference_pbr(), options);
        let (ms, pbr_ms) = timer
            .interleaved_ms(&mut renderer, &s, &reference, 10)
            .expect("frame");
        println!(
            "| UBO2014-shaped DFMF, {label} | {ms:.2} | {:.2} |",
            ms / pbr_ms
        );
    }
}
