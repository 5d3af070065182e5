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

/// `viewer --write-web-factors DIR`: every built-in's environment factors, laid out as the viewer's
/// cache keeps them (so a viewer caching in DIR reads them instead of factorising), made once.
#[test]
fn web_factors_are_written_where_the_cache_reads_them() {
    let tmp = tempfile::tempdir().unwrap();
    let forms = tmp.path().join("forms");
    let write = || {
        cargo_bin_cmd!("viewer")
            .args(["--builtin-size", "16", "--write-web-factors"])
            .arg(&forms)
            .assert()
            .success()
    };
    let made = String::from_utf8(write().get_output().stdout.clone()).unwrap();
    assert_eq!(made.matches("factorised in").count(), 4, "{made}");
    let kept = String::from_utf8(write().get_output().stdout.clone()).unwrap();
    assert_eq!(kept.matches(": kept ").count(), 4, "{kept}");
    // Only the factors: no slices beside them.
    for built_in in std::fs::read_dir(&forms).unwrap() {
        let names: Vec<_> = std::fs::read_dir(built_in.unwrap().path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["environment-factors-r16"], "{names:?}");
    }
    let out = tmp.path().join("shot.png");
    cargo_bin_cmd!("viewer")
        .env("BTF_VIEWER_CACHE", &forms)
        .args(["--material", "leather", "--builtin-size", "16"])
        .args(["--size", "64x48", "--screenshot"])
        .arg(&out)
        .assert()
        .success()
        .stderr(
            predicate::str::contains("'leather' factorised for the environment")
                .and(predicate::str::contains("read from the cache"))
                .and(predicate::str::contains("factorising").not()),
        );
    // A file where the folder should be is refused, naming it.
    let blocked = tmp.path().join("blocked");
    std::fs::write(&blocked, "").unwrap();
    cargo_bin_cmd!("viewer")
        .args(["--builtin-size", "16", "--write-web-factors"])
        .arg(&blocked)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("blocked"));
}
