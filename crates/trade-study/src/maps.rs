//! The lookup maps' own trade (`btf_core::angular_map`, what the GPU reads instead of searching):
//! for each layout, map resolution, weight encoding and tap threshold, how far the map's weights
//! are from the exact ones over many directions, and what that costs in ΔE2000 against ground
//! truth (`ii/bilinear`, one image size, both materials, beside the exact weights' figure).

use super::study::{MappedRow, Row, unit};
use btf_core::angular_map::{AngularMap, MapSpec, weight_error};
use btf_core::direction::{Dir, Spherical};
use btf_core::layout::{Layout, LayoutSpec};
use btf_core::sampler::AngularMode;
use rayon::prelude::*;
use std::fmt::Write as _;

/// How close one map configuration is to the exact weights, over a fixed set of directions.
#[derive(Clone, Debug)]
pub struct Accuracy {
    /// Layout.
    pub layout: LayoutSpec,
    /// Map configuration.
    pub spec: MapSpec,
    /// Largest weight error of the interpolated map (any direction, any index).
    pub max_weight_error: f64,
    /// Mean of the per-direction largest weight error.
    pub mean_weight_error: f64,
    /// Share of directions whose nearest map names another direction than the exact nearest.
    pub nearest_mismatch: f64,
}

/// One configuration's results: its accuracy, and its rows against ground truth per material.
#[derive(Clone, Debug)]
pub struct MapRow {
    /// Accuracy of the weights.
    pub accuracy: Accuracy,
    /// The reconstructions through the maps (one per material).
    pub mapped: Vec<MappedRow>,
    /// The same materials with the exact weights (`ii/bilinear`).
    pub exact: Vec<Row>,
    /// GPU frame time and multiple of the GGX shader, when measured.
    pub gpu: Option<(f64, f64)>,
}

/// `samples` directions: uniform in solid angle over the hemisphere, and every tenth between
/// 70° and 90° (past the last ring of most layouts).
fn directions(samples: usize) -> Vec<Dir> {
    (0..samples as u64)
        .map(|i| {
            let azimuth = 360.0 * unit(i, 2);
            let polar = if i % 10 == 0 {
                70.0 + 20.0 * unit(i, 1)
            } else {
                unit(i, 1).acos().to_degrees()
            };
            Spherical::from_deg(polar, azimuth).to_dir()
        })
        .collect()
}

/// The accuracy of `spec`'s maps for `layout` over `samples` directions.
pub fn accuracy(layout: &LayoutSpec, spec: MapSpec, samples: usize) -> Accuracy {
    let l = Layout::new(layout.clone()).expect("valid study layout");
    let interpolated = AngularMap::bake(&l, AngularMode::Interpolated, spec);
    let nearest = AngularMap::bake(&l, AngularMode::Nearest, spec);
    let dirs = directions(samples);
    let (max, sum, wrong) = dirs
        .par_iter()
        .map(|&d| {
            let e = weight_error(&interpolated, &l, AngularMode::Interpolated, d) as f64;
            let n = nearest.lookup(d).weights.iter().next().map(|w| w.0);
            (e, e, usize::from(n != Some(l.nearest(d))))
        })
        .reduce(
            || (0.0, 0.0, 0),
            |a, b| (a.0.max(b.0), a.1 + b.1, a.2 + b.2),
        );
    let n = dirs.len().max(1) as f64;
    Accuracy {
        layout: layout.clone(),
        spec,
        max_weight_error: max,
        mean_weight_error: sum / n,
        nearest_mismatch: wrong as f64 / n,
    }
}

fn label(spec: &MapSpec) -> String {
    format!(
        "{}² {}-bit{}",
        spec.resolution,
        spec.weight_bits,
        if spec.tap_threshold > 0.0 {
            format!(", τ {}", spec.tap_threshold)
        } else {
            String::new()
        }
    )
}

/// Mean of `f` over rows.
fn mean<T>(rows: &[T], f: impl Fn(&T) -> f64) -> f64 {
    rows.iter().map(f).sum::<f64>() / rows.len().max(1) as f64
}

/// Every map row as CSV.
pub fn csv(rows: &[MapRow]) -> String {
    let mut s = String::from(
        "layout,resolution,weight_bits,tap_threshold,max_weight_error,mean_weight_error,nearest_mismatch,material,size,pairs_per_sample,delta_e2000_mean,delta_e2000_mean_exact,psnr_db,gpu_ms_1280x720,gpu_x_pbr\n",
    );
    for r in rows {
        let a = &r.accuracy;
        for (m, e) in r.mapped.iter().zip(&r.exact) {
            let gpu = r
                .gpu
                .map(|(ms, x)| format!("{ms:.2},{x:.2}"))
                .unwrap_or_else(|| ",".into());
            let _ = writeln!(
                s,
                "{},{},{},{},{:.6},{:.6},{:.6},{},{},{:.2},{:.4},{:.4},{:.3},{gpu}",
                a.layout,
                a.spec.resolution,
                a.spec.weight_bits,
                a.spec.tap_threshold,
                a.max_weight_error,
                a.mean_weight_error,
                a.nearest_mismatch,
                m.row.material,
                m.row.size,
                m.mean_pairs,
                m.row.delta_e_mean,
                e.delta_e_mean,
                m.row.psnr_db,
            );
        }
    }
    s
}

