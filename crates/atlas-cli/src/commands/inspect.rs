//! `inspect` (describe a material of any kind) and `validate` (read every part of it, report
//! every problem).

use super::{open, print_json};
use crate::progress::Context;
use btf_core::factor::{FactorisedBtf, Terms};
use btf_core::gpu::FactorLayout;
use btf_core::{AnyMaterial, Btf};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::ExitCode;

/// `inspect` arguments.
#[derive(clap::Args, Debug)]
pub struct InspectArgs {
    /// The material: a package directory (images or factors), a Bonn `.btf` file or `.zip`
    /// archive, or a folder of UTIA-style images.
    package: PathBuf,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Size of the files under `path` (a file, or a directory's files one level down).
fn bytes_on_disk(path: &std::path::Path) -> u64 {
    let size = |p: &std::path::Path| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
    if path.is_file() {
        return size(path);
    }
    std::fs::read_dir(path)
        .map(|entries| {
            entries
                .flatten()
                .map(|e| {
                    let p = e.path();
                    if p.is_dir() {
                        bytes_on_disk(&p)
                    } else {
                        size(&p)
                    }
                })
                .sum()
        })
        .unwrap_or(0)
}

/// The terms of factorised material, as JSON.
fn terms_json(f: &FactorisedBtf) -> Value {
    match f.terms() {
        Terms::Shared {
            rank,
            space,
            clusters,
            ..
        } => {
            json!({"form": "shared", "rank": rank, "space": space, "clusters": clusters})
        }
        Terms::PerChannel {
            color_model,
            channels,
        } => json!({
            "form": "per_channel", "color_model": color_model,
            "ranks": channels.each_ref().map(|c| c.rank),
        }),
        Terms::Quantised(q) => json!({
            "form": "quantised", "rank": q.rank(), "space": q.space(), "clusters": q.clusters(),
            "cluster_ranks": q.cluster_ranks(), "map_format": q.map_format(),
            "basis": q.basis(),
        }),
    }
}

/// Values a factorised material stores (what `validate` checked when it opened it).
fn factor_values(f: &FactorisedBtf) -> usize {
    match f.terms() {
        Terms::Quantised(q) => q.coefficients().len() + q.map_bytes().len(),
        _ => f.compressed_bytes() / 2,
    }
}

/// Runs `inspect` (reads the description; factorised kinds read their factors).
pub fn inspect(a: InspectArgs) -> anyhow::Result<ExitCode> {
    let material = open(&a.package)?;
    let info = material.info().clone();
    let btf = Btf::new(info.clone())?;
    let (lights, views) = (btf.light_layout().len(), btf.view_layout().len());
    let present = material.available_lights().len();
    let on_disk = bytes_on_disk(&a.package);
    let (range, atlas, format_version, block_format) = match &material {
        AnyMaterial::Package(p) => {
            let m = p.manifest();
            (
                m.value_range.map(|r| (r.min, r.max)),
                Some((m.atlas.columns, m.atlas.rows)),
                Some(m.format_version),
                m.block_format,
            )
        }
        _ => (None, None, None, None),
    };
    let factors = material.factorised();
    let image_format = match &material {
        AnyMaterial::Images(d) => Some(d.image_format()),
        _ => None,
    };
    if a.json {
        print_json(&json!({
            "name": info.name,
            "kind": material.kind(),
            "format_version": format_version,
            "block_format": block_format,
            "light_layout": info.light_layout.to_string(), "lights": lights, "lights_present": present,
            "view_layout": info.view_layout.to_string(), "views": views,
            "image_width": info.image_width, "image_height": info.image_height,
            "encoding": info.encoding, "image_format": image_format,
            "atlas": atlas.map(|(columns, rows)| json!({"columns": columns, "rows": rows})),
            "terms": factors.map(terms_json),
            "bytes_on_disk": on_disk,
            "bytes_per_slice_resident": factors.is_none().then(|| btf.bytes_per_slice()),
            "bytes_full_resident": factors.map_or(btf.full_bytes(), FactorisedBtf::compressed_bytes),
            "gpu_bytes": factors.map(|f| FactorLayout::of(f).gpu_bytes(f)),
            "bytes_decoded_8bit": btf.light_layout().len() * btf.bytes_per_slice() / info.encoding.bytes_per_channel(),
            "value_range": range.map(|(lo, hi)| json!({"min": lo, "max": hi})),
        }));
        return Ok(ExitCode::SUCCESS);
    }
    let mib = |b: f64| b / (1024.0 * 1024.0);
    println!("name            {}", info.name);
    println!("kind            {}", material.kind());
    if let Some(v) = format_version {
        let blocks = block_format.map(|f| format!(", slices stored as {f} GPU layers"));
        println!("format          version {v}{}", blocks.unwrap_or_default());
    }
    println!(
        "light layout    {} ({lights} directions, {present} with data)",
        info.light_layout
    );
    println!("view layout     {} ({views} directions)", info.view_layout);
    println!(
        "images          {}x{} {}{}",
        info.image_width,
        info.image_height,
        info.encoding,
        image_format
            .map(|f| format!(" ({f} files)"))
            .unwrap_or_default()
    );
    if let Some((columns, rows)) = atlas {
        println!("atlas           {columns} x {rows} cells");
    }
    println!("on disk         {:.2} MiB", mib(on_disk as f64));
    match factors {
        Some(f) => {
            println!("terms           {}", f.terms());
            println!(
                "resident        {:.2} MiB of factors, every light ({:.1}:1 against {:.2} MiB of 8-bit images)",
                mib(f.compressed_bytes() as f64),
                f.compression_ratio(),
                mib(f.raw_8bit_bytes() as f64)
            );
            println!(
                "on the GPU      {:.2} MiB (the factors' textures, without the lookup maps)",
                mib(FactorLayout::of(f).gpu_bytes(f) as f64)
            );
        }
        None => println!(
            "resident        {:.2} MiB per light slice, {:.2} MiB for all {lights}",
            mib(btf.bytes_per_slice() as f64),
            mib(btf.full_bytes() as f64)
        ),
    }
    if let AnyMaterial::Package(_) = material {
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
    /// The material: a package directory (images or factors), a Bonn `.btf` file or `.zip`
    /// archive, or a folder of UTIA-style images.
    package: PathBuf,
    /// Print JSON: {"valid": bool, "problems": [...]}.
    #[arg(long)]
    json: bool,
}

/// Runs `validate`: exit code 0 when every check passes, 1 otherwise. Images are read slice by
/// slice; factors are checked whole when they are opened (sizes, checksums, finite values).
pub fn validate(a: ValidateArgs, ctx: &Context) -> anyhow::Result<ExitCode> {
    let mut problems = Vec::new();
    let (mut slices, mut factor_values) = (0, 0);
    match open(&a.package) {
        Err(e) => problems.push(e.to_string()),
        Ok(material) => match material.factorised() {
            Some(f) => factor_values = self::factor_values(f),
            None => {
                let lights = material.available_lights();
                let bar = ctx.bar(lights.len() as u64, "validate");
                for l in lights {
                    if let Err(e) = material.source().load_slice(l) {
                        problems.push(e.to_string());
                    }
                    slices += 1;
                    bar.inc(1);
                }
                bar.finish_and_clear();
            }
        },
    }
    if a.json {
        print_json(&json!({
            "valid": problems.is_empty(), "slices_checked": slices,
            "factor_values_checked": factor_values, "problems": problems,
        }));
    } else if problems.is_empty() {
        let checked = if factor_values > 0 {
            format!("{factor_values} factor values checked")
        } else {
            format!("{slices} slices checked")
        };
        println!("{}: valid ({checked})", a.package.display());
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
