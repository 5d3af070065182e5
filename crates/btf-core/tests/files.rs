//! Material files: package round trips, selective loading, atomic writing, the UTIA-style
//! directory reader, and one test per kind of bad input.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking"
)]

use btf_core::codec::{RgbImage, encode_image};
use btf_core::layout::{LayoutSpec, UniformGrid};
use btf_core::material::SliceData;
use btf_core::package::{MANIFEST_FILE, Package, PackageWriter, write_package};
use btf_core::utia_dir::{AzimuthOrientation, UtiaDir, UtiaReadOptions, utia_file_stem};
use btf_core::{Btf, Encoding, Layout, LightSlice, MaterialInfo, Problem, SliceSource};
use std::path::{Path, PathBuf};

const SMALL_GRID: LayoutSpec = LayoutSpec::Uniform(UniformGrid {
    azimuth_steps: 4,
    polar_steps: 2,
    max_polar_deg: 60.0,
});

fn info(encoding: Encoding, light: LayoutSpec, view: LayoutSpec) -> MaterialInfo {
    MaterialInfo {
        name: "test".into(),
        light_layout: light,
        view_layout: view,
        image_width: 5,
        image_height: 3,
        encoding,
    }
}

/// A distinctive value per (light, view, texel, channel).
fn value(light: u32, view: u32, i: usize) -> f32 {
    ((light * 7 + view * 3) as usize + i) as f32 * 0.013 % 1.0 + 1e-6
}

fn slice_for(info: &MaterialInfo, light: u32) -> LightSlice {
    let views = Layout::new(info.view_layout.clone()).unwrap().len() as u32;
    let mut s = LightSlice::zeroed(info.encoding, views, info.image_width, info.image_height);
    let per_view = (info.image_width * info.image_height * 3) as usize;
    for view in 0..views {
        for i in 0..per_view {
            let o = view as usize * per_view + i;
            s.data_mut().set_linear(
                o,
                value(light, view, i)
                    * if info.encoding == Encoding::Srgb8 {
                        1.0
                    } else {
                        1e3
                    },
            );
        }
    }
    s
}

