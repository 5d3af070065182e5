//! The Pareto plots: error (mean ΔE2000) against cost, one point per configuration, one panel per
//! material, the Pareto-optimal points labelled. The trade study's cost is CPU ns per sample
//! (encoded materials as their own series, labelled by encoding); the encodings' is GPU bytes.
//! Drawn with plotters to PNG and SVG (text in egui's bundled Ubuntu font, so no system fonts are
//! needed).

use super::study::{EncodedRow, Row};
use plotters::prelude::*;
use std::path::Path;

/// Indices of the Pareto-optimal rows (lowest error for their cost) among `rows`.
pub fn pareto_front(rows: &[&Row]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| {
        rows[a]
            .cpu_ns_per_sample
            .total_cmp(&rows[b].cpu_ns_per_sample)
    });
    let mut best = f64::MAX;
    let mut front = Vec::new();
    for i in order {
        if rows[i].delta_e_mean < best {
            best = rows[i].delta_e_mean;
            front.push(i);
        }
    }
    front
}

fn label(r: &Row) -> String {
    format!("{} {} {}", r.layout, r.size, r.mode.label())
}

/// A panel's chart: mean ΔE2000 (linear, from 0 to `ymax`) against a cost over `x` (log), its
/// axes drawn.
fn error_chart<'a, DB: DrawingBackend>(
    panel: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: String,
    x: std::ops::Range<f64>,
    ymax: f64,
    x_desc: &str,
) -> Result<ErrorChart<'a, DB>, String>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(panel)
        .caption(caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x.log_scale(), 0.0..ymax)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_labels(8)
        .y_labels(8)
        .light_line_style(WHITE)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .x_desc(x_desc)
        .y_desc("mean ΔE2000 against ground truth")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

/// Draws `chart`'s legend at `position`.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ErrorChart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())
}

/// The charts' coordinates: log cost, linear error.
type ErrorChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<
        plotters::coord::combinators::LogCoord<f64>,
        plotters::coord::types::RangedCoordf64,
    >,
