//! `unpack`: a material of any kind out as one UTIA-style image per (light, view), or as a Bonn
//! UBO2003 / ATRIUM zip archive (JPEG for 8-bit data, ATRIUM's RGBE for linear), written
//! atomically (factors are decoded, negative reconstructions clamped to zero).

use crate::progress::Context;
use anyhow::bail;
use btf_core::atomic::AtomicDir;
use btf_core::bonn_archive::{ImageFormat, write_bonn_archive};
use btf_core::codec::{encode_image, file_extension};
use btf_core::utia_dir::utia_file_stem;
use btf_core::{BtfError, Layout};
use rayon::prelude::*;
use std::collections::HashSet;
use std::path::PathBuf;
use std::process::ExitCode;

/// `unpack` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The material: a package directory (images or factors), a Bonn `.btf` file or a folder of
    /// UTIA-style images.
    package: PathBuf,
    /// Output directory for the images, or a `.zip` archive laid out as Bonn's UBO2003 (JPEG,
    /// for 8-bit materials) and ATRIUM HDR (Radiance RGBE, for linear ones) archives are.
    #[arg(long, short)]
    output: PathBuf,
    /// JPEG quality of a `.zip` output's images (1 to 100).
    #[arg(long, default_value_t = 95, value_parser = clap::value_parser!(u8).range(1..=100))]
    quality: u8,
    /// One sub-folder per view (tv000_pv000/...), as some UTIA downloads are laid out.
    #[arg(long)]
    per_view_folders: bool,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
}

/// Runs `unpack`.
pub fn run(a: Args, ctx: &Context) -> anyhow::Result<ExitCode> {
    let material = super::open(&a.package)?;
    let package = material.source();
    let info = package.info().clone();
    let light_layout = Layout::new(info.light_layout.clone())?;
    let view_layout = Layout::new(info.view_layout.clone())?;
    let ext = file_extension(info.encoding);
    let lights = material.available_lights();
    // Names carry whole degrees: make sure no two images would share one.
    let name = |l: u32, v: u32| {
        utia_file_stem(
            light_layout.directions()[l as usize],
            view_layout.directions()[v as usize],
        )
    };
    let mut seen = HashSet::new();
    for &l in &lights {
        for v in 0..view_layout.len() as u32 {
            if !seen.insert(name(l, v)) {
                bail!(
                    "{}: two images would be named {} (directions closer than the names' whole degrees)",
                    a.package.display(),
                    name(l, v)
                );
            }
        }
    }
    if btf_core::utia_dir::is_zip(&a.output) {
        return archive(&a, ctx, package, lights.len());
    }
    let out = AtomicDir::create(&a.output, a.force)?;
    let bar = ctx.bar(lights.len() as u64, "unpack");
    lights.par_iter().try_for_each(|&l| {
        let slice = package.load_slice(l)?;
        for v in 0..view_layout.len() as u32 {
            let stem = name(l, v);
            let dir = if a.per_view_folders {
                out.path().join(&stem[12..])
            } else {
                out.path().to_path_buf()
            };
            std::fs::create_dir_all(&dir).map_err(|e| BtfError::io(&dir, e))?;
            let path = dir.join(format!("{stem}.{ext}"));
            let bytes = encode_image(&path, &slice.view_image(v))?;
            std::fs::write(&path, bytes).map_err(|e| BtfError::io(&path, e))?;
        }
        bar.inc(1);
        Ok::<_, BtfError>(())
    })?;
    bar.finish_and_clear();
    let done = out.commit()?;
    ctx.info(format!(
        "wrote {} images to {}",
        lights.len() * view_layout.len(),
        done.display()
    ));
    Ok(ExitCode::SUCCESS)
}

/// `unpack -o X.zip`: every light slice into a Bonn-style archive.
fn archive(
    a: &Args,
    ctx: &Context,
    package: &(dyn btf_core::SliceSource + Send + Sync),
    available: usize,
) -> anyhow::Result<ExitCode> {
    let info = package.info();
    let lights = info.light_layout.direction_count()?;
    if available < lights {
        bail!(
            "{}: {available} of {lights} lights have data; an archive holds every light",
            a.package.display()
        );
    }
    if a.output.exists() && !a.force {
        return Err(BtfError::bad(&a.output, btf_core::Problem::OutputExists).into());
    }
    let format = if info.encoding == btf_core::Encoding::Srgb8 {
        ImageFormat::Jpeg { quality: a.quality }
    } else {
        ImageFormat::AtriumHdr
    };
    let start = std::time::Instant::now();
    let spinner = ctx.spinner("unpack");
    let images = write_bonn_archive(&a.output, package, format)?;
    spinner.finish_and_clear();
    ctx.info(format!(
        "wrote {} ({images} images, {format:?}) in {:.1} s",
        a.output.display(),
        start.elapsed().as_secs_f64()
    ));
    Ok(ExitCode::SUCCESS)
}