fn full_btf(info: &MaterialInfo) -> Btf {
    let mut btf = Btf::new(info.clone()).unwrap();
    for l in 0..btf.light_layout().len() as u32 {
        btf.insert_slice(l, slice_for(info, l)).unwrap();
    }
    btf
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn packages_round_trip_bit_exactly_in_every_encoding() {
    let tmp = tempfile::tempdir().unwrap();
    for encoding in [Encoding::Srgb8, Encoding::LinearF16, Encoding::LinearF32] {
        let info = info(encoding, SMALL_GRID, LayoutSpec::Utia81);
        let btf = full_btf(&info);
        let out = tmp.path().join(format!("pkg-{encoding}"));
        write_package(&btf, &out, false).unwrap();
        let pkg = Package::open(&out).unwrap();
        assert_eq!(pkg.manifest().info, info);
        assert_eq!(pkg.available_lights(), (0..8).collect::<Vec<_>>());
        assert_eq!(pkg.atlas_grid().columns, 9);
        assert!(pkg.validate().is_empty());
        let back = pkg.load(&(0..8).collect::<Vec<_>>()).unwrap();
        for l in 0..8 {
            assert_eq!(back.slice(l), btf.slice(l), "{encoding} light {l}");
        }
        let ext = if encoding == Encoding::Srgb8 {
            "png"
        } else {
            "exr"
        };
        assert!(out.join(format!("light_000.{ext}")).exists());
    }
    // Nothing but the packages is left in the parent directory (no temporary folders).
    assert_eq!(
        entries(tmp.path()),
        ["pkg-linear_f16", "pkg-linear_f32", "pkg-srgb8"]
    );
}

#[test]
fn only_the_requested_slices_are_read() {
    let tmp = tempfile::tempdir().unwrap();
    let info = info(Encoding::Srgb8, SMALL_GRID, SMALL_GRID);
    let out = tmp.path().join("pkg");
    write_package(&full_btf(&info), &out, false).unwrap();
    // Destroy every slice file except light 5's: loading light 5 alone must still work.
    for l in (0..8).filter(|&l| l != 5) {
        std::fs::remove_file(out.join(format!("light_{l:03}.png"))).unwrap();
    }
    let pkg = Package::open(&out).unwrap();
    let btf = pkg.load(&[5]).unwrap();
    assert_eq!(btf.resident_lights(), vec![5]);
    assert_eq!(btf.resident_bytes(), btf.bytes_per_slice());
    let err = pkg.load(&[4]).unwrap_err();
    assert!(err.to_string().contains("light_004.png"), "{err}");
    assert_eq!(pkg.validate().len(), 7);
}

#[test]
fn a_package_in_memory_reads_and_checks_as_on_disk() {
    let tmp = tempfile::tempdir().unwrap();
    let info = info(Encoding::Srgb8, SMALL_GRID, SMALL_GRID);
    let btf = full_btf(&info);
    let out = tmp.path().join("pkg");
    write_package(&btf, &out, false).unwrap();
    let files = || -> std::collections::HashMap<String, Vec<u8>> {
        entries(&out)
            .into_iter()
            .map(|name| (name.clone(), std::fs::read(out.join(&name)).unwrap()))
            .collect()
    };
    // The manifest names every slice file to fetch.
    let manifest = std::fs::read_to_string(out.join(MANIFEST_FILE)).unwrap();
    let mut slices = entries(&out);
    slices.retain(|name| name != MANIFEST_FILE);
    assert_eq!(btf_core::package::listed_files(&manifest), slices);
    assert!(btf_core::package::listed_files("not json").is_empty());
    let name = Path::new("https://example.invalid/pkg");
    let opened = btf_core::open_package_files(name, files()).unwrap();
    assert_eq!(opened.kind(), "image package");
    let pkg = Package::from_files(name, files()).unwrap();
    assert_eq!(pkg.manifest(), Package::open(&out).unwrap().manifest());
    for l in 0..8 {
        assert_eq!(pkg.load_slice(l).unwrap(), *btf.slice(l).unwrap());
    }
    // A damaged download fails its checksum, a missing one names its file, a missing manifest
    // names the manifest.
    let mut damaged = files();
    damaged.get_mut("light_002.png").unwrap()[40] ^= 1;
    damaged.remove("light_006.png");
    let pkg = Package::from_files(name, damaged).unwrap();
    let e = pkg.load_slice(2).unwrap_err().to_string();
    assert!(e.contains("light_002.png") && e.contains("checksum"), "{e}");
    let e = pkg.load_slice(6).unwrap_err().to_string();
    assert!(e.contains("light_006.png"), "{e}");
    let mut no_manifest = files();
    no_manifest.remove(MANIFEST_FILE);
    let e = Package::from_files(name, no_manifest)
        .unwrap_err()
        .to_string();
    assert!(e.contains("material.json"), "{e}");
}

#[test]
fn a_subset_capture_is_a_valid_package() {
    let tmp = tempfile::tempdir().unwrap();
    let info = info(Encoding::Srgb8, LayoutSpec::Utia81, SMALL_GRID);
    let writer = PackageWriter::create(tmp.path().join("pkg"), info.clone(), false).unwrap();
    writer.write_slice(3, &slice_for(&info, 3)).unwrap();
    writer.write_slice(70, &slice_for(&info, 70)).unwrap();
    let out = writer.finish().unwrap();
    let pkg = Package::open(&out).unwrap();
    assert_eq!(pkg.available_lights(), vec![3, 70]);
    let err = pkg.load_slice(4).unwrap_err();
    assert_eq!(err.problem(), Some(&Problem::MissingSlice(4)));
}

#[test]
fn unfinished_writers_leave_nothing_and_existing_output_needs_force() {
    let tmp = tempfile::tempdir().unwrap();
    let info = info(Encoding::Srgb8, SMALL_GRID, SMALL_GRID);
    let out = tmp.path().join("pkg");
    {
        let writer = PackageWriter::create(&out, info.clone(), false).unwrap();
        writer.write_slice(0, &slice_for(&info, 0)).unwrap();
        // Dropped without finish(): an interrupted run.
    }
    assert!(entries(tmp.path()).is_empty(), "{:?}", entries(tmp.path()));
    write_package(&full_btf(&info), &out, false).unwrap();
    let err = write_package(&full_btf(&info), &out, false).unwrap_err();
    assert_eq!(err.problem(), Some(&Problem::OutputExists));
    assert!(err.to_string().contains("pkg"), "{err}");
    write_package(&full_btf(&info), &out, true).unwrap();
    assert_eq!(entries(tmp.path()), ["pkg"]);
    // A slice of the wrong shape is refused.
    let writer = PackageWriter::create(tmp.path().join("other"), info.clone(), false).unwrap();
    assert!(
        writer
            .write_slice(0, &LightSlice::zeroed(Encoding::Srgb8, 8, 4, 3))
            .is_err()
    );
}

/// Writes a package, then edits `material.json` with `edit`, returning the open error.
fn open_after(edit: impl FnOnce(&mut serde_json::Value, &Path)) -> btf_core::BtfError {
    let tmp = tempfile::tempdir().unwrap();
    let info = info(Encoding::Srgb8, SMALL_GRID, SMALL_GRID);
    let out = tmp.path().join("pkg");
    write_package(&full_btf(&info), &out, false).unwrap();
    let path = out.join(MANIFEST_FILE);
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut json, &out);
    std::fs::write(&path, json.to_string()).unwrap();
    let err = Package::open(&out)
        .and_then(|p| p.load_slice(0).map(|_| ()))
        .unwrap_err();
    // Every error names a file inside the package.
    assert!(err.to_string().contains("pkg"), "{err}");
    err
}

