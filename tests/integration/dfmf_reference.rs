//! btf-core's DFMF (`.btf`) reader and writer against the reference loader of the btf-extractor
//! Python package. The fixtures are written by btf-core (`WRITE_DFMF_FIXTURES=1`), decoded by
//! btf-extractor's `btf.hh` (`scripts/dfmf-reference.sh` stores what it printed in
//! `*.reference.txt`), and every run checks that btf-core decodes them to the same numbers, that
//! writing what it read reproduces the file byte for byte, and that `pack`'s source agrees.

use btf_core::Spherical;
use btf_core::dfmf::{ColorModel, Dfmf, DfmfChannel, DfmfHeader, Scalar, import};
use btf_core::factor::{CompressOptions, FactorSpace, compress};
use btf_core::layout::LayoutSpec;
use btf_core::material::{Encoding, SliceSource};
use btf_core::synth::{MaterialKind, SynthSource};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dfmf")
}

/// The synthetic test material factorised by btf-core and written as an RGB, half-float file.
fn rgb_f16() -> Dfmf {
    // The pole and a ring of six at 40°: 7 x 7 pairs.
    let dome = LayoutSpec::Measured {
        directions: std::iter::once(Spherical::from_deg(0.0, 0.0))
            .chain((0..6).map(|i| Spherical::from_deg(40.0, 60.0 * i as f32)))
            .collect(),
    };
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        dome.clone(),
        dome,
        6,
        Encoding::LinearF32,
    )
    .unwrap();
    let options = CompressOptions {
        rank: 3,
        space: Some(FactorSpace::Linear),
        ..CompressOptions::default()
    };
    let f = compress(&source, &options, &|| {}).unwrap();
    Dfmf::from_factorised(&f).unwrap()
}

/// A hand-made log-YUV file in single floats with a rotation block and header text.
fn log_yuv_f32() -> Dfmf {
    let dirs: Vec<Spherical> = (0..6)
        .map(|i| Spherical::from_deg(12.0 * i as f32, 47.0 * i as f32))
        .collect();
    let value = |i: usize, c: usize| (((i * 37 + c * 11) % 29) as f32 / 29.0 - 0.5) * 0.6;
    Dfmf {
        path: "log_yuv_f32.btf".into(),
        header: DfmfHeader {
            version: 4,
            measurement_setup: "btf-core test fixture".into(),
            image_sensor: "none".into(),
            light_source: "none".into(),
            ppmm: 10.0,
            rgb: [1.0, 0.9, 0.8],
            cosine_flag: 0,
            xml: "<fixture/>".into(),
            channel_names: vec!["Y".into(), "U".into(), "V".into()],
        },
        lights: dirs.clone(),
        views: dirs,
        width: 3,
        height: 2,
        rotations: Some(vec![[0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0]]),
        color_model: ColorModel::LogYuv,
        color_mean: [0.0; 3],
        color_transform: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        scalar: Scalar::F32,
        channels: (0..3)
            .map(|c| {
                let k = 3 - c; // a different component count per channel
                DfmfChannel {
                    singular_values: (0..k).map(|j| 1.0 / (j + 1) as f64).collect(),
                    u: (0..36 * k)
                        .map(|i| value(i, c) + if c == 0 { 0.3 } else { 0.0 })
                        .collect(),
                    sxv: (0..6 * k)
                        .map(|i| value(i + 3, c) - if c == 0 { 2.0 } else { 0.0 })
                        .collect(),
                }
            })
            .collect(),
    }
}

struct Reference {
    lights: Vec<[f32; 3]>,
    views: Vec<[f32; 3]>,
    texels: Vec<(usize, usize, u32, u32, [f32; 3])>,
}

