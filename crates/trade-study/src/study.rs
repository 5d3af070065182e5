//! The measurements: for each material, layout and image size, a sparse capture of exactly the
//! images the test directions need, the generator's ground truth at those directions (which are
//! not measured), and every sampling mode's reconstruction, compared with PSNR, SSIM, ΔE2000 and
//! FLIP, and timed on the CPU.
//!
//! Evaluation: each test (light, view) pair is looked at through a grid of `size / 1.5` points
//! (a 1.5x minification, as a surface seen at a moderate distance; mip level log2 1.5), each
//! compared with the generator's value over the same footprint.

use btf_core::angular_map::{LookupMaps, MapSpec};
use btf_core::bc::BlockFormat;
use btf_core::direction::Dir;
use btf_core::factor::MapFormat;
use btf_core::layout::{Layout, LayoutSpec, UniformGrid};
use btf_core::metrics::{ImageRef, delta_e2000_stats, psnr_db, ssim};
use btf_core::mip::build_mips_for_views;
use btf_core::sampler::{
    AngularMode, HorizonPolicy, SampleWeights, SpatialFilter, blend, fetch_at_lod, sample_weights,
};
use btf_core::synth::{Generator, MaterialKind};
use btf_core::tonemap::ToneMap;
use btf_core::{Btf, Encoding, LightSlice, MaterialInfo, SampleOptions, Spherical};
use glam::Vec2;
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::time::Instant;

/// Minification of the evaluation grid against the captured images.
pub const MINIFICATION: f32 = 1.5;

/// One sampling mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Mode {
    /// View axis.
    pub view: AngularMode,
    /// Light axis.
    pub light: AngularMode,
    /// Inside an image (trilinear at the evaluation's level of detail).
    pub spatial: SpatialFilter,
}

impl Mode {
    /// All 12 modes.
    pub fn all() -> Vec<Mode> {
        let axes = [AngularMode::Nearest, AngularMode::Interpolated];
        let mut v = Vec::new();
        for spatial in [
            SpatialFilter::Nearest,
            SpatialFilter::Bilinear,
            SpatialFilter::Trilinear,
        ] {
            for view in axes {
                for light in axes {
                    v.push(Mode {
                        view,
                        light,
                        spatial,
                    });
                }
            }
        }
        v
    }

    /// A short label: `view/light/spatial`, each `n` or `i` and `nearest|bilinear|mip`.
    pub fn label(&self) -> String {
        let a = |m: AngularMode| if m == AngularMode::Nearest { "n" } else { "i" };
        format!(
            "{}{}/{}",
            a(self.view),
            a(self.light),
            spatial_label(self.spatial)
        )
    }

    /// btf-core's options for this mode, with the default horizon policies.
    pub fn options(&self) -> SampleOptions {
        SampleOptions {
            view: self.view,
            light: self.light,
            spatial: self.spatial,
            ..SampleOptions::default()
        }
    }
}

/// The study's name of a spatial filter (`mip` for trilinear, as in its tables since the start).
pub fn spatial_label(spatial: SpatialFilter) -> &'static str {
    match spatial {
        SpatialFilter::Nearest => "nearest",
        SpatialFilter::Bilinear => "bilinear",
        SpatialFilter::Trilinear => "mip",
    }
}

/// What the study covers.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Materials.
    pub materials: Vec<MaterialKind>,
    /// Layouts (light and view alike).
    pub layouts: Vec<LayoutSpec>,
    /// Image sizes.
    pub sizes: Vec<u32>,
    /// Test pairs at random directions.
    pub random_pairs: usize,
    /// Test pairs near and past the last ring.
    pub grazing_pairs: usize,
    /// Samples of the stability check per case.
    pub stability_samples: usize,
    /// Measure GPU frame times too.
    pub gpu: bool,
    /// Encodings of the encoded rows (UTIA 81 x 81, full capture, `ii/bilinear`).
    pub encodings: Vec<GpuEncoding>,
    /// Image sizes of the encoded rows.
    pub encoding_sizes: Vec<u32>,
    /// Only the encoded rows (`--encodings`): no sampling-mode rows, maps, stability or GPU.
    pub encodings_only: bool,
    /// Lookup-map configurations studied (`ii/bilinear` through the maps).
    pub map_specs: Vec<MapSpec>,
    /// Image size of the lookup-map rows.
    pub map_size: u32,
    /// Directions over which each map's weight error is measured.
    pub map_samples: usize,
}

/// The lookup-map configurations of the full study: resolutions, 8-bit weights, tap thresholds.
fn map_specs(resolutions: &[u32], eight_bit: bool, thresholds: &[f32]) -> Vec<MapSpec> {
    let mut v: Vec<MapSpec> = resolutions
        .iter()
        .map(|&resolution| MapSpec {
            resolution,
            ..MapSpec::default()
        })
        .collect();
    if eight_bit {
        v.push(MapSpec {
            weight_bits: 8,
            ..MapSpec::default()
        });
    }
    v.extend(thresholds.iter().map(|&tap_threshold| MapSpec {
        tap_threshold,
        ..MapSpec::default()
    }));
    v
}

