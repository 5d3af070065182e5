//! `pack`: a material of any kind into a package: a UTIA-style image directory or a Bonn
//! UBO2003 / ATRIUM zip archive into an image package (one light slice at a time), a Bonn DFMF `.btf` file into a factorised package that
//! keeps the file's factors, or, with `--decode`, any factors into images.

use super::print_json;
use crate::progress::Context;
use btf_core::factor::FactorisedBtf;
use btf_core::package::write_from_source;
use btf_core::utia_dir::{AzimuthOrientation, UtiaReadOptions};
use btf_core::{AnyMaterial, BtfError, Layout, LightSlice, MaterialInfo, SliceSource};
use clap::ValueEnum;
use serde_json::json;
use std::path::Path;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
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
    /// The material: a directory of images named tl{θ}_pl{φ}_tv{θ}_pv{φ}.png|.exr (flat or one
    /// folder per view), a Bonn UBO2003 / ATRIUM `.zip` archive of images named
    /// `tl{θ} pl{φ} tv{θ} pv{φ}.jpg|.hdr` (or the folder it was unpacked to), a Bonn DFMF `.btf`
    /// file (kept as its factors unless --decode), or a package (images, or factors).
    input: PathBuf,
    /// Output package directory.
    #[arg(long, short)]
    output: PathBuf,
    /// Expand factors (a `.btf` file or a factorised package) to linear float images; negative
    /// reconstructions are clamped to zero and counted.
    #[arg(long)]
    decode: bool,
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

/// Bytes free for an unprivileged user on the file system that will hold `path` (`None` where
/// it cannot be told).
fn free_bytes(path: &Path) -> Option<u64> {
    let absolute = std::path::absolute(path).ok()?;
    let existing = absolute.ancestors().find(|p| p.exists())?;
    #[cfg(unix)]
    {
        let s = rustix::fs::statvfs(existing).ok()?;
        Some(s.f_bavail.saturating_mul(s.f_frsize))
    }
    #[cfg(not(unix))]
    {
        let _ = existing;
        None
    }
}

/// Decodes slices of factors, counting the texel channels clamped at zero.
struct Decoder<'a> {
    factors: &'a FactorisedBtf,
    clamped: AtomicU64,
}

impl SliceSource for Decoder<'_> {
    fn info(&self) -> &MaterialInfo {
        self.factors.info()
    }

    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError> {
        let (slice, clamped) = self.factors.decode_slice(light)?;
        self.clamped.fetch_add(clamped, Ordering::Relaxed);
        Ok(slice)
    }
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
    let material = btf_core::open_material(&a.input, &options)?;
    let info = material.info().clone();
    let lights = Layout::new(info.light_layout.clone())?.len() as u32;
    let views = Layout::new(info.view_layout.clone())?.len();
    if let AnyMaterial::Images(dir) = &material {
        for ignored in &dir.report().ignored {
            ctx.info(format!(
                "warning: ignored {} (name is not tl…_pl…_tv…_pv….png|exr or tl… pl… tv… pv….jpg|hdr)",
                ignored.display()
            ));
        }
        ctx.info(format!("found {} images", dir.report().images));
    }
    ctx.info(format!(
        "{}: light layout {} ({lights}), view layout {} ({views}), {}x{} {}",
        material.kind(),
        info.light_layout,
        info.view_layout,
        info.image_width,
        info.image_height,
        info.encoding
    ));
    if let Some(f) = material.factorised().filter(|_| !a.decode) {
        ctx.info(format!("keeping the factors: {}", f.terms()));
        let out = f.write(&a.output, a.force)?;
        let seconds = start.elapsed().as_secs_f64();
        let written = f.compressed_bytes() as u64;
        if a.json {
            print_json(&json!({
                "output": out, "kind": "factorised", "terms": f.terms().to_string(),
                "lights": lights, "views": views,
                "image_width": info.image_width, "image_height": info.image_height,
                "bytes_written": written, "seconds": seconds,
                "peak_memory_mib": super::compress::peak_memory_mib(),
            }));
        } else {
            ctx.info(format!(
                "wrote {} ({:.2} MiB of factors, every light) in {seconds:.1} s",
                out.display(),
                written as f64 / (1 << 20) as f64
            ));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let available = material.available_lights();
    let btf = btf_core::Btf::new(info.clone())?;
    let mib = |b: u64| b as f64 / (1 << 20) as f64;
    // Lossless EXR and PNG compress, so the uncompressed size bounds what is written.
    let estimate = btf.bytes_per_slice() as u64 * available.len() as u64;
    let free = free_bytes(&a.output);
    match free {
        Some(free) if estimate > free => anyhow::bail!(
            "{}: the images would take up to {:.1} MiB ({} slices of {:.1} MiB, uncompressed), only {:.1} MiB are free there",
            a.output.display(),
            mib(estimate),
            available.len(),
            mib(btf.bytes_per_slice() as u64),
            mib(free)
        ),
        Some(free) => ctx.info(format!(
            "writing up to {:.1} MiB of images ({:.1} MiB free)",
            mib(estimate),
            mib(free)
        )),
        None => ctx.info(format!("writing up to {:.1} MiB of images", mib(estimate))),
    }
    let decoder = material.factorised().map(|factors| Decoder {
        factors,
        clamped: AtomicU64::new(0),
    });
    let source: &(dyn SliceSource + Sync) = match &decoder {
        Some(d) => d,
        None => material.source(),
    };
    let bar = ctx.bar(available.len() as u64, "pack");
    let out = write_from_source(source, &available, &a.output, a.force, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    let clamped = decoder.map(|d| d.clamped.into_inner());
    let images = match &material {
        AnyMaterial::Images(dir) => Some(dir.report().images),
        _ => None,
    };
    if a.json {
        print_json(&json!({
            "output": out, "kind": "images",
            "images": images,
            "ignored": match &material { AnyMaterial::Images(dir) => json!(dir.report().ignored), _ => json!([]) },
            "light_layout": info.light_layout.to_string(), "lights": lights,
            "view_layout": info.view_layout.to_string(), "views": views,
            "image_width": info.image_width, "image_height": info.image_height,
            "encoding": info.encoding, "seconds": seconds,
            "estimated_bytes": estimate, "clamped_values": clamped,
        }));
    } else {
        if let Some(n) = clamped {
            ctx.info(format!(
                "{n} texel channels reconstructed below zero were clamped to zero"
            ));
        }
        ctx.info(format!("wrote {} in {seconds:.1} s", out.display()));
    }
    Ok(ExitCode::SUCCESS)
}