fn read_reference(path: &Path) -> Reference {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (run scripts/dfmf-reference.sh to decode the fixtures with btf-extractor)",
            path.display()
        )
    });
    let mut r = Reference {
        lights: vec![],
        views: vec![],
        texels: vec![],
    };
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let num = |i: usize| f[i].parse::<f32>().unwrap();
        match f[0] {
            "light" => r.lights.push([num(2), num(3), num(4)]),
            "view" => r.views.push([num(2), num(3), num(4)]),
            "texel" => r.texels.push((
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
                f[3].parse().unwrap(),
                f[4].parse().unwrap(),
                [num(5), num(6), num(7)],
            )),
            _ => {}
        }
    }
    r
}

#[test]
fn btf_core_decodes_dfmf_as_btf_extractor_does() {
    let dir = fixtures();
    let cases = [("rgb_f16", rgb_f16()), ("log_yuv_f32", log_yuv_f32())];
    if std::env::var_os("WRITE_DFMF_FIXTURES").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        for (name, d) in &cases {
            d.write(dir.join(format!("{name}.btf")), true).unwrap();
        }
        eprintln!("wrote the fixtures; decode them with scripts/dfmf-reference.sh");
        return;
    }
    for (name, made) in &cases {
        let path = dir.join(format!("{name}.btf"));
        let read = Dfmf::read(&path).unwrap();
        // The fixture is what today's writer writes, and writing what was read gives its bytes.
        let tmp = tempfile::tempdir().unwrap();
        let again = tmp.path().join("again.btf");
        made.write(&again, false).unwrap();
        assert_eq!(
            std::fs::read(&again).unwrap(),
            std::fs::read(&path).unwrap(),
            "{name}: the writer no longer reproduces the fixture (rerun scripts/dfmf-reference.sh)"
        );
        read.write(&again, true).unwrap();
        assert_eq!(
            std::fs::read(&again).unwrap(),
            std::fs::read(&path).unwrap()
        );

        let reference = read_reference(&dir.join(format!("{name}.reference.txt")));
        let to_vec = |s: &Spherical| {
            let v = s.to_dir().vec();
            [v.x, v.y, v.z]
        };
        for (ours, theirs) in [
            (&read.lights, &reference.lights),
            (&read.views, &reference.views),
        ] {
            assert_eq!(ours.len(), theirs.len(), "{name}: direction count");
            for (a, b) in ours.iter().zip(theirs) {
                let a = to_vec(a);
                assert!(
                    (0..3).all(|k| (a[k] - b[k]).abs() < 1e-5),
                    "{name}: {a:?} vs {b:?}"
                );
            }
        }
        let expected = read.lights.len() * read.views.len() * (read.width * read.height) as usize;
        assert_eq!(reference.texels.len(), expected, "{name}: texel count");
        // The file as imported (its factors kept, as half floats): what pack, the renderer and
        // every command read.
        let imported = import(&path).unwrap();
        let (mut worst, mut worst_imported) = (0.0f32, 0.0f32);
        let relative = |a: f32, b: f32| (a - b).abs() / b.abs().max(1e-3);
        for light in 0..read.lights.len() {
            let slice = imported.load_slice(light as u32).unwrap();
            for &(l, v, x, y, rgb) in reference.texels.iter().filter(|t| t.0 == light) {
                let ours = read.fetch(l, v, x, y);
                let decoded = slice.texel(v as u32, x, y);
                for k in 0..3 {
                    worst = worst.max(relative(ours[k], rgb[k]));
                    worst_imported = worst_imported.max(relative(decoded[k], rgb[k].max(0.0)));
                }
            }
        }
        // Summation order (btf.hh sums half floats with AVX) differs by a few ulps.
        assert!(worst < 1e-5, "{name}: worst relative difference {worst}");
        // A half-float file imports exactly; a single-float one is rounded to half floats.
        let bound = if read.scalar == Scalar::F16 {
            1e-5
        } else {
            5e-3
        };
        assert!(
            worst_imported < bound,
            "{name}: imported, worst relative difference {worst_imported}"
        );
        eprintln!(
            "{name}: {} texels, worst relative difference {worst:e} read, {worst_imported:e} imported",
            reference.texels.len()
        );
    }
}
