//! `synth`: capture a synthetic material into a package, streaming slice by slice (at most a few
//! slices are in memory at once, whatever the layout).

use super::print_json;
use crate::args::{self, Lights};
use crate::progress::Context;
use btf_core::package::write_from_source;
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::{Encoding, LayoutSpec, SliceSource};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// `synth` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// fabric, grass, test or leather.
    #[arg(long, short)]
    material: MaterialKind,
    /// Light layout: utia, ubo151 or uniform:AxP:MAX. Default: the material's own
    /// (uniform:16x8:55 for grass, utia otherwise).
    #[arg(long)]
    layout: Option<LayoutSpec>,
    /// View layout, when it differs from the light layout.
    #[arg(long)]
    view_layout: Option<LayoutSpec>,
    /// Image size in pixels (square).
    #[arg(long, default_value_t = 128)]
    size: u32,
    /// Light slices to capture: all, or indices such as 0,5,9.
    #[arg(long, default_value = "all", value_parser = args::lights)]
    lights: Lights,
    /// Texel encoding: srgb8 (PNG), linear_f16 or linear_f32 (OpenEXR).
    #[arg(long, default_value = "srgb8")]
    encoding: Encoding,
    /// Seed of the procedural sample.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output package directory.
    #[arg(long, short)]
    output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
}

/// Runs `synth`.
pub fn run(a: Args, ctx: &Context) -> anyhow::Result<ExitCode> {
    let light_spec = a.layout.unwrap_or(a.material.default_layout());
    let view_spec = a.view_layout.unwrap_or(light_spec.clone());
    let source = SynthSource::new(
        a.material, a.seed, light_spec, view_spec, a.size, a.encoding,
    )
    .map_err(|e| anyhow::anyhow!("--size {} / --layout: {e}", a.size))?;
    let light_count = btf_core::Layout::new(source.info().light_layout.clone())?.len();
    let view_count = btf_core::Layout::new(source.info().view_layout.clone())?.len();
    let lights = a.lights.resolve(light_count)?;
    let start = Instant::now();
    let bar = ctx.bar(lights.len() as u64, "synth");
    let out = write_from_source(&source, &lights, &a.output, a.force, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    if a.json {
        print_json(&json!({
            "output": out, "material": a.material.to_string(),
            "light_layout": source.info().light_layout.to_string(),
            "view_layout": source.info().view_layout.to_string(),
            "lights": lights.len(), "views": view_count, "size": a.size, "seconds": seconds,
        }));
    } else {
        ctx.info(format!(
            "wrote {} ({} of {light_count} light slices x {view_count} views, {}x{} {}) in {seconds:.1} s",
            out.display(), lights.len(), a.size, a.size, a.encoding
        ));
    }
    Ok(ExitCode::SUCCESS)
}
