//! The bodies of the fuzz targets: one per parser, each reaching it through the public API as a
//! user's file would. `fuzz/` (cargo-fuzz, nightly) wraps each in a libFuzzer target;
//! `tests/replay.rs` runs every corpus entry and every past crash input through the same
//! functions on stable, so a fixed crash stays fixed.
//!
//! A body may return an error for bad input (that is the point); it must not panic, hang or
//! allocate without bound, and whatever it accepts must sample to finite, non-negative values.

#![allow(
    clippy::expect_used,
    reason = "a fuzz body panics where a property fails: the panic is what the fuzzer finds"
)]

use arbitrary::{Arbitrary, Unstructured};
use btf_core::dfmf::{self, Dfmf};
use btf_core::factor::FactorisedBtf;
use btf_core::utia_dir::{UtiaDir, UtiaReadOptions};
use btf_core::{Dir, Layout, LayoutSpec, SampleOptions, SliceSource, Spherical};
use glam::Vec2;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// A target's body.
pub type Body = fn(&[u8]);

/// Every target: its name (the `fuzz/` binary and corpus folder) and body.
pub const TARGETS: &[(&str, Body)] = &[
    ("manifest", manifest),
    ("slice_image", slice_image),
    ("dfmf", dfmf_file),
    ("utia_names", utia_names),
    ("bonn_archive", bonn_archive),
    ("layout_spec", layout_spec),
    ("factorised", factorised),
    ("quantised", quantised),
    ("block_layer", block_layer),
    ("obj", obj),
    ("gltf", gltf),
];

/// A scratch directory for one input, in memory where the system has a RAM disk.
/// Writes `bytes` as `dir/name` and returns its manifest entry (`file`, true `sha256`, `bytes`),
/// so that mutation gets past the checksum to the parser.
fn write_listed(dir: &Path, name: &str, bytes: &[u8]) -> serde_json::Value {
    std::fs::write(dir.join(name), bytes).expect("scratch write");
    use sha2::Digest;
    let sha: String = sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    serde_json::json!({"file": name, "sha256": sha, "bytes": bytes.len()})
}

fn scratch() -> tempfile::TempDir {
    let shm = Path::new("/dev/shm");
    let base = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    tempfile::Builder::new()
        .prefix("btf-fuzz-")
        .tempdir_in(base)
        .expect("a scratch directory")
}

/// Panics when `rgb` is not finite and non-negative: a bug the fuzzer should report.
fn check_rgb(rgb: [f32; 3], what: &str) {
    assert!(
        rgb.iter().all(|c| c.is_finite() && *c >= 0.0),
        "{what}: {rgb:?}"
    );
}

/// Samples an opened material at a few extreme directions and texture coordinates.
fn exercise(material: &btf_core::AnyMaterial) {
    let directions = [(0.0, 0.0), (89.9, 359.9), (45.0, 180.0)];
    let uvs = [Vec2::ZERO, Vec2::new(-1e6, 0.5), Vec2::new(0.999_999, 1e6)];
    if let Some(f) = material.factorised() {
        for (&(lp, la), &uv) in directions.iter().zip(&uvs) {
            let (l, v) = (
                Spherical::from_deg(lp, la).to_dir(),
                Spherical::from_deg(90.0 - lp, la).to_dir(),
            );
            check_rgb(
                f.sample(uv, l, v, &SampleOptions::default()),
                "factorised sample",
            );
        }
        return;
    }
    let Ok(mut btf) = btf_core::Btf::new(material.info().clone()) else {
        return;
    };
    let Some(&first) = material.available_lights().first() else {
        return;
    };
    if btf.load_lights(material.source(), &[first]).is_ok() {
        let l = btf.light_layout().vector(first);
        for &uv in &uvs {
            if let Ok(rgb) = btf_core::sample(
                &btf,
                uv,
                Dir::new(l),
                Dir::new(glam::Vec3::Z),
                &SampleOptions::default(),
            ) {
                check_rgb(rgb, "image sample");
            }
        }
    }
}

