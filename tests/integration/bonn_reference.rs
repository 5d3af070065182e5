//! btf-core's reader of Bonn's UBO2003 / ATRIUM archives against btf-extractor's (`Ubo2003`,
//! `AtriumHdr`). The fixture archives are written by btf-core (`WRITE_BONN_FIXTURES=1`), decoded
//! by btf-extractor (`scripts/bonn-reference.sh` stores what it decoded in `*.reference.txt`),
//! and every run checks that btf-core decodes each image, matched to its direction by its name,
//! to the same values: within [`JPEG_BOUND`] per channel (two JPEG decoders: zune-jpeg here,
//! libjpeg-turbo there) and [`HDR_BOUND`] for RGBE.

use btf_core::bonn_archive::{ImageFormat, write_bonn_archive};
use btf_core::layout::{LayoutSpec, UniformGrid};
use btf_core::material::{Encoding, SliceSource};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::utia_dir::{UtiaDir, UtiaReadOptions};
use btf_core::{Btf, LightSlice, MaterialInfo, Spherical};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The most two JPEG decoders may differ by, per channel, in 8-bit levels.
const JPEG_BOUND: u8 = 2;
/// The most the RGBE decodes may differ by, relative to the texel's largest channel (one step
/// of RGBE's 8-bit mantissa: decoders differ in whether they add half a step).
const HDR_BOUND: f32 = 1.0 / 256.0;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bonn")
}

/// UBO2003's naming and images, at 16 x 16 on an 8 x 8 grid of directions.
fn ubo_jpeg() -> SynthSource {
    let grid = LayoutSpec::Uniform(UniformGrid {
        azimuth_steps: 4,
        polar_steps: 2,
        max_polar_deg: 60.0,
    });
    SynthSource::new(
        MaterialKind::Fabric,
        1,
        grid.clone(),
        grid,
        16,
        Encoding::Srgb8,
    )
    .unwrap()
}

/// ATRIUM HDR's images at their 256 x 256 (btf-extractor reads no other size): one light, two
/// views, a pattern that tells rows from columns and top from bottom.
fn atrium_hdr() -> Btf {
    let size = 256;
    let info = MaterialInfo {
        name: "atrium".into(),
        light_layout: LayoutSpec::Measured {
            directions: vec![Spherical::from_deg(0.0, 0.0)],
        },
        view_layout: LayoutSpec::Measured {
            directions: vec![
                Spherical::from_deg(0.0, 0.0),
                Spherical::from_deg(45.0, 90.0),
            ],
        },
        image_width: size,
        image_height: size,
        encoding: Encoding::LinearF32,
    };
    let mut btf = Btf::new(info).unwrap();
    let mut slice = LightSlice::zeroed(Encoding::LinearF32, 2, size, size);
    for view in 0..2 {
        for y in 0..size {
            for x in 0..size {
                let (u, v) = (x as f32 / size as f32, y as f32 / size as f32);
                let hdr = 40.0 * (1 + view) as f32;
                slice.set_texel(view, x, y, [hdr * u, hdr * v * v, 0.25 + u * v]);
            }
        }
    }
    btf.insert_slice(0, slice).unwrap();
    btf
}

/// One image as btf-extractor decoded it.
struct Decoded {
    angles: [u32; 4],
    width: u32,
    bytes: Vec<u8>,
    texels: Vec<(u32, u32, [f32; 3])>,
}

fn read_reference(path: &Path) -> Vec<Decoded> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (run scripts/bonn-reference.sh to decode the fixtures with btf-extractor)",
            path.display()
        )
    });
    let mut images: Vec<Decoded> = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let int = |i: usize| f[i].parse::<u32>().unwrap();
        let num = |i: usize| f[i].parse::<f32>().unwrap();
        match f[0] {
            "image" => images.push(Decoded {
                angles: [int(1), int(2), int(3), int(4)],
                width: int(5),
                bytes: vec![],
                texels: vec![],
            }),
            "bytes" => {
                let hex = f[1].as_bytes();
                images.last_mut().unwrap().bytes = hex
                    .chunks(2)
                    .map(|p| u8::from_str_radix(std::str::from_utf8(p).unwrap(), 16).unwrap())
                    .collect();
            }
            "texel" => {
                images
                    .last_mut()
                    .unwrap()
                    .texels
                    .push((int(1), int(2), [num(3), num(4), num(5)]))
            }
            other => panic!("{}: unknown line '{other}'", path.display()),
        }
    }
    images
}

