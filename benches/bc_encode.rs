//! `cargo bench --bench bc_encode`: the block-compression encoders measured before choosing
//! one (docs/compression.md). A synthetic fabric slice on UTIA 81 (all 81 view images, at 128 x
//! 128 and 256 x 256) is encoded by each candidate. Each gets its throughput in MiB/s of raw RGB8
//! input (both cores, one view image per task) and its PSNR against the input over every view
//! (8-bit values; HDR: log2 of linear values). Candidates: `block_compression`'s CPU port of
//! Intel's ISPC kernels (BC1, BC7 at three efforts, BC6H at three; btf-core's `bc-encode`) and
//! texpresso (BC1, range and cluster fit). Both are pure Rust. intel_tex_2 (the ISPC kernels
//! themselves) does not link here: its prebuilt objects need libstdc++'s development library.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a benchmark stops at its first failure, and its table of rows reads as one list"
)]

use btf_core::bc::{self, BlockFormat, Effort, Texels};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::{Encoding, LayoutSpec, LightSlice, SliceSource};
use rayon::prelude::*;
use std::time::Instant;

/// Light 40 of UTIA 81 (polar 45°): neither the easiest nor the darkest slice.
const LIGHT: u32 = 40;
const RUNS: usize = 3;

fn slice(size: u32, encoding: Encoding) -> LightSlice {
    SynthSource::new(
        MaterialKind::Fabric,
        1,
        LayoutSpec::Utia81,
        LayoutSpec::Utia81,
        size,
        encoding,
    )
    .unwrap()
    .load_slice(LIGHT)
    .unwrap()
}

/// Best of [`RUNS`] timings of `encode` over every view, and the decoded views.
fn time(
    views: &[bc::TexelImage],
    encode: &(dyn Fn(&bc::TexelImage) -> bc::TexelImage + Sync),
) -> (f64, Vec<bc::TexelImage>) {
    let mut best = f64::INFINITY;
    let mut decoded = Vec::new();
    for _ in 0..RUNS {
        let start = Instant::now();
        decoded = views.par_iter().map(encode).collect();
        best = best.min(start.elapsed().as_secs_f64());
    }
    (best, decoded)
}

/// PSNR of `test` against `reference` over every view: 8-bit RGB, or log2 of linear RGB
/// (peak: the log range of the reference) for half floats.
fn psnr(reference: &[bc::TexelImage], test: &[bc::TexelImage]) -> f64 {
    let (mut sum, mut n, mut lo, mut hi) = (0.0f64, 0usize, f64::MAX, f64::MIN);
    for (a, b) in reference.iter().zip(test) {
        let pairs: Vec<(f64, f64)> = match (&a.texels, &b.texels) {
            (Texels::Rgba8(x), Texels::Rgba8(y)) => x
                .chunks(4)
                .zip(y.chunks(4))
                .flat_map(|(p, q)| (0..3).map(move |c| (p[c] as f64, q[c] as f64)))
                .collect(),
            (Texels::RgbaF16(x), Texels::RgbaF16(y)) => {
                let log = |v: half::f16| (v.to_f64().max(1e-4)).log2();
                x.chunks(4)
                    .zip(y.chunks(4))
                    .flat_map(|(p, q)| (0..3).map(move |c| (log(p[c]), log(q[c]))))
                    .collect()
            }
            _ => unreachable!("same texel type"),
        };
        for (p, q) in pairs {
            sum += (p - q) * (p - q);
            n += 1;
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    let peak = if matches!(reference[0].texels, Texels::Rgba8(_)) {
        255.0
    } else {
        hi - lo
    };
    10.0 * (peak * peak / (sum / n as f64).max(1e-12)).log10()
}

fn main() {
    println!("| size | encoder | MiB/s of RGB8 input (2 cores) | PSNR dB | bytes per texel |");
    println!("|---:|---|---:|---:|---:|");
    for size in [128, 256] {
        let srgb = slice(size, Encoding::Srgb8);
        let hdr = slice(size, Encoding::LinearF16);
        let raw_mib = (81 * size * size * 3) as f64 / (1 << 20) as f64;
        let srgb_views: Vec<_> = (0..81)
            .map(|v| bc::view_texels(&srgb, v, BlockFormat::Bc7))
            .collect();
        let hdr_views: Vec<_> = (0..81)
            .map(|v| bc::view_texels(&hdr, v, BlockFormat::Bc6h))
            .collect();
        let coder = |format: BlockFormat, effort: Effort| {
            move |image: &bc::TexelImage| {
                let blocks = bc::encode(format, image, effort).unwrap();
                bc::decode(format, image.width, image.height, &blocks).unwrap()
            }
        };
        let texpresso = |algorithm: texpresso::Algorithm| {
            move |image: &bc::TexelImage| {
                let Texels::Rgba8(rgba) = &image.texels else {
                    unreachable!("8-bit views")
                };
                let (w, h) = (image.width as usize, image.height as usize);
                let format = texpresso::Format::Bc1;
                let mut blocks = vec![0; format.compressed_size(w, h)];
                let params = texpresso::Params {
                    algorithm,
                    ..Default::default()
                };
                format.compress(rgba, w, h, params, &mut blocks);
                bc::decode(BlockFormat::Bc1, image.width, image.height, &blocks).unwrap()
            }
        };
        type Encoder<'a> = Box<dyn Fn(&bc::TexelImage) -> bc::TexelImage + Sync + 'a>;
        let mut rows: Vec<(String, BlockFormat, Encoder)> = vec![(
            "block_compression BC1".into(),
            BlockFormat::Bc1,
            Box::new(coder(BlockFormat::Bc1, Effort::Fast)),
        )];
        for (algorithm, name) in [
            (texpresso::Algorithm::RangeFit, "range fit"),
            (texpresso::Algorithm::ClusterFit, "cluster fit"),
        ] {
            let label = format!("texpresso BC1, {name}");
            rows.push((label, BlockFormat::Bc1, Box::new(texpresso(algorithm))));
        }
        for format in [BlockFormat::Bc7, BlockFormat::Bc6h] {
            for (effort, name) in [
                (Effort::VeryFast, "very fast"),
                (Effort::Fast, "fast"),
                (Effort::Basic, "basic"),
            ] {
                let label = format!(
                    "block_compression {} {name}",
                    format.to_string().to_uppercase()
                );
                rows.push((label, format, Box::new(coder(format, effort))));
            }
        }
        for (name, format, encode) in rows {
            let views = if format == BlockFormat::Bc6h {
                &hdr_views
            } else {
                &srgb_views
            };
            let (seconds, decoded) = time(views, &*encode);
            let per_texel = format.block_bytes() as f64 / 16.0;
            println!(
                "| {size} | {name} | {:.0} | {:.2} | {per_texel} |",
                raw_mib / seconds,
                psnr(views, &decoded)
            );
        }
    }
}
