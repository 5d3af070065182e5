//! `trade-study`: the speed/accuracy study of every sampling option against the generator's
//! ground truth. Writes `README.md` (tables, machine, adapter, command, the recommended default),
//! `tradeoff.csv` (every row), `lookup_maps.csv` and `pareto.png` / `pareto.svg` to the output
//! directory, replacing a previous study there. A crate of its own so that atlas-cli, the packing
//! tool, does not pull in the GPU stack, plotting and FLIP.
//!
//! Exit codes: 0 success, 1 failure (including a non-finite sample in the stability check),
//! 2 bad usage.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a measurement binary: a failed step stops the study with its backtrace, and each study reads as one list of steps"
)]

mod environment;
mod gpu;
mod maps;
mod plot;
mod report;
mod study;

use btf_core::atomic::AtomicDir;
use btf_core::synth::Generator;
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;

/// Measures the speed/accuracy trade of every sampling option against the ground truth.
#[derive(Parser, Debug)]
#[command(name = "trade-study", version, about, long_about = None)]
struct Args {
    /// The CI-sized study: one material, two layouts, 32 x 32, four test pairs, no GPU columns
    /// (under two minutes).
    #[arg(long)]
    quick: bool,
    /// Only the encoded rows (raw, BC1, BC7, factorised) of fabric and grass at 128 and 256,
    /// with their Pareto plot of ΔE2000 against GPU bytes (with --quick: the CI-sized ones).
    #[arg(long)]
    encodings: bool,
    /// With --encodings: only these image sizes (repeatable; default 128 and 256).
    #[arg(long, requires = "encodings")]
    size: Vec<u32>,
    /// With --encodings: only these materials (repeatable; default fabric and grass).
    #[arg(long, requires = "encodings")]
    material: Vec<btf_core::synth::MaterialKind>,
    /// With --encodings: only these encodings (repeatable: raw, bc1, bc7, bc6h, svd:K,
    /// lpca:CxK; default raw, BC1, BC7, and the factorisations the study lists).
    #[arg(long, requires = "encodings")]
    encoding: Vec<study::GpuEncoding>,
    /// Only the environment rows: fabric and grass at 64 x 64 under the built-in sky against
    /// the generator's ground truth (with --quick: fabric at 16 x 16 against a coarser truth).
    #[arg(long, conflicts_with = "encodings")]
    environment: bool,
    /// Output directory (e.g. docs/tradeoff).
    #[arg(long, short)]
    output: PathBuf,
    /// Replace an existing directory that is not a previous study.
    #[arg(long)]
    force: bool,
    /// No progress bar or summary line (errors are still printed).
    #[arg(long, short)]
    quiet: bool,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(code) => code,
        Err(e) => {
            let refused = e.chain().any(|c| {
                c.downcast_ref::<btf_core::BtfError>()
                    .is_some_and(btf_core::BtfError::refuses_to_replace)
            });
            let hint = if refused {
                " (pass --force to replace it)"
            } else {
                ""
            };
            eprintln!("error: {e:#}{hint}");
            ExitCode::FAILURE
        }
    }
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    format!(
        "{cpu}, {} threads, {}",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        std::env::consts::OS
    )
}