/// Raw, BC1, BC7, the factorised material at `ranks`, local PCA at `(clusters, rank)`, quantised
/// local PCA at `(clusters, rank, maps)`, and the encoder's choice at each ratio of `auto`.
fn encodings(
    ranks: &[u32],
    lpca: &[(u32, u32)],
    quantised: &[(u32, u32, MapFormat, Option<u32>)],
    auto: &[u32],
) -> Vec<GpuEncoding> {
    [
        GpuEncoding::Raw,
        GpuEncoding::Block(BlockFormat::Bc1),
        GpuEncoding::Block(BlockFormat::Bc7),
    ]
    .into_iter()
    .chain(ranks.iter().map(|&k| GpuEncoding::Svd(k)))
    .chain(
        lpca.iter()
            .map(|&(clusters, rank)| GpuEncoding::Lpca { clusters, rank }),
    )
    .chain(
        quantised
            .iter()
            .map(|&(clusters, rank, maps, terms)| GpuEncoding::Quantised {
                clusters,
                rank,
                maps,
                terms,
            }),
    )
    .chain(auto.iter().map(|&r| GpuEncoding::Auto(r)))
    .collect()
}

/// The quantised configurations of the encodings study (issue 28's frontier at 256 x 256: about
/// 1000:1, 500:1, 260:1 and 190:1), and 74 clusters whose 512 terms (64 x 8's) are allocated by
/// energy: per-cluster ranks at the same bytes.
const QUANTISED: [(u32, u32, MapFormat, Option<u32>); 5] = [
    (32, 4, MapFormat::Bc5, None),
    (32, 8, MapFormat::Bc5, None),
    (64, 8, MapFormat::Unorm8, None),
    (74, 8, MapFormat::Unorm8, Some(512)),
    (96, 8, MapFormat::Unorm8, None),
];
/// The ratio targets of the encodings study (`atlas-cli compress --method auto`).
const AUTO: [u32; 2] = [250, 1000];

/// The local PCA configurations of the encodings study: 8 terms in 16, 32 and 64 clusters
/// (at 256 x 256, about 270:1, 200:1 and 130:1).
const LPCA: [(u32, u32); 3] = [(16, 8), (32, 8), (64, 8)];

impl Plan {
    /// The full study.
    pub fn full() -> Plan {
        Plan {
            materials: vec![MaterialKind::Fabric, MaterialKind::Grass],
            layouts: vec![
                LayoutSpec::Utia81,
                LayoutSpec::Uniform(UniformGrid::THESIS_GRASS),
                LayoutSpec::Uniform(UniformGrid {
                    azimuth_steps: 32,
                    polar_steps: 16,
                    max_polar_deg: 90.0,
                }),
                LayoutSpec::Ubo151,
            ],
            sizes: vec![64, 128, 256],
            random_pairs: 8,
            grazing_pairs: 4,
            stability_samples: 10_000_000,
            gpu: true,
            encodings: encodings(&[4, 8, 16, 32, 64], &LPCA, &[], &[]),
            encoding_sizes: vec![128],
            encodings_only: false,
            map_specs: map_specs(&[64, 128, 256, 512], true, &[0.1, 0.2]),
            map_size: 128,
            map_samples: 200_000,
        }
    }

    /// The encoded rows alone, at the sizes the memory issue's targets name: fabric and grass
    /// at 128 and 256, raw, BC1, BC7, ranks 16 and 32, and local PCA (`--encodings`).
    pub fn encodings() -> Plan {
        Plan {
            encodings: encodings(&[16, 32], &LPCA, &QUANTISED, &AUTO),
            encoding_sizes: vec![128, 256],
            encodings_only: true,
            gpu: false,
            ..Plan::full()
        }
    }

    /// The CI-sized check (under two minutes).
    pub fn quick() -> Plan {
        Plan {
            materials: vec![MaterialKind::Fabric],
            layouts: vec![
                LayoutSpec::Utia81,
                LayoutSpec::Uniform(UniformGrid::THESIS_GRASS),
            ],
            sizes: vec![32],
            random_pairs: 3,
            grazing_pairs: 1,
            stability_samples: 100_000,
            gpu: false,
            encodings: encodings(
                &[2, 4],
                &[(4, 2)],
                &[
                    (4, 2, MapFormat::Unorm8, None),
                    (4, 2, MapFormat::Bc5, None),
                ],
                &[40],
            ),
            encoding_sizes: vec![16],
            encodings_only: false,
            map_specs: map_specs(&[64, 256], false, &[0.2]),
            map_size: 32,
            map_samples: 5_000,
        }
    }
}

/// A test pair.
#[derive(Clone, Copy, Debug)]
pub struct Pair {
    /// Light direction.
    pub light: Spherical,
    /// View direction.
    pub view: Spherical,
    /// Near or past the last ring.
    pub grazing: bool,
}

/// A deterministic hash to `[0, 1)`.
pub fn unit(i: u64, k: u64) -> f32 {
    let mut x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k.wrapping_mul(0xD1B5_4A32_D192_ED03);
    x ^= x >> 31;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 29;
    (x >> 40) as f32 / (1u64 << 24) as f32
}

