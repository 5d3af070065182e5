//! `compress`: factorise a material (every light) to `--rank` terms, streaming its slices,
//! quantise clustered factors (`--method quantised`, or `--method auto` to a target ratio or
//! ΔE2000), or block-compress its slices into a package of GPU layers (`--method
//! bc1|bc7|bc6h`); report the compression ratio, the GPU bytes, the PSNR against the input,
//! throughput and peak memory.

use super::print_json;
use crate::progress::Context;
use btf_core::SliceSource;
use btf_core::bc::BlockFormat;
use btf_core::factor::{
    ColorBasis, CompressOptions, FactorSpace, MapFormat, QuantiseOptions, Target, compress,
    delta_e_against, psnr_against, quantise, quantise_for,
};
use btf_core::gpu::FactorLayout;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// How `compress` encodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The factorisation (randomised SVD).
    Svd,
    /// Clustered factorisation (local PCA): texels clustered by reflectance, `--rank` terms
    /// each.
    Lpca,
    /// Local PCA quantised to 8 bits as the GPU reads it (format version 5).
    Quantised,
    /// Quantised, the clusters, rank and maps chosen for `--target-ratio` or
    /// `--target-delta-e`.
    Auto,
    /// Block compression of every slice, as the GPU holds it.
    Block(BlockFormat),
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Method, String> {
        if s.eq_ignore_ascii_case("svd") {
            return Ok(Method::Svd);
        }
        if s.eq_ignore_ascii_case("lpca") {
            return Ok(Method::Lpca);
        }
        if s.eq_ignore_ascii_case("quantised") {
            return Ok(Method::Quantised);
        }
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Method::Auto);
        }
        s.parse().map(Method::Block).map_err(|_| {
            format!("'{s}' is not a method (svd, lpca, quantised, auto, bc1, bc7, bc6h)")
        })
    }
}

/// `compress` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The material (every light must have data): a package directory (images or factors, which
    /// are decoded and factorised again), a Bonn `.btf` file or `.zip` archive, or a folder of
    /// UTIA-style images.
    input: PathBuf,
    /// svd (factorise), lpca (factorise clusters of texels, each its own basis), quantised
    /// (lpca in 8 bits: a package of format version 5), auto (quantised, its clusters, rank and
    /// maps chosen for --target-ratio or --target-delta-e), or bc1 / bc7 (8-bit materials) /
    /// bc6h (HDR): a block-compressed package (format version 2) of the GPU's layers, which the
    /// renderer uploads as they are.
    #[arg(long, default_value = "svd")]
    method: Method,
    /// auto: the least compression ratio against raw 8-bit RGB (the error is then the least
    /// the encoder finds).
    #[arg(long, conflicts_with = "target_delta_e")]
    target_ratio: Option<f64>,
    /// auto: the largest mean ΔE2000 against the input (in the fewest bytes found).
    #[arg(long)]
    target_delta_e: Option<f64>,
    /// quantised: how the spatial maps are stored, unorm8 (a byte per value) or bc5 (half a
    /// byte; sRGB factors, images in whole 4 x 4 blocks).
    #[arg(long, default_value = "unorm8")]
    maps: MapFormat,
    /// quantised and auto: the colour axes factorised, ycc (luma and weighted chroma) or rgb.
    #[arg(long, default_value = "ycc")]
    basis: ColorBasis,
    /// quantised: a rank per cluster, this many terms in all, allocated four at a time to the
    /// clusters whose next terms take the most energy (at most --rank each; default: --rank
    /// each).
    #[arg(long)]
    terms: Option<u32>,
    /// Terms kept (spatial maps and angular coefficients per (light, view) pair; per cluster
    /// for lpca).
    #[arg(long, default_value_t = 16)]
    rank: u32,
    /// Clusters of texels (lpca), at most 256.
    #[arg(long, default_value_t = 16)]
    clusters: u32,
    /// Output: a factorised package directory, or a Bonn DFMF file when it ends in `.btf`; a
    /// block-compressed package for the bc methods.
    #[arg(long, short)]
    output: PathBuf,
    /// Value space of the factorisation (default: srgb for 8-bit input, linear for HDR; a
    /// `.btf` output is always linear).
    #[arg(long)]
    space: Option<FactorSpace>,
    /// Power iterations of the randomised SVD (each adds two passes over the slices).
    #[arg(long, default_value_t = 1)]
    power_iterations: u32,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
    /// Print a JSON report.
    #[arg(long)]
    json: bool,
}

/// MiB of raw 8-bit input encoded per second.
fn throughput_mib_per_s(raw_bytes: u64, seconds: f64) -> f64 {
    raw_bytes as f64 / (1 << 20) as f64 / seconds.max(1e-9)
}

