//! The trade study end to end, at its CI size (`--quick`): the report, the CSVs and the plots
//! are written, every value is finite, and an unrelated output directory is refused.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking"
)]

use assert_cmd::cargo::cargo_bin_cmd;
use predicates::prelude::*;

fn cli() -> assert_cmd::Command {
    let mut c = cargo_bin_cmd!("trade-study");
    c.arg("--quiet");
    c
}

/// The encoded rows of `csv`: raw, bc1, bc7, svd k=2 and k=4, local PCA (4 clusters of 2
/// terms), the same quantised with 8-bit and BC5 maps, and the encoder's choice for 40:1, in
/// that order, each costing and keeping what its encoding should.
fn check_encodings(csv: &str) {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let encoded: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| !f[col("encoding")].is_empty())
        .collect();
    let names: Vec<&str> = encoded.iter().map(|f| f[col("encoding")]).collect();
    assert_eq!(
        names[..8],
        [
            "raw",
            "bc1",
            "bc7",
            "svd k=2",
            "svd k=4",
            "lpca c=4 k=2",
            "q8 c=4 k=2 unorm8",
            "q8 c=4 k=2 bc5"
        ]
    );
    // The auto row says what it chose.
    assert!(names[8].starts_with("auto 40:1 (c="), "{names:?}");
    assert_eq!(names.len(), 9);
    let num = |i: usize, name: &str| encoded[i][col(name)].parse::<f64>().unwrap();
    let (raw, bc1, bc7, k2, k4, lpca, q8, bc5, auto) = (0, 1, 2, 3, 4, 5, 6, 7, 8);
    // Quantised: about half local PCA's bytes, BC5 maps fewer still, and within a little of its
    // fit; the encoder's choice meets its ratio.
    assert!(num(q8, "compression_ratio") > 1.8 * num(lpca, "compression_ratio"));
    assert!(num(bc5, "compression_ratio") > num(q8, "compression_ratio"));
    assert!(num(q8, "psnr_vs_input_db") > num(lpca, "psnr_vs_input_db") - 1.0);
    assert!(num(auto, "compression_ratio") >= 40.0);
    // Four bases of two terms fit better than one of two, and cost more coefficients.
    assert!(num(lpca, "psnr_vs_input_db") > num(k2, "psnr_vs_input_db"));
    assert!(num(lpca, "compression_ratio") < num(k2, "compression_ratio"));
    assert_eq!(num(raw, "compression_ratio"), 1.0);
    assert_eq!(num(bc1, "compression_ratio"), 6.0);
    assert_eq!(num(bc7, "compression_ratio"), 3.0);
    assert!(num(k2, "compression_ratio") > num(k4, "compression_ratio"));
    assert!(num(bc1, "gpu_bytes") < num(bc7, "gpu_bytes"));
    assert!(num(bc7, "gpu_bytes") < num(raw, "gpu_bytes"));
    assert!(encoded[raw][col("psnr_vs_input_db")].is_empty());
    assert!(num(bc7, "psnr_vs_input_db") > num(bc1, "psnr_vs_input_db"));
    assert!(num(k4, "psnr_vs_input_db") > num(k2, "psnr_vs_input_db"));
    for (i, row) in encoded.iter().enumerate() {
        assert!(num(i, "delta_e2000_mean").is_finite(), "{row:?}");
    }
}