/// `material.json` of an image package (version 1, or 2 block-compressed) or a factorised
/// package (versions 2 to 5), opened as the tools open any material.
///
/// # Panics
///
/// When a material that opens samples to a non-finite or negative value, or when opening or
/// sampling it panics inside btf-core: each is a bug for the fuzzer to report.
/// Also, not from the input, when the scratch directory or a file in it cannot be written.
pub fn manifest(data: &[u8]) {
    let dir = scratch();
    std::fs::write(dir.path().join("material.json"), data).expect("scratch write");
    if let Ok(material) = btf_core::open_material(dir.path(), &UtiaReadOptions::default()) {
        exercise(&material);
    }
}

/// A slice image (PNG or OpenEXR, told apart by content) through btf-core's decoder, with and
/// without an expected size and encoding.
///
/// # Panics
///
/// When an image that decodes with no expectation fails to decode with its own size and
/// encoding expected, or when the decoder panics.
pub fn slice_image(data: &[u8]) {
    let path = Path::new("slice");
    if let Ok(image) = btf_core::codec::decode_image(path, data, None) {
        let expected = (image.width, image.height, image.data.encoding());
        let again = btf_core::codec::decode_image(path, data, Some(expected));
        assert!(again.is_ok(), "decodes once, not twice: {again:?}");
    }
}

/// A Bonn DFMF `.btf` file, read whole and imported as its factors.
///
/// # Panics
///
/// When `dfmf::import` and `dfmf::import_bytes` disagree (one fails and the other does not,
/// their terms differ, or their error messages do), when `Dfmf::read`'s decode of the first
/// texel is not finite, when an imported material samples to a non-finite or negative value,
/// or when a reader panics.
/// Also, not from the input, when the scratch directory or a file in it cannot be written.
pub fn dfmf_file(data: &[u8]) {
    let dir = scratch();
    let path = dir.path().join("m.btf");
    std::fs::write(&path, data).expect("scratch write");
    let read = Dfmf::read(&path);
    let imported = dfmf::import(&path);
    // The web page's reader of the same bytes in memory agrees, error or not.
    let in_memory = dfmf::import_bytes(&path, data);
    match (&imported, &in_memory) {
        (Ok(a), Ok(b)) => assert!(a.terms() == b.terms(), "import_bytes differs"),
        (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
        (a, b) => panic!(
            "import and import_bytes disagree: {:?} vs {:?}",
            a.is_ok(),
            b.is_ok()
        ),
    }
    // The reference loader's decode: finite (RGB files may reconstruct below zero).
    if let Ok(d) = &read
        && !d.lights.is_empty()
        && !d.views.is_empty()
    {
        let rgb = d.fetch(0, 0, 0, 0);
        assert!(rgb.iter().all(|c| c.is_finite()), "DFMF fetch: {rgb:?}");
    }
    if let Ok(f) = imported {
        exercise(&btf_core::AnyMaterial::Dfmf(f));
    }
}

/// UTIA file names (one per line; every file a valid 2 x 2 PNG) scanned as a capture folder,
/// both azimuth orientations and a loose tolerance.
///
/// # Panics
///
/// When a folder that opens loads a slice for light 0 whose images are not 2 texels wide
/// (every file is a 2 x 2 PNG), or when the scan or the load panics.
/// Also, not from the input, when the scratch directory or a file in it cannot be written.
pub fn utia_names(data: &[u8]) {
    const PNG_2X2: &[u8] = include_bytes!("png_2x2.png");
    let text = String::from_utf8_lossy(data);
    let dir = scratch();
    for line in text.lines().take(64) {
        // Names stay inside the scratch folder: one level of folders at most, no escapes.
        let clean: String = line
            .chars()
            .filter(|c| !matches!(c, '\0' | '\\'))
            .take(100)
            .collect();
        let rel = PathBuf::from(clean.trim_start_matches('/'));
        if rel.components().count() > 2
            || rel
                .components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            continue;
        }
        let path = dir.path().join(&rel);
        if let Some(parent) = path.parent() {
            let _ = std::fs::create_dir_all(parent);
        }
        let _ = std::fs::write(&path, PNG_2X2);
    }
    for (orientation, tolerance_deg) in [
        (
            btf_core::utia_dir::AzimuthOrientation::CounterClockwise,
            1.0,
        ),
        (btf_core::utia_dir::AzimuthOrientation::Clockwise, 20.0),
    ] {
        let options = UtiaReadOptions {
            orientation,
            tolerance_deg,
        };
        if let Ok(folder) = UtiaDir::open(dir.path(), &options)
            && let Ok(slice) = folder.load_slice(0)
        {
            assert_eq!(slice.width(), 2);
        }
    }
}

