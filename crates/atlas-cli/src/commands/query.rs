//! `sample` (the reference sampler on a package) and `truth` (the generator's exact value), so the
//! two can be compared point by point.

use super::{print_json, weights_json};
use crate::args;
use anyhow::Context as _;
use btf_core::sampler::{AngularMode, HorizonPolicy, SpatialFilter, sample_weights};
use btf_core::synth::{Generator, MaterialKind};
use btf_core::{Btf, Layout, LayoutSpec, SampleOptions, Spherical};
use glam::Vec2;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;

/// `sample` arguments.
#[derive(clap::Args, Debug)]
pub struct SampleArgs {
    /// The material: a package directory (images or factors), a Bonn `.btf` file or `.zip`
    /// archive, or a folder of UTIA-style images.
    package: PathBuf,
    /// Light direction, POLAR,AZIMUTH in degrees (tangent frame).
    #[arg(long, value_parser = args::direction, allow_hyphen_values = true)]
    light: Spherical,
    /// View direction, POLAR,AZIMUTH in degrees (tangent frame).
    #[arg(long, value_parser = args::direction, allow_hyphen_values = true)]
    view: Spherical,
    /// Texture coordinate U,V (origin bottom-left, wraps).
    #[arg(long, value_parser = args::uv, allow_hyphen_values = true)]
    uv: Vec2,
    /// View axis: nearest or interpolated.
    #[arg(long, default_value = "interpolated")]
    view_interp: AngularMode,
    /// Light axis: nearest or interpolated.
    #[arg(long, default_value = "interpolated")]
    light_interp: AngularMode,
    /// Inside an image: nearest or bilinear.
    #[arg(long, default_value = "bilinear")]
    spatial: SpatialFilter,
    /// Lights past the last ring: clamp or fade.
    #[arg(long, default_value = "fade")]
    light_horizon: HorizonPolicy,
    /// Views past the last ring: clamp or fade.
    #[arg(long, default_value = "clamp")]
    view_horizon: HorizonPolicy,
    /// Print JSON: {"rgb": [r, g, b], "light_weights": [...], "view_weights": [...]}.
    #[arg(long)]
    json: bool,
}

/// Samples a material: images loading only the light slices the query needs, factors directly.
pub fn sample(a: SampleArgs) -> anyhow::Result<ExitCode> {
    let material = super::open(&a.package)?;
    let options = SampleOptions {
        view: a.view_interp,
        light: a.light_interp,
        spatial: a.spatial,
        view_horizon: a.view_horizon,
        light_horizon: a.light_horizon,
    };
    let (light, view) = (a.light.to_dir(), a.view.to_dir());
    let mut btf = Btf::new(material.info().clone())?;
    let weights = sample_weights(&btf, light, view, &options);
    let rgb = match material.factorised() {
        Some(f) => f.sample(a.uv, light, view, &options),
        None => {
            let needed: Vec<u32> = weights.light.iter().map(|(l, _)| l).collect();
            btf.load_lights(material.source(), &needed)?;
            btf_core::sample(&btf, a.uv, light, view, &options)?
        }
    };
    if a.json {
        print_json(&json!({
            "rgb": rgb,
            "light_weights": weights_json(btf.light_layout(), &weights.light),
            "view_weights": weights_json(btf.view_layout(), &weights.view),
            "horizon_scale": weights.scale,
        }));
    } else {
        println!("{} {} {}", rgb[0], rgb[1], rgb[2]);
    }
    Ok(ExitCode::SUCCESS)
}

/// `truth` arguments.
#[derive(clap::Args, Debug)]
pub struct TruthArgs {
    /// fabric, grass, test or leather.
    #[arg(long, short)]
    material: MaterialKind,
    /// Light direction, POLAR,AZIMUTH in degrees.
    #[arg(long, value_parser = args::direction, allow_hyphen_values = true)]
    light: Spherical,
    /// View direction, POLAR,AZIMUTH in degrees.
    #[arg(long, value_parser = args::direction, allow_hyphen_values = true)]
    view: Spherical,
    /// Texture coordinate U,V of the pixel footprint's centre.
    #[arg(long, value_parser = args::uv, allow_hyphen_values = true)]
    uv: Vec2,
    /// Image size whose pixel footprint is averaged (as `synth --size`).
    #[arg(long, default_value_t = 128)]
    size: u32,
    /// Seed (as `synth --seed`).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Layout whose indices the test material prints (as `synth --layout`).
    #[arg(long)]
    layout: Option<LayoutSpec>,
    /// Print JSON: {"rgb": [r, g, b]}.
    #[arg(long)]
    json: bool,
}

/// Evaluates the generator at one point.
pub fn truth(a: TruthArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        (1..=btf_core::material::MAX_IMAGE_SIZE).contains(&a.size),
        "--size must be in 1..={}",
        btf_core::material::MAX_IMAGE_SIZE
    );
    let spec = a.layout.unwrap_or(a.material.default_layout());
    let layout = Layout::shared(&spec).context("--layout")?;
    let generator = Generator::new(a.material, a.seed).with_label_layouts(layout.clone(), layout);
    let rgb = generator.pixel(a.light.to_dir(), a.view.to_dir(), a.uv, a.size);
    if a.json {
        print_json(&json!({ "rgb": rgb }));
    } else {
        println!("{} {} {}", rgb[0], rgb[1], rgb[2]);
    }
    Ok(ExitCode::SUCCESS)
}
