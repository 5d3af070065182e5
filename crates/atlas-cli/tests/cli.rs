//! End-to-end tests of every atlas-cli command and its errors (exit codes and one-line messages).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking"
)]

use assert_cmd::cargo::cargo_bin_cmd;
use predicates::prelude::*;
use serde_json::Value;
use std::path::Path;

fn cli() -> assert_cmd::Command {
    let mut c = cargo_bin_cmd!("atlas-cli");
    c.arg("--quiet");
    c
}

fn json_of(out: &[u8]) -> Value {
    serde_json::from_slice(out).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(out)))
}

/// A tiny synthetic package: 8 x 8 images, uniform 4 x 2 light grid, UTIA views.
fn synth(dir: &Path, name: &str, encoding: &str, lights: &str) -> std::path::PathBuf {
    let out = dir.join(name);
    cli()
        .args([
            "synth",
            "-m",
            "fabric",
            "--layout",
            "uniform:4x2:60",
            "--view-layout",
            "utia",
        ])
        .args([
            "--size",
            "8",
            "--encoding",
            encoding,
            "--lights",
            lights,
            "-o",
        ])
        .arg(&out)
        .assert()
        .success();
    out
}

fn manifest(pkg: &Path) -> Value {
    json_of(&std::fs::read(pkg.join("material.json")).unwrap())
}

#[test]
fn every_command_has_help() {
    for cmd in [
        "synth", "pack", "unpack", "inspect", "validate", "layout", "weights", "sample", "truth",
        "compress",
    ] {
        cli()
            .args([cmd, "--help"])
            .assert()
            .success()
            .stdout(predicate::str::contains("Usage"));
    }
    cli().arg("--help").assert().success();
    cli().arg("frobnicate").assert().code(2);
}

#[test]
fn utia_layout_equals_the_reference_table() {
    let out = cli()
        .args(["layout", "utia"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let reference = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/utia-atlas-layout.csv"
    ))
    .unwrap();
    assert_eq!(
        String::from_utf8(out).unwrap().trim_end(),
        reference.trim_end()
    );
}

