//! Bonn's UBO2003 / ATRIUM archives: read from the zip in place and from the folder it was
//! unpacked to, equal to the images stored; and one test per kind of bad archive (truncated,
//! corrupt, zip bomb, JPEG bomb, entries outside the archive, duplicate and missing directions,
//! mixed sizes), each a clear error naming the archive or the entry.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking"
)]

use btf_core::bonn_archive::{ImageFormat, bonn_file_name, write_bonn_archive};
use btf_core::codec::decode_image;
use btf_core::layout::{LayoutSpec, UniformGrid};
use btf_core::material::SliceData;
use btf_core::utia_dir::{Container, Naming, UtiaDir, UtiaReadOptions};
use btf_core::{
    AnyMaterial, Btf, BtfError, Encoding, Layout, LightSlice, MaterialInfo, Problem, SliceSource,
    Spherical, open_material,
};
use std::io::Write;
use std::path::{Path, PathBuf};

const GRID: LayoutSpec = LayoutSpec::Uniform(UniformGrid {
    azimuth_steps: 4,
    polar_steps: 2,
    max_polar_deg: 60.0,
});

/// A smooth pattern per (light, view) (JPEG keeps it within a few levels).
fn material(encoding: Encoding, size: u32) -> Btf {
    let info = MaterialInfo {
        name: "test".into(),
        light_layout: GRID,
        view_layout: GRID,
        image_width: size,
        image_height: size,
        encoding,
    };
    let mut btf = Btf::new(info).unwrap();
    for light in 0..8 {
        let mut s = LightSlice::zeroed(encoding, 8, size, size);
        for view in 0..8 {
            for y in 0..size {
                for x in 0..size {
                    let t = (x + 2 * y) as f32 / (3 * size) as f32;
                    let base = 0.1 + 0.1 * light as f32 + 0.03 * view as f32;
                    let scale = if encoding == Encoding::Srgb8 {
                        1.0
                    } else {
                        20.0
                    };
                    let rgb = [base * t, base * (1.0 - t), base];
                    s.set_texel(view, x, y, rgb.map(|c| (c * scale).min(scale)));
                }
            }
        }
        btf.insert_slice(light, s).unwrap();
    }
    btf
}

fn jpeg_archive(dir: &Path) -> (PathBuf, Btf) {
    let btf = material(Encoding::Srgb8, 16);
    let path = dir.join("UBO_TEST.zip");
    let written = write_bonn_archive(&path, &btf, ImageFormat::Jpeg { quality: 95 }).unwrap();
    assert_eq!(written, 64);
    (path, btf)
}

/// The archive's entries, by name, with their bytes.
fn entries(path: &Path) -> Vec<(String, Vec<u8>)> {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    (0..zip.len())
        .map(|i| {
            let mut e = zip.by_index(i).unwrap();
            let mut bytes = Vec::new();
            std::io::Read::read_to_end(&mut e, &mut bytes).unwrap();
            (e.name().to_string(), bytes)
        })
        .collect()
}

