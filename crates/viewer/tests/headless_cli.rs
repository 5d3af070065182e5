//! `viewer ... --screenshot`: renders without a window and exits; bad inputs print an error naming
//! the file, still write the fallback image, and exit with 1.

use assert_cmd::cargo::cargo_bin_cmd;
use predicates::prelude::*;

#[test]
fn screenshots_render_and_bad_meshes_fall_back() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("shot.png");
    cargo_bin_cmd!("viewer")
        .env("BTF_VIEWER_CACHE", tmp.path().join("cache"))
        .args([
            "--scene",
            "plane",
            "--material",
            "test",
            "--light",
            "30,45",
            "--mode",
            "nearest",
            "--size",
            "64x48",
            "--screenshot",
        ])
        .arg(&out)
        .assert()
        .success();
    assert_eq!(image::open(&out).unwrap().width(), 64);
    let bad = tmp.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\n").unwrap();
    cargo_bin_cmd!("viewer")
        .env("BTF_VIEWER_CACHE", tmp.path().join("cache"))
        .args(["--material", "test", "--size", "64x48", "--mesh"])
        .arg(&bad)
        .arg("--screenshot")
        .arg(&out)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("bad.obj").and(predicate::str::contains("default cube")));
    assert!(out.exists());
    cargo_bin_cmd!("viewer")
        .args(["--size", "10x10", "--screenshot", "x.png"])
        .assert()
        .code(2);
}