#[test]
fn layout_formats_and_errors() {
    let out = cli()
        .args(["layout", "uniform:16x8:55", "--format", "json"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let rows = json_of(&out);
    assert_eq!(rows.as_array().unwrap().len(), 128);
    assert_eq!(rows[17]["polar_deg"], 6.875);
    assert_eq!(rows[17]["azimuth_deg"], 22.5);
    assert_eq!(rows[17]["column"], 1);
    assert_eq!(rows[17]["row_from_bottom"], 1);
    let ubo = cli()
        .args(["layout", "ubo151"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    assert_eq!(String::from_utf8(ubo).unwrap().lines().count(), 152);
    cli()
        .args(["layout", "uniform:16x8"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("uniform:AxP:MAX"));
}

#[test]
fn weights_reproduce_the_thesis_example() {
    let out = cli()
        .args([
            "weights",
            "--layout",
            "utia",
            "--polar",
            "27",
            "--azimuth",
            "110",
            "--method",
            "barycentric",
            "--json",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let v = json_of(&out);
    let mut idx: Vec<u64> = v["weights"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["index"].as_u64().unwrap())
        .collect();
    idx.sort();
    assert_eq!(idx, vec![3, 10, 11]);
    let sum: f64 = v["weights"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["weight"].as_f64().unwrap())
        .sum();
    assert!((sum - 1.0).abs() < 1e-5);
    let bilinear = cli()
        .args([
            "weights",
            "--layout",
            "uniform:16x8:55",
            "--polar",
            "10",
            "--azimuth",
            "-1e-9",
            "--json",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    assert_eq!(json_of(&bilinear)["method"], "bilinear");
    cli()
        .args([
            "weights",
            "--layout",
            "utia",
            "--polar",
            "10",
            "--azimuth",
            "0",
            "--method",
            "bilinear",
        ])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("--method").and(predicate::str::contains("uniform grid")));
}

#[test]
fn synth_inspect_validate_sample_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = synth(tmp.path(), "fabric", "linear_f32", "0,6");
    let info = json_of(
        &cli()
            .arg("inspect")
            .arg(&pkg)
            .arg("--json")
            .assert()
            .success()
            .get_output()
            .stdout,
    );
    assert_eq!(info["lights"], 8);
    assert_eq!(info["lights_present"], 2);
    assert_eq!(info["views"], 81);
    assert_eq!(info["bytes_per_slice_resident"], 81 * 8 * 8 * 3 * 4);
    assert!(info["bytes_on_disk"].as_u64().unwrap() > 0);
    cli()
        .arg("inspect")
        .arg(&pkg)
        .assert()
        .success()
        .stdout(predicate::str::contains("uniform:4x2:60"));
    cli().arg("validate").arg(&pkg).assert().success();

    // At a measured light (index 0: polar 0), a measured view (index 20: 45°, 20°) and a pixel
    // centre, nearest sampling returns the stored value, which is the generator's exact value.
    let query = [
        "--light",
        "0,90",
        "--view",
        "45,20",
        "--uv",
        "0.3125,0.6875",
    ];
    let sampled = json_of(
        &cli()
            .arg("sample")
            .arg(&pkg)
            .args(query)
            .args([
                "--view-interp",
                "nearest",
                "--light-interp",
                "nearest",
                "--spatial",
                "nearest",
                "--json",
            ])
            .assert()
            .success()
            .get_output()
            .stdout,
    );
    let truth = json_of(
        &cli()
            .args(["truth", "-m", "fabric", "--size", "8", "--json"])
            .args(query)
            .assert()
            .success()
            .get_output()
            .stdout,
    );
    assert_eq!(sampled["rgb"], truth["rgb"], "{sampled} vs {truth}");
    assert_eq!(sampled["light_weights"][0]["index"], 0);
    assert_eq!(sampled["view_weights"][0]["index"], 20);
    // A light the package lacks is a clear error.
    cli()
        .arg("sample")
        .arg(&pkg)
        .args([
            "--light",
            "30,270",
            "--view",
            "0,0",
            "--uv",
            "0,0",
            "--light-interp",
            "nearest",
        ])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("light 7 has no slice"));
}

#[test]
fn synth_refuses_bad_arguments() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let base = |extra: &[&str]| {
        let mut c = cli();
        c.args(["synth", "-m", "test", "-o"]).arg(&out).args(extra);
        if !extra.contains(&"--size") {
            c.args(["--size", "8"]);
        }
        c
    };
    base(&["--lights", "0,81"])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("--lights").and(predicate::str::contains("81")));
    base(&["--lights", "0,x"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--lights"));
    base(&["--layout", "uniform:0x8:55"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--layout"));
    base(&["--size", "0"])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("--size"));
    cli()
        .args(["synth", "-m", "velvet", "-o", "y"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("fabric"));
    // Nothing was left behind by the failures.
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);
    base(&["--lights", "3"]).assert().success();
    base(&["--lights", "3"])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("already exists"));
    base(&["--lights", "3", "--force"]).assert().success();
}

/// pack -> unpack -> pack gives byte-identical slice files, for 8-bit and HDR.
#[test]
fn pack_unpack_pack_round_trips_bit_exactly() {
    for encoding in ["srgb8", "linear_f16"] {
        let tmp = tempfile::tempdir().unwrap();
        let first = synth(tmp.path(), "first", encoding, "all");
        let images = tmp.path().join("images");
        cli()
            .arg("unpack")
            .arg(&first)
            .arg("-o")
            .arg(&images)
            .assert()
            .success();
        let ext = if encoding == "srgb8" { "png" } else { "exr" };
        assert!(
            images
                .join(format!("tl030_pl090_tv045_pv020.{ext}"))
                .exists()
        );
        assert_eq!(std::fs::read_dir(&images).unwrap().count(), 8 * 81);
        let second = tmp.path().join("second");
        let report = json_of(
            &cli()
                .arg("pack")
                .arg(&images)
                .arg("-o")
                .arg(&second)
                .arg("--json")
                .assert()
                .success()
                .get_output()
                .stdout,
        );
        assert_eq!(report["light_layout"], "uniform:4x2:60");
        assert_eq!(report["view_layout"], "utia");
        assert_eq!(report["images"], 8 * 81);
        let (a, b) = (manifest(&first), manifest(&second));
        assert_eq!(a["slices"], b["slices"], "{encoding}");
        assert_eq!(a["encoding"], b["encoding"]);
        // Per-view folders read back the same.
        let folders = tmp.path().join("folders");
        cli()
            .arg("unpack")
            .arg(&first)
            .arg("-o")
            .arg(&folders)
            .arg("--per-view-folders")
            .assert()
            .success();
        let third = tmp.path().join("third");
        cli()
            .arg("pack")
            .arg(&folders)
            .arg("-o")
            .arg(&third)
            .assert()
            .success();
        assert_eq!(manifest(&third)["slices"], a["slices"]);
    }
}

#[test]
fn pack_and_unpack_report_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    cli()
        .arg("pack")
        .arg(tmp.path().join("nope"))
        .arg("-o")
        .arg(tmp.path().join("o"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("nope"));
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    cli()
        .arg("pack")
        .arg(&empty)
        .arg("-o")
        .arg(tmp.path().join("o"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("no images named by their angles"));

    let pkg = synth(tmp.path(), "pkg", "srgb8", "all");
    let images = tmp.path().join("images");
    cli()
        .arg("unpack")
        .arg(&pkg)
        .arg("-o")
        .arg(&images)
        .assert()
        .success();
    cli()
        .arg("unpack")
        .arg(&pkg)
        .arg("-o")
        .arg(&images)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("already exists"));
    // A missing image names itself.
    std::fs::remove_file(images.join("tl030_pl090_tv045_pv020.png")).unwrap();
    cli()
        .arg("pack")
        .arg(&images)
        .arg("-o")
        .arg(tmp.path().join("o"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("tl030_pl090_tv045_pv020"));
    // A corrupt image found while packing leaves no partial package.
    cli()
        .arg("unpack")
        .arg(&pkg)
        .arg("-o")
        .arg(&images)
        .arg("--force")
        .assert()
        .success();
    let victim = images.join("tl030_pl090_tv045_pv020.png");
    let bytes = std::fs::read(&victim).unwrap();
    std::fs::write(&victim, &bytes[..bytes.len() - 12]).unwrap();
    cli()
        .arg("pack")
        .arg(&images)
        .arg("-o")
        .arg(tmp.path().join("o"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("tl030_pl090_tv045_pv020.png"));
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 3, "{leftovers:?}"); // empty, pkg, images
}

#[test]
fn validate_reports_every_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = synth(tmp.path(), "pkg", "srgb8", "all");
    std::fs::write(pkg.join("light_002.png"), b"garbage").unwrap();
    std::fs::remove_file(pkg.join("light_005.png")).unwrap();
    let out = cli()
        .arg("validate")
        .arg(&pkg)
        .arg("--json")
        .assert()
        .code(1)
        .get_output()
        .stdout
        .clone();
    let v = json_of(&out);
    assert_eq!(v["valid"], false);
    assert_eq!(v["slices_checked"], 8);
    let problems: Vec<String> = v["problems"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap().to_string())
        .collect();
    assert_eq!(problems.len(), 2, "{problems:?}");
    assert!(
        problems[0].contains("light_002.png") && problems[0].contains("checksum"),
        "{problems:?}"
    );
    assert!(problems[1].contains("light_005.png"), "{problems:?}");
    cli()
        .arg("validate")
        .arg(tmp.path().join("nothing"))
        .assert()
        .code(1);
    cli()
        .arg("inspect")
        .arg(tmp.path().join("nothing"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("nothing: No such file"));
}

#[test]
fn truth_is_finite_at_the_extremes() {
    for (light, view) in [
        ("0,0", "89.99,359.9999"),
        ("120,0", "0,0"),
        ("75,360", "-5,10"),
    ] {
        let v = json_of(
            &cli()
                .args([
                    "truth", "-m", "grass", "--size", "16", "--light", light, "--view", view,
                    "--uv", "1e6,-3", "--json",
                ])
                .assert()
                .success()
                .get_output()
                .stdout,
        );
        for c in v["rgb"].as_array().unwrap() {
            assert!(c.as_f64().unwrap().is_finite());
        }
    }
}

#[test]
fn compress_reports_ratio_and_psnr_and_writes_dfmf_that_packs() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = synth(tmp.path(), "full", "srgb8", "all");
    let run = |rank: &str, out: &Path| {
        json_of(
            &cli()
                .args(["compress", "--rank", rank, "--json", "-o"])
                .arg(out)
                .arg(&pkg)
                .assert()
                .success()
                .get_output()
                .stdout,
        )
    };
    let low = run("1", &tmp.path().join("k1"));
    let high = run("12", &tmp.path().join("k12"));
    assert_eq!(high["terms"], "rank 12 in srgb");
    let (psnr_low, psnr_high) = (
        low["psnr_db"].as_f64().unwrap(),
        high["psnr_db"].as_f64().unwrap(),
    );
    assert!(
        psnr_high > psnr_low + 3.0,
        "rank 12 {psnr_high} dB vs rank 1 {psnr_low} dB"
    );
    // 8 lights x 81 views of 8 x 8 x 3 bytes, against (12 maps of 8 x 8 x 3 + 648 x 12) halves.
    let ratio = 8.0 * 81.0 * 192.0 / ((12.0 * 192.0 + 648.0 * 12.0) * 2.0);
    assert!((high["compression_ratio"].as_f64().unwrap() - ratio).abs() < 1e-9);
    assert!(tmp.path().join("k12/spatial.f16").is_file());
    // A factorised package inspects as one.
    cli()
        .args(["inspect"])
        .arg(tmp.path().join("k12"))
        .assert()
        .success()
        .stdout(predicate::str::contains("factorised package"));
    // Output exists: refused without --force.
    cli()
        .args(["compress", "-o"])
        .arg(tmp.path().join("k12"))
        .arg(&pkg)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("already exists"));
    // A DFMF file, packed back into images.
    let btf = tmp.path().join("m.btf");
    let dfmf = run("12", &btf);
    assert_eq!(dfmf["terms"], "rank 12 in linear");
    let packed = tmp.path().join("from-btf");
    let report = json_of(
        &cli()
            .args(["pack", "--json", "-o"])
            .arg(&packed)
            .arg(&btf)
            .assert()
            .success()
            .get_output()
            .stdout,
    );
    assert_eq!(report["lights"], 8);
    assert_eq!(report["views"], 81);
    // Kept as its factors: no bigger than the file (the file also holds singular values and
    // directions).
    assert_eq!(report["kind"], "factorised");
    let file_bytes = std::fs::metadata(&btf).unwrap().len() as f64;
    assert!(report["bytes_written"].as_f64().unwrap() <= 1.2 * file_bytes);
    cli().arg("validate").arg(&packed).assert().success();
    // A truncated DFMF file: named, exit 1.
    let bytes = std::fs::read(&btf).unwrap();
    std::fs::write(&btf, &bytes[..bytes.len() / 2]).unwrap();
    cli()
        .args(["pack", "-o"])
        .arg(tmp.path().join("bad"))
        .arg(&btf)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("m.btf").and(predicate::str::contains("truncated")));
    // A package missing lights cannot be compressed.
    let partial = synth(tmp.path(), "partial", "srgb8", "0,1");
    cli()
        .args(["compress", "-o"])
        .arg(tmp.path().join("p"))
        .arg(&partial)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("light 2 has no slice"));
}

/// The console session of issue 16: every command that takes a material takes each kind (image
/// package, folder of UTIA-style images, factorised package with shared terms, Bonn `.btf`
/// file, factorised package with a `.btf` file's own terms) and prints what a user expects.
#[test]
fn every_command_accepts_every_material_kind() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let images = synth(t, "images", "srgb8", "all");
    let ok = |args: &[&str], paths: &[&Path]| {
        let mut c = cli();
        c.args(args);
        for p in paths {
            c.arg(p);
        }
        c.assert().success().get_output().stdout.clone()
    };
    let folder = t.join("folder");
    ok(&["unpack", "-o"], &[&folder, &images]);
    let shared = t.join("shared");
    ok(&["compress", "--rank", "4", "-o"], &[&shared, &images]);
    let btf = t.join("m.btf");
    ok(&["compress", "--rank", "4", "-o"], &[&btf, &images]);
    let per_channel = t.join("per-channel");
    ok(&["pack", "-o"], &[&per_channel, &btf]);
    let archive = t.join("UBO_FABRIC.zip");
    let package = btf_core::package::Package::open(&images).unwrap();
    let jpeg = btf_core::bonn_archive::ImageFormat::Jpeg { quality: 95 };
    btf_core::bonn_archive::write_bonn_archive(&archive, &package, jpeg).unwrap();
    let kinds = [
        (&images, "image package"),
        (&folder, "folder of UTIA-style images"),
        (&archive, "Bonn UBO2003/ATRIUM zip archive"),
        (&shared, "factorised package"),
        (&btf, "Bonn DFMF file"),
        (&per_channel, "factorised package"),
    ];
    for (i, (path, kind)) in kinds.into_iter().enumerate() {
        let inspect = json_of(&ok(&["inspect", "--json"], &[path]));
        assert!(
            inspect["kind"].as_str().unwrap().starts_with(kind),
            "{inspect}"
        );
        assert_eq!(inspect["lights"], 8, "{kind}");
        let valid = json_of(&ok(&["validate", "--json"], &[path]));
        assert_eq!(valid["valid"], true, "{kind}: {valid}");
        let sample = json_of(&ok(
            &[
                "sample", "--light", "30,100", "--view", "27,110", "--uv", "0.2,0.3", "--json",
            ],
            &[path],
        ));
        let rgb: Vec<f64> = sample["rgb"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!(
            rgb.iter().all(|c| c.is_finite() && *c >= 0.0) && rgb.iter().any(|c| *c > 0.01),
            "{kind}: {rgb:?}"
        );
        ok(&["unpack", "-o"], &[&t.join(format!("unpacked{i}")), path]);
        ok(
            &["compress", "--rank", "2", "-o"],
            &[&t.join(format!("k2-{i}")), path],
        );
        let packed = t.join(format!("packed{i}"));
        ok(&["pack", "--decode", "-o"], &[&packed, path]);
        ok(&["validate"], &[&packed]);
    }
    // --decode counts what it clamps (higher terms make these RGB factors dip below zero).
    let utia16 = t.join("utia16");
    ok(&["synth", "-m", "fabric", "--size", "16", "-o"], &[&utia16]);
    let btf12 = t.join("m12.btf");
    ok(&["compress", "--rank", "8", "-o"], &[&btf12, &utia16]);
    let report = json_of(&ok(
        &["pack", "--decode", "--json", "-o"],
        &[&t.join("dec"), &btf12],
    ));
    assert!(report["clamped_values"].as_u64().unwrap() > 0, "{report}");
    assert!(report["estimated_bytes"].as_u64().unwrap() >= 8 * 81 * 64 * 3 * 4);
    // Not a material: said plainly.
    let stray = t.join("notes.txt");
    std::fs::write(&stray, "x").unwrap();
    cli()
        .arg("inspect")
        .arg(&stray)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("notes.txt: not a material"));
}

/// Two processes writing one output at once: one wins whole, the other fails cleanly with
/// "already exists", and no temporary directory is left (docs/reliability.md).
#[test]
fn two_processes_writing_one_output_one_wins_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("raced");
    let spawn = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_atlas-cli"))
            .args(["--quiet", "synth", "-m", "test", "--size", "16", "-o"])
            .arg(&out)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let outputs = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
    let won = outputs.iter().filter(|o| o.status.success()).count();
    assert_eq!(won, 1, "{outputs:?}");
    let lost = outputs.iter().find(|o| !o.status.success()).unwrap();
    let message = String::from_utf8_lossy(&lost.stderr);
    assert!(message.contains("already exists"), "{message}");
    cli().arg("validate").arg(&out).assert().success();
    let names: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["raced"], "no temporary left");
}