/// (tl, pl, tv, pv) from an image's name: its last four space-separated fields.
fn angles_of(name: &Path) -> [u32; 4] {
    let stem = name.file_stem().unwrap().to_str().unwrap();
    let fields: Vec<u32> = stem
        .rsplitn(5, ' ')
        .take(4)
        .map(|f| f[2..].parse().unwrap())
        .collect();
    [fields[3], fields[2], fields[1], fields[0]]
}

#[test]
fn btf_core_decodes_bonn_archives_as_btf_extractor_does() {
    let dir = fixtures();
    let jpeg = dir.join("UBO_SYNTH.zip");
    let hdr = dir.join("ATRIUM_SYNTH_HDR.zip");
    if std::env::var_os("WRITE_BONN_FIXTURES").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        write_bonn_archive(&jpeg, &ubo_jpeg(), ImageFormat::Jpeg { quality: 90 }).unwrap();
        write_bonn_archive(&hdr, &atrium_hdr(), ImageFormat::AtriumHdr).unwrap();
        eprintln!("wrote the fixtures; decode them with scripts/bonn-reference.sh");
        return;
    }
    for archive in [jpeg, hdr] {
        let ours = UtiaDir::open(&archive, &UtiaReadOptions::default()).unwrap();
        let reference = read_reference(&archive.with_extension("reference.txt"));
        let (lights, views) = (
            ours.info().light_layout.direction_count().unwrap() as u32,
            ours.info().view_layout.direction_count().unwrap() as u32,
        );
        assert_eq!(
            reference.len() as u32,
            lights * views,
            "every image decoded"
        );
        // Directions matched by name, not by order.
        let by_angles: HashMap<[u32; 4], (u32, u32)> = (0..lights)
            .flat_map(|l| (0..views).map(move |v| (l, v)))
            .map(|(l, v)| (angles_of(ours.image_path(l, v)), (l, v)))
            .collect();
        let slices: Vec<LightSlice> = (0..lights).map(|l| ours.load_slice(l).unwrap()).collect();
        let (mut worst_jpeg, mut worst_hdr, mut compared) = (0u8, 0f32, 0usize);
        for image in &reference {
            let (l, v) = by_angles[&image.angles];
            let slice = &slices[l as usize];
            assert_eq!(image.width, slice.width());
            if !image.bytes.is_empty() {
                let btf_core::material::SliceData::Srgb8(got) = &slice.view_image(v).data else {
                    panic!("a JPEG archive decodes to 8-bit texels");
                };
                assert_eq!(got.len(), image.bytes.len());
                for (a, b) in got.iter().zip(&image.bytes) {
                    worst_jpeg = worst_jpeg.max(a.abs_diff(*b));
                }
                compared += got.len();
            }
            for &(x, y, want) in &image.texels {
                let got = slice.texel(v, x, y);
                let scale = want[0].max(want[1]).max(want[2]).max(1e-30);
                for c in 0..3 {
                    worst_hdr = worst_hdr.max((got[c] - want[c]).abs() / scale);
                }
                compared += 3;
            }
        }
        let worst = if ours.info().encoding == Encoding::Srgb8 {
            format!("{worst_jpeg}/255")
        } else {
            format!("{worst_hdr:.1e} of the texel's largest channel")
        };
        println!(
            "{}: {} images, {compared} values compared, worst difference {worst}",
            archive.file_name().unwrap().to_string_lossy(),
            reference.len()
        );
        assert!(compared > 0);
        assert!(worst_jpeg <= JPEG_BOUND, "JPEG: {worst_jpeg}/255");
        assert!(worst_hdr <= HDR_BOUND, "RGBE: {worst_hdr}");
    }
}
