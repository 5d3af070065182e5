//! Faults on purpose: slice files that change under a package the renderer is streaming, a slice
//! source that panics, outputs that fail half-way or that two writers race for, and
//! decompression bombs. Each must end in a clear error or a logged fallback, never a panic, a
//! hang, a half-written output or an unbounded allocation.

use crate::common;
#[path = "../../benches/common/memory.rs"]
mod memory;

use btf_core::package::{Package, write_package};
use btf_core::synth::{MaterialKind, SynthSource, capture};
use btf_core::{BtfError, Encoding, LayoutSpec, LightSlice, MaterialInfo, SliceSource};
use render::{BtfMaterial, Material, RenderOptions};
use std::path::Path;
use std::sync::Arc;

/// A full UTIA package of the test material at 8 px.
fn package(dir: &Path) -> std::path::PathBuf {
    let source = SynthSource::new(
        MaterialKind::Test,
        1,
        LayoutSpec::Utia81,
        LayoutSpec::Utia81,
        8,
        Encoding::Srgb8,
    )
    .unwrap();
    let btf = capture(&source, &(0..81).collect::<Vec<u32>>()).unwrap();
    write_package(&btf, dir.join("pkg"), false).unwrap()
}

/// A sphere needs many lights: prepares it (waiting for the loader) twice and returns the log.
fn stream(renderer: &mut render::Renderer, material: &Arc<BtfMaterial>) -> Vec<String> {
    let scene = common::sphere_scene(Material::Btf(material.clone()), RenderOptions::default());
    let mut log = Vec::new();
    for _ in 0..2 {
        renderer.prepare(&scene, true);
        renderer.render_to_image(&scene, 48, 32).expect("a frame");
        log.extend(renderer.take_log().into_iter().map(|e| e.note.to_string()));
    }
    log
}

#[test]
fn slices_deleted_truncated_or_corrupted_after_opening_fail_alone_and_are_logged_once() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = package(tmp.path());
    let opened = Package::open(&pkg).unwrap();
    // After opening: one deleted, one truncated, one corrupted with its length kept.
    let file = |l: u32| pkg.join(format!("light_{l:03}.png"));
    std::fs::remove_file(file(0)).unwrap();
    let bytes = std::fs::read(file(1)).unwrap();
    std::fs::write(file(1), &bytes[..bytes.len() / 2]).unwrap();
    let mut bytes = std::fs::read(file(2)).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0xff;
    std::fs::write(file(2), &bytes).unwrap();
    let material = BtfMaterial::new("faulty", Arc::new(opened), 1.0);
    let mut renderer = common::renderer();
    let log = stream(&mut renderer, &material);
    let report = renderer.residency(material.id()).unwrap();
    let mut failed = report.failed.clone();
    failed.sort_unstable();
    assert_eq!(failed, [0, 1, 2], "{report:?}");
    assert!(report.resident_lights.len() > 10, "the others still stream");
    assert_eq!(report.pending, 0);
    for l in 0..3 {
        let lines: Vec<_> = log
            .iter()
            .filter(|m| m.contains(&format!("light slice {l} failed")))
            .collect();
        assert_eq!(lines.len(), 1, "light {l} logged once: {log:?}");
        assert!(
            lines[0].contains(&format!("light_{l:03}.png")),
            "{}",
            lines[0]
        );
    }
    assert!(log.iter().any(|m| m.contains("checksum")), "{log:?}");
}

/// A source that panics on one light and fails on another.
struct Panicky(Package);

impl SliceSource for Panicky {
    fn info(&self) -> &MaterialInfo {
        self.0.info()
    }
    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError> {
        match light {
            0 => panic!("a bug in a slice source"),
            1 => Err(BtfError::NotResident { light }),
            _ => self.0.load_slice(light),
        }
    }
}

#[test]
fn a_panicking_slice_source_fails_that_slice_and_the_loader_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let pkg = Package::open(package(tmp.path())).unwrap();
    let material = BtfMaterial::new("panicky", Arc::new(Panicky(pkg)), 1.0);
    let mut renderer = common::renderer();
    // `prepare` with blocking waits for the loader: a dead loader would hang or drop slices.
    let log = stream(&mut renderer, &material);
    let report = renderer.residency(material.id()).unwrap();
    assert!(
        report.failed.contains(&0) && report.failed.contains(&1),
        "{report:?}"
    );
    assert!(report.resident_lights.len() > 10, "{report:?}");
    assert!(
        log.iter()
            .any(|m| m.contains("light slice 0") && m.contains("panicked: a bug in a slice source")),
        "{log:?}"
    );
    assert!(!log.iter().any(|m| m.contains("loader stopped")), "{log:?}");
}

#[test]
fn a_write_that_fails_half_way_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out.bin");
    // The disk filling up, as the writer sees it.
    let full = || std::io::Error::from_raw_os_error(28);
    let err = btf_core::atomic::write_file(&out, |w| {
        use std::io::Write;
        w.write_all(&[7; 100_000])?;
        Err(full())
    })
    .unwrap_err();
    assert!(err.to_string().contains("No space left"), "{err}");
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
    assert!(left.is_empty(), "nothing left behind: {left:?}");
    // A package whose source fails half-way: no package, no partial directory.
    let pkg = Package::open(package(tmp.path())).unwrap();
    std::fs::remove_file(pkg.dir().join("light_040.png")).unwrap();
    let all: Vec<u32> = (0..81).collect();
    let copy = tmp.path().join("copy");
    assert!(btf_core::package::write_from_source(&pkg, &all, &copy, false, &|| {}).is_err());
    let names: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["pkg"], "no partial output next to the source");
}