/// A zip archive held in memory, read as a Bonn UBO2003 / ATRIUM archive: its directory, its
/// entries' names and headers, and (when it opens) its first light slice, sampled.
///
/// # Panics
///
/// When what it accepts samples to a non-finite or negative value.
pub fn bonn_archive(data: &[u8]) {
    let options = UtiaReadOptions::default();
    if let Ok(archive) = UtiaDir::open_zip_bytes("fuzz.zip", data.to_vec(), &options) {
        exercise(&btf_core::AnyMaterial::Images(archive));
    }
}

/// A layout spec (`utia`, `ubo151`, `uniform:AxE:MAX`, measured lists as JSON), its layout, and
/// the weights of a few directions.
///
/// # Panics
///
/// When, for a layout that builds and one of the probe directions, a weight names a direction
/// outside the layout or is not finite, the weights' sum is not finite, or the nearest
/// direction is outside the layout; or when parsing or building the layout panics.
pub fn layout_spec(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let spec = LayoutSpec::from_str(text)
        .ok()
        .or_else(|| serde_json::from_str::<LayoutSpec>(text).ok());
    let Some(spec) = spec else { return };
    // Spec strings can ask for very many directions; the layout refuses what it cannot build.
    let Ok(layout) = Layout::new(spec) else {
        return;
    };
    for (p, a) in [(0.0, 0.0), (89.99, 359.99), (30.0, 100.0), (120.0, -5.0)] {
        let dir = Spherical::from_deg(p, a).to_dir();
        let w = layout.interpolated(dir);
        let sum: f32 = w.iter().map(|(_, weight)| weight).sum();
        assert!(
            w.iter()
                .all(|(i, weight)| (i as usize) < layout.len() && weight.is_finite())
        );
        assert!(sum.is_finite(), "weights sum to {sum}");
        assert!((layout.nearest(dir) as usize) < layout.len());
    }
}

/// A factorised package built from structured input: a consistent manifest (checksums right)
/// whose fields, sizes and values the fuzzer chooses, so that mutation reaches past the checksum
/// into the shape checks, the value checks and sampling.
#[derive(Arbitrary, Debug)]
struct FactorisedInput {
    version: u8,
    per_channel: bool,
    log_yuv: bool,
    srgb: bool,
    width: u8,
    height: u8,
    ranks: [u8; 3],
    /// Data files' lengths off by this many values (0 most of the time).
    length_error: i8,
    /// Replace the manifest with these bytes when present.
    raw_manifest: Option<String>,
    /// Shared terms: clusters of texels (version 4) when this is 2 or 3 (mod 4).
    clusters: u8,
    values: Vec<u16>,
}