#[test]
fn compress_lpca_clusters_texels_and_reports_gpu_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = synth(tmp.path(), "full", "srgb8", "all");
    let run = |args: &[&str], out: &Path| {
        json_of(
            &cli()
                .args(["compress", "--json", "-o"])
                .arg(out)
                .args(args)
                .arg(&pkg)
                .assert()
                .success()
                .get_output()
                .stdout,
        )
    };
    let svd = run(&["--rank", "2"], &tmp.path().join("svd"));
    let lpca = run(
        &["--method", "lpca", "--clusters", "4", "--rank", "2"],
        &tmp.path().join("lpca"),
    );
    assert_eq!(
        (svd["method"].as_str(), svd["clusters"].as_u64()),
        (Some("svd"), Some(1))
    );
    assert_eq!(lpca["method"], "lpca");
    assert_eq!(lpca["terms"], "4 clusters of rank 2 in srgb");
    // Four bases fit the material better than one, for four times the coefficients.
    let (p_svd, p_lpca) = (
        svd["psnr_db"].as_f64().unwrap(),
        lpca["psnr_db"].as_f64().unwrap(),
    );
    assert!(p_lpca > p_svd + 1.0, "lpca {p_lpca} dB vs svd {p_svd} dB");
    // 8 lights x 81 views of 8 x 8 x 3 bytes against (2 maps of 8 x 8 x 3 + 4 x 648 x 2) halves
    // and a byte per texel.
    let ratio = 8.0 * 81.0 * 192.0 / ((2.0 * 192.0 + 4.0 * 648.0 * 2.0) * 2.0 + 64.0);
    assert!((lpca["compression_ratio"].as_f64().unwrap() - ratio).abs() < 1e-9);
    let bytes = |j: &serde_json::Value, key: &str| j[key].as_u64().unwrap();
    assert!(bytes(&lpca, "gpu_bytes") > bytes(&svd, "gpu_bytes"));
    // What fitted mode with interpolated views adds on the GPU: a global basis's 64 x 64 map of
    // nine moments (one texel per pair at rank 2); clusters have none.
    assert_eq!(bytes(&svd, "gpu_bytes_fitted_moment_map"), 64 * 64 * 9 * 16);
    assert_eq!(bytes(&lpca, "gpu_bytes_fitted_moment_map"), 0);
    // Version 4, inspected as clustered; no DFMF form.
    assert_eq!(
        manifest(&tmp.path().join("lpca"))["format_version"].as_u64(),
        Some(4)
    );
    cli()
        .args(["inspect"])
        .arg(tmp.path().join("lpca"))
        .assert()
        .success()
        .stdout(predicate::str::contains("4 clusters of rank 2"));
    cli()
        .args(["compress", "--method", "lpca", "-o"])
        .arg(tmp.path().join("no.btf"))
        .arg(&pkg)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("no DFMF form"));
}