/// The test pairs: random directions up to 70° and a grazing set at 72-86°. Fixed, so every
/// configuration sees the same ones.
pub fn pairs(random: usize, grazing: usize) -> Vec<Pair> {
    let dir = |i: u64, k: u64, lo: f32, hi: f32| {
        Spherical::from_deg(lo + (hi - lo) * unit(i, k), 360.0 * unit(i, k + 1))
    };
    let mut v: Vec<Pair> = (0..random as u64)
        .map(|i| Pair {
            light: dir(i, 1, 5.0, 70.0),
            view: dir(i, 3, 5.0, 70.0),
            grazing: false,
        })
        .collect();
    v.extend((0..grazing as u64).map(|i| Pair {
        light: dir(
            i + 100,
            1,
            if i % 2 == 0 { 72.0 } else { 20.0 },
            if i % 2 == 0 { 86.0 } else { 60.0 },
        ),
        view: dir(i + 100, 3, 72.0, 86.0),
        grazing: true,
    }));
    v
}

/// One row of results.
#[derive(Clone, Debug)]
pub struct Row {
    /// Material.
    pub material: MaterialKind,
    /// Layout.
    pub layout: LayoutSpec,
    /// Image size.
    pub size: u32,
    /// Mode.
    pub mode: Mode,
    /// PSNR over all test pairs, dB.
    pub psnr_db: f64,
    /// PSNR over the grazing pairs, dB.
    pub psnr_grazing_db: f64,
    /// Mean SSIM.
    pub ssim: f64,
    /// Mean ΔE2000.
    pub delta_e_mean: f64,
    /// 95th percentile ΔE2000.
    pub delta_e_p95: f64,
    /// Mean FLIP.
    pub flip_mean: f64,
    /// CPU reference sampler time per sample, ns (one thread).
    pub cpu_ns_per_sample: f64,
    /// GPU frame time at 1280x720, ms (fabric 128, same layout and mode), when measured.
    pub gpu_ms: Option<f64>,
    /// GPU frame time as a multiple of the GGX shader's.
    pub gpu_x_pbr: Option<f64>,
    /// Bytes of one light slice (RGB, 8-bit storage).
    pub bytes_per_slice: u64,
    /// Bytes of the whole material (RGB, 8-bit storage).
    pub bytes_full: u64,
}

fn display(rgb: [f32; 3]) -> [f32; 3] {
    ToneMap::None.apply(rgb, 1.0)
}

fn mean_flip(reference: &[[f32; 3]], test: &[[f32; 3]], w: usize, h: usize) -> f64 {
    let bytes = |img: &[[f32; 3]]| {
        img.iter()
            .flat_map(|p| p.map(|c| (c * 255.0).round().clamp(0.0, 255.0) as u8))
            .collect::<Vec<u8>>()
    };
    let a = nv_flip::FlipImageRgb8::with_data(w as u32, h as u32, &bytes(reference));
    let b = nv_flip::FlipImageRgb8::with_data(w as u32, h as u32, &bytes(test));
    let map = nv_flip::flip(a, b, nv_flip::DEFAULT_PIXELS_PER_DEGREE).to_vec();
    map.iter().map(|&x| x as f64).sum::<f64>() / map.len().max(1) as f64
}

/// The evaluation points of one pair (footprint centres), rows top-down.
fn eval_points(size: u32) -> (usize, Vec<Vec2>) {
    let e = ((size as f32 / MINIFICATION).round() as usize).max(4);
    let points = (0..e * e)
        .map(|i| {
            Vec2::new(
                ((i % e) as f32 + 0.5) / e as f32,
                1.0 - ((i / e) as f32 + 0.5) / e as f32,
            )
        })
        .collect();
    (e, points)
}

/// Ground truth of every pair for `material` at `size`: display-encoded, pair by pair.
pub fn truths(generator: &Generator, pairs: &[Pair], size: u32) -> Vec<Vec<[f32; 3]>> {
    let (e, points) = eval_points(size);
    pairs
        .iter()
        .map(|p| {
            points
                .par_iter()
                .map(|uv| {
                    display(generator.pixel(p.light.to_dir(), p.view.to_dir(), *uv, e as u32))
                })
                .collect()
        })
        .collect()
}

/// A lookup-map configuration's reconstruction (`ii/bilinear` through the maps).
#[derive(Clone, Debug)]
pub struct MappedRow {
    /// How the maps were baked.
    pub spec: MapSpec,
    /// (light taps) x (view taps) per sample, averaged over the evaluation.
    pub mean_pairs: f64,
    /// Errors against ground truth and cost, like every other row.
    pub row: Row,
}