/// A factorised package made from structured input (`FactorisedInput`): see there.
///
/// # Panics
///
/// When a package that opens samples to a non-finite or negative value, or when opening or
/// sampling it panics. The `expect` on the manifest's JSON object never fails (it is built
/// from an object literal).
/// Also, not from the input, when the scratch directory or a file in it cannot be written.
pub fn factorised(data: &[u8]) {
    let Ok(input) = FactorisedInput::arbitrary_take_rest(Unstructured::new(data)) else {
        return;
    };
    let dir = scratch();
    let (w, h) = (input.width.max(1) as u64 % 9, input.height as u64 % 9);
    let (lights, views) = (8u64, 81u64);
    let pairs = lights * views;
    let file = |name: &str, count: u64| {
        let n = (count as i64 + input.length_error as i64).clamp(0, 1 << 16) as usize;
        let bytes: Vec<u8> = (0..n)
            .flat_map(|i| {
                let v = input
                    .values
                    .get(i % input.values.len().max(1))
                    .copied()
                    .unwrap_or(0x3c00);
                v.to_le_bytes()
            })
            .collect();
        write_listed(dir.path(), name, &bytes)
    };
    let common = serde_json::json!({
        "kind": "factorised", "name": "fuzz",
        "light_layout": {"kind": "uniform", "azimuth_steps": 4, "polar_steps": 2, "max_polar_deg": 60.0},
        "view_layout": {"kind": "utia81"},
        "image_width": w, "image_height": h,
        "encoding": if input.srgb { "srgb8" } else { "linear_f16" },
    });
    let mut manifest = common.as_object().expect("an object").clone();
    if input.per_channel {
        let channels: Vec<_> = (0..3)
            .map(|c| {
                let k = input.ranks[c] as u64 % 6;
                serde_json::json!({
                    "rank": k,
                    "spatial": file(&format!("spatial_{c}.f16"), w * h * k),
                    "angular": file(&format!("angular_{c}.f16"), pairs * k),
                })
            })
            .collect();
        manifest.insert(
            "format_version".into(),
            (2 + input.version as u64 % 3).into(),
        );
        manifest.insert(
            "color_model".into(),
            (if input.log_yuv { "log_yuv" } else { "rgb" }).into(),
        );
        manifest.insert("channels".into(), channels.into());
    } else {
        let k = input.ranks[0] as u64 % 6;
        let clusters = input.clusters as u64 % 4;
        manifest.insert(
            "format_version".into(),
            (1 + input.version as u64 % 4).into(),
        );
        if clusters >= 2 {
            // Each texel's cluster from the values' low bytes: now and then one that is not there.
            let n = (w * h) as usize;
            let map: Vec<u8> = (0..n)
                .map(|i| {
                    let v = input.values.get(i).copied().unwrap_or(0);
                    (v as u64 % (clusters + 1)) as u8
                })
                .collect();
            manifest.insert(
                "clusters".into(),
                serde_json::json!({"count": clusters,
                    "map": write_listed(dir.path(), "clusters.u8", &map)}),
            );
        }
        manifest.insert("rank".into(), k.into());
        manifest.insert(
            "space".into(),
            (if input.srgb { "srgb" } else { "linear" }).into(),
        );
        manifest.insert("spatial".into(), file("spatial.f16", k * w * h * 3));
        manifest.insert(
            "angular".into(),
            file("angular.f16", pairs * k * clusters.max(1)),
        );
    }
    let text = input
        .raw_manifest
        .unwrap_or_else(|| serde_json::Value::Object(manifest).to_string());
    std::fs::write(dir.path().join("material.json"), text).expect("scratch write");
    if let Ok(f) = FactorisedBtf::open(dir.path()) {
        exercise(&btf_core::AnyMaterial::Factorised(f));
    }
}

/// A quantised factorised package (format version 5) built from structured input: a consistent
/// manifest (checksums right) whose shape, ranks, map format and bytes the fuzzer chooses (the
/// scales from raw bits, so NaN, infinities and negatives arrive), so that mutation reaches
/// the shape and value checks, the BC5 decode, sampling and the GPU packing.
#[derive(Arbitrary, Debug)]
struct QuantisedInput {
    version: u8,
    width: u8,
    height: u8,
    rank: u8,
    /// Each cluster's rank (their count is the clusters'; none: one cluster of `rank`).
    cluster_ranks: Vec<u8>,
    bc5: bool,
    ycc: bool,
    srgb: bool,
    /// Data files' lengths off by this many bytes (0 most of the time).
    length_error: i8,
    /// Leave the cluster map out (or add one to a single cluster).
    flip_cluster_map: bool,
    /// Replace the manifest with these bytes when present.
    raw_manifest: Option<String>,
    scales: Vec<u32>,
    bytes: Vec<u8>,
}