/// The smallest exact (16-bit, no threshold) resolution whose mean ΔE2000 over every layout and
/// material is within `tolerance` (relative) of the exact weights', and the figures.
pub fn smallest_faithful(rows: &[MapRow], tolerance: f64) -> Option<(u32, f64, f64)> {
    let mut resolutions: Vec<u32> = rows
        .iter()
        .filter(|r| r.accuracy.spec.weight_bits == 16 && r.accuracy.spec.tap_threshold == 0.0)
        .map(|r| r.accuracy.spec.resolution)
        .collect();
    resolutions.sort_unstable();
    resolutions.dedup();
    resolutions.into_iter().find_map(|res| {
        let at: Vec<&MapRow> = rows
            .iter()
            .filter(|r| {
                r.accuracy.spec
                    == MapSpec {
                        resolution: res,
                        ..MapSpec::default()
                    }
            })
            .collect();
        let mapped = mean(&at, |r| mean(&r.mapped, |m| m.row.delta_e_mean));
        let exact = mean(&at, |r| mean(&r.exact, |e| e.delta_e_mean));
        (mapped <= exact * (1.0 + tolerance)).then_some((res, mapped, exact))
    })
}

/// The README section.
pub fn section(rows: &[MapRow], samples: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Lookup maps: the GPU's angular lookup\n");
    let _ = writeln!(
        s,
        "The renderer reads each axis's weights from a hemi-octahedral map (`btf_core::angular_map`, one texel per lookup) instead of searching the layout. \
         Weight error: the largest difference between the map's and the exact weight of any direction, over {samples} directions (uniform in solid angle, a tenth of them at 70-90°); \
         `nearest wrong`: the share of those directions whose nearest map names another direction than the exact nearest. \
         ΔE2000: `ii/bilinear` through the maps against ground truth at the same test pairs as above, beside the exact weights' figure. \
         τ is the tap threshold (`MapSpec::tap_threshold`): an approximation that drops taps lighter than τ; `pairs` is the mean number of (light, view) images blended per sample. \
         GPU: `ii/bilinear` frame time with the renderer's maps ({res}², 16-bit) at that tap threshold, as in the mode tables above.\n",
        res = btf_core::angular_map::DEFAULT_RESOLUTION
    );
    if let Some((res, mapped, exact)) = smallest_faithful(rows, 0.005) {
        let _ = writeln!(
            s,
            "**Smallest 16-bit resolution within 0.5 % of the exact weights' mean ΔE2000: {res}²** ({mapped:.3} against {exact:.3}); the renderer bakes {}² (`DEFAULT_RESOLUTION`).\n",
            btf_core::angular_map::DEFAULT_RESOLUTION
        );
    }
    let at_bits = |bits| {
        let v: Vec<&MapRow> = rows
            .iter()
            .filter(|r| {
                r.accuracy.spec
                    == MapSpec {
                        weight_bits: bits,
                        ..MapSpec::default()
                    }
            })
            .collect();
        (!v.is_empty()).then(|| mean(&v, |r| mean(&r.mapped, |m| m.row.delta_e_mean)))
    };
    if let (Some(eight), Some(sixteen)) = (at_bits(8), at_bits(16)) {
        let _ = writeln!(
            s,
            "8-bit weights at the same resolution: mean ΔE2000 {eight:.3} against {sixteen:.3} with 16 bits. The texel (`rgba32uint`) holds 16 bits either way, so the renderer keeps them.\n"
        );
    }
    let _ = writeln!(
        s,
        "| layout | map | max weight error | mean weight error | nearest wrong | pairs | ΔE2000 mean (maps) | ΔE2000 mean (exact) | GPU ms | x PBR |"
    );
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let a = &r.accuracy;
        // The renderer bakes one resolution and encoding; only its rows have a frame time.
        let rendered = a.spec.resolution == btf_core::angular_map::DEFAULT_RESOLUTION
            && a.spec.weight_bits == MapSpec::default().weight_bits;
        let (ms, x) = r
            .gpu
            .filter(|_| rendered)
            .map(|(ms, x)| (format!("{ms:.1}"), format!("{x:.2}")))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "| {} | {} | {:.5} | {:.5} | {:.3} % | {:.2} | {:.3} | {:.3} | {ms} | {x} |",
            a.layout,
            label(&a.spec),
            a.max_weight_error,
            a.mean_weight_error,
            100.0 * a.nearest_mismatch,
            mean(&r.mapped, |m| m.mean_pairs),
            mean(&r.mapped, |m| m.row.delta_e_mean),
            mean(&r.exact, |e| e.delta_e_mean),
        );
    }
    let _ = writeln!(
        s,
        "\nΔE2000 columns are means over the materials at the maps' image size; `lookup_maps.csv` has them per material.\n"
    );
    s
}