/// Rows for one material, layout and size: every mode with the exact weights, and `ii/bilinear`
/// through lookup maps baked with each of `map_specs`.
pub fn evaluate(
    generator: &Generator,
    truth: &[Vec<[f32; 3]>],
    pairs: &[Pair],
    spec: &LayoutSpec,
    size: u32,
    material: MaterialKind,
    map_specs: &[MapSpec],
) -> (Vec<Row>, Vec<MappedRow>) {
    let info = MaterialInfo {
        name: material.to_string(),
        light_layout: spec.clone(),
        view_layout: spec.clone(),
        image_width: size,
        image_height: size,
        encoding: Encoding::Srgb8,
    };
    let mut btf = Btf::new(info).expect("valid study configuration");
    let modes = Mode::all();
    let maps: Vec<LookupMaps> = map_specs
        .iter()
        .map(|s| LookupMaps::bake(btf.light_layout(), btf.view_layout(), *s))
        .collect();
    let mapped_options = RANK_MODE.options();
    // Which images any mode or map needs: light -> views.
    let mut needed: BTreeMap<u32, BTreeSet<u32>> = BTreeMap::new();
    for p in pairs {
        let (l, v) = (p.light.to_dir(), p.view.to_dir());
        let exact = modes
            .iter()
            .map(|m| sample_weights(&btf, l, v, &m.options()));
        let mapped = maps.iter().map(|m| m.weights(l, v, &mapped_options));
        for w in exact.chain(mapped) {
            for (l, _) in w.light.iter() {
                needed
                    .entry(l)
                    .or_default()
                    .extend(w.view.iter().map(|(v, _)| v));
            }
        }
    }
    // Capture only those images (the others stay black: nothing reads them).
    let view_layout: &Layout = btf.view_layout();
    let light_layout: &Layout = btf.light_layout();
    let all_views: BTreeSet<u32> = needed.values().flatten().copied().collect();
    let hits: HashMap<u32, Vec<glam::Vec3>> = all_views
        .iter()
        .map(|&v| {
            (
                v,
                generator.view_hits(view_layout.directions()[v as usize].to_dir(), size),
            )
        })
        .collect();
    let views = view_layout.len() as u32;
    let mut slices: Vec<(u32, LightSlice, Vec<LightSlice>)> = Vec::new();
    for (&l, vs) in &needed {
        let light_dir = light_layout.directions()[l as usize].to_dir();
        let mut slice = LightSlice::zeroed(Encoding::Srgb8, views, size, size);
        let images: Vec<(u32, Vec<[f32; 3]>)> = vs
            .par_iter()
            .map(|&v| {
                (
                    v,
                    generator.shade_image(
                        light_dir,
                        view_layout.directions()[v as usize].to_dir(),
                        &hits[&v],
                        size,
                    ),
                )
            })
            .collect();
        for (v, pixels) in images {
            for (i, rgb) in pixels.iter().enumerate() {
                slice.set_texel(v, i as u32 % size, i as u32 / size, *rgb);
            }
        }
        let list: Vec<u32> = vs.iter().copied().collect();
        let mips = build_mips_for_views(&slice, &list);
        slices.push((l, slice, mips));
    }
    let mips: HashMap<u32, Vec<LightSlice>> =
        slices.iter().map(|(l, _, m)| (*l, m.clone())).collect();
    for (l, s, _) in slices {
        btf.insert_slice(l, s).expect("shape matches");
    }
    // Each resident light's mip chain from its base, for `fetch_at_lod`.
    let levels: Vec<Option<Vec<&LightSlice>>> = (0..btf.light_layout().len() as u32)
        .map(|l| {
            let base = btf.slice(l)?;
            Some(std::iter::once(base).chain(mips[&l].iter()).collect())
        })
        .collect();
    let (e, points) = eval_points(size);
    let lod = MINIFICATION.log2();
    let bytes_per_slice = btf.bytes_per_slice() as u64;
    let bytes_full = btf.full_bytes() as u64;
    // One mode's reconstruction of every pair with the angular weights `weights` gives, timed:
    // its row, and the mean number of (light, view) images blended per sample.
    let reconstruct = |m: &Mode, weights: &dyn Fn(Dir, Dir) -> SampleWeights| -> (Row, f64) {
        let start = Instant::now();
        let mut taps = 0usize;
        let recon: Vec<Vec<[f32; 3]>> = pairs
            .iter()
            .map(|p| {
                let w = weights(p.light.to_dir(), p.view.to_dir());
                taps += w.light.len() * w.view.len();
                points
                    .iter()
                    .map(|uv| {
                        blend(&w, |li, vi| {
                            let chain = levels[li as usize].as_ref()?;
                            Some(fetch_at_lod(chain, vi, *uv, lod, m.spatial))
                        })
                    })
                    .collect()
            })
            .collect();
        let samples = (pairs.len() * points.len()).max(1);
        let cpu_ns_per_sample = start.elapsed().as_secs_f64() * 1e9 / samples as f64;
        let recon: Vec<Vec<[f32; 3]>> = recon
            .into_iter()
            .map(|img| img.into_iter().map(display).collect())
            .collect();
        let row = score(
            material,
            spec,
            size,
            *m,
            truth,
            &recon,
            pairs,
            e,
            cpu_ns_per_sample,
            bytes_per_slice,
            bytes_full,
        );
        (row, taps as f64 / pairs.len().max(1) as f64)
    };
    let mapped_rows = maps
        .iter()
        .zip(map_specs)
        .map(|(lookup, map_spec)| {
            let (row, mean_pairs) =
                reconstruct(&RANK_MODE, &|l, v| lookup.weights(l, v, &mapped_options));
            MappedRow {
                spec: *map_spec,
                mean_pairs,
                row,
            }
        })
        .collect();
    let rows = modes
        .iter()
        .map(|m| reconstruct(m, &|l, v| sample_weights(&btf, l, v, &m.options())).0)
        .collect();
    (rows, mapped_rows)
}