#[test]
fn encodings_alone_write_their_report_csv_and_plot() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("encodings");
    cli()
        .args(["--quick", "--encodings", "-o"])
        .arg(&out)
        .assert()
        .success();
    let csv = std::fs::read_to_string(out.join("encodings.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 9, "{csv}");
    check_encodings(&csv);
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(readme.contains("| fabric | 16 | bc7 |"), "{readme}");
    assert!(readme.contains("--quick --encodings"), "{readme}");
    assert!(readme.contains("## The frontier"), "{readme}");
    for f in ["gpu_bytes_fabric.png", "gpu_bytes_fabric.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 1000, "{f}");
    }
    assert!(!out.join("tradeoff.csv").exists());
}

/// `--encoding` picks rows; BC6H holds the same capture in half floats, at BC7's bytes.
#[test]
fn chosen_encodings_alone_and_bc6h_of_an_hdr_capture() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bc6h");
    cli()
        .args([
            "--quick",
            "--encodings",
            "--encoding",
            "raw",
            "--encoding",
            "bc6h",
            "-o",
        ])
        .arg(&out)
        .assert()
        .success();
    let csv = std::fs::read_to_string(out.join("encodings.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let names: Vec<&str> = rows.iter().map(|r| r[col("encoding")]).collect();
    assert_eq!(names, ["raw", "bc6h"], "{csv}");
    let bc6h = &rows[1];
    assert_eq!(bc6h[col("compression_ratio")], "3.00");
    assert!(
        bc6h[col("psnr_vs_input_db")].parse::<f64>().unwrap() > 30.0,
        "{csv}"
    );
    assert!(
        bc6h[col("delta_e2000_mean")]
            .parse::<f64>()
            .unwrap()
            .is_finite()
    );
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(
        readme.contains("--encoding raw --encoding bc6h"),
        "{readme}"
    );
    // A name that is not an encoding is refused by clap, with the list.
    cli()
        .args(["--quick", "--encodings", "--encoding", "lpca:8", "-o"])
        .arg(tmp.path().join("no"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("q8:CxK"));
}

#[test]
fn tradeoff_quick_writes_the_report_csv_and_plots() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("tradeoff");
    cli().args(["--quick", "-o"]).arg(&out).assert().success();
    let csv = std::fs::read_to_string(out.join("tradeoff.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for column in [
        "psnr_db",
        "ssim",
        "delta_e2000_mean",
        "flip_mean",
        "cpu_ns_per_sample",
        "gpu_x_pbr",
        "bytes_full",
    ] {
        assert!(header.contains(&column), "{column} missing from {header:?}");
    }
    // Two layouts x 12 modes, and the encodings of the full capture (`check_encodings`), every
    // value finite.
    assert_eq!(csv.lines().count(), 1 + 24 + 9);
    check_encodings(&csv);
    let psnr = header.iter().position(|c| *c == "psnr_db").unwrap();
    for line in csv.lines().skip(1) {
        let v: f64 = line.split(',').nth(psnr).unwrap().parse().unwrap();
        assert!(v.is_finite() && v > 5.0, "{line}");
    }
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(
        readme.contains("Recommended default sampling mode"),
        "{readme}"
    );
    assert!(
        readme.contains("| 0 |"),
        "the stability table reports no NaN/Inf: {readme}"
    );
    for f in ["pareto.png", "pareto.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 1000, "{f}");
    }
    // Lookup maps: two layouts x three configurations (64², 256², 256² with a tap threshold);
    // a finer map is closer to the exact weights, and the threshold drops taps.
    let maps = std::fs::read_to_string(out.join("lookup_maps.csv")).unwrap();
    let header: Vec<&str> = maps.lines().next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = maps
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 6, "{maps}");
    let at = |r: &Vec<&str>, name: &str| -> f64 {
        r[header.iter().position(|c| *c == name).unwrap()]
            .parse()
            .unwrap()
    };
    for pair in rows.chunks(3) {
        assert!(at(&pair[1], "max_weight_error") < at(&pair[0], "max_weight_error"));
        assert!(at(&pair[2], "pairs_per_sample") < at(&pair[1], "pairs_per_sample"));
        for r in pair {
            assert!(at(r, "delta_e2000_mean").is_finite());
        }
    }
    assert!(readme.contains("Lookup maps"), "{readme}");
    // Rerunning replaces the previous study; an unrelated directory needs --force.
    cli().args(["--quick", "-o"]).arg(&out).assert().success();
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    cli()
        .args(["--quick", "-o"])
        .arg(&other)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("already exists"));
}

/// The environment rows at CI size: each view's ten methods against the ground truth, every
/// figure finite, progressive mode's error falling with frames, above exact mode's, and fitted
/// mode within reach of exact mode's in the linear factor space.
#[test]
fn environment_rows_against_the_ground_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("environment");
    cli()
        .args(["--quick", "--environment", "-o"])
        .arg(&out)
        .assert()
        .success();
    let csv = std::fs::read_to_string(out.join("environment.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 10, "{csv}");
    let error = |view: &str, method: &str| -> f64 {
        csv.lines()
            .find(|l| l.starts_with(&format!("fabric,16,{view},\"{method}\"")))
            .unwrap_or_else(|| panic!("{view} {method} in {csv}"))
            .rsplit(',')
            .nth(2)
            .unwrap()
            .parse()
            .unwrap()
    };
    for view in ["0", "60"] {
        let exact = error(view, "factorised rank 16, exact");
        let progressive = |frames: u32| {
            error(
                view,
                &format!("factorised rank 16, progressive 1/frame, {frames} frames"),
            )
        };
        for e in [
            exact,
            progressive(1),
            progressive(64),
            error(view, "image, 81 directions"),
        ] {
            assert!(e.is_finite() && e >= 0.0, "{csv}");
        }
        assert!(progressive(64) < progressive(16), "{csv}");
        assert!(progressive(16) < progressive(1), "{csv}");
        assert!(exact < progressive(64), "{csv}");
        let linear = error(view, "factorised rank 16 linear space, exact");
        let fitted = error(view, "factorised rank 16 linear space, fitted");
        assert!(fitted.is_finite() && error(view, "factorised rank 16, fitted").is_finite());
        assert!(fitted < linear + 1.5, "{csv}");
    }
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(readme.contains("--quick --environment"), "{readme}");
}