#[test]
fn bad_manifests_are_named_and_explained() {
    let e = open_after(|j, _| j["format_version"] = 3.into());
    assert!(
        matches!(e.problem(), Some(Problem::Version { found: 3, .. })),
        "{e}"
    );
    // Version 2 is the block-compressed variant: it needs its block format.
    let e = open_after(|j, _| j["format_version"] = 2.into());
    assert!(
        e.to_string()
            .contains("format version 2 needs a block_format"),
        "{e}"
    );
    let e = open_after(|j, _| {
        j.as_object_mut().unwrap().remove("image_width");
    });
    assert!(matches!(e.problem(), Some(Problem::Manifest(_))), "{e}");
    let e = open_after(|j, _| j["image_width"] = 100_000.into());
    assert!(
        matches!(e.problem(), Some(Problem::AbsurdDimensions { .. })),
        "{e}"
    );
    let e = open_after(|j, _| j["atlas"]["columns"] = 1.into());
    assert!(matches!(e.problem(), Some(Problem::BadAtlas { .. })), "{e}");
    let e = open_after(
        |j, _| j["light_layout"] = serde_json::json!({"kind": "uniform", "azimuth_steps": 0, "polar_steps": 2, "max_polar_deg": 60.0}),
    );
    assert!(matches!(e.problem(), Some(Problem::Layout(_))), "{e}");
    let e = open_after(|j, _| j["slices"][1]["light"] = 0.into());
    assert_eq!(e.problem(), Some(&Problem::DuplicateSlice(0)));
    let e = open_after(|j, _| j["slices"][1]["light"] = 99.into());
    assert!(
        matches!(
            e.problem(),
            Some(Problem::LightOutOfRange { light: 99, .. })
        ),
        "{e}"
    );
    for escape in ["../outside.png", "/etc/passwd", ""] {
        let e = open_after(|j, _| j["slices"][0]["file"] = escape.into());
        assert!(
            matches!(e.problem(), Some(Problem::PathEscapes(_))),
            "{escape}: {e}"
        );
    }
    let e = open_after(|j, _| j["slices"][0]["sha256"] = "00".into());
    assert!(matches!(e.problem(), Some(Problem::Checksum { .. })), "{e}");
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join(MANIFEST_FILE), b"{ not json").unwrap();
    let e = Package::open(tmp.path()).unwrap_err();
    assert!(matches!(e.problem(), Some(Problem::Manifest(_))), "{e}");
    assert!(e.to_string().contains(MANIFEST_FILE), "{e}");
    let e = Package::open(tmp.path().join("missing")).unwrap_err();
    assert!(
        matches!(e, btf_core::BtfError::Io { .. }) && e.to_string().contains("missing"),
        "{e}"
    );
}