/// How the GPU holds a material: its light slices as RGBA8 layers, as block-compressed ones, or
/// the material factorised to `rank` terms (`svd`), or clusters of its texels factorised to
/// `rank` terms each (`lpca`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GpuEncoding {
    /// RGBA8 layers (the uncompressed material).
    Raw,
    /// Block-compressed layers.
    Block(BlockFormat),
    /// Factorised to this many terms.
    Svd(u32),
    /// Local PCA: `clusters` clusters of texels, `rank` terms each.
    Lpca {
        /// Clusters of texels.
        clusters: u32,
        /// Terms per cluster.
        rank: u32,
    },
    /// Local PCA quantised as the GPU reads it (YCbCr basis): `clusters` of `rank` terms, maps
    /// stored as `maps`.
    Quantised {
        /// Clusters of texels.
        clusters: u32,
        /// Terms per cluster.
        rank: u32,
        /// How the maps are stored.
        maps: MapFormat,
        /// A rank per cluster, this many terms in all (`QuantiseOptions::terms`); `None`:
        /// `rank` each.
        terms: Option<u32>,
    },
    /// Quantised, the encoder choosing for a ratio target (`atlas-cli compress --method auto
    /// --target-ratio`).
    Auto(u32),
}

impl std::fmt::Display for GpuEncoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GpuEncoding::Raw => write!(f, "raw"),
            GpuEncoding::Block(b) => write!(f, "{b}"),
            GpuEncoding::Svd(rank) => write!(f, "svd k={rank}"),
            GpuEncoding::Lpca { clusters, rank } => write!(f, "lpca c={clusters} k={rank}"),
            GpuEncoding::Quantised {
                clusters,
                rank,
                maps,
                terms: None,
            } => write!(f, "q8 c={clusters} k={rank} {maps}"),
            GpuEncoding::Quantised {
                clusters,
                rank,
                maps,
                terms: Some(t),
            } => write!(f, "q8 c={clusters} k<={rank} {t} terms {maps}"),
            GpuEncoding::Auto(ratio) => write!(f, "auto {ratio}:1"),
        }
    }
}

impl GpuEncoding {
    /// The `--encoding` argument that names this encoding.
    pub fn to_arg(self) -> String {
        match self {
            GpuEncoding::Svd(rank) => format!("svd:{rank}"),
            GpuEncoding::Lpca { clusters, rank } => format!("lpca:{clusters}x{rank}"),
            GpuEncoding::Quantised {
                clusters,
                rank,
                maps,
                terms,
            } => match terms {
                None => format!("q8:{clusters}x{rank}:{maps}"),
                Some(t) => format!("q8:{clusters}x{rank}:{maps}:{t}"),
            },
            GpuEncoding::Auto(ratio) => format!("auto:{ratio}"),
            other => other.to_string(),
        }
    }
}

/// `raw`, `bc1`, `bc7`, `bc6h`, `svd:K`, `lpca:CxK`, `q8:CxK:MAPS` or `auto:R` (the
/// `--encoding` option).
impl std::str::FromStr for GpuEncoding {
    type Err = String;
    fn from_str(s: &str) -> Result<GpuEncoding, String> {
        let bad = || {
            format!(
                "'{s}' is not an encoding: raw, bc1, bc7, bc6h, svd:K, lpca:CxK, \
                 q8:CxK:unorm8|bc5[:TERMS] or auto:R (e.g. svd:16, lpca:32x8, q8:64x8:unorm8, \
                 q8:74x8:unorm8:512, auto:250)"
            )
        };
        let number = |t: &str| t.parse::<u32>().map_err(|_| bad());
        if s == "raw" {
            Ok(GpuEncoding::Raw)
        } else if let Some(rank) = s.strip_prefix("svd:") {
            Ok(GpuEncoding::Svd(number(rank)?))
        } else if let Some(rest) = s.strip_prefix("q8:") {
            let (shape, rest) = rest.split_once(':').ok_or_else(bad)?;
            let (clusters, rank) = shape.split_once('x').ok_or_else(bad)?;
            let (maps, terms) = match rest.split_once(':') {
                Some((maps, terms)) => (maps, Some(number(terms)?)),
                None => (rest, None),
            };
            Ok(GpuEncoding::Quantised {
                clusters: number(clusters)?,
                rank: number(rank)?,
                maps: maps.parse().map_err(|_| bad())?,
                terms,
            })
        } else if let Some(ratio) = s.strip_prefix("auto:") {
            Ok(GpuEncoding::Auto(number(ratio)?))
        } else if let Some(rest) = s.strip_prefix("lpca:") {
            let (clusters, rank) = rest.split_once('x').ok_or_else(bad)?;
            Ok(GpuEncoding::Lpca {
                clusters: number(clusters)?,
                rank: number(rank)?,
            })
        } else {
            s.parse().map(GpuEncoding::Block).map_err(|_| bad())
        }
    }
}

/// One encoding of a full capture: its compression, its GPU bytes, and its row against ground
/// truth.
#[derive(Clone, Debug)]
pub struct EncodedRow {
    /// The encoding.
    pub encoding: GpuEncoding,
    /// Raw 8-bit RGB bytes of every image over the encoded bytes (blocks or factors, without
    /// the GPU's gutters and mips).
    pub compression_ratio: f64,
    /// Bytes on the GPU with every light resident (layers with gutters and mips, or the
    /// factorised textures).
    pub gpu_bytes: u64,
    /// PSNR of every image against the uncompressed capture, 8-bit, dB (`None` for raw).
    pub psnr_vs_input_db: Option<f64>,
    /// Seconds encoding took (both cores).
    pub encode_seconds: f64,
    /// What the encoder chose (auto rows): clusters, rank and maps.
    pub chosen: Option<String>,
    /// Errors against ground truth and cost, like every other row (`bytes_*` are the encoded
    /// bytes).
    pub row: Row,
}

