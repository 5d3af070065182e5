//! `layout` (a layout's directions and atlas cells) and `weights` (the interpolation weights
//! btf-core computes for one direction).

use super::{fmt_deg, print_json, weights_json};
use btf_core::layout::AngularMethod;
use btf_core::{Layout, LayoutSpec, Spherical};
use clap::ValueEnum;
use serde_json::json;
use std::process::ExitCode;

/// Output formats of `layout`.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum TableFormat {
    /// `index,column,row_from_bottom,azimuth_deg,polar_deg`.
    Csv,
    /// An array of objects with the same fields.
    Json,
}

/// `layout` arguments.
#[derive(clap::Args, Debug)]
pub struct LayoutArgs {
    /// utia, ubo151 or uniform:AxP:MAX (e.g. uniform:16x8:55).
    layout: LayoutSpec,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    format: TableFormat,
}

/// Prints the directions in storage order with their atlas cells.
pub fn layout(a: LayoutArgs) -> anyhow::Result<ExitCode> {
    let layout = Layout::new(a.layout)?;
    let grid = layout.atlas_grid();
    // The atlas grid holds a cell for every direction.
    let cells = (0..layout.len() as u32).filter_map(|i| grid.cell(i));
    let rows = layout
        .directions()
        .iter()
        .zip(cells)
        .enumerate()
        .map(|(i, (d, cell))| {
            (
                i,
                cell.column,
                cell.row_from_bottom,
                fmt_deg(d.azimuth_deg()),
                fmt_deg(d.polar_deg()),
            )
        });
    match a.format {
        TableFormat::Csv => {
            println!("index,column,row_from_bottom,azimuth_deg,polar_deg");
            for (i, c, r, az, p) in rows {
                println!("{i},{c},{r},{az},{p}");
            }
        }
        TableFormat::Json => {
            let v: Vec<_> = rows
                .map(|(i, c, r, az, p)| {
                    json!({"index": i, "column": c, "row_from_bottom": r,
                           "azimuth_deg": az.parse::<f64>().unwrap_or(0.0),
                           "polar_deg": p.parse::<f64>().unwrap_or(0.0)})
                })
                .collect();
            print_json(&json!(v));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `weights` arguments.
#[derive(clap::Args, Debug)]
pub struct WeightsArgs {
    /// utia, ubo151 or uniform:AxP:MAX.
    #[arg(long)]
    layout: LayoutSpec,
    /// Polar angle of the query, degrees from the normal.
    #[arg(long, allow_hyphen_values = true)]
    polar: f32,
    /// Azimuth of the query, degrees from the tangent (counter-clockwise seen from above).
    #[arg(long, allow_hyphen_values = true)]
    azimuth: f32,
    /// nearest, barycentric or bilinear (uniform grids only). Default: the layout's own
    /// interpolation (bilinear for uniform grids, barycentric otherwise).
    #[arg(long)]
    method: Option<AngularMethod>,
    /// Print JSON: {"weights": [{"index": 3, "weight": 0.15, ...}, ...]}.
    #[arg(long)]
    json: bool,
}

/// Prints the indices and weights for one direction.
pub fn weights(a: WeightsArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        a.polar.is_finite() && a.azimuth.is_finite(),
        "--polar and --azimuth must be finite"
    );
    let layout = Layout::new(a.layout)?;
    let method = a.method.unwrap_or(layout.interpolation_method());
    let dir = Spherical::from_deg(a.polar, a.azimuth).to_dir();
    let w = layout
        .weights(dir, method)
        .map_err(|e| anyhow::anyhow!("--method: {e}"))?;
    if a.json {
        print_json(&json!({
            "layout": layout.spec().to_string(),
            "method": method,
            "query": {"polar_deg": a.polar, "azimuth_deg": a.azimuth},
            "weights": weights_json(&layout, &w),
        }));
    } else {
        println!("index  weight      polar_deg  azimuth_deg");
        for (i, x) in w.iter() {
            let d = layout.directions()[i as usize];
            println!(
                "{i:>5}  {x:<10.6}  {:>9}  {:>11}",
                fmt_deg(d.polar_deg()),
                fmt_deg(d.azimuth_deg())
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
