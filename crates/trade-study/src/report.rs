//! The study's outputs: the CSV of every row, and the README with the tables, the machine and
//! adapter, the command, the recommended default and the stability table.

use super::plot::pareto_front;
use super::study::{EncodedRow, GpuEncoding, Mode, RANK_MODE, Row, Stability, spatial_label};
use btf_core::SpatialFilter;
use btf_core::sampler::AngularMode;
use std::fmt::Write as _;

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}")).unwrap_or_default()
}

/// Every row as CSV (header first); the encoded rows have an encoding, a compression ratio,
/// their GPU bytes and their PSNR against the uncompressed capture, the others leave those
/// empty.
pub fn csv(rows: &[Row], encoded: &[EncodedRow]) -> String {
    let mut s = String::from(
        "material,layout,size,view,light,spatial,encoding,compression_ratio,gpu_bytes,psnr_vs_input_db,psnr_db,psnr_grazing_db,ssim,delta_e2000_mean,delta_e2000_p95,flip_mean,cpu_ns_per_sample,gpu_ms_1280x720,gpu_x_pbr,bytes_per_slice,bytes_full\n",
    );
    let encoded = encoded.iter().map(|k| {
        (
            &k.row,
            format!(
                "{},{:.2},{},{}",
                k.label(),
                k.compression_ratio,
                k.gpu_bytes,
                opt(k.psnr_vs_input_db, 3)
            ),
        )
    });
    let axis = |m: AngularMode| {
        if m == AngularMode::Nearest {
            "nearest"
        } else {
            "interpolated"
        }
    };
    for (r, encoding) in rows.iter().map(|r| (r, ",,,".to_string())).chain(encoded) {
        let spatial = spatial_label(r.mode.spatial);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{encoding},{:.3},{:.3},{:.5},{:.4},{:.4},{:.5},{:.1},{},{},{},{}",
            r.material,
            r.layout,
            r.size,
            axis(r.mode.view),
            axis(r.mode.light),
            spatial,
            r.psnr_db,
            r.psnr_grazing_db,
            r.ssim,
            r.delta_e_mean,
            r.delta_e_p95,
            r.flip_mean,
            r.cpu_ns_per_sample,
            opt(r.gpu_ms, 2),
            opt(r.gpu_x_pbr, 2),
            r.bytes_per_slice,
            r.bytes_full
        );
    }
    s
}

/// Means over (material, layout) of `f` for each mode at `size`.
fn per_mode(rows: &[Row], size: u32, f: impl Fn(&Row) -> f64) -> Vec<(Mode, f64)> {
    Mode::all()
        .into_iter()
        .map(|m| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r.size == size && r.mode == m)
                .map(&f)
                .collect();
            (m, v.iter().sum::<f64>() / v.len().max(1) as f64)
        })
        .collect()
}

/// The recommended default mode and the sentence that justifies it.
pub fn recommendation(rows: &[Row]) -> (Mode, String) {
    let mut sizes: Vec<u32> = rows.iter().map(|r| r.size).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let size = sizes[sizes.len() / 2];
    let err = per_mode(rows, size, |r| r.delta_e_mean);
    let cost = per_mode(rows, size, |r| r.cpu_ns_per_sample);
    let psnr = per_mode(rows, size, |r| r.psnr_db);
    let best_err = err.iter().map(|(_, e)| *e).fold(f64::MAX, f64::min);
    // The cheapest mode within 2 % of the lowest error.
    let chosen = err
        .iter()
        .zip(&cost)
        .filter(|((_, e), _)| *e <= best_err * 1.02)
        .min_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .map(|((m, _), _)| *m)
        .expect("modes");
    let find = |v: &[(Mode, f64)], m: Mode| {
        v.iter()
            .find(|(x, _)| *x == m)
            .map(|(_, y)| *y)
            .unwrap_or(f64::NAN)
    };
    let cheapest = Mode {
        view: AngularMode::Nearest,
        light: AngularMode::Nearest,
        spatial: SpatialFilter::Nearest,
    };
    let text = format!(
        "At {size} x {size}, averaged over the materials and layouts, `{}` gives a mean ΔE2000 of {:.2} (PSNR {:.1} dB) against {:.2} ({:.1} dB) for `{}`, at {:.1}x its CPU cost ({:.0} against {:.0} ns per sample); it is the cheapest mode within 2 % of the lowest error measured ({best_err:.2}).",
        chosen.label(),
        find(&err, chosen),
        find(&psnr, chosen),
        find(&err, cheapest),
        find(&psnr, cheapest),
        cheapest.label(),
        find(&cost, chosen) / find(&cost, cheapest),
        find(&cost, chosen),
        find(&cost, cheapest),
    );
    (chosen, text)
}