#[cfg(unix)]
#[test]
fn a_symlink_out_of_the_package_is_refused() {
    let outside = tempfile::tempdir().unwrap();
    let e = open_after(|j, dir| {
        let target = outside.path().join("x.png");
        std::fs::copy(dir.join("light_000.png"), &target).unwrap();
        std::os::unix::fs::symlink(&target, dir.join("link.png")).unwrap();
        j["slices"][0]["file"] = "link.png".into();
    });
    assert!(matches!(e.problem(), Some(Problem::PathEscapes(_))), "{e}");
}

/// Replaces slice 0's file by `bytes` and fixes its checksum, so the decoder sees them.
fn with_slice_bytes(bytes: Vec<u8>) -> btf_core::BtfError {
    open_after(move |j, dir| {
        std::fs::write(dir.join("light_000.png"), &bytes).unwrap();
        use sha2::Digest as _;
        let hex: String = sha2::Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        j["slices"][0]["sha256"] = hex.into();
    })
}

#[test]
fn bad_slice_images_are_named_and_explained() {
    let e = with_slice_bytes(b"\x89PNG\r\n\x1a\ngarbage".to_vec());
    assert!(matches!(e.problem(), Some(Problem::CorruptImage(_))), "{e}");
    assert!(e.to_string().contains("light_000.png"), "{e}");
    let small = RgbImage {
        width: 4,
        height: 4,
        data: SliceData::zeroed(Encoding::Srgb8, 48),
    };
    let e = with_slice_bytes(encode_image(Path::new("x"), &small).unwrap());
    assert!(
        matches!(e.problem(), Some(Problem::WrongImageSize { .. })),
        "{e}"
    );
    let hdr = RgbImage {
        width: 20,
        height: 6,
        data: SliceData::zeroed(Encoding::LinearF32, 360),
    };
    let e = with_slice_bytes(encode_image(Path::new("x"), &hdr).unwrap());
    assert!(
        matches!(e.problem(), Some(Problem::WrongEncoding { .. })),
        "{e}"
    );
}

// ---- UTIA-style directories ----

fn write_png(path: &Path, w: u32, h: u32, fill: u8) {
    let img = RgbImage {
        width: w,
        height: h,
        data: SliceData::Srgb8(vec![fill; (w * h * 3) as usize]),
    };
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, encode_image(path, &img).unwrap()).unwrap();
}

/// Writes one PNG per (light, view) of `light x view`, in per-view folders when `folders`.
fn utia_dir(root: &Path, light: &LayoutSpec, view: &LayoutSpec, folders: bool) -> Vec<PathBuf> {
    let (l, v) = (
        Layout::new(light.clone()).unwrap(),
        Layout::new(view.clone()).unwrap(),
    );
    let mut paths = Vec::new();
    for (li, ld) in l.directions().iter().enumerate() {
        for (vi, vd) in v.directions().iter().enumerate() {
            let stem = utia_file_stem(*ld, *vd);
            let dir = if folders {
                root.join(&stem[12..])
            } else {
                root.to_path_buf()
            };
            let path = dir.join(format!("{stem}.png"));
            write_png(&path, 4, 2, (li * 10 + vi) as u8);
            paths.push(path);
        }
    }
    paths
}