#[test]
fn compress_quantised_and_auto_write_version_5_packages() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = synth(tmp.path(), "full", "srgb8", "all");
    let run = |args: &[&str], out: &Path| {
        json_of(
            &cli()
                .args(["compress", "--json", "-o"])
                .arg(out)
                .args(args)
                .arg(&pkg)
                .assert()
                .success()
                .get_output()
                .stdout,
        )
    };
    let lpca = run(
        &["--method", "lpca", "--clusters", "4", "--rank", "2"],
        &tmp.path().join("lpca"),
    );
    let q8 = run(
        &["--method", "quantised", "--clusters", "4", "--rank", "2"],
        &tmp.path().join("q8"),
    );
    let bc5 = run(
        &[
            "--method",
            "quantised",
            "--clusters",
            "4",
            "--rank",
            "2",
            "--maps",
            "bc5",
        ],
        &tmp.path().join("bc5"),
    );
    assert_eq!(q8["method"], "quantised");
    assert_eq!(q8["map_format"], "unorm8");
    assert_eq!(bc5["map_format"], "bc5");
    assert_eq!(q8["basis"], "ycc");
    assert_eq!(
        q8["terms"],
        "4 clusters of rank 2, quantised (unorm8 maps, ycc basis) in srgb"
    );
    let num = |j: &serde_json::Value, key: &str| j[key].as_f64().unwrap();
    // A byte per value where local PCA keeps two: about twice the ratio; BC5 maps more still.
    assert!(num(&q8, "compression_ratio") > 1.8 * num(&lpca, "compression_ratio"));
    assert!(num(&bc5, "compression_ratio") > num(&q8, "compression_ratio"));
    assert!(num(&q8, "gpu_bytes") < num(&lpca, "gpu_bytes"));
    assert!(num(&q8, "delta_e2000_vs_input").is_finite());
    // 8 lights x 81 views of 8 x 8 x 3 bytes against 3 x 2 maps of 8 x 8 bytes, 4 x 648 x 2
    // coefficients, 4 x (12 + 8) bytes of ranges and scales, and a byte per texel.
    let stored = 3.0 * 2.0 * 64.0 + 4.0 * 648.0 * 2.0 + 4.0 * (12.0 + 8.0) + 64.0;
    assert!((num(&q8, "compression_ratio") - 8.0 * 81.0 * 192.0 / stored).abs() < 1e-9);
    assert_eq!(
        manifest(&tmp.path().join("q8"))["format_version"].as_u64(),
        Some(5)
    );
    // inspect describes them and their bytes; validate reads them; sample samples them.
    let inspect = json_of(
        &cli()
            .args(["inspect", "--json"])
            .arg(tmp.path().join("bc5"))
            .assert()
            .success()
            .get_output()
            .stdout,
    );
    assert_eq!(inspect["terms"]["form"], "quantised");
    assert_eq!(inspect["terms"]["map_format"], "bc5");
    assert_eq!(inspect["gpu_bytes"], bc5["gpu_bytes"]);
    cli()
        .args(["inspect"])
        .arg(tmp.path().join("q8"))
        .assert()
        .success()
        .stdout(
            predicate::str::contains("quantised (unorm8 maps")
                .and(predicate::str::contains("on the GPU")),
        );
    cli()
        .args(["validate"])
        .arg(tmp.path().join("bc5"))
        .assert()
        .success();
    cli()
        .args([
            "sample", "--light", "30,100", "--view", "27,110", "--uv", "0.25,0.5",
        ])
        .arg(tmp.path().join("q8"))
        .assert()
        .success();
    // The encoder's choice for a ratio: at least that ratio, the candidates named.
    let auto = run(
        &["--method", "auto", "--target-ratio", "40"],
        &tmp.path().join("auto"),
    );
    assert_eq!(auto["method"], "auto");
    assert!(num(&auto, "compression_ratio") >= 40.0);
    let candidates = auto["candidates"].as_array().unwrap();
    assert_eq!(candidates.len(), 2, "{auto}");
    // Refusals: no DFMF form, a target without auto, auto without a target, one out of reach.
    let refused = |args: &[&str], out: &str, what: &str| {
        cli()
            .args(["compress", "-o"])
            .arg(tmp.path().join(out))
            .args(args)
            .arg(&pkg)
            .assert()
            .code(1)
            .stderr(predicate::str::contains(what));
    };
    refused(&["--method", "quantised"], "no.btf", "no DFMF form");
    refused(&["--target-ratio", "40"], "no", "take --method auto");
    refused(&["--method", "auto"], "no", "needs --target-ratio");
    refused(
        &["--method", "auto", "--target-ratio", "1e9"],
        "no",
        "no quantised encoding meets",
    );
    assert!(!tmp.path().join("no").exists());
}