impl EncodedRow {
    /// The encoding, with what the encoder chose for an auto row.
    pub fn label(&self) -> String {
        match &self.chosen {
            Some(chosen) => format!("{} ({chosen})", self.encoding),
            None => self.encoding.to_string(),
        }
    }
}

/// The sampling mode of the encoded rows (bilinear: level 0, which block-compressed layers
/// decode exactly as `bc::roundtrip_slice` does).
pub const RANK_MODE: Mode = Mode {
    view: AngularMode::Interpolated,
    light: AngularMode::Interpolated,
    spatial: SpatialFilter::Bilinear,
};

/// Rows for encoded materials: a full UTIA 81 x 81 capture at `size`, held in each of
/// `encodings` and sampled with [`RANK_MODE`] at the same test pairs as every other row.
pub fn evaluate_encodings(
    truth: &[Vec<[f32; 3]>],
    pairs: &[Pair],
    size: u32,
    material: MaterialKind,
    encodings: &[GpuEncoding],
    on_encoding: &dyn Fn(),
) -> Vec<EncodedRow> {
    use btf_core::atlas::SliceAtlas;
    use btf_core::factor::{
        CompressOptions, QuantiseOptions, Target, compress, psnr_against, quantise, quantise_for,
    };
    use btf_core::gpu::FactorLayout;
    use btf_core::synth::{SynthSource, capture};
    let spec = LayoutSpec::Utia81;
    let source = SynthSource::new(
        material,
        1,
        spec.clone(),
        spec.clone(),
        size,
        Encoding::Srgb8,
    )
    .expect("valid study configuration");
    let all: Vec<u32> = (0..81).collect();
    let btf = capture(&source, &all).expect("synthetic capture");
    let raw_bytes = 81 * 81 * size as u64 * size as u64 * 3;
    let (e, points) = eval_points(size);
    let options = SampleOptions {
        view: RANK_MODE.view,
        light: RANK_MODE.light,
        spatial: SpatialFilter::Bilinear,
        view_horizon: HorizonPolicy::Clamp,
        light_horizon: HorizonPolicy::Fade,
    };
    // Every pair's reconstruction, display-encoded, and the CPU time per sample.
    let reconstruct = |sample: &(dyn Fn(Vec2, Dir, Dir) -> [f32; 3] + Sync)| {
        let start = Instant::now();
        let recon: Vec<Vec<[f32; 3]>> = pairs
            .iter()
            .map(|p| {
                let (l, v) = (p.light.to_dir(), p.view.to_dir());
                points.iter().map(|uv| display(sample(*uv, l, v))).collect()
            })
            .collect();
        let samples = (pairs.len() * points.len()).max(1);
        (recon, start.elapsed().as_secs_f64() * 1e9 / samples as f64)
    };
    let sample_images = |b: &Btf| {
        reconstruct(&|uv, l, v| {
            btf_core::sampler::sample(b, uv, l, v, &options).expect("every light resident")
        })
    };
    encodings
        .iter()
        .map(|&encoding| {
            let start = Instant::now();
            let mut chosen = None;
            let (encoded_bytes, gpu_bytes, psnr_vs_input_db, (recon, ns)) = match encoding {
                GpuEncoding::Raw => {
                    let atlas = SliceAtlas::new(81, size, size);
                    let result = sample_images(&btf);
                    (raw_bytes, 81 * atlas.rgba_layer_bytes(4), None, result)
                }
                GpuEncoding::Block(format) => {
                    // BC6H holds HDR materials: the same capture in half floats.
                    let hdr;
                    let input = if format.holds(Encoding::Srgb8) {
                        &btf
                    } else {
                        let source = SynthSource::new(
                            material,
                            1,
                            spec.clone(),
                            spec.clone(),
                            size,
                            Encoding::LinearF16,
                        )
                        .expect("valid study configuration");
                        hdr = capture(&source, &all).expect("synthetic capture");
                        &hdr
                    };
                    let mut encoded = Btf::new(input.info().clone()).expect("same info");
                    let slices: Vec<(u32, LightSlice)> = all
                        .par_iter()
                        .map(|&l| {
                            let slice = input.slice(l).expect("captured");
                            let back = btf_core::bc::roundtrip_slice(
                                slice,
                                format,
                                format.upload_effort(),
                            )
                            .expect("a slice the format holds");
                            (l, back)
                        })
                        .collect();
                    for (l, slice) in slices {
                        encoded.insert_slice(l, slice).expect("same shape");
                    }
                    let atlas = SliceAtlas::block_aligned(81, size, size).expect("whole blocks");
                    let blocks = 81 * 81 * format.encoded_bytes(size, size) as u64;
                    let psnr = psnr_against(input, &encoded, &|| {}).expect("in memory");
                    let result = sample_images(&encoded);
                    (
                        blocks,
                        81 * btf_core::bc::layer_bytes(&atlas, format),
                        Some(psnr),
                        result,
                    )
                }
                GpuEncoding::Quantised { .. } | GpuEncoding::Auto(_) => {
                    let (f, what) = match encoding {
                        GpuEncoding::Quantised {
                            clusters,
                            rank,
                            maps,
                            terms,
                        } => {
                            let options = QuantiseOptions {
                                clusters,
                                rank,
                                map_format: maps,
                                terms,
                                ..QuantiseOptions::default()
                            };
                            (
                                quantise(&btf, &options, &|| {}).expect("in-memory source"),
                                None,
                            )
                        }
                        GpuEncoding::Auto(ratio) => {
                            let choice = quantise_for(
                                &btf,
                                Target::Ratio(ratio as f64),
                                &QuantiseOptions::default(),
                                &|_| {},
                                &|| {},
                            )
                            .expect("a quantised encoding of the ratio");
                            let o = choice.chosen.options;
                            let what = format!("c={} k={} {}", o.clusters, o.rank, o.map_format);
                            (choice.factors, Some(what))
                        }
                        _ => unreachable!("quantised encodings"),
                    };
                    chosen = what;
                    let psnr = psnr_against(&btf, &f, &|| {}).expect("in-memory source");
                    let result = reconstruct(&|uv, l, v| f.sample(uv, l, v, &options));
                    let gpu = FactorLayout::of(&f).gpu_bytes(&f);
                    (f.compressed_bytes() as u64, gpu, Some(psnr), result)
                }
                GpuEncoding::Svd(rank) | GpuEncoding::Lpca { rank, .. } => {
                    let clusters = match encoding {
                        GpuEncoding::Lpca { clusters, .. } => clusters,
                        _ => 1,
                    };
                    let compress_options = CompressOptions {
                        rank,
                        clusters,
                        ..CompressOptions::default()
                    };
                    let f = compress(&btf, &compress_options, &|| {}).expect("in-memory source");
                    let psnr = psnr_against(&btf, &f, &|| {}).expect("in-memory source");
                    let result = reconstruct(&|uv, l, v| f.sample(uv, l, v, &options));
                    let gpu = FactorLayout::of(&f).gpu_bytes(&f);
                    (f.compressed_bytes() as u64, gpu, Some(psnr), result)
                }
            };
            // The time to encode, not to sample (sampling is timed per sample above).
            let encode_seconds = (start.elapsed().as_secs_f64()
                - ns * 1e-9 * (pairs.len() * points.len()) as f64)
                .max(0.0);
            on_encoding();
            EncodedRow {
                encoding,
                compression_ratio: raw_bytes as f64 / encoded_bytes.max(1) as f64,
                gpu_bytes,
                psnr_vs_input_db,
                encode_seconds,
                chosen,
                row: score(
                    material,
                    &spec,
                    size,
                    RANK_MODE,
                    truth,
                    &recon,
                    pairs,
                    e,
                    ns,
                    encoded_bytes / 81,
                    encoded_bytes,
                ),
            }
        })
        .collect()
}