/// The README of the study.
pub fn readme(
    rows: &[Row],
    encoded: &[EncodedRow],
    stability: &[Stability],
    command: &str,
    machine: &str,
    adapter: Option<&str>,
    pbr_ms: Option<f64>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# The speed/accuracy trade, measured\n");
    let _ = writeln!(
        s,
        "Produced by `{command}` on {machine}. Every figure below is in `tradeoff.csv`; rerun the command to reproduce them.\n"
    );
    let (mode, why) = recommendation(rows);
    let _ = writeln!(
        s,
        "## Recommended default sampling mode: `{}`\n\n{why}\n",
        mode.label()
    );
    let _ = writeln!(
        s,
        "Mode labels: view axis then light axis, `n` nearest or `i` interpolated (barycentric on triangulated layouts, bilinear on uniform grids), then the spatial filter (`nearest`, `bilinear`, `mip` = trilinear). \
         Errors compare the reference CPU sampler with the generator's exact value at test directions that are not measured (random pairs up to 70°, and a grazing set of views at 72-86°, near and past the last ring), \
         over a grid 1.5x coarser than the images (as a surface seen at a moderate distance), display-encoded (sRGB). CPU cost: one thread of this machine. \
         Bytes: RGB at 8 bits, one light slice and the whole material.\n"
    );
    match (adapter, pbr_ms) {
        (Some(a), Some(p)) => {
            let _ = writeln!(
                s,
                "GPU: frame time at 1280x720 of a sphere covering the frame, fabric at 128 x 128 on each layout, on {a}; each row is timed interleaved with the GGX shader (the fastest of 5 frames of each, as `cargo bench --bench frame_time` does) and `x PBR` is the ratio; the GGX shader took {p:.2} ms there (the median over rows).\n"
            );
        }
        _ => {
            let _ = writeln!(s, "GPU columns: not measured in this run (`--quick`).\n");
        }
    }
    let plotted = "![Pareto plot: mean ΔE2000 against CPU ns per sample](pareto.png)\n\n(`pareto.svg` is the same plot as SVG; labelled points are Pareto-optimal.)\n";
    let _ = writeln!(s, "{plotted}");
    let mut materials: Vec<String> = rows.iter().map(|r| r.material.to_string()).collect();
    materials.dedup();
    for material in &materials {
        let subset: Vec<&Row> = rows
            .iter()
            .filter(|r| &r.material.to_string() == material)
            .collect();
        let _ = writeln!(s, "## {material}\n");
        let _ = writeln!(
            s,
            "Pareto-optimal configurations (lowest error for their cost):\n"
        );
        let _ = writeln!(
            s,
            "| layout | size | mode | ΔE2000 mean | ΔE2000 p95 | PSNR dB | PSNR grazing dB | SSIM | FLIP | CPU ns/sample | GPU x PBR | MiB per slice | MiB full |"
        );
        let _ = writeln!(
            s,
            "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        let mib = |b: u64| b as f64 / 1048576.0;
        for i in pareto_front(&subset) {
            let r = subset[i];
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.2} | {:.2} | {:.1} | {:.1} | {:.3} | {:.3} | {:.0} | {} | {:.2} | {:.1} |",
                r.layout,
                r.size,
                r.mode.label(),
                r.delta_e_mean,
                r.delta_e_p95,
                r.psnr_db,
                r.psnr_grazing_db,
                r.ssim,
                r.flip_mean,
                r.cpu_ns_per_sample,
                opt(r.gpu_x_pbr, 1),
                mib(r.bytes_per_slice),
                mib(r.bytes_full)
            );
        }
        let _ = writeln!(
            s,
            "\nEvery mode, per layout and size (mean ΔE2000 / CPU ns per sample):\n"
        );
        let mut header = String::from("| layout | size |");
        let mut rule = String::from("|---|---:|");
        for m in Mode::all() {
            let _ = write!(header, " {} |", m.label());
            rule.push_str("---:|");
        }
        let _ = writeln!(s, "{header}\n{rule}");
        let mut keys: Vec<(String, u32)> = subset
            .iter()
            .map(|r| (r.layout.to_string(), r.size))
            .collect();
        keys.dedup();
        for (layout, size) in keys {
            let mut line = format!("| {layout} | {size} |");
            for m in Mode::all() {
                if let Some(r) = subset
                    .iter()
                    .find(|r| r.layout.to_string() == layout && r.size == size && r.mode == m)
                {
                    let _ = write!(
                        line,
                        " {:.2} / {:.0} |",
                        r.delta_e_mean, r.cpu_ns_per_sample
                    );
                }
            }
            let _ = writeln!(s, "{line}");
        }
        let _ = writeln!(s);
    }
    s.push_str(&encodings_section(encoded));
    let _ = writeln!(s, "## Numerical stability at the extremes\n");
    let _ = writeln!(
        s,
        "A constant material sampled with adversarial inputs: the pole, the horizon, past the last ring, below the horizon, azimuths 359.9999°, 360°, -1e-9° and 1e6°, degenerate tangent frames (n = -up, a zero tangent, a 1e-30 normal), uvs up to ±1e6, every mode and horizon policy. \
         The exact answer is the stored value times the horizon scale, so the error is measurable.\n"
    );
    let _ = writeln!(
        s,
        "| storage | value written | value stored | samples | NaN/Inf | max relative error |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    for t in stability {
        let _ = writeln!(
            s,
            "| {} | {:e} | {:e} | {} | {} | {:.2e} |",
            t.encoding, t.value, t.stored, t.samples, t.non_finite, t.max_relative_error
        );
    }
    s
}

