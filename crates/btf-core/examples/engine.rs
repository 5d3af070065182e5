//! What an engine does with btf-core alone, with no default features
//! (`btf-core = { version = "0.1", default-features = false }`):
//!
//! 1. open a material package;
//! 2. choose the light slices its scene needs (a plane under one directional light);
//! 3. get the layout of the GPU texture those slices go into (one array layer per slice, the
//!    views as atlas cells with gutters, a mip chain), and the packed bytes of its level 0;
//! 4. sample the material on the CPU, as the GPU will.
//!
//! Run: `cargo run -p btf-core --no-default-features --example engine -- PACKAGE`, on a
//! package made with e.g. `atlas-cli synth --material fabric --size 32 -o fabric32`.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "an example shows the calls; a failure should stop it"
)]

use btf_core::angular_map::available_weights;
use btf_core::angular_map::{LookupMaps, MapSpec};
use btf_core::atlas::SliceAtlas;
use btf_core::frame::TangentFrame;
use btf_core::light::Emitter;
use btf_core::package::Package;
use btf_core::residency::{SurfaceSample, required_lights};
use btf_core::sampler::{AngularMode, blend, fetch};
use btf_core::{Btf, Dir, SampleOptions, Spherical};
use glam::{Vec2, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!(
            "usage: engine PACKAGE (e.g. made by `atlas-cli synth -m fabric --size 32 -o p`)"
        );
        std::process::exit(2);
    };
    // 1. The package: its description now, its slices on demand.
    let package = Package::open(&path)?;
    let info = package.manifest().info.clone();
    let mut btf = Btf::new(info.clone())?;
    println!(
        "{}: {} lights x {} views of {}x{} {}",
        info.name,
        btf.light_layout().len(),
        btf.view_layout().len(),
        info.image_width,
        info.image_height,
        info.encoding
    );

    // 2. The scene: a floor (normal +z, tangent +x) under a light from 40° polar, 60° azimuth.
    // The lookup maps are what the GPU reads; residency reads the light axis's map too.
    let sampling = SampleOptions::default();
    let maps = LookupMaps::bake(btf.light_layout(), btf.view_layout(), MapSpec::default());
    let towards_light = Spherical::from_deg(40.0, 60.0).to_dir().vec();
    let floor = TangentFrame::from_normal_tangent(Vec3::Z, Vec3::X, 1.0);
    let samples: Vec<SurfaceSample> = (0..16)
        .map(|i| SurfaceSample {
            position: Vec3::new((i % 4) as f32, (i / 4) as f32, 0.0),
            frame: floor,
        })
        .collect();
    let needed = required_lights(
        &samples,
        &[Emitter::Directional {
            direction: -towards_light,
        }],
        maps.light.get(sampling.light),
        btf.light_layout().len(),
    );
    let lights: Vec<u32> = needed.iter().map(|&(l, _)| l).collect();
    let available = package.available_lights();
    let missing: Vec<u32> = lights
        .iter()
        .copied()
        .filter(|l| !available.contains(l))
        .collect();
    if !missing.is_empty() {
        return Err(format!("{path} lacks light slices {missing:?} that the scene needs").into());
    }
    btf.load_lights(&package, &lights)?;
    println!(
        "the scene needs light slices {lights:?}: {} of {} KiB",
        btf.resident_bytes() >> 10,
        btf.full_bytes() >> 10
    );

    // 3. The GPU texture: one layer per resident slice, each slice an atlas of view cells.
    let atlas = SliceAtlas::new(
        btf.view_layout().len() as u32,
        info.image_width,
        info.image_height,
    );
    println!(
        "texture array: {} layers of {}x{} texels, {} levels, gutter {} px, cells {}x{}",
        lights.len(),
        atlas.width(),
        atlas.height(),
        atlas.levels,
        atlas.gutter,
        atlas.grid.columns,
        atlas.grid.rows
    );
    if let Some(&first) = lights.first() {
        let level0 = atlas.rgba_level(btf.slice(first).expect("loaded above"), 0);
        println!(
            "layer 0 (light {first}), level 0: {} bytes of RGBA",
            level0.len()
        );
    }

    // 4. The CPU sample at one point, for a camera straight above: the weights the GPU uses
    // (maps, and stand-ins for slices not resident), then the blend of the images.
    let (light, view) = (Dir::new(towards_light), Dir::new(Vec3::Z));
    let weights = available_weights(&maps, btf.light_layout(), light, view, &sampling, |l| {
        btf.slice(l).is_some()
    });
    let uv = Vec2::new(0.25, 0.5);
    let rgb = blend(&weights, |l, v| {
        Some(fetch(btf.slice(l)?, v, uv, sampling.spatial))
    });
    let nearest = SampleOptions {
        view: AngularMode::Nearest,
        light: AngularMode::Nearest,
        ..sampling
    };
    let nearest_rgb = btf_core::sample(&btf, uv, light, view, &nearest)?;
    println!("linear RGB at uv {uv}: {rgb:?} (interpolated), {nearest_rgb:?} (nearest)");
    Ok(())
}