fn square(pixels: &[[f32; 3]], side: usize) -> ImageRef<'_> {
    ImageRef {
        width: side,
        height: side,
        pixels,
    }
}

/// Pooled pixels as one row (metrics that do not look at neighbours).
fn flat(pixels: &[[f32; 3]]) -> ImageRef<'_> {
    ImageRef {
        width: pixels.len(),
        height: 1,
        pixels,
    }
}

#[allow(clippy::too_many_arguments)]
fn score(
    material: MaterialKind,
    spec: &LayoutSpec,
    size: u32,
    mode: Mode,
    truth: &[Vec<[f32; 3]>],
    recon: &[Vec<[f32; 3]>],
    pairs: &[Pair],
    e: usize,
    cpu_ns_per_sample: f64,
    bytes_per_slice: u64,
    bytes_full: u64,
) -> Row {
    let pooled = |filter: &dyn Fn(&Pair) -> bool| {
        let (a, b): (Vec<[f32; 3]>, Vec<[f32; 3]>) = truth
            .iter()
            .zip(recon)
            .zip(pairs)
            .filter(|(_, p)| filter(p))
            .flat_map(|((t, r), _)| t.iter().copied().zip(r.iter().copied()))
            .unzip();
        (a, b)
    };
    let (ta, ra) = pooled(&|_| true);
    let (tg, rg) = pooled(&|p| p.grazing);
    let (de_mean, de_p95) = delta_e2000_stats(flat(&ta), flat(&ra));
    let n = pairs.len().max(1) as f64;
    Row {
        material,
        layout: spec.clone(),
        size,
        mode,
        psnr_db: psnr_db(flat(&ta), flat(&ra)),
        psnr_grazing_db: if tg.is_empty() {
            f64::NAN
        } else {
            psnr_db(flat(&tg), flat(&rg))
        },
        ssim: truth
            .iter()
            .zip(recon)
            .map(|(t, r)| ssim(square(t, e), square(r, e)))
            .sum::<f64>()
            / n,
        delta_e_mean: de_mean,
        delta_e_p95: de_p95,
        flip_mean: truth
            .iter()
            .zip(recon)
            .map(|(t, r)| mean_flip(t, r, e, e))
            .sum::<f64>()
            / n,
        cpu_ns_per_sample,
        gpu_ms: None,
        gpu_x_pbr: None,
        bytes_per_slice,
        bytes_full,
    }
}