/// A zip archive of these entries (stored, so their bytes are where a test can patch them).
fn zip_of(path: &Path, items: &[(String, Vec<u8>)]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, bytes) in items {
        zip.start_file(name.as_str(), options).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

fn problem(e: &BtfError) -> &Problem {
    e.problem()
        .unwrap_or_else(|| panic!("expected bad input, got {e}"))
}

fn open_err(path: &Path) -> BtfError {
    UtiaDir::open(path, &UtiaReadOptions::default()).unwrap_err()
}

#[test]
fn a_bonn_archive_is_read_in_place_and_equals_its_images() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, btf) = jpeg_archive(tmp.path());
    let material = open_material(&path, &UtiaReadOptions::default()).unwrap();
    assert_eq!(material.kind(), "Bonn UBO2003/ATRIUM zip archive");
    let AnyMaterial::Images(dir) = &material else {
        panic!("an archive opens as images");
    };
    assert_eq!(
        (dir.naming(), dir.container()),
        (Naming::Bonn, Container::Zip)
    );
    assert_eq!(dir.info().light_layout, GRID);
    assert_eq!(dir.info().view_layout, GRID);
    assert_eq!(dir.info().encoding, Encoding::Srgb8);
    assert_eq!((dir.info().image_width, dir.info().image_height), (16, 16));
    assert_eq!(dir.info().name, "UBO_TEST");
    let layout = Layout::new(GRID).unwrap();
    let by_name: std::collections::HashMap<String, Vec<u8>> = entries(&path).into_iter().collect();
    for light in [0u32, 5] {
        let slice = dir.load_slice(light).unwrap();
        for view in 0..8u32 {
            // The entry this (light, view) maps to by its name decodes to the slice's image ...
            let n = (light * 8 + view) as usize;
            let name = bonn_file_name(
                n,
                layout.directions()[light as usize],
                layout.directions()[view as usize],
                ImageFormat::Jpeg { quality: 95 },
            );
            assert_eq!(dir.image_path(light, view), Path::new(&name));
            let image = decode_image(Path::new(&name), &by_name[&name], None).unwrap();
            assert_eq!(slice.view_image(view), image, "light {light} view {view}");
            // ... and is the stored image within JPEG's loss.
            let (SliceData::Srgb8(want), SliceData::Srgb8(got)) = (
                &btf.slice(light).unwrap().view_image(view).data,
                &image.data,
            ) else {
                panic!("8-bit images");
            };
            let worst = want.iter().zip(got).map(|(a, b)| a.abs_diff(*b)).max();
            let worst = worst.unwrap();
            assert!(worst <= 12, "JPEG error {worst}/255");
        }
    }
}

#[test]
fn the_folder_an_archive_was_unpacked_to_reads_the_same() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, _) = jpeg_archive(tmp.path());
    // Named like the archive, as unpacking tools may name it: a folder is read as a folder.
    let unpacked = tmp.path().join("unpacked.zip");
    for (name, bytes) in entries(&path) {
        let file = unpacked.join(name);
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(file, bytes).unwrap();
    }
    let zip = UtiaDir::open(&path, &UtiaReadOptions::default()).unwrap();
    let folder = open_material(&unpacked, &UtiaReadOptions::default()).unwrap();
    assert_eq!(folder.kind(), "folder of Bonn UBO2003/ATRIUM images");
    assert_eq!(folder.info().name, "unpacked.zip");
    assert_eq!(folder.info().light_layout, zip.info().light_layout);
    for light in 0..8 {
        assert_eq!(
            folder.source().load_slice(light).unwrap().data(),
            zip.load_slice(light).unwrap().data()
        );
    }
    // An archive in memory (the web page's download) reads the same too.
    let memory = UtiaDir::open_zip_bytes(
        "UBO_TEST.zip",
        std::fs::read(&path).unwrap(),
        &UtiaReadOptions::default(),
    )
    .unwrap();
    assert_eq!(
        memory.load_slice(3).unwrap().data(),
        zip.load_slice(3).unwrap().data()
    );
}

