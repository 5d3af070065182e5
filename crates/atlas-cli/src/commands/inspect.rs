//! `inspect` (describe a package) and `validate` (read every slice, report every problem).

use super::print_json;
use crate::progress::Context;
use btf_core::package::Package;
use btf_core::{Btf, SliceSource};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;

/// `inspect` arguments.
#[derive(clap::Args, Debug)]
pub struct InspectArgs {
    /// The package directory.
    package: PathBuf,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `inspect` (reads `material.json` only).
pub fn inspect(a: InspectArgs) -> anyhow::Result<ExitCode> {
    let package = Package::open(&a.package)?;
    let m = package.manifest();
    let btf = Btf::new(m.info.clone())?;
    let (lights, views) = (btf.light_layout().len(), btf.view_layout().len());
    let present = package.available_lights().len();
    let range = m.value_range.map(|r| (r.min, r.max));
    if a.json {
        print_json(&json!({
            "name": m.info.name,
            "format_version": m.format_version,
            "light_layout": m.info.light_layout.to_string(), "lights": lights, "lights_present": present,
            "view_layout": m.info.view_layout.to_string(), "views": views,
            "image_width": m.info.image_width, "image_height": m.info.image_height,
            "encoding": m.info.encoding,
            "atlas": {"columns": m.atlas.columns, "rows": m.atlas.rows},
            "bytes_on_disk": package.bytes_on_disk(),
            "bytes_per_slice_resident": btf.bytes_per_slice(),
            "bytes_full_resident": btf.full_bytes(),
            "value_range": range.map(|(lo, hi)| json!({"min": lo, "max": hi})),
        }));
    } else {
        let mib = |b: f64| b / (1024.0 * 1024.0);
        println!("name            {}", m.info.name);
        println!("format          version {}", m.format_version);
        println!(
            "light layout    {} ({lights} directions, {present} slices present)",
            m.info.light_layout
        );
        println!(
            "view layout     {} ({views} directions)",
            m.info.view_layout
        );
        println!(
            "images          {}x{} {}",
            m.info.image_width, m.info.image_height, m.info.encoding
        );
        println!(
            "atlas           {} x {} cells",
            m.atlas.columns, m.atlas.rows
        );
        println!(
            "on disk         {:.2} MiB",
            mib(package.bytes_on_disk() as f64)
        );
        println!(
            "resident        {:.2} MiB per light slice, {:.2} MiB for all {lights}",
            mib(btf.bytes_per_slice() as f64),
            mib(btf.full_bytes() as f64)
        );
        match range {
            Some((lo, hi)) => println!("value range     {lo} .. {hi} (linear)"),
            None => println!("value range     (no slices)"),
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `validate` arguments.
#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    /// The package directory.
    package: PathBuf,
    /// Print JSON: {"valid": bool, "problems": [...]}.
    #[arg(long)]
    json: bool,
}

/// Runs `validate`: exit code 0 when every check passes, 1 otherwise.
pub fn validate(a: ValidateArgs, ctx: &Context) -> anyhow::Result<ExitCode> {
    let mut problems = Vec::new();
    let mut checked = 0;
    match Package::open(&a.package) {
        Err(e) => problems.push(e.to_string()),
        Ok(package) => {
            let lights = package.available_lights();
            let bar = ctx.bar(lights.len() as u64, "validate");
            for l in lights {
                if let Err(e) = package.load_slice(l) {
                    problems.push(e.to_string());
                }
                checked += 1;
                bar.inc(1);
            }
            bar.finish_and_clear();
        }
    }
    if a.json {
        print_json(
            &json!({"valid": problems.is_empty(), "slices_checked": checked, "problems": problems}),
        );
    } else if problems.is_empty() {
        println!("{}: valid ({checked} slices checked)", a.package.display());
    } else {
        for p in &problems {
            println!("{p}");
        }
        println!("{}: {} problem(s)", a.package.display(), problems.len());
    }
    Ok(if problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