/// A quantised factorised package made from structured input (`QuantisedInput`): see there.
///
/// # Panics
///
/// When a package that opens samples to a non-finite or negative value, or when opening it,
/// sampling it or packing its GPU bytes (`gpu::FactorLayout`) panics.
/// Also, not from the input, when the scratch directory or a file in it cannot be written.
pub fn quantised(data: &[u8]) {
    let Ok(input) = QuantisedInput::arbitrary_take_rest(Unstructured::new(data)) else {
        return;
    };
    let dir = scratch();
    let (w, h) = (input.width as u64 % 13, input.height as u64 % 13);
    let pairs = 8u64 * 81;
    let rank = input.rank as u64 % 10;
    let ranks: Vec<u64> = if input.cluster_ranks.is_empty() {
        vec![rank]
    } else {
        input
            .cluster_ranks
            .iter()
            .take(6)
            .map(|&r| r as u64 % (rank + 2))
            .collect()
    };
    let clusters = ranks.len() as u64;
    let terms: u64 = ranks.iter().sum();
    let file = |name: &str, count: u64, byte: &dyn Fn(usize) -> u8| {
        let n = (count as i64 + input.length_error as i64).clamp(0, 1 << 18) as usize;
        let bytes: Vec<u8> = (0..n).map(byte).collect();
        write_listed(dir.path(), name, &bytes)
    };
    let value = |i: usize| {
        input
            .bytes
            .get(i % input.bytes.len().max(1))
            .copied()
            .unwrap_or(0)
    };
    let (maps_name, map_bytes) = if input.bc5 {
        (
            "maps.bc5",
            3 * rank.div_ceil(2) * w.div_ceil(4) * h.div_ceil(4) * 16,
        )
    } else {
        ("maps.u8", 3 * rank * w * h)
    };
    let scale_count = 6 * rank + terms;
    let scale = |i: usize| {
        let bits = input.scales.get(i / 4 % input.scales.len().max(1)).copied();
        bits.unwrap_or(0x3f80_0000).to_le_bytes()[i % 4]
    };
    let mut quantised = serde_json::json!({
        "rank": rank,
        "space": if input.srgb { "srgb" } else { "linear" },
        "basis": if input.ycc { "ycc" } else { "rgb" },
        "map_format": if input.bc5 { "bc5" } else { "unorm8" },
        "cluster_ranks": ranks,
        "maps": file(maps_name, map_bytes, &value),
        "coefficients": file("coefficients.i8", terms * pairs, &|i| value(i + 7)),
        "scales": file("scales.f32", 4 * scale_count, &scale),
    });
    if (clusters > 1) != input.flip_cluster_map {
        // Each texel's cluster from the bytes: now and then one that is not there.
        let map = file("clusters.u8", w * h, &|i| {
            (value(i + 3) as u64 % (clusters + 1)) as u8
        });
        quantised["clusters"] = map;
    }
    let manifest = serde_json::json!({
        "format_version": 4 + input.version as u64 % 3,
        "kind": "factorised", "name": "fuzz",
        "light_layout": {"kind": "uniform", "azimuth_steps": 4, "polar_steps": 2, "max_polar_deg": 60.0},
        "view_layout": {"kind": "utia81"},
        "image_width": w, "image_height": h,
        "encoding": if input.srgb { "srgb8" } else { "linear_f16" },
        "quantised": quantised,
    });
    let text = input.raw_manifest.unwrap_or_else(|| manifest.to_string());
    std::fs::write(dir.path().join("material.json"), text).expect("scratch write");
    if let Ok(f) = FactorisedBtf::open(dir.path()) {
        exercise(&btf_core::AnyMaterial::Factorised(f.clone()));
        // The GPU's bytes are packed for whatever opens.
        let layout = btf_core::gpu::FactorLayout::of(&f);
        let _ = (
            layout.coefficient_bytes(&f, None),
            layout.spatial_map_bytes(&f),
        );
        let _ = layout.params(&f, 256, 1.0);
    }
}

/// An OBJ file through render's loader and `Mesh::validate`.
///
/// # Panics
///
/// When the loader returns a mesh that `Mesh::validate` rejects, or when the loader panics.
pub fn obj(data: &[u8]) {
    if let Ok(mesh) = render::Mesh::from_obj_bytes("fuzz.obj", data) {
        assert!(
            mesh.validate().is_ok(),
            "the loader validates what it returns"
        );
    }
}