#[test]
fn atrium_hdr_archives_are_read_the_way_btf_extractor_reads_them() {
    let tmp = tempfile::tempdir().unwrap();
    let btf = material(Encoding::LinearF32, 6);
    let path = tmp.path().join("ATRIUM_TEST_HDR.zip");
    write_bonn_archive(&path, &btf, ImageFormat::AtriumHdr).unwrap();
    let (name, bytes) = entries(&path).swap_remove(0);
    assert!(name.ends_with(" tl000 pl000 tv000 pv000.hdr"), "{name}");
    // ATRIUM's header: the resolution line `+X H -Y W` at byte 53.
    assert_eq!(&bytes[53..63], b"+X 6 -Y 6\n");
    let dir = UtiaDir::open(&path, &UtiaReadOptions::default()).unwrap();
    assert_eq!(dir.info().encoding, Encoding::LinearF32);
    for light in [0u32, 7] {
        let got = dir.load_slice(light).unwrap();
        let want = btf.slice(light).unwrap();
        for view in 0..8 {
            for (y, x) in [(0, 0), (0, 5), (5, 0), (2, 3)] {
                let (g, w) = (got.texel(view, x, y), want.texel(view, x, y));
                for c in 0..3 {
                    // RGBE keeps 8 bits of mantissa of the largest channel.
                    let tolerance = w[0].max(w[1]).max(w[2]) / 128.0;
                    assert!(
                        (g[c] - w[c]).abs() <= tolerance,
                        "light {light} view {view} ({x}, {y}): {g:?} vs {w:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn truncated_and_corrupt_archives_are_refused_naming_them() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, _) = jpeg_archive(tmp.path());
    let bytes = std::fs::read(&path).unwrap();
    // Cut: the central directory is gone.
    let cut = tmp.path().join("cut.zip");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = open_err(&cut);
    assert!(matches!(problem(&e), Problem::CorruptArchive(_)), "{e}");
    assert!(e.to_string().starts_with(&cut.display().to_string()), "{e}");
    // Not a zip at all.
    let junk = tmp.path().join("junk.zip");
    std::fs::write(&junk, b"not an archive").unwrap();
    assert!(matches!(
        problem(&open_err(&junk)),
        Problem::CorruptArchive(_)
    ));
    // Damaged deflate data inside one entry: opening reads headers only (which may or may not
    // reach the damage); reading the slice reaches it. Either fails naming the entry.
    let mut damaged = bytes.clone();
    let first_data = 30 + entries(&path)[0].0.len();
    for b in &mut damaged[first_data + 40..first_data + 200] {
        *b ^= 0x5a;
    }
    let bad = tmp.path().join("damaged.zip");
    std::fs::write(&bad, &damaged).unwrap();
    let e = match UtiaDir::open(&bad, &UtiaReadOptions::default()) {
        Err(e) => e,
        Ok(dir) => dir.load_slice(0).unwrap_err(),
    };
    let text = e.to_string();
    assert!(text.contains("tl000 pl000 tv000 pv000.jpg"), "{text}");
}

#[test]
fn zip_bombs_and_jpeg_bombs_are_refused_before_inflating() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, _) = jpeg_archive(tmp.path());
    let items = entries(&path);
    // An entry declaring 3 GB: patch the sizes in its local header and the central directory.
    let stored = tmp.path().join("stored.zip");
    zip_of(&stored, &items);
    let mut bytes = std::fs::read(&stored).unwrap();
    let central = bytes
        .windows(4)
        .position(|w| w == b"PK\x01\x02")
        .expect("a central directory");
    bytes[central + 24..central + 28].copy_from_slice(&3_000_000_000u32.to_le_bytes());
    bytes[22..26].copy_from_slice(&3_000_000_000u32.to_le_bytes());
    let bomb = tmp.path().join("bomb.zip");
    std::fs::write(&bomb, &bytes).unwrap();
    let e = open_err(&bomb);
    assert!(
        matches!(problem(&e), Problem::EntryTooLarge { declared, .. } if *declared == 3_000_000_000),
        "{e}"
    );
    assert!(e.to_string().contains(&items[0].0), "{e}");

    // A JPEG whose frame header declares 60000 x 60000 (its SOF0 patched).
    let mut jpeg = items[0].1.clone();
    let sof = jpeg.windows(2).position(|w| w == [0xff, 0xc0]).unwrap();
    jpeg[sof + 5..sof + 9].copy_from_slice(&[0xea, 0x60, 0xea, 0x60]);
    let e = decode_image(Path::new("bomb.jpg"), &jpeg, None).unwrap_err();
    assert!(
        matches!(problem(&e), Problem::TooLargeDecoded { .. }),
        "{e}"
    );
    // In an archive every other image is 16 x 16: the scan names the odd one.
    let mut odd = items.clone();
    odd[9].1 = jpeg.clone();
    let mixed = tmp.path().join("mixed.zip");
    zip_of(&mixed, &odd);
    let e = open_err(&mixed);
    assert!(
        matches!(problem(&e), Problem::MixedImageSizes { other_size, .. } if other_size == "60000x60000"),
        "{e}"
    );
    // Alone, it is an absurd material.
    let alone = tmp.path().join("alone.zip");
    zip_of(&alone, &[(items[0].0.clone(), jpeg)]);
    let e = open_err(&alone);
    assert!(
        matches!(problem(&e), Problem::AbsurdDimensions { .. }),
        "{e}"
    );
}

#[test]
fn entries_outside_the_archive_and_bad_direction_sets_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, _) = jpeg_archive(tmp.path());
    let items = entries(&path);
    let with = |name: &str, items: Vec<(String, Vec<u8>)>| {
        let p = tmp.path().join(name);
        zip_of(&p, &items);
        open_err(&p)
    };
    for escaping in [
        "../tl000 pl000 tv000 pv000.jpg",
        "UBO2003/../../tl000 pl000 tv000 pv000.jpg",
        "/etc/tl000 pl000 tv000 pv000.jpg",
    ] {
        let mut v = items.clone();
        v.push((escaping.to_string(), items[0].1.clone()));
        let e = with("escape.zip", v);
        assert!(
            matches!(problem(&e), Problem::EntryEscapes(name) if name == escaping),
            "{e}"
        );
    }
    // The same angles twice (another folder, another number).
    let mut v = items.clone();
    v.push((
        "OTHER/99999 tl000 pl000 tv000 pv000.jpg".into(),
        items[0].1.clone(),
    ));
    let e = with("duplicate.zip", v);
    assert!(
        matches!(problem(&e), Problem::DuplicateAngles { second, .. } if second.starts_with("UBO2003") || second.starts_with("OTHER")),
        "{e}"
    );
    // One (light, view) image missing.
    let mut v = items.clone();
    v.remove(10);
    let e = with("missing.zip", v);
    assert!(
        matches!(problem(&e), Problem::MissingAngles { count: 1, .. }),
        "{e}"
    );
    // Nothing named by its angles.
    let e = with("empty.zip", vec![("readme.txt".into(), b"hello".to_vec())]);
    assert!(matches!(problem(&e), Problem::NoImages), "{e}");
}

#[test]
fn files_are_not_mistaken_for_archives() {
    let tmp = tempfile::tempdir().unwrap();
    let other = tmp.path().join("notes.txt");
    std::fs::write(&other, "x").unwrap();
    let e = open_material(&other, &UtiaReadOptions::default()).unwrap_err();
    assert!(matches!(problem(&e), Problem::NotAMaterial), "{e}");
    assert!(e.to_string().contains("UBO2003/ATRIUM .zip"), "{e}");
    // A UTIA name whose prefix holds a space is still UTIA's naming.
    let (path, _) = jpeg_archive(tmp.path());
    let utia = tmp.path().join("utia");
    std::fs::create_dir(&utia).unwrap();
    let jpeg = &entries(&path)[0].1;
    std::fs::write(utia.join("my fabric_tl000_pl000_tv000_pv000.jpg"), jpeg).unwrap();
    let dir = UtiaDir::open(&utia, &UtiaReadOptions::default()).unwrap();
    assert_eq!(
        (dir.naming(), dir.container()),
        (Naming::Utia, Container::Folder)
    );
    // The names parse with either separator.
    let d = Spherical::from_deg(15.0, 60.0);
    assert_eq!(
        bonn_file_name(1, d, d, ImageFormat::AtriumHdr),
        "UBO2003/MANYFILES/tv015_pv060/00001 tl015 pl060 tv015 pv060.hdr"
    );
}

#[test]
fn grey_jpegs_are_refused_as_not_rgb() {
    use image::ImageEncoder;
    let mut grey = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut grey, 90)
        .write_image(&[128u8; 64], 8, 8, image::ExtendedColorType::L8)
        .unwrap();
    let e = decode_image(Path::new("grey.jpg"), &grey, None).unwrap_err();
    assert!(matches!(problem(&e), Problem::PixelFormat(_)), "{e}");
    assert!(e.to_string().starts_with("grey.jpg: "), "{e}");
}
