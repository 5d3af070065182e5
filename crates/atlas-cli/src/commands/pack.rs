//! `pack`: a UTIA-style image directory, or a Bonn DFMF `.btf` file, into a package, streaming
//! one light slice at a time.

use super::print_json;
use crate::progress::Context;
use btf_core::dfmf::DfmfSource;
use btf_core::package::write_from_source;
use btf_core::utia_dir::{AzimuthOrientation, UtiaDir, UtiaReadOptions};
use btf_core::{Layout, SliceSource};
use clap::ValueEnum;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Which way the file names count azimuth, seen from above.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Orientation {
    /// Counter-clockwise (this project's convention).
    Ccw,
    /// Clockwise: a named azimuth φ is read as 360° − φ.
    Cw,
}

/// `pack` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Directory of images named tl{θ}_pl{φ}_tv{θ}_pv{φ}.png|.exr, flat or one folder per view;
    /// or a DFMF `.btf` file (decoded to linear float images).
    input: PathBuf,
    /// Output package directory.
    #[arg(long, short)]
    output: PathBuf,
    /// Azimuth orientation of the file names.
    #[arg(long, value_enum, default_value = "ccw")]
    orientation: Orientation,
    /// Largest difference in degrees between a named angle and a layout direction (raise it for
    /// captures that list shifted light angles where light and view meet).
    #[arg(long, default_value_t = 1.0)]
    tolerance_deg: f32,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
    /// Print a JSON report.
    #[arg(long)]
    json: bool,
}

/// Runs `pack`.
pub fn run(a: Args, ctx: &Context) -> anyhow::Result<ExitCode> {
    let options = UtiaReadOptions {
        orientation: match a.orientation {
            Orientation::Ccw => AzimuthOrientation::CounterClockwise,
            Orientation::Cw => AzimuthOrientation::Clockwise,
        },
        tolerance_deg: a.tolerance_deg,
    };
    let start = Instant::now();
    if a.input.is_file() && a.input.extension().is_some_and(|e| e == "btf") {
        return pack_dfmf(&a, ctx, start);
    }
    let dir = UtiaDir::open(&a.input, &options)?;
    let info = dir.info().clone();
    let lights = Layout::new(info.light_layout.clone())?.len() as u32;
    let views = Layout::new(info.view_layout.clone())?.len();
    for ignored in &dir.report().ignored {
        ctx.info(format!(
            "warning: ignored {} (name is not tl…_pl…_tv…_pv….png|exr)",
            ignored.display()
        ));
    }
    ctx.info(format!(
        "found {} images: light layout {} ({lights}), view layout {} ({views}), {}x{} {}",
        dir.report().images,
        info.light_layout,
        info.view_layout,
        info.image_width,
        info.image_height,
        info.encoding
    ));
    let bar = ctx.bar(lights as u64, "pack");
    let all: Vec<u32> = (0..lights).collect();
    let out = write_from_source(&dir, &all, &a.output, a.force, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    if a.json {
        print_json(&json!({
            "output": out,
            "images": dir.report().images,
            "ignored": dir.report().ignored,
            "light_layout": info.light_layout.to_string(), "lights": lights,
            "view_layout": info.view_layout.to_string(), "views": views,
            "image_width": info.image_width, "image_height": info.image_height,
            "encoding": info.encoding, "seconds": seconds,
        }));
    } else {
        ctx.info(format!("wrote {} in {seconds:.1} s", out.display()));
    }
    Ok(ExitCode::SUCCESS)
}

/// `pack` of a DFMF file: its measured directions become the layouts.
fn pack_dfmf(a: &Args, ctx: &Context, start: Instant) -> anyhow::Result<ExitCode> {
    let source = DfmfSource::open(&a.input)?;
    let info = source.info().clone();
    let (lights, views) = (source.dfmf().lights.len(), source.dfmf().views.len());
    ctx.info(format!(
        "DFMF: {lights} lights x {views} views, {}x{}, colour model {:?}, {:?} factors",
        info.image_width,
        info.image_height,
        source.dfmf().color_model,
        source.dfmf().scalar
    ));
    let bar = ctx.bar(lights as u64, "pack");
    let all: Vec<u32> = (0..lights as u32).collect();
    let out = write_from_source(&source, &all, &a.output, a.force, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    if a.json {
        print_json(&json!({
            "output": out, "lights": lights, "views": views,
            "image_width": info.image_width, "image_height": info.image_height,
            "encoding": info.encoding, "seconds": seconds,
        }));
    } else {
        ctx.info(format!("wrote {} in {seconds:.1} s", out.display()));
    }
    Ok(ExitCode::SUCCESS)
}
