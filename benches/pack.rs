//! Benchmark (not a test): `pack` of a synthetic 81 x 81 material against the time to just
//! decode and re-encode the same PNGs, on the same machine in the same run.
//!
//! `cargo bench --bench pack` (image size from `BTF_BENCH_SIZE`, default 128). Both sides use
//! the same codec settings and the same parallelism (rayon over all cores).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a benchmark stops at its first failure, and its table of rows reads as one list"
)]

use btf_core::codec::{decode_image, encode_image};
use btf_core::package::write_from_source;
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::utia_dir::{UtiaDir, UtiaReadOptions, utia_file_stem};
use btf_core::{Encoding, LayoutSpec, SliceSource};
use rayon::prelude::*;
use std::time::Instant;

fn main() {
    let size: u32 = std::env::var("BTF_BENCH_SIZE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(128);
    let tmp = tempfile::tempdir().expect("temporary directory");
    let images = tmp.path().join("images");
    std::fs::create_dir(&images).unwrap();

    let t = Instant::now();
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        LayoutSpec::Utia81,
        LayoutSpec::Utia81,
        size,
        Encoding::Srgb8,
    )
    .unwrap();
    let layout = btf_core::Layout::new(LayoutSpec::Utia81).unwrap();
    (0..81u32).into_par_iter().for_each(|l| {
        let slice = source.load_slice(l).unwrap();
        for v in 0..81u32 {
            let name = utia_file_stem(
                layout.directions()[l as usize],
                layout.directions()[v as usize],
            );
            let path = images.join(format!("{name}.png"));
            std::fs::write(&path, encode_image(&path, &slice.view_image(v)).unwrap()).unwrap();
        }
    });
    let synth_s = t.elapsed().as_secs_f64();

    let mut files: Vec<_> = std::fs::read_dir(&images)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let input_bytes: u64 = files.iter().map(|f| f.metadata().unwrap().len()).sum();

    let t = Instant::now();
    files.par_iter().for_each(|f| {
        let bytes = std::fs::read(f).unwrap();
        let image = decode_image(f, &bytes, None).unwrap();
        std::hint::black_box(encode_image(f, &image).unwrap());
    });
    let codec_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let dir = UtiaDir::open(&images, &UtiaReadOptions::default()).unwrap();
    let scan_s = t.elapsed().as_secs_f64();
    let lights: Vec<u32> = (0..81).collect();
    let out = write_from_source(&dir, &lights, tmp.path().join("pkg"), false, &|| {}).unwrap();
    let pack_s = t.elapsed().as_secs_f64();
    let output_bytes: u64 = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().len())
        .sum();

    println!(
        "pack benchmark: synthetic fabric, UTIA 81 x 81, {size}x{size} 8-bit PNG, {} threads",
        rayon::current_num_threads()
    );
    println!("| step | seconds | note |");
    println!("|---|---:|---|");
    println!(
        "| write {} input PNGs (generator) | {synth_s:.2} | setup, {:.1} MiB |",
        files.len(),
        input_bytes as f64 / 1048576.0
    );
    println!("| decode + re-encode every PNG (codec only) | {codec_s:.2} | baseline |");
    println!(
        "| pack (scan, decode, atlas, encode, checksum, write) | {pack_s:.2} | {:.1} MiB out |",
        output_bytes as f64 / 1048576.0
    );
    println!("| of which: scan names and headers | {scan_s:.2} | |");
    println!("pack / codec = {:.2} (target <= 1.3)", pack_s / codec_s);
}