/// The encoded rows' section: every encoding of each full capture, against ground truth and
/// against the same capture uncompressed.
pub fn encodings_section(encoded: &[EncodedRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Encodings: what the GPU holds\n");
    let _ = writeln!(
        s,
        "A full capture on UTIA 81 x 81, held on the GPU as `raw` RGBA8 layers, block-compressed layers (`bc1`, `bc7`; `bc6h` of the same capture in half floats: `btf_core::bc`, the renderer's encoder and effort), factorised (`svd k=`: `atlas-cli compress`, a randomised SVD in display-encoded space, half-float factors) clustered and factorised per cluster (`lpca c= k=`: local PCA, `atlas-cli compress --method lpca`), or local PCA in luma and chroma quantised to 8 bits as the GPU reads it (`q8 c= k= unorm8|bc5`: 8-bit or BC5 maps, `atlas-cli compress --method quantised`; `k<=8 N terms`: ranks per cluster allocated by energy; `auto R:1`: the encoder's choice for that ratio, `--method auto --target-ratio R`), sampled with `{}` at the same test pairs as the trade study's sampling-mode rows. \
         Ratio: raw 8-bit RGB bytes over the encoded bytes (blocks or factors). GPU MiB: every light resident, as the renderer stores it (layers with gutters and mips, or the factorised textures; the lookup maps, the same for all, are left out). \
         `PSNR vs input`: every image against the uncompressed capture, 8-bit. `ΔE vs raw`: the mean ΔE2000 against ground truth minus the raw row's.\n",
        RANK_MODE.label()
    );
    let _ = writeln!(
        s,
        "| material | size | encoding | ratio | GPU MiB | PSNR vs input dB | ΔE2000 mean | ΔE vs raw | PSNR dB | SSIM | FLIP | CPU ns/sample | encode s | encode MiB/s |"
    );
    let _ = writeln!(
        s,
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for k in encoded {
        let r = &k.row;
        let raw = encoded.iter().find(|x| {
            x.encoding == GpuEncoding::Raw && x.row.material == r.material && x.row.size == r.size
        });
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.0}:1 | {:.1} | {} | {:.2} | {} | {:.1} | {:.3} | {:.3} | {:.0} | {:.1} | {} |",
            r.material,
            r.size,
            k.label(),
            k.compression_ratio,
            k.gpu_bytes as f64 / 1048576.0,
            opt(k.psnr_vs_input_db, 1),
            r.delta_e_mean,
            opt(raw.map(|x| r.delta_e_mean - x.row.delta_e_mean), 2),
            r.psnr_db,
            r.ssim,
            r.flip_mean,
            r.cpu_ns_per_sample,
            k.encode_seconds,
            if k.encode_seconds > 0.0 && k.encoding != GpuEncoding::Raw {
                format!("{:.1}", raw_mib(r.size) / k.encode_seconds)
            } else {
                String::new()
            }
        );
    }
    let _ = writeln!(s);
    s.push_str(&frontier_section(encoded));
    s
}

