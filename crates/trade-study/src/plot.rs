//! The Pareto plot: error (mean ΔE2000) against cost (CPU ns per sample), one point per
//! configuration (factorised materials as their own series, labelled by rank), one panel per
//! material, the Pareto-optimal points labelled. Drawn with
//! plotters to PNG and SVG (text in egui's bundled Ubuntu font, so no system fonts are needed).

use super::study::{RankRow, Row};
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

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    rows: &[Row],
    rank_rows: &[RankRow],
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
        let ranks: Vec<&RankRow> = rank_rows
            .iter()
            .filter(|k| &k.row.material.to_string() == material)
            .collect();
        let all = subset.iter().copied().chain(ranks.iter().map(|k| &k.row));
        let (xmin, xmax) = all.clone().fold((f64::MAX, f64::MIN), |(a, b), r| {
            (a.min(r.cpu_ns_per_sample), b.max(r.cpu_ns_per_sample))
        });
        let ymax = all.map(|r| r.delta_e_mean).fold(0.0, f64::max) * 1.1 + 1e-3;
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{material}: error against cost"),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((xmin * 0.8..xmax * 1.25).log_scale(), 0.0..ymax)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_labels(8)
            .y_labels(8)
            .light_line_style(WHITE)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.1}"))
            .x_desc("CPU reference sampler, ns per sample (log)")
            .y_desc("mean ΔE2000 against ground truth")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, layout) in layouts.iter().enumerate() {
            let colour = Palette99::pick(k).to_rgba();
            let points: Vec<(f64, f64)> = subset
                .iter()
                .filter(|r| &r.layout.to_string() == layout)
                .map(|r| (r.cpu_ns_per_sample, r.delta_e_mean))
                .collect();
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                .map_err(|e| e.to_string())?
                .label(layout.clone())
                .legend(move |(x, y)| Circle::new((x, y), 4, colour.filled()));
        }
        if !ranks.is_empty() {
            let size = ranks[0].row.size;
            chart
                .draw_series(ranks.iter().map(|k| {
                    let p = (k.row.cpu_ns_per_sample, k.row.delta_e_mean);
                    EmptyElement::at(p)
                        + TriangleMarker::new((0, 0), 5, BLACK.filled())
                        + Text::new(format!("k={}", k.rank), (6, -4), ("sans-serif", 11))
                }))
                .map_err(|e| e.to_string())?
                .label(format!("utia {size} factorised (rank k)"))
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
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Writes the plot as PNG and SVG.
pub fn write(rows: &[Row], rank_rows: &[RankRow], png: &Path, svg: &Path) -> anyhow::Result<()> {
    // Registering twice fails harmlessly.
    let _ = plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        epaint_default_fonts::UBUNTU_LIGHT,
    );
    let width = 720
        * rows
            .iter()
            .map(|r| r.material.to_string())
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            .max(1) as u32;
    draw(
        BitMapBackend::new(png, (width, 520)).into_drawing_area(),
        rows,
        rank_rows,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", png.display()))?;
    draw(
        SVGBackend::new(svg, (width, 520)).into_drawing_area(),
        rows,
        rank_rows,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", svg.display()))?;
    Ok(())
}