>;

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    rows: &[Row],
    encoded: &[EncodedRow],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut materials: Vec<String> = rows.iter().map(|r| r.material.to_string()).collect();
    materials.dedup();
    let panels = root.split_evenly((1, materials.len().max(1)));
    let layouts: Vec<String> = {
        let mut v: Vec<String> = rows.iter().map(|r| r.layout.to_string()).collect();
        v.sort();
        v.dedup();
        v
    };
    for (panel, material) in panels.iter().zip(&materials) {
        let subset: Vec<&Row> = rows
            .iter()
            .filter(|r| &r.material.to_string() == material)
            .collect();
        let ranks: Vec<&EncodedRow> = encoded
            .iter()
            .filter(|k| &k.row.material.to_string() == material)
            .collect();
        let all = subset.iter().copied().chain(ranks.iter().map(|k| &k.row));
        let (xmin, xmax) = all.clone().fold((f64::MAX, f64::MIN), |(a, b), r| {
            (a.min(r.cpu_ns_per_sample), b.max(r.cpu_ns_per_sample))
        });
        let ymax = all.map(|r| r.delta_e_mean).fold(0.0, f64::max) * 1.1 + 1e-3;
        let mut chart = error_chart(
            panel,
            format!("{material}: error against cost"),
            xmin * 0.8..xmax * 1.25,
            ymax,
            "CPU reference sampler, ns per sample (log)",
        )?;
        for (k, layout) in layouts.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let points: Vec<(f64, f64)> = subset
                .iter()
                .filter(|r| &r.layout.to_string() == layout)
                .map(|r| (r.cpu_ns_per_sample, r.delta_e_mean))
                .collect();
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| e.to_string())?
                .label(layout.clone())
                .legend(move |(x, y)| Circle::new((x, y), 4, color.filled()));
        }
        if !ranks.is_empty() {
            let size = ranks[0].row.size;
            chart
                .draw_series(ranks.iter().map(|k| {
                    let p = (k.row.cpu_ns_per_sample, k.row.delta_e_mean);
                    EmptyElement::at(p)
                        + TriangleMarker::new((0, 0), 5, BLACK.filled())
                        + Text::new(k.label(), (6, -4), ("sans-serif", 11))
                }))
                .map_err(|e| e.to_string())?
                .label(format!("utia {size} encoded"))
                .legend(|(x, y)| TriangleMarker::new((x, y), 5, BLACK.filled()));
        }
        for i in pareto_front(&subset) {
            let r = subset[i];
            chart
                .draw_series(std::iter::once(Text::new(
                    label(r),
                    (r.cpu_ns_per_sample, r.delta_e_mean),
                    ("sans-serif", 11),
                )))
                .map_err(|e| e.to_string())?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Mean ΔE2000 against GPU MiB (log), one panel per material, one series per image size, each
/// point labelled with its encoding, the Pareto front joined by a line.
fn draw_encodings<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    encoded: &[EncodedRow],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut materials: Vec<String> = encoded.iter().map(|k| k.row.material.to_string()).collect();
    materials.dedup();
    let panels = root.split_evenly((1, materials.len().max(1)));
    let mib = |k: &EncodedRow| k.gpu_bytes as f64 / 1048576.0;
    for (panel, material) in panels.iter().zip(&materials) {
        let subset: Vec<&EncodedRow> = encoded
            .iter()
            .filter(|k| &k.row.material.to_string() == material)
            .collect();
        let (xmin, xmax) = subset.iter().fold((f64::MAX, f64::MIN), |(a, b), k| {
            (a.min(mib(k)), b.max(mib(k)))
        });
        let ymax = subset
            .iter()
            .map(|k| k.row.delta_e_mean)
            .fold(0.0, f64::max)
            * 1.15
            + 1e-3;
        let mut chart = error_chart(
            panel,
            format!("{material}: error against GPU memory"),
            xmin * 0.7..xmax * 1.5,
            ymax,
            "GPU MiB, every light resident (log)",
        )?;
        let mut sizes: Vec<u32> = subset.iter().map(|k| k.row.size).collect();
        sizes.sort_unstable();
        sizes.dedup();
        for (c, size) in sizes.iter().enumerate() {
            let color = Palette99::pick(c).to_rgba();
            let these: Vec<&EncodedRow> = subset
                .iter()
                .copied()
                .filter(|k| k.row.size == *size)
                .collect();
            chart
                .draw_series(these.iter().map(|k| {
                    EmptyElement::at((mib(k), k.row.delta_e_mean))
                        + Circle::new((0, 0), 4, color.filled())
                        + Text::new(k.encoding.to_string(), (6, -4), ("sans-serif", 11))
                }))
                .map_err(|e| e.to_string())?
                .label(format!("utia {size}"))
                .legend(move |(x, y)| Circle::new((x, y), 4, color.filled()));
            // The front: the least error at each cost or below.
            let mut order = these.clone();
            order.sort_by_key(|k| k.gpu_bytes);
            let mut best = f64::MAX;
            let front: Vec<(f64, f64)> = order
                .iter()
                .filter(|k| {
                    let better = k.row.delta_e_mean < best;
                    best = best.min(k.row.delta_e_mean);
                    better
                })
                .map(|k| (mib(k), k.row.delta_e_mean))
                .collect();
            chart
                .draw_series(LineSeries::new(front, color.stroke_width(1)))
                .map_err(|e| e.to_string())?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Registers the plots' font (registering twice fails harmlessly) and gives the width of a plot
/// of `panels` panels.
fn setup(panels: usize) -> u32 {
    let _ = plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        epaint_default_fonts::UBUNTU_LIGHT,
    );
    720 * panels.max(1) as u32
}

/// Number of distinct materials among `materials`.
fn count(materials: impl Iterator<Item = String>) -> usize {
    materials.collect::<std::collections::BTreeSet<_>>().len()
}

/// Writes the trade study's plot as PNG and SVG.
pub fn write(rows: &[Row], encoded: &[EncodedRow], png: &Path, svg: &Path) -> anyhow::Result<()> {
    let width = setup(count(rows.iter().map(|r| r.material.to_string())));
    draw(
        BitMapBackend::new(png, (width, 700)).into_drawing_area(),
        rows,
        encoded,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", png.display()))?;
    draw(
        SVGBackend::new(svg, (width, 700)).into_drawing_area(),
        rows,
        encoded,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", svg.display()))?;
    Ok(())
}

/// Writes the encodings' plot as PNG and SVG.
pub fn write_encodings(encoded: &[EncodedRow], png: &Path, svg: &Path) -> anyhow::Result<()> {
    let width = setup(1).max(900);
    draw_encodings(
        BitMapBackend::new(png, (width, 700)).into_drawing_area(),
        encoded,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", png.display()))?;
    draw_encodings(
        SVGBackend::new(svg, (width, 700)).into_drawing_area(),
        encoded,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", svg.display()))?;
    Ok(())
}