#[test]
fn utia_directories_are_read_flat_or_per_view() {
    for folders in [false, true] {
        let tmp = tempfile::tempdir().unwrap();
        let view = LayoutSpec::Uniform(UniformGrid {
            azimuth_steps: 6,
            polar_steps: 3,
            max_polar_deg: 75.0,
        });
        utia_dir(tmp.path(), &SMALL_GRID, &view, folders);
        std::fs::write(tmp.path().join("README.txt"), "not an image").unwrap();
        let dir = UtiaDir::open(tmp.path(), &UtiaReadOptions::default()).unwrap();
        assert_eq!(dir.info().light_layout, SMALL_GRID);
        assert_eq!(dir.info().view_layout, view);
        assert_eq!((dir.info().image_width, dir.info().image_height), (4, 2));
        assert_eq!(dir.report().images, 8 * 18);
        assert_eq!(dir.report().ignored.len(), 1);
        let s = dir.load_slice(5).unwrap();
        // Light 5, view 7 was filled with 57.
        assert_eq!(
            s.data(),
            &SliceData::Srgb8((0..18u32).flat_map(|v| vec![(50 + v) as u8; 24]).collect())
        );
    }
}

#[test]
fn the_utia_81_layout_is_recognised() {
    let tmp = tempfile::tempdir().unwrap();
    let light = LayoutSpec::Utia81;
    let view = LayoutSpec::Measured {
        directions: vec![btf_core::Spherical::from_deg(0.0, 0.0)],
    };
    utia_dir(tmp.path(), &light, &view, false);
    let dir = UtiaDir::open(tmp.path(), &UtiaReadOptions::default()).unwrap();
    assert_eq!(dir.info().light_layout, LayoutSpec::Utia81);
    assert!(
        matches!(dir.info().view_layout, LayoutSpec::Measured { ref directions } if directions.len() == 1)
    );
}

#[test]
fn clockwise_orientation_mirrors_the_azimuths() {
    let tmp = tempfile::tempdir().unwrap();
    utia_dir(tmp.path(), &SMALL_GRID, &SMALL_GRID, false);
    let ccw = UtiaDir::open(tmp.path(), &UtiaReadOptions::default()).unwrap();
    let cw = UtiaDir::open(
        tmp.path(),
        &UtiaReadOptions {
            orientation: AzimuthOrientation::Clockwise,
            ..UtiaReadOptions::default()
        },
    )
    .unwrap();
    // Light index 5 is (30°, 90°) counter-clockwise; read clockwise, the file named 90° is at
    // 270°, index 7, so index 5 now comes from the file named 270°.
    assert!(
        ccw.image_path(5, 0)
            .to_string_lossy()
            .contains("tl030_pl090")
    );
    assert!(
        cw.image_path(5, 0)
            .to_string_lossy()
            .contains("tl030_pl270")
    );
    assert!(
        cw.image_path(4, 0)
            .to_string_lossy()
            .contains("tl030_pl000")
    );
}