fn run(a: Args) -> anyhow::Result<ExitCode> {
    let previous = ["tradeoff.csv", "encodings.csv", "environment.csv"]
        .iter()
        .any(|f| a.output.join(f).is_file());
    let out = AtomicDir::create(&a.output, a.force || previous)?;
    if a.environment {
        return write_environment(&a, out);
    }
    let plan = match (a.quick, a.encodings) {
        (true, encodings_only) => study::Plan {
            encodings_only,
            ..study::Plan::quick()
        },
        (false, true) => study::Plan::encodings(),
        (false, false) => study::Plan::full(),
    };
    let plan = study::Plan {
        encoding_sizes: if a.size.is_empty() {
            plan.encoding_sizes
        } else {
            a.size.clone()
        },
        materials: if a.material.is_empty() {
            plan.materials
        } else {
            a.material.clone()
        },
        encodings: if a.encoding.is_empty() {
            plan.encodings
        } else {
            a.encoding.clone()
        },
        ..plan
    };
    let pairs = study::pairs(plan.random_pairs, plan.grazing_pairs);
    let encoded_steps =
        plan.materials.len() * plan.encoding_sizes.len() * (1 + plan.encodings.len());
    let steps = if plan.encodings_only {
        encoded_steps
    } else {
        encoded_steps
            + plan.materials.len() * plan.sizes.len() * (1 + plan.layouts.len())
            + plan.layouts.len() * plan.map_specs.len()
            + 1
            + if plan.gpu {
                plan.layouts.len() * (12 + plan.map_specs.len())
            } else {
                0
            }
    };
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(steps as u64).with_style(
            ProgressStyle::with_template("[{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}")?
                .progress_chars("=> "),
        )
    };
    let mut rows = Vec::new();
    let mut encoded_rows = Vec::new();
    let mut mapped = Vec::new();
    for &material in &plan.materials {
        let generator = Generator::new(material, 1);
        for &size in &plan.encoding_sizes {
            let truth = study::truths(&generator, &pairs, size);
            bar.inc(1);
            encoded_rows.extend(study::evaluate_encodings(
                &truth,
                &pairs,
                size,
                material,
                &plan.encodings,
                &|| bar.inc(1),
            ));
        }
        if plan.encodings_only {
            continue;
        }
        for &size in &plan.sizes {
            let truth = study::truths(&generator, &pairs, size);
            bar.inc(1);
            for layout in &plan.layouts {
                let specs: &[_] = if size == plan.map_size {
                    &plan.map_specs
                } else {
                    &[]
                };
                let (r, m) =
                    study::evaluate(&generator, &truth, &pairs, layout, size, material, specs);
                rows.extend(r);
                mapped.extend(m);
                bar.inc(1);
            }
        }
    }
    if plan.encodings_only {
        bar.finish_and_clear();
        return write_encodings(&a, out, &encoded_rows);
    }
    let stability = study::stability(plan.stability_samples);
    bar.inc(1);
    let gpu = if plan.gpu {
        Some(gpu::measure(&plan.layouts, &plan.map_specs, &|| {
            bar.inc(1)
        })?)
    } else {
        None
    };
    let mut map_rows = Vec::new();
    for layout in &plan.layouts {
        for spec in &plan.map_specs {
            let of_this = |m: &&study::MappedRow| m.row.layout == *layout && m.spec == *spec;
            let these: Vec<study::MappedRow> = mapped.iter().filter(of_this).cloned().collect();
            let exact = these
                .iter()
                .filter_map(|m| {
                    rows.iter()
                        .find(|r| {
                            r.layout == *layout
                                && r.size == m.row.size
                                && r.material == m.row.material
                                && r.mode == study::RANK_MODE
                        })
                        .cloned()
                })
                .collect();
            map_rows.push(maps::MapRow {
                accuracy: maps::accuracy(layout, *spec, plan.map_samples),
                mapped: these,
                exact,
                gpu: gpu
                    .as_ref()
                    .and_then(|g| g.by_map.get(&(layout.to_string(), gpu::map_key(spec))))
                    .copied(),
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    if let Some(g) = &gpu {
        for r in &mut rows {
            if let Some(&(ms, x)) = g.by_mode.get(&(r.layout.to_string(), r.mode.label())) {
                r.gpu_ms = Some(ms);
                r.gpu_x_pbr = Some(x);
            }
        }
    }
    let command = command(&a);
    let mut readme = report::readme(
        &rows,
        &encoded_rows,
        &stability,
        &command,
        &machine(),
        gpu.as_ref().map(|g| g.adapter.as_str()),
        gpu.as_ref().map(|g| g.pbr_ms),
    );
    readme.push_str(&maps::section(&map_rows, plan.map_samples));
    let write = |name: &str, text: &str| -> anyhow::Result<()> {
        let path = out.path().join(name);
        std::fs::write(&path, text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    };
    write("README.md", &readme)?;
    write("tradeoff.csv", &report::csv(&rows, &encoded_rows))?;
    write("lookup_maps.csv", &maps::csv(&map_rows))?;
    plot::write(
        &rows,
        &encoded_rows,
        &out.path().join("pareto.png"),
        &out.path().join("pareto.svg"),
    )?;
    let dir = out.commit()?;
    let (mode, why) = report::recommendation(&rows);
    if !a.quiet {
        eprintln!(
            "wrote {} ({} rows); recommended `{}`: {why}",
            dir.display(),
            rows.len(),
            mode.label()
        );
    }
    let bad: usize = stability.iter().map(|s| s.non_finite).sum();
    if bad > 0 {
        anyhow::bail!(
            "{bad} non-finite samples in the stability check (see {}/README.md)",
            dir.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The environment rows (`--environment`) into `out`.
fn write_environment(a: &Args, out: AtomicDir) -> anyhow::Result<ExitCode> {
    use btf_core::synth::MaterialKind;
    let (materials, size, dense) = if a.quick {
        let coarse = btf_core::layout::UniformGrid {
            azimuth_steps: 16,
            polar_steps: 4,
            max_polar_deg: 85.0,
        };
        (vec![MaterialKind::Fabric], 16, coarse)
    } else {
        (
            vec![MaterialKind::Fabric, MaterialKind::Grass],
            64,
            environment::DENSE,
        )
    };
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(materials.len() as u64 * 4).with_style(
            ProgressStyle::with_template("[{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}")?
                .progress_chars("=> "),
        )
    };
    let rows = environment::rows(&materials, size, dense, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let (readme, csv) = environment::report(&rows, &command(a), &machine());
    for (name, text) in [("README.md", readme), ("environment.csv", csv)] {
        let path = out.path().join(name);
        std::fs::write(&path, text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    let dir = out.commit()?;
    if !a.quiet {
        eprintln!("wrote {} ({} rows)", dir.display(), rows.len());
    }
    Ok(ExitCode::SUCCESS)
}

/// The command that reproduces `a`'s study.
fn command(a: &Args) -> String {
    let flag = match (a.quick, a.encodings, a.environment) {
        (true, true, _) => " --quick --encodings",
        (false, true, _) => " --encodings",
        (true, false, true) => " --quick --environment",
        (false, false, true) => " --environment",
        (true, false, false) => " --quick",
        (false, false, false) => "",
    };
    let only: String = a
        .material
        .iter()
        .map(|m| format!(" --material {m}"))
        .chain(a.size.iter().map(|s| format!(" --size {s}")))
        .chain(
            a.encoding
                .iter()
                .map(|e| format!(" --encoding {}", e.to_arg())),
        )
        .collect();
    format!(
        "cargo run --release -p trade-study --{flag}{only} -o {}",
        a.output.display()
    )
}

/// The `--encodings` study's outputs: its README (the table and the targets), `encodings.csv`
/// and the plot of ΔE2000 against GPU bytes.
fn write_encodings(
    a: &Args,
    out: AtomicDir,
    encoded: &[study::EncodedRow],
) -> anyhow::Result<ExitCode> {
    let write = |name: &str, text: &str| -> anyhow::Result<()> {
        let path = out.path().join(name);
        std::fs::write(&path, text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    };
    write(
        "README.md",
        &report::encodings_readme(encoded, &command(a), &machine()),
    )?;
    write("encodings.csv", &report::csv(&[], encoded))?;
    // One plot per material.
    let mut materials: Vec<_> = encoded.iter().map(|k| k.row.material).collect();
    materials.dedup();
    for material in materials {
        let these: Vec<study::EncodedRow> = encoded
            .iter()
            .filter(|k| k.row.material == material)
            .cloned()
            .collect();
        plot::write_encodings(
            &these,
            &out.path().join(format!("gpu_bytes_{material}.png")),
            &out.path().join(format!("gpu_bytes_{material}.svg")),
        )?;
    }
    let dir = out.commit()?;
    if !a.quiet {
        eprintln!("wrote {} ({} rows)", dir.display(), encoded.len());
    }
    Ok(ExitCode::SUCCESS)
}