/// One line of the stability table.
#[derive(Clone, Debug)]
pub struct Stability {
    /// Storage encoding.
    pub encoding: Encoding,
    /// The constant value written.
    pub value: f32,
    /// What the encoding stores for it (f16 saturates at 65504, 8-bit rounds).
    pub stored: f32,
    /// Samples taken.
    pub samples: usize,
    /// NaN or infinite results.
    pub non_finite: usize,
    /// Largest relative error against the stored value times the horizon scale.
    pub max_relative_error: f64,
}

/// Samples a constant material with adversarial inputs (the pole, the horizon, past the last
/// ring, below the horizon, azimuth wrap, degenerate tangent frames, huge uvs) and counts
/// non-finite results; for a constant material the exact answer is the value times the horizon
/// scale, so the error is measurable.
pub fn stability(samples: usize) -> Vec<Stability> {
    use btf_core::frame::TangentFrame;
    use glam::Vec3;
    let mut out = Vec::new();
    for encoding in [Encoding::LinearF32, Encoding::LinearF16, Encoding::Srgb8] {
        let values: &[f32] = if encoding == Encoding::Srgb8 {
            &[0.001, 0.5, 1.0]
        } else {
            &[1e-6, 1.0, 1e6]
        };
        for &value in values {
            let info = MaterialInfo {
                name: "constant".into(),
                light_layout: LayoutSpec::Utia81,
                view_layout: LayoutSpec::Utia81,
                image_width: 4,
                image_height: 4,
                encoding,
            };
            let mut btf = Btf::new(info).expect("valid");
            let mut stored = 0.0;
            for l in 0..81 {
                let mut s = LightSlice::zeroed(encoding, 81, 4, 4);
                for v in 0..81 {
                    for y in 0..4 {
                        for x in 0..4 {
                            s.set_texel(v, x, y, [value; 3]);
                        }
                    }
                }
                stored = s.texel(0, 0, 0)[0];
                btf.insert_slice(l, s).expect("shape");
            }
            let pick = |i: u64, k: u64| -> f32 {
                let specials = [
                    0.0, 1e-7, 74.99, 75.0, 75.01, 89.999, 90.0, 90.001, 135.0, 180.0,
                ];
                let u = unit(i, k);
                if u < 0.3 {
                    specials[(unit(i, k + 7) * specials.len() as f32) as usize % specials.len()]
                } else {
                    u * 180.0
                }
            };
            let azimuths = [0.0, 359.9999, 360.0, -1e-9, 1e6];
            let (non_finite, max_err) = (0..samples as u64)
                .into_par_iter()
                .map(|i| {
                    let az = |k| {
                        if unit(i, k) < 0.2 {
                            azimuths[(unit(i, k + 1) * 5.0) as usize % 5]
                        } else {
                            unit(i, k) * 360.0
                        }
                    };
                    let l = Spherical::from_deg(pick(i, 1), az(2)).to_dir();
                    let v = Spherical::from_deg(pick(i, 3), az(4)).to_dir();
                    let frame = match i % 4 {
                        0 => TangentFrame::IDENTITY,
                        1 => TangentFrame::from_normal_tangent(-Vec3::Y, Vec3::ZERO, 0.0),
                        2 => TangentFrame::from_normal_tangent(
                            Vec3::new(1e-30, 0.0, 0.0),
                            Vec3::new(1.0, 0.0, 0.0),
                            -1.0,
                        ),
                        _ => TangentFrame::from_normal(Vec3::new(
                            unit(i, 9) - 0.5,
                            unit(i, 10) - 0.5,
                            unit(i, 11) - 0.5,
                        )),
                    };
                    let (lt, vt) = (
                        Dir::new(frame.to_tangent(l.vec())),
                        Dir::new(frame.to_tangent(v.vec())),
                    );
                    let uv = Vec2::new((unit(i, 12) - 0.5) * 2e6, (unit(i, 13) - 0.5) * 2e6);
                    let mode = Mode::all()[(i % 12) as usize];
                    let o = SampleOptions {
                        view_horizon: if i % 2 == 0 {
                            HorizonPolicy::Clamp
                        } else {
                            HorizonPolicy::Fade
                        },
                        light_horizon: if i % 3 == 0 {
                            HorizonPolicy::Clamp
                        } else {
                            HorizonPolicy::Fade
                        },
                        ..mode.options()
                    };
                    let rgb = btf_core::sample(&btf, uv, lt, vt, &o).expect("all resident");
                    let scale = sample_weights(&btf, lt, vt, &o).scale;
                    let bad = rgb.iter().any(|c| !c.is_finite());
                    let expected = stored as f64 * scale as f64;
                    let err = rgb
                        .iter()
                        .map(|&c| (c as f64 - expected).abs() / (stored as f64).max(1e-30))
                        .fold(0.0, f64::max);
                    (bad as usize, if bad { 0.0 } else { err })
                })
                .reduce(|| (0, 0.0), |a, b| (a.0 + b.0, a.1.max(b.1)));
            out.push(Stability {
                encoding,
                value,
                stored,
                samples,
                non_finite,
                max_relative_error: max_err,
            });
        }
    }
    out
}
