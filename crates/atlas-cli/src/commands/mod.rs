//! One module per group of subcommands, plus the output helpers they share.

pub mod compress;
pub mod inspect;
pub mod layout;
pub mod pack;
pub mod query;
pub mod synth;
pub mod unpack;

use btf_core::utia_dir::UtiaReadOptions;
use btf_core::{AngularWeights, AnyMaterial, Layout};
use serde_json::{Value, json};
use std::path::Path;

/// Opens a material of any kind (image or factorised package, Bonn `.btf` or `.zip`, UTIA-style
/// folder).
pub fn open(path: &Path) -> anyhow::Result<AnyMaterial> {
    // btf-core's errors name the path and the problem.
    Ok(btf_core::open_material(path, &UtiaReadOptions::default())?)
}

/// Prints a JSON value (pretty) to stdout.
pub fn print_json(value: &Value) {
    // A Value's alternate Display is serde_json's pretty printer.
    println!("{value:#}");
}

/// An angle for tables: rounded to 1e-4°, without trailing zeros (`60`, `6.875`, `22.5`).
pub fn fmt_deg(deg: f32) -> String {
    let rounded = (deg as f64 * 1e4).round() / 1e4;
    let s = format!("{rounded:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// Weights as JSON rows with the measured direction of each index.
pub fn weights_json(layout: &Layout, weights: &AngularWeights) -> Value {
    let rows: Vec<Value> = weights
        .iter()
        .map(|(index, weight)| {
            let d = layout.directions()[index as usize];
            json!({
                "index": index,
                "weight": weight,
                "polar_deg": fmt_deg(d.polar_deg()).parse::<f64>().unwrap_or(0.0),
                "azimuth_deg": fmt_deg(d.azimuth_deg()).parse::<f64>().unwrap_or(0.0),
            })
        })
        .collect();
    Value::Array(rows)
}

#[cfg(test)]
mod tests {
    #[test]
    fn degrees_print_like_the_reference_table() {
        use super::fmt_deg;
        assert_eq!(fmt_deg(60.0), "60");
        assert_eq!(fmt_deg(344.99997), "345");
        assert_eq!(fmt_deg(6.875), "6.875");
        assert_eq!(fmt_deg(22.5), "22.5");
        assert_eq!(fmt_deg(-0.00001), "0");
    }
}