#[test]
fn compress_block_formats_write_packages_of_gpu_layers() {
    let tmp = tempfile::tempdir().unwrap();
    let srgb = synth(tmp.path(), "srgb", "srgb8", "all");
    let hdr = synth(tmp.path(), "hdr", "linear_f16", "all");
    let run = |method: &str, input: &Path| {
        let out = tmp.path().join(method);
        let report = json_of(
            &cli()
                .args(["compress", "--method", method, "--json", "-o"])
                .arg(&out)
                .arg(input)
                .assert()
                .success()
                .get_output()
                .stdout,
        );
        (out, report)
    };
    let (bc1, r1) = run("bc1", &srgb);
    let (_, r7) = run("bc7", &srgb);
    let (bc6h, r6) = run("bc6h", &hdr);
    // 8 lights x 81 views of 8 x 8: BC1 is 6:1 against 8-bit RGB, BC7 3:1.
    assert_eq!(r1["compression_ratio"].as_f64(), Some(6.0));
    assert_eq!(r7["compression_ratio"].as_f64(), Some(3.0));
    assert_eq!(r1["raw_8bit_bytes"].as_u64(), Some(8 * 81 * 8 * 8 * 3));
    // The GPU holds more than the blocks (gutters), and BC7 beats BC1.
    let gpu = r1["gpu_bytes"].as_u64().unwrap();
    assert!(gpu > r1["compressed_bytes"].as_u64().unwrap());
    assert_eq!(r7["gpu_bytes"].as_u64(), Some(2 * gpu));
    let (p1, p7) = (
        r1["psnr_db"].as_f64().unwrap(),
        r7["psnr_db"].as_f64().unwrap(),
    );
    assert!(p7 > p1 && p1 > 20.0, "bc1 {p1} dB, bc7 {p7} dB");
    assert!(r6["psnr_db"].as_f64().unwrap() > 20.0, "{r6}");
    assert!(r1["peak_memory_mib"].as_f64().unwrap() > 0.0);
    // Format version 2, inspected and validated as such.
    let m = manifest(&bc1);
    assert_eq!(
        (m["format_version"].as_u64(), m["block_format"].as_str()),
        (Some(2), Some("bc1"))
    );
    assert!(bc6h.join("light_000.bc6h").is_file());
    cli()
        .args(["inspect"])
        .arg(&bc1)
        .assert()
        .success()
        .stdout(predicate::str::contains(
            "version 2, slices stored as bc1 GPU layers",
        ));
    cli().args(["validate"]).arg(&bc1).assert().success();
    // A format that cannot hold the material, and a .btf output, are refused before writing.
    cli()
        .args(["compress", "--method", "bc6h", "-o"])
        .arg(tmp.path().join("no"))
        .arg(&srgb)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("bc6h"));
    cli()
        .args(["compress", "--method", "bc1", "-o"])
        .arg(tmp.path().join("no.btf"))
        .arg(&srgb)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("holds factors"));
    cli()
        .args(["compress", "--method", "bc2", "-o"])
        .arg(tmp.path().join("no"))
        .arg(&srgb)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("not a method"));
    assert!(!tmp.path().join("no").exists());
}