/// Peak resident memory of this process, MiB (Linux; `None` elsewhere).
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Runs `compress`.
pub fn run(a: Args, ctx: &Context) -> anyhow::Result<ExitCode> {
    let dfmf = a.output.extension().is_some_and(|e| e == "btf");
    if a.output.exists() && !a.force {
        anyhow::bail!(
            "{}: already exists (pass --force to replace it)",
            a.output.display()
        );
    }
    let material = super::open(&a.input)?;
    let package = material.source();
    let lights = btf_core::Layout::new(package.info().light_layout.clone())?.len() as u32;
    let available = material.available_lights();
    if let Some(missing) = (0..lights).find(|l| !available.contains(l)) {
        anyhow::bail!(
            "{}: light {missing} has no slice; compress needs every light",
            a.input.display()
        );
    }
    if let Method::Block(format) = a.method {
        if dfmf {
            anyhow::bail!(
                "{}: a .btf output holds factors; {format} writes a package directory",
                a.output.display()
            );
        }
        return block_compress(&a, ctx, package, lights, format);
    }
    if dfmf && a.method != Method::Svd {
        anyhow::bail!(
            "{}: clustered and quantised factors have no DFMF form; write a package directory",
            a.output.display()
        );
    }
    if matches!(a.method, Method::Quantised | Method::Auto) {
        return quantised(&a, ctx, package, lights);
    }
    if a.target_ratio.is_some() || a.target_delta_e.is_some() {
        anyhow::bail!("--target-ratio and --target-delta-e take --method auto");
    }
    let options = CompressOptions {
        rank: a.rank,
        space: if dfmf {
            Some(FactorSpace::Linear)
        } else {
            a.space
        },
        power_iterations: a.power_iterations,
        clusters: if a.method == Method::Lpca {
            a.clusters
        } else {
            1
        },
        ..CompressOptions::default()
    };
    let start = Instant::now();
    let bar = ctx.bar(
        (options.svd_passes() as u64 + 1) * lights as u64,
        "compress",
    );
    let factorised = compress(package, &options, &|| bar.inc(1))?;
    let compress_seconds = start.elapsed().as_secs_f64();
    let psnr = psnr_against(package, &factorised, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let out = if dfmf {
        btf_core::dfmf::Dfmf::from_factorised(&factorised)?.write(&a.output, a.force)?;
        a.output.clone()
    } else {
        factorised.write(&a.output, a.force)?
    };
    let raw = factorised.raw_8bit_bytes();
    let gpu = FactorLayout::of(&factorised).gpu_bytes(&factorised);
    let report = json!({
        "output": out,
        "method": if options.clusters > 1 { "lpca" } else { "svd" },
        "rank": factorised.rank(),
        "clusters": factorised.clusters(),
        "terms": factorised.terms().to_string(),
        "raw_8bit_bytes": raw,
        "compressed_bytes": factorised.compressed_bytes(),
        "compression_ratio": factorised.compression_ratio(),
        "gpu_bytes": gpu,
        "gpu_bytes_fitted_moment_map": FactorLayout::moment_map_bytes(&factorised),
        "psnr_db": psnr,
        "compress_seconds": compress_seconds,
        "throughput_mib_per_s": throughput_mib_per_s(raw as u64, compress_seconds),
        "slice_passes": options.svd_passes(),
        "peak_memory_mib": peak_memory_mib(),
    });
    if a.json {
        print_json(&report);
    } else {
        ctx.info(format!(
            "wrote {}: rank {}, {:.1}:1 against raw 8-bit, PSNR {psnr:.2} dB, {compress_seconds:.1} s",
            out.display(),
            factorised.rank(),
            factorised.compression_ratio()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// `compress --method quantised|auto`: clustered factors quantised as the GPU reads them, as
/// asked or as chosen for the target, with the ΔE2000 against the input the choice is made by.
fn quantised(
    a: &Args,
    ctx: &Context,
    source: &(dyn SliceSource + Sync),
    lights: u32,
) -> anyhow::Result<ExitCode> {
    let base = QuantiseOptions {
        clusters: a.clusters,
        rank: a.rank,
        map_format: a.maps,
        basis: a.basis,
        space: a.space,
        power_iterations: a.power_iterations,
        terms: a.terms,
    };
    let start = Instant::now();
    let (factorised, tried) = if a.method == Method::Auto {
        let target = match (a.target_ratio, a.target_delta_e) {
            (Some(r), None) if r >= 1.0 && r.is_finite() => Target::Ratio(r),
            (None, Some(d)) if d > 0.0 && d.is_finite() => Target::DeltaE(d),
            (None, None) => anyhow::bail!("--method auto needs --target-ratio or --target-delta-e"),
            _ => anyhow::bail!("--target-ratio must be at least 1 and --target-delta-e above 0"),
        };
        let bar = ctx.spinner("compress auto");
        let choice = quantise_for(
            source,
            target,
            &base,
            &|c| {
                ctx.info(format!(
                    "tried {} clusters of rank {}, {} maps: {:.1}:1, ΔE2000 {:.3} against the input",
                    c.options.clusters,
                    c.options.rank,
                    c.options.map_format,
                    c.compression_ratio,
                    c.delta_e
                ))
            },
            &|| bar.inc(1),
        )?;
        bar.finish_and_clear();
        (choice.factors, Some(choice.tried))
    } else {
        let bar = ctx.bar(
            base.svd_passes() as u64 * lights as u64,
            "compress quantised",
        );
        let f = quantise(source, &base, &|| bar.inc(1))?;
        bar.finish_and_clear();
        (f, None)
    };
    let compress_seconds = start.elapsed().as_secs_f64();
    let delta_e = delta_e_against(source, &factorised)?;
    let psnr = psnr_against(source, &factorised, &|| {})?;
    let out = factorised.write(&a.output, a.force)?;
    let raw = factorised.raw_8bit_bytes();
    let gpu = FactorLayout::of(&factorised).gpu_bytes(&factorised);
    let btf_core::factor::Terms::Quantised(q) = factorised.terms() else {
        anyhow::bail!("the encoder made no quantised terms");
    };
    let report = json!({
        "output": out,
        "method": if tried.is_some() { "auto" } else { "quantised" },
        "terms": factorised.terms().to_string(),
        "clusters": q.clusters(),
        "rank": q.rank(),
        "cluster_ranks": q.cluster_ranks(),
        "map_format": q.map_format().to_string(),
        "basis": q.basis().to_string(),
        "raw_8bit_bytes": raw,
        "compressed_bytes": factorised.compressed_bytes(),
        "compression_ratio": factorised.compression_ratio(),
        "gpu_bytes": gpu,
        "psnr_db": psnr,
        "delta_e2000_vs_input": delta_e,
        "candidates": tried.as_ref().map(|t| t.iter().map(|c| json!({
            "clusters": c.options.clusters,
            "rank": c.options.rank,
            "map_format": c.options.map_format.to_string(),
            "compression_ratio": c.compression_ratio,
            "delta_e2000_vs_input": c.delta_e,
        })).collect::<Vec<_>>()),
        "compress_seconds": compress_seconds,
        "throughput_mib_per_s": throughput_mib_per_s(raw as u64, compress_seconds),
        "peak_memory_mib": peak_memory_mib(),
    });
    if a.json {
        print_json(&report);
    } else {
        ctx.info(format!(
            "wrote {}: {}, {:.1}:1 against raw 8-bit, ΔE2000 {delta_e:.3} against the input, PSNR {psnr:.2} dB, {compress_seconds:.1} s",
            out.display(),
            factorised.terms(),
            factorised.compression_ratio()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// `compress --method bc1|bc7|bc6h`: every slice encoded as the GPU's layer into a
/// block-compressed package, several at a time; the PSNR is taken on the decoded images.
fn block_compress(
    a: &Args,
    ctx: &Context,
    source: &(dyn SliceSource + Sync),
    lights: u32,
    format: BlockFormat,
) -> anyhow::Result<ExitCode> {
    use btf_core::package::{Package, PackageWriter};
    use rayon::prelude::*;
    let info = source.info().clone();
    let writer = PackageWriter::create_block_compressed(&a.output, info.clone(), format, a.force)?;
    let bar = ctx.bar(2 * lights as u64, &format!("compress {format}"));
    let all: Vec<u32> = (0..lights).collect();
    let start = Instant::now();
    all.par_iter().try_for_each(|&light| {
        writer.write_layer(light, &source.load_slice(light)?, format.upload_effort())?;
        bar.inc(1);
        Ok::<_, btf_core::BtfError>(())
    })?;
    let out = writer.finish()?;
    let compress_seconds = start.elapsed().as_secs_f64();
    // The PSNR of what the package now reads as (the blocks decoded) against the input.
    let package = Package::open(&out)?;
    let psnr = psnr_against(source, &package, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let views = btf_core::Layout::new(info.view_layout.clone())?.len() as u64;
    let images = lights as u64 * views;
    let (w, h) = (info.image_width, info.image_height);
    let raw = images * w as u64 * h as u64 * 3;
    let blocks = images * format.encoded_bytes(w, h) as u64;
    let gpu = package.bytes_on_disk();
    let report = json!({
        "output": out,
        "method": format.to_string(),
        "raw_8bit_bytes": raw,
        "compressed_bytes": blocks,
        "compression_ratio": raw as f64 / blocks.max(1) as f64,
        "gpu_bytes": gpu,
        "psnr_db": psnr,
        "compress_seconds": compress_seconds,
        "throughput_mib_per_s": throughput_mib_per_s(raw, compress_seconds),
        "peak_memory_mib": peak_memory_mib(),
    });
    if a.json {
        print_json(&report);
    } else {
        ctx.info(format!(
            "wrote {}: {format}, {:.1}:1 against raw 8-bit, {:.1} MiB on the GPU, PSNR {psnr:.2} dB, {compress_seconds:.1} s",
            out.display(),
            raw as f64 / blocks.max(1) as f64,
            gpu as f64 / (1 << 20) as f64
        ));
    }
    Ok(ExitCode::SUCCESS)
}