/// A glTF file (JSON `.gltf`, or binary `.glb` when it starts with the magic) through render's
/// loaders: the scene graph, its materials (this project's measured-material extension among
/// them), lights and camera (`GltfScene::load`), and the merged mesh (`Mesh::load`).
///
/// # Panics
///
/// When a loader returns a mesh that `Mesh::validate` rejects, a light or camera that is not
/// finite, or when a loader panics.
/// Also, not from the input, when the scratch directory or a file in it cannot be written.
pub fn gltf(data: &[u8]) {
    let dir = scratch();
    let name = if data.starts_with(b"glTF") {
        "m.glb"
    } else {
        "m.gltf"
    };
    let path = dir.path().join(name);
    std::fs::write(&path, data).expect("scratch write");
    if let Ok(scene) = render::GltfScene::load(&path) {
        assert_eq!(scene.objects.len(), scene.sources.len());
        for o in &scene.objects {
            assert!(o.mesh.validate().is_ok());
        }
        for l in &scene.lights {
            assert!(l.color.is_finite() && l.intensity.is_finite());
        }
        let c = scene.camera_or_framing();
        assert!(c.view_proj(1.5).is_finite());
    }
    if let Ok(mesh) = render::Mesh::load(&path) {
        assert!(mesh.validate().is_ok());
    }
}

/// A block-compressed package's slice file (format version 2): the first byte picks the format
/// (BC1 or BC7 of sRGB bytes, BC6H of half floats), the second the image size (4 to 16 a side),
/// the third's low bit pads or cuts the rest to the layer's exact length (so that the decoder is
/// reached, not only the length check); the rest is the file, listed with its true checksum.
///
/// # Panics
///
/// When a package that opens gives a stored layer without one entry per atlas level, samples
/// to a non-finite or negative value, or panics while opening, decoding or sampling. The
/// `expect`s on the fixed 4 x 2 layout and its block-aligned atlas (sides 4 to 16) never fail.
/// Also, not from the input, when the scratch directory or a file in it cannot be written.
pub fn block_layer(data: &[u8]) {
    use btf_core::atlas::SliceAtlas;
    use btf_core::bc::{self, BlockFormat};
    let [format, side, exact, rest @ ..] = data else {
        return;
    };
    let (format, encoding) = match format % 3 {
        0 => (BlockFormat::Bc1, "srgb8"),
        1 => (BlockFormat::Bc7, "srgb8"),
        _ => (BlockFormat::Bc6h, "linear_f16"),
    };
    let side = 4 * (1 + *side as u32 % 4);
    let grid = serde_json::json!({"kind": "uniform", "azimuth_steps": 4, "polar_steps": 2, "max_polar_deg": 60.0});
    let layout = Layout::new(serde_json::from_value(grid.clone()).expect("a layout spec"))
        .expect("a layout");
    let (views, cells) = (layout.len() as u32, layout.atlas_grid());
    let atlas = SliceAtlas::block_aligned(views, side, side).expect("whole blocks");
    let mut bytes = rest.to_vec();
    if exact & 1 == 1 {
        bytes.resize(bc::layer_bytes(&atlas, format) as usize, 0);
    }
    let dir = scratch();
    let mut slice = write_listed(dir.path(), "light_000.layer", &bytes);
    slice["light"] = 0.into();
    let manifest = serde_json::json!({
        "format_version": 2, "name": "fuzz", "block_format": format,
        "light_layout": grid, "view_layout": grid,
        "image_width": side, "image_height": side, "encoding": encoding,
        "atlas": {"columns": cells.columns, "rows": cells.rows},
        "slices": [slice],
    });
    std::fs::write(dir.path().join("material.json"), manifest.to_string()).expect("scratch write");
    let Ok(material) = btf_core::open_material(dir.path(), &UtiaReadOptions::default()) else {
        return;
    };
    if let Some(Ok(layer)) = material.source().encoded_layer(0, &atlas, format) {
        assert_eq!(layer.len(), atlas.levels as usize, "a layer of every level");
    }
    exercise(&material);
}