#[test]
fn bad_utia_directories_are_named_and_explained() {
    let open = |root: &Path| UtiaDir::open(root, &UtiaReadOptions::default()).unwrap_err();
    // Empty.
    let tmp = tempfile::tempdir().unwrap();
    assert_eq!(open(tmp.path()).problem(), Some(&Problem::NoImages));
    // Unreadable (missing) directory.
    let e = open(&tmp.path().join("nope"));
    assert!(
        matches!(e, btf_core::BtfError::Io { .. }) && e.to_string().contains("nope"),
        "{e}"
    );
    // Missing image.
    let tmp = tempfile::tempdir().unwrap();
    let paths = utia_dir(tmp.path(), &SMALL_GRID, &SMALL_GRID, false);
    std::fs::remove_file(&paths[9]).unwrap();
    let e = open(tmp.path());
    assert!(
        matches!(e.problem(), Some(Problem::MissingAngles { count: 1, .. })),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains(paths[9].file_stem().unwrap().to_str().unwrap()),
        "{e}"
    );
    // Duplicate: the same angles flat and in a view folder.
    let tmp = tempfile::tempdir().unwrap();
    let paths = utia_dir(tmp.path(), &SMALL_GRID, &SMALL_GRID, false);
    let dup = tmp
        .path()
        .join("tv000_pv000")
        .join(paths[0].file_name().unwrap());
    write_png(&dup, 4, 2, 0);
    assert!(matches!(
        open(tmp.path()).problem(),
        Some(Problem::DuplicateAngles { .. })
    ));
    // Mixed sizes.
    let tmp = tempfile::tempdir().unwrap();
    let paths = utia_dir(tmp.path(), &SMALL_GRID, &SMALL_GRID, false);
    write_png(&paths[3], 8, 2, 0);
    assert!(matches!(
        open(tmp.path()).problem(),
        Some(Problem::MixedImageSizes { .. })
    ));
    // Mixed encodings: one EXR among PNGs.
    let tmp = tempfile::tempdir().unwrap();
    let paths = utia_dir(tmp.path(), &SMALL_GRID, &SMALL_GRID, false);
    std::fs::remove_file(&paths[3]).unwrap();
    let exr = RgbImage {
        width: 4,
        height: 2,
        data: SliceData::zeroed(Encoding::LinearF16, 24),
    };
    let exr_path = paths[3].with_extension("exr");
    std::fs::write(&exr_path, encode_image(&exr_path, &exr).unwrap()).unwrap();
    assert!(matches!(
        open(tmp.path()).problem(),
        Some(Problem::MixedEncodings { .. })
    ));
    // Wrong channel count.
    let tmp = tempfile::tempdir().unwrap();
    let paths = utia_dir(tmp.path(), &SMALL_GRID, &SMALL_GRID, false);
    let mut grey = Vec::new();
    use image::ImageEncoder as _;
    image::codecs::png::PngEncoder::new(&mut grey)
        .write_image(&[0; 8], 4, 2, image::ExtendedColorType::L8)
        .unwrap();
    std::fs::write(&paths[2], grey).unwrap();
    let e = open(tmp.path());
    assert!(matches!(e.problem(), Some(Problem::PixelFormat(_))), "{e}");
    assert!(
        e.to_string()
            .contains(paths[2].file_name().unwrap().to_str().unwrap()),
        "{e}"
    );
    // Corrupt image (valid header, broken data): found when the slice is loaded.
    let tmp = tempfile::tempdir().unwrap();
    let paths = utia_dir(tmp.path(), &SMALL_GRID, &SMALL_GRID, false);
    let bytes = std::fs::read(&paths[0]).unwrap();
    std::fs::write(&paths[0], &bytes[..bytes.len() - 20]).unwrap();
    let dir = UtiaDir::open(tmp.path(), &UtiaReadOptions::default()).unwrap();
    let e = dir.load_slice(0).unwrap_err();
    assert!(matches!(e.problem(), Some(Problem::CorruptImage(_))), "{e}");
    // NaN in an EXR.
    let tmp = tempfile::tempdir().unwrap();
    let mut nan = RgbImage {
        width: 4,
        height: 2,
        data: SliceData::zeroed(Encoding::LinearF32, 24),
    };
    if let SliceData::LinearF32(d) = &mut nan.data {
        d[5] = f32::NAN;
    }
    let p = tmp.path().join("tl000_pl000_tv000_pv000.exr");
    std::fs::write(&p, encode_image(&p, &nan).unwrap()).unwrap();
    let dir = UtiaDir::open(tmp.path(), &UtiaReadOptions::default()).unwrap();
    let e = dir.load_slice(0).unwrap_err();
    assert!(
        matches!(e.problem(), Some(Problem::NonFinite { x: 1, y: 0, .. })),
        "{e}"
    );
}