/// A damaged Bonn archive: `pack` names the entry it could not read and leaves no output.
#[test]
fn pack_of_a_damaged_archive_names_the_entry_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let images = synth(tmp.path(), "images", "srgb8", "all");
    let archive = tmp.path().join("UBO_FABRIC.zip");
    let package = btf_core::package::Package::open(&images).unwrap();
    let jpeg = btf_core::bonn_archive::ImageFormat::Jpeg { quality: 95 };
    btf_core::bonn_archive::write_bonn_archive(&archive, &package, jpeg).unwrap();
    let inspect = cli().arg("inspect").arg(&archive).assert().success();
    let text = String::from_utf8_lossy(&inspect.get_output().stdout).into_owned();
    assert!(text.contains("Bonn UBO2003/ATRIUM zip archive"), "{text}");
    assert!(text.contains("8x8 srgb8 (JPEG files)"), "{text}");
    // Damage the last light's entries (the scan reads headers only; pack reads them all).
    let mut bytes = std::fs::read(&archive).unwrap();
    let central = bytes.windows(4).position(|w| w == b"PK\x01\x02").unwrap();
    for b in &mut bytes[central - 3000..central - 100] {
        *b = !*b;
    }
    std::fs::write(&archive, &bytes).unwrap();
    let out = tmp.path().join("packed");
    cli()
        .args(["pack", "-o"])
        .arg(&out)
        .arg(&archive)
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "UBO_FABRIC.zip/UBO2003/MANYFILES/",
        ));
    assert!(!out.exists());
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