#[test]
fn two_writers_of_one_output_one_wins_whole_and_the_other_fails_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let source = Package::open(package(tmp.path())).unwrap();
    let all: Vec<u32> = (0..81).collect();
    let out = tmp.path().join("raced");
    for round in 0..3 {
        let _ = std::fs::remove_dir_all(&out);
        let results: Vec<Result<_, BtfError>> = std::thread::scope(|s| {
            let a = s
                .spawn(|| btf_core::package::write_from_source(&source, &all, &out, false, &|| {}));
            let b = s
                .spawn(|| btf_core::package::write_from_source(&source, &all, &out, false, &|| {}));
            vec![a.join().unwrap(), b.join().unwrap()]
        });
        let won = results.iter().filter(|r| r.is_ok()).count();
        assert_eq!(won, 1, "round {round}: {results:?}");
        let lost = results.iter().find_map(|r| r.as_ref().err()).unwrap();
        assert!(lost.refuses_to_replace(), "round {round}: {lost}");
        let written = Package::open(&out).unwrap();
        assert!(
            written.validate().is_empty(),
            "the winner's package is whole"
        );
        let leftovers = std::fs::read_dir(tmp.path())
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with('.')
            })
            .count();
        assert_eq!(leftovers, 0, "round {round}: no temporary directories left");
    }
}

/// A PNG header declaring `width x height` RGB8, with a token of compressed data.
fn png_bomb(width: u32, height: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8], data: &[u8]) {
        out.extend((data.len() as u32).to_be_bytes());
        let start = out.len();
        out.extend(kind);
        out.extend(data);
        let crc = crc32(&out[start..]);
        out.extend(crc.to_be_bytes());
    }
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend(height.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    chunk(&mut png, b"IHDR", &ihdr);
    // A zlib stream of a few zero bytes: the pixels are "there" for a decoder that trusts the
    // header.
    chunk(
        &mut png,
        b"IDAT",
        &[0x78, 0x9c, 0x63, 0x60, 0x00, 0x00, 0x00, 0x02, 0x00, 0x01],
    );
    chunk(&mut png, b"IEND", &[]);
    png
}

/// Set in the child process that runs [`decompression_bombs_are_refused_before_allocating`] alone.
const ALONE: &str = "BTF_TEST_ALONE";

#[test]
fn decompression_bombs_are_refused_before_allocating() {
    // Peak memory is the process's, and this binary runs every cross-crate test in parallel: the
    // measured part runs alone, in a child process of this same binary.
    if std::env::var_os(ALONE).is_none() {
        let name = "faults::decompression_bombs_are_refused_before_allocating";
        let child = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", name, "--nocapture", "--test-threads=1"])
            .env(ALONE, "1")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&child.stdout);
        let stderr = String::from_utf8_lossy(&child.stderr);
        assert!(child.status.success(), "{stdout}\n{stderr}");
        assert!(
            stdout.contains("1 passed"),
            "the child ran no test: {stdout}"
        );
        eprint!("{stderr}");
        return;
    }
    let before = memory::peak_mib();
    let path = Path::new("bomb.png");
    let err = btf_core::codec::decode_image(path, &png_bomb(60_000, 60_000), None).unwrap_err();
    assert!(err.to_string().contains("60000x60000"), "{err}");
    // An OpenEXR header declaring the same: written with a real header, then its size edited.
    let exr = {
        let small = btf_core::codec::encode_image(
            Path::new("x.exr"),
            &btf_core::codec::RgbImage {
                width: 2,
                height: 2,
                data: btf_core::material::SliceData::LinearF32(vec![1.0; 12]),
            },
        )
        .unwrap();
        // dataWindow and displayWindow are box2i attributes: (0, 0, 1, 1); make them 59999.
        let mut bytes = small.clone();
        let mut edited = 0;
        for name in [&b"dataWindow\0box2i\0"[..], &b"displayWindow\0box2i\0"[..]] {
            let at = bytes.windows(name.len()).position(|w| w == name).unwrap() + name.len() + 4;
            for k in [2, 3] {
                bytes[at + 4 * k..at + 4 * k + 4].copy_from_slice(&59_999i32.to_le_bytes());
            }
            edited += 1;
        }
        assert_eq!(edited, 2);
        bytes
    };
    let err = btf_core::codec::decode_image(Path::new("bomb.exr"), &exr, None).unwrap_err();
    assert!(err.to_string().contains("60000x60000"), "{err}");
    // A DFMF file declaring 2^31 directions.
    let tmp = tempfile::tempdir().unwrap();
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dfmf/rgb_f16.btf");
    let mut bytes = std::fs::read(good).unwrap();
    let d = btf_core::dfmf::Dfmf::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dfmf/rgb_f16.btf"),
    )
    .unwrap();
    // The view count follows the header, whose size is its first word after the signature.
    let header = u32::from_le_bytes(bytes[9..13].try_into().unwrap()) as usize;
    let at = 9 + header;
    assert_eq!(
        u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize,
        d.views.len()
    );
    bytes[at..at + 4].copy_from_slice(&(1u32 << 31).to_le_bytes());
    let bomb = tmp.path().join("bomb.btf");
    std::fs::write(&bomb, &bytes).unwrap();
    for err in [
        btf_core::dfmf::Dfmf::read(&bomb).unwrap_err(),
        btf_core::dfmf::import(&bomb).unwrap_err(),
    ] {
        assert!(err.to_string().contains("2147483648"), "{err}");
    }
    let grown = memory::peak_mib() - before;
    eprintln!("peak memory grew by {grown:.1} MiB refusing the three bombs");
    // NaN where the platform does not report peak memory.
    assert!(
        grown.is_nan() || grown < 64.0,
        "peak memory grew by {grown:.1} MiB"
    );
}