/// A block-compressed package (format version 2) stores each light's GPU layer: it reads back as
/// the blocks decoded, hands the layer over as stored, and refuses a manifest or file that does
/// not fit.
#[cfg(feature = "bc-encode")]
#[test]
fn block_compressed_packages_store_the_gpu_layers() {
    use btf_core::atlas::SliceAtlas;
    use btf_core::bc::{self, BlockFormat, Effort};
    let tmp = tempfile::tempdir().unwrap();
    let info = MaterialInfo {
        image_width: 8,
        image_height: 4,
        ..info(Encoding::Srgb8, SMALL_GRID, SMALL_GRID)
    };
    let out = tmp.path().join("bc1");
    let writer =
        PackageWriter::create_block_compressed(&out, info.clone(), BlockFormat::Bc1, false)
            .unwrap();
    let btf = full_btf(&info);
    for l in btf.resident_lights() {
        writer
            .write_layer(l, btf.slice(l).unwrap(), Effort::Fast)
            .unwrap();
    }
    // Images go through write_layer in such a package, and layers need one.
    assert!(writer.write_slice(0, btf.slice(0).unwrap()).is_err());
    writer.finish().unwrap();
    assert!(entries(&out).contains(&"light_000.bc1".to_string()));
    let package = Package::open(&out).unwrap();
    assert_eq!(package.manifest().format_version, 2);
    assert_eq!(package.block_format(), Some(BlockFormat::Bc1));
    let views = btf.view_layout().len() as u32;
    let atlas = SliceAtlas::block_aligned(views, 8, 4).unwrap();
    let slice = btf.slice(3).unwrap();
    let layer = bc::encode_layer(&atlas, slice, BlockFormat::Bc1, Effort::Fast).unwrap();
    assert_eq!(
        package
            .encoded_layer(3, &atlas, BlockFormat::Bc1)
            .unwrap()
            .unwrap(),
        layer
    );
    // Another format or atlas is not what the package stores.
    assert!(package.encoded_layer(3, &atlas, BlockFormat::Bc7).is_none());
    let other = SliceAtlas::new(views, 8, 4);
    assert!(package.encoded_layer(3, &other, BlockFormat::Bc1).is_none());
    // The slice is what the GPU reads: the images of the decoded level 0, and the round trip.
    let read = package.load_slice(3).unwrap();
    assert_eq!(
        read,
        bc::roundtrip_slice(slice, BlockFormat::Bc1, Effort::Fast).unwrap()
    );
    assert_ne!(&read, slice, "lossless BC1?");
    assert!(package.validate().is_empty());

    // A truncated layer names its file and both sizes.
    let file = out.join("light_003.bc1");
    let bytes = std::fs::read(&file).unwrap();
    let damaged = tmp.path().join("damaged");
    let writer =
        PackageWriter::create_block_compressed(&damaged, info.clone(), BlockFormat::Bc1, false)
            .unwrap();
    let range = btf_core::package::ValueRange { min: 0.0, max: 1.0 };
    let short = &bytes[..bytes.len() - 8];
    writer
        .write_file(3, "light_003.bc1".into(), short, range)
        .unwrap();
    writer.finish().unwrap();
    let e = Package::open(&damaged).unwrap().load_slice(3).unwrap_err();
    assert_eq!(
        e.problem(),
        Some(&Problem::BlockLayerSize {
            format: "bc1".into(),
            expected: bytes.len() as u64,
            found: bytes.len() as u64 - 8,
        }),
        "{e}"
    );
    assert!(e.to_string().contains("light_003.bc1"), "{e}");
    let manifest = std::fs::read_to_string(out.join(MANIFEST_FILE)).unwrap();

    // Manifests that do not fit are refused when opened.
    for (from, to, says) in [
        (
            "\"format_version\": 2",
            "\"format_version\": 1",
            "has no block_format (a bc1 package is version 2)",
        ),
        (
            "\"block_format\": \"bc1\"",
            "\"block_format\": \"bc6h\"",
            "cannot hold srgb8",
        ),
        (
            "\"block_format\": \"bc1\"",
            "\"block_format\": \"bc9\"",
            "unknown variant",
        ),
    ] {
        let dir = tmp.path().join(format!("bad-{}", says.len()));
        copy_dir(&out, &dir);
        assert!(manifest.contains(from), "{manifest}");
        std::fs::write(dir.join(MANIFEST_FILE), manifest.replace(from, to)).unwrap();
        let e = Package::open(&dir).unwrap_err();
        assert!(e.to_string().contains(says), "{says}: {e}");
        assert!(e.to_string().contains(MANIFEST_FILE), "{e}");
    }
    // Images whose sides are not whole blocks cannot be written as blocks.
    let odd = info.clone();
    let odd = MaterialInfo {
        image_width: 5,
        ..odd
    };
    assert!(
        PackageWriter::create_block_compressed(
            tmp.path().join("odd"),
            odd,
            BlockFormat::Bc1,
            false
        )
        .is_err()
    );
}

#[cfg(feature = "bc-encode")]
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}