/// Raw 8-bit RGB MiB of a full UTIA 81 x 81 capture at `size`.
fn raw_mib(size: u32) -> f64 {
    81.0 * 81.0 * size as f64 * size as f64 * 3.0 / 1048576.0
}

/// The ratios the frontier table reports (issue 28's targets).
const FRONTIER_RATIOS: [f64; 3] = [250.0, 500.0, 1000.0];

/// The frontier: per material and size, the least error at each of [`FRONTIER_RATIOS`] or more.
fn frontier_section(encoded: &[EncodedRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## The frontier: the least error at each ratio or more
"
    );
    let _ = writeln!(
        s,
        "Per material and size, the encoding of the least mean ΔE2000 against ground truth among those of at least each ratio (`ΔE vs raw` as above; none: no encoding measured reaches it).\n"
    );
    let _ = writeln!(
        s,
        "| material | size | at least | encoding | ratio | GPU MiB | ΔE vs raw |"
    );
    let _ = writeln!(s, "|---|---:|---:|---|---:|---:|---:|");
    let mut keys: Vec<(String, u32)> = encoded
        .iter()
        .map(|k| (k.row.material.to_string(), k.row.size))
        .collect();
    keys.dedup();
    for (material, size) in keys {
        let these: Vec<&EncodedRow> = encoded
            .iter()
            .filter(|k| k.row.material.to_string() == material && k.row.size == size)
            .collect();
        let raw = these.iter().find(|k| k.encoding == GpuEncoding::Raw);
        for ratio in FRONTIER_RATIOS {
            let best = these
                .iter()
                .filter(|k| k.compression_ratio >= ratio)
                .min_by(|a, b| a.row.delta_e_mean.total_cmp(&b.row.delta_e_mean));
            match best {
                Some(k) => {
                    let _ = writeln!(
                        s,
                        "| {material} | {size} | {ratio:.0}:1 | {} | {:.0}:1 | {:.1} | {} |",
                        k.label(),
                        k.compression_ratio,
                        k.gpu_bytes as f64 / 1048576.0,
                        opt(raw.map(|x| k.row.delta_e_mean - x.row.delta_e_mean), 2)
                    );
                }
                None => {
                    let _ = writeln!(s, "| {material} | {size} | {ratio:.0}:1 | none | | | |");
                }
            }
        }
    }
    let _ = writeln!(s);
    s
}

/// The README of the `--encodings` study.
pub fn encodings_readme(encoded: &[EncodedRow], command: &str, machine: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# GPU memory against error: the encodings, measured\n");
    let _ = writeln!(
        s,
        "Produced by `{command}` on {machine}. Every figure below is in `encodings.csv`; `gpu_bytes_MATERIAL.png` plots mean ΔE2000 against GPU bytes, one plot per material. The test pairs and ground truth are the trade study's (docs/tradeoff): unmeasured directions, compared with the generator's value over the same footprint.\n"
    );
    s.push_str(&encodings_section(encoded));
    s
}
