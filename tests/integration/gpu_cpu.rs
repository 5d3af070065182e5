//! GPU = CPU: the BTF shader against btf-core's CPU twin (the same lookup maps, the streaming
//! rule, the blend, and the slices' mips up to the atlas's last level), for every sampling mode,
//! on a plane and on a sphere.
//!
//! The GPU renders the display image and, per pixel, the inputs of its BTF lookup (uv and mip
//! level, light and view directions in the tangent frame). btf-core evaluates the same lookup
//! from those inputs; the two must agree to >= 99.9 % of pixels within 2/255 and none beyond
//! 8/255 (sRGB). Why these numbers: the inputs are bit-identical, so the only differences are the
//! GPU's fixed-point bilinear and mip weights (llvmpipe: 8 fractional bits, at most ~1/255 of a
//! neighbouring texel's contrast), transcendental functions in the weights (~1e-6 relative) and
//! 8-bit rounding (1/255): 2/255 covers them; 8/255 would mean a different image was chosen.

use crate::common;

use btf_core::angular_map::available_weights;
use btf_core::atlas::wrap_unit;
use btf_core::bc::{BlockFormat, decode_cells, encode_layer};
use btf_core::light::incoming;
use btf_core::mip::build_mips;
use btf_core::sampler::{AngularMode, HorizonPolicy, SpatialFilter, blend};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::tonemap::ToneMap;
use btf_core::{
    Btf, Dir, Encoding, LayoutSpec, LightSlice, SampleOptions, SliceSource, UniformGrid,
    fetch_at_lod,
};
use glam::{Vec2, Vec3};
use render::{BtfMaterial, Emitter, Light, Material, OutputMode, RenderOptions, Renderer, Scene};
use std::collections::HashMap;
use std::sync::Arc;

const SIZE: (u32, u32) = (128, 96);

struct Agreement {
    pixels: usize,
    within_2: usize,
    max_diff: u32,
}

/// The CPU twin's copy of the material: the slices the GPU has held so far, each as the levels
/// the GPU holds (the slice and its mips from the resident base level; for block-compressed
/// layers, every level's cells decoded from the same blocks, gutters included).
struct Reference {
    btf: Btf,
    levels: HashMap<u32, Vec<LightSlice>>,
    /// The resident base level `levels` start at.
    base: u32,
    blocks: Option<BlockFormat>,
}

impl Reference {
    fn new(source: &SynthSource, blocks: Option<BlockFormat>) -> Reference {
        Reference {
            btf: Btf::new(source.info().clone()).unwrap(),
            levels: HashMap::new(),
            base: 0,
            blocks,
        }
    }
}

/// Renders `scene` and, per covered pixel, compares the display value with `cpu(uv, lod, light,
/// view)` evaluated from the GPU's own lookup inputs (uv already times the material's uv scale 2).
fn agreement(
    renderer: &mut Renderer,
    scene: &Scene,
    cpu: impl Fn(Vec2, f32, Dir, Dir) -> [f32; 3],
) -> Agreement {
    let (w, h) = SIZE;
    let mut render = |mode| renderer.render_pixels(scene, w, h, mode).unwrap();
    let display = render(OutputMode::Display);
    let uv_lod = render(OutputMode::UvLod);
    let light = render(OutputMode::LightInTangent);
    let view = render(OutputMode::ViewInTangent);
    let mut a = Agreement {
        pixels: 0,
        within_2: 0,
        max_diff: 0,
    };
    for y in 0..h {
        for x in 0..w {
            let g = uv_lod.get(x, y);
            if g[3] < 0.5 {
                continue; // background
            }
            let l = Dir::new(Vec3::from_slice(&light.get(x, y)[..3]));
            let v = Dir::new(Vec3::from_slice(&view.get(x, y)[..3]));
            let rgb = cpu(Vec2::new(g[0], g[1]) * 2.0, g[2], l, v);
            let cpu = scene
                .options
                .tone_map
                .apply(rgb, scene.options.exposure)
                .map(|c| (c * 255.0).round() as i32);
            let gpu = display.get(x, y).map(|c| (c * 255.0).round() as i32);
            let diff = (0..3)
                .map(|k| (cpu[k] - gpu[k]).unsigned_abs())
                .max()
                .unwrap();
            a.pixels += 1;
            a.within_2 += (diff <= 2) as usize;
            a.max_diff = a.max_diff.max(diff);
        }
    }
    a
}

impl Agreement {
    fn share(&self) -> f64 {
        self.within_2 as f64 / self.pixels.max(1) as f64
    }

    /// The target: >= 99.9 % within 2/255, none beyond 8/255, on a real number of pixels.
    fn passes(&self) -> bool {
        self.pixels >= 1000 && self.share() >= 0.999 && self.max_diff <= 8
    }

    /// Prints the line of `what` and keeps it in `failed` when it does not pass.
    fn record(&self, what: &str, failed: &mut Vec<String>) {
        let line = self.line(what);
        println!("{line}");
        if !self.passes() {
            failed.push(line);
        }
    }

    fn line(&self, what: &str) -> String {
        format!(
            "{what}: {} px, {:.4} % within 2/255, max {}/255",
            self.pixels,
            self.share() * 100.0,
            self.max_diff
        )
    }
}

/// The plane of `common::plane_scene` (2 x 2 at y = 0) at a material uv (uv scale 2): where a
/// point or spot light's distance is measured from.
fn plane_point(uv: Vec2) -> Vec3 {
    Vec3::new(uv.x - 1.0, 0.0, 1.0 - uv.y)
}

/// For scenes under a directional light, where the position does not matter.
fn anywhere(_: Vec2) -> Vec3 {
    Vec3::ZERO
}

/// Fabric on UTIA 81 at 32 x 32, with an empty CPU twin.
fn fabric_utia_32() -> (Arc<BtfMaterial>, Arc<SynthSource>, Reference) {
    let (material, source) = common::synth(
        MaterialKind::Fabric,
        LayoutSpec::Utia81,
        32,
        Encoding::Srgb8,
    );
    let cpu = Reference::new(&source, None);
    (material, source, cpu)
}

fn assert_none_failed(failed: &[String]) {
    assert!(
        failed.is_empty(),
        "GPU and CPU disagree:\n{}",
        failed.join("\n")
    );
}

/// The image path: the CPU twin holds exactly the slices the GPU holds (and their mips), and
/// lights the point with the scene's (single) light through btf-core's `light::incoming`, at
/// `world(uv)`.
fn compare(
    renderer: &mut Renderer,
    scene: &Scene,
    source: &SynthSource,
    material_id: render::MaterialId,
    cpu: &mut Reference,
    world: fn(Vec2) -> Vec3,
) -> Agreement {
    // Rendering makes the needed slices resident; the CPU copy follows what the GPU holds.
    renderer.prepare(scene, true);
    let report = renderer.residency(material_id).unwrap();
    for l in cpu.btf.resident_lights() {
        if !report.resident_lights.contains(&l) {
            cpu.btf.evict(l);
        }
    }
    cpu.btf
        .load_lights(source, &report.resident_lights)
        .unwrap();
    let gpu = renderer.gpu_btf(material_id).unwrap();
    let (atlas, base) = (gpu.atlas(), gpu.base_level());
    if cpu.base != base {
        cpu.levels.clear();
        cpu.base = base;
    }
    for &l in &report.resident_lights {
        if !cpu.levels.contains_key(&l) {
            // The slice's levels from the resident base level.
            let slice = cpu.btf.slice(l).unwrap();
            let from_base: Vec<LightSlice> = std::iter::once(slice.clone())
                .chain(build_mips(slice))
                .skip(base as usize)
                .take(atlas.levels as usize)
                .collect();
            let levels = match cpu.blocks {
                Some(f) => {
                    let layer = encode_layer(&atlas, &from_base[0], f, f.upload_effort()).unwrap();
                    decode_cells(&atlas, f, slice.views(), &layer).unwrap()
                }
                None => from_base,
            };
            cpu.levels.insert(l, levels);
        }
    }
    let (btf, levels, blocks) = (&cpu.btf, &cpu.levels, cpu.blocks);
    let maps = renderer.lookup_maps(material_id).unwrap();
    let options = scene.options.sampling;
    let light_layout = btf.light_layout();
    assert_eq!(
        scene.lights.len(),
        1,
        "the comparison lights with one light"
    );
    let light = scene.lights[0];
    let (emitter, radiance) = (light.kind, light.color * light.intensity);
    agreement(renderer, scene, |uv, lod, l, v| {
        let arriving = incoming(&emitter, radiance, world(uv)).radiance;
        let weights = available_weights(&maps, light_layout, l, v, &options, |l| {
            btf.slice(l).is_some()
        });
        // Cells are sampled where the GPU samples the atlas (the same point at every level).
        let at = match blocks {
            Some(_) => atlas.cell_uv(Vec2::new(wrap_unit(uv.x), wrap_unit(uv.y))),
            None => uv,
        };
        let rgb = blend(&weights, |li, vi| {
            btf.slice(li)?;
            let levels: Vec<&LightSlice> = levels[&li].iter().collect();
            Some(fetch_at_lod(&levels, vi, at, lod, options.spatial))
        });
        [0, 1, 2].map(|k| rgb[k] * arriving[k])
    })
}

/// The plane and the sphere of `common` in `material` under `options`, by name.
fn shapes(material: &Arc<BtfMaterial>, options: RenderOptions) -> [(&'static str, Scene); 2] {
    let m = || Material::Btf(material.clone());
    [
        ("plane", common::plane_scene(m(), options)),
        ("sphere", common::sphere_scene(m(), options)),
    ]
}

/// The default options with `spatial` filtering.
fn filtered(spatial: SpatialFilter) -> RenderOptions {
    RenderOptions {
        sampling: SampleOptions {
            spatial,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn run_modes(kind: MaterialKind, layout: LayoutSpec) {
    let mut renderer = common::renderer();
    let (material, source) = common::synth(kind, layout.clone(), 32, Encoding::Srgb8);
    let mut cpu = Reference::new(&source, None);
    let mut report = Vec::new();
    let mut failed = Vec::new();
    // Geometry does not depend on the sampling mode: every mode covers the same pixels.
    let mut coverage: HashMap<&str, usize> = HashMap::new();
    for spatial in [
        SpatialFilter::Nearest,
        SpatialFilter::Bilinear,
        SpatialFilter::Trilinear,
    ] {
        for view_mode in [AngularMode::Nearest, AngularMode::Interpolated] {
            for light_mode in [AngularMode::Nearest, AngularMode::Interpolated] {
                let options = RenderOptions {
                    sampling: SampleOptions {
                        view: view_mode,
                        light: light_mode,
                        spatial,
                        ..Default::default()
                    },
                    ..Default::default()
                };
                for (shape, scene) in shapes(&material, options) {
                    let a = compare(
                        &mut renderer,
                        &scene,
                        &source,
                        material.id(),
                        &mut cpu,
                        anywhere,
                    );
                    let line = a.line(&format!(
                        "{kind} {layout} {shape} view {view_mode:?} light {light_mode:?} {spatial:?}"
                    ));
                    let first = *coverage.entry(shape).or_insert(a.pixels);
                    if !a.passes() || a.pixels != first {
                        failed.push(line.clone());
                    }
                    report.push(line);
                }
            }
        }
    }
    println!("{}", report.join("\n"));
    assert_none_failed(&failed);
}

/// The approximation and the streaming rule have the same twin: a tap threshold (the maps drop
/// light taps, the CPU reads the same maps), and a budget of two slices on a sphere that needs
/// many (most fragments use stand-ins from the slot table; the CPU applies `with_stand_in`).
#[test]
fn gpu_equals_cpu_with_a_tap_threshold_and_stand_ins() {
    let (material, source, mut cpu) = fabric_utia_32();
    let mut renderer = common::renderer();
    let thresholded = RenderOptions {
        tap_threshold: 0.2,
        ..Default::default()
    };
    let mut failed = Vec::new();
    for (shape, scene) in [
        (
            "plane",
            common::plane_scene(Material::Btf(material.clone()), thresholded),
        ),
        (
            "sphere",
            common::sphere_scene(Material::Btf(material.clone()), thresholded),
        ),
    ] {
        let a = compare(
            &mut renderer,
            &scene,
            &source,
            material.id(),
            &mut cpu,
            anywhere,
        );
        a.record(&format!("{shape}, tap threshold 0.2"), &mut failed);
    }
    // Two slots of this material's size.
    let slot = {
        let r = renderer.residency(material.id()).unwrap();
        r.resident_bytes / r.resident_lights.len() as u64
    };
    let tight = RenderOptions {
        slice_budget_bytes: 2 * slot,
        ..Default::default()
    };
    let (material, source, mut cpu) = fabric_utia_32();
    let scene = common::sphere_scene(Material::Btf(material.clone()), tight);
    let a = compare(
        &mut renderer,
        &scene,
        &source,
        material.id(),
        &mut cpu,
        anywhere,
    );
    let report = renderer.residency(material.id()).unwrap();
    assert_eq!(report.resident_lights.len(), 2, "{report:?}");
    assert!(report.over_budget > 10, "{report:?}");
    a.record("sphere, 2 of many slices resident", &mut failed);
    assert_none_failed(&failed);
}

/// The display transforms and the horizon rules have the same twin: both tone maps (at an
/// exposure above 1, so the curves' shoulders are reached), and each of the four combinations of
/// horizon policy on the light and view axes, on a sphere (its rim sees views and lights past
/// UTIA's last ring at 75°).
#[test]
fn gpu_equals_cpu_with_tone_maps_and_horizon_policies() {
    let (material, source, mut cpu) = fabric_utia_32();
    let mut renderer = common::renderer();
    let mut cases = Vec::new();
    for tone_map in [ToneMap::HejlBurgessDawson, ToneMap::AcesFitted] {
        cases.push((
            format!("{tone_map:?}, exposure 2.5"),
            RenderOptions {
                tone_map,
                exposure: 2.5,
                ..Default::default()
            },
        ));
    }
    for light_horizon in [HorizonPolicy::Clamp, HorizonPolicy::Fade] {
        for view_horizon in [HorizonPolicy::Clamp, HorizonPolicy::Fade] {
            cases.push((
                format!("light horizon {light_horizon:?}, view horizon {view_horizon:?}"),
                RenderOptions {
                    sampling: SampleOptions {
                        light_horizon,
                        view_horizon,
                        ..Default::default()
                    },
                    ..Default::default()
                },
            ));
        }
    }
    let mut failed = Vec::new();
    let mut sums = Vec::new();
    for (what, options) in cases {
        let scene = common::sphere_scene(Material::Btf(material.clone()), options);
        let a = compare(
            &mut renderer,
            &scene,
            &source,
            material.id(),
            &mut cpu,
            anywhere,
        );
        a.record(&format!("sphere, {what}"), &mut failed);
        let image = renderer.render_pixels(&scene, SIZE.0, SIZE.1, OutputMode::Display);
        let image = image.unwrap();
        let sum: f64 = (0..SIZE.1)
            .flat_map(|y| (0..SIZE.0).map(move |x| (x, y)))
            .map(|(x, y)| image.get(x, y)[..3].iter().map(|&c| c as f64).sum::<f64>())
            .sum();
        sums.push(sum);
    }
    // The cases are not one image: each option changes what is drawn.
    for (i, a) in sums.iter().enumerate() {
        for b in &sums[i + 1..] {
            assert!(
                (a - b).abs() > 1e-3 * a.abs(),
                "two cases render alike: {sums:?}"
            );
        }
    }
    assert_none_failed(&failed);
}

/// Point and spot lights have the same twin (btf-core's `light::incoming`: inverse-square
/// falloff, the cone's smooth edge), on the plane: a point light near it, and a spot whose cone
/// edge crosses it. Degenerate lights too: a spot and a directional light given no direction
/// (zero vectors) both read it as +z, on the GPU as on the CPU, and stay finite.
#[test]
fn gpu_equals_cpu_under_point_and_spot_lights() {
    let (material, source, mut cpu) = fabric_utia_32();
    let mut renderer = common::renderer();
    let point = Light {
        kind: Emitter::Point {
            position: Vec3::new(0.4, 1.1, 0.3),
        },
        color: Vec3::new(1.0, 0.8, 0.6),
        intensity: 1.5,
    };
    let spot = Light {
        kind: Emitter::Spot {
            position: Vec3::new(-0.2, 1.4, 0.1),
            direction: Vec3::new(0.1, -1.0, 0.0),
            inner_deg: 15.0,
            outer_deg: 30.0,
        },
        color: Vec3::ONE,
        intensity: 2.5,
    };
    let axisless_spot = Light {
        kind: Emitter::Spot {
            // Read as +z, the cone crosses the plane (normal +y) from behind it.
            position: Vec3::new(0.0, 0.6, -1.5),
            direction: Vec3::ZERO,
            inner_deg: 25.0,
            outer_deg: 35.0,
        },
        ..spot
    };
    let directionless = Light {
        kind: Emitter::Directional {
            direction: Vec3::ZERO,
        },
        color: Vec3::ONE,
        intensity: 1.0,
    };
    let mut failed = Vec::new();
    for (what, light) in [
        ("point light", point),
        ("spot light", spot),
        ("spot light with a zero axis", axisless_spot),
        ("directional light with a zero direction", directionless),
    ] {
        let mut scene =
            common::plane_scene(Material::Btf(material.clone()), RenderOptions::default());
        scene.lights = vec![light];
        let a = compare(
            &mut renderer,
            &scene,
            &source,
            material.id(),
            &mut cpu,
            plane_point,
        );
        a.record(&format!("plane, {what}"), &mut failed);
    }
    assert_none_failed(&failed);
}

#[test]
fn gpu_equals_cpu_on_the_utia_layout() {
    run_modes(MaterialKind::Fabric, LayoutSpec::Utia81);
}

#[test]
fn gpu_equals_cpu_on_a_uniform_grid() {
    run_modes(
        MaterialKind::Test,
        LayoutSpec::Uniform(UniformGrid::THESIS_GRASS),
    );
}

/// Block-compressed slices: the GPU samples BC1 and BC7 layers (sRGB fabric) and BC6H ones
/// (half-float fabric); the CPU twin decodes the same blocks with `bcdec_rs`, not the GPU's
/// decoder, and samples each level's cells where the GPU samples the atlas, gutters included.
/// Same tolerance as above, for every spatial filter, on a plane and a sphere, interpolated in
/// both axes.
#[test]
fn gpu_equals_cpu_for_block_compressed_slices() {
    let mut renderer = common::renderer();
    let mut failed = Vec::new();
    for (format, encoding) in [
        (BlockFormat::Bc1, Encoding::Srgb8),
        (BlockFormat::Bc7, Encoding::Srgb8),
        (BlockFormat::Bc6h, Encoding::LinearF16),
    ] {
        // A coarse grid: the layers are encoded on both sides, and BC7's encoder is slow.
        let grid = LayoutSpec::Uniform(UniformGrid {
            azimuth_steps: 8,
            polar_steps: 4,
            max_polar_deg: 80.0,
        });
        let (_, source) = common::synth(MaterialKind::Fabric, grid, 32, encoding);
        let material = BtfMaterial::encoded("fabric", source.clone(), 2.0, Some(format));
        let mut cpu = Reference::new(&source, Some(format));
        for spatial in [
            SpatialFilter::Nearest,
            SpatialFilter::Bilinear,
            SpatialFilter::Trilinear,
        ] {
            for (shape, scene) in shapes(&material, filtered(spatial)) {
                let a = compare(
                    &mut renderer,
                    &scene,
                    &source,
                    material.id(),
                    &mut cpu,
                    anywhere,
                );
                a.record(&format!("{format} {shape} {spatial:?}"), &mut failed);
            }
        }
        // Not a silent fallback: the layers are blocks, and cost what blocks cost.
        let gpu = renderer.gpu_btf(material.id()).unwrap();
        assert_eq!(gpu.block_format(), Some(format), "{:?}", gpu.fallback());
        let report = renderer.residency(material.id()).unwrap();
        assert_eq!(report.gpu_encoding.to_string(), format.to_string());
        let texels: u64 = (0..gpu.atlas().levels)
            .map(|k| {
                let (w, h) = btf_core::bc::layer_level_size(&gpu.atlas(), k);
                w as u64 * h as u64
            })
            .sum();
        let per_texel = if format == BlockFormat::Bc1 { 2 } else { 1 };
        assert_eq!(
            report.resident_bytes,
            report.resident_lights.len() as u64 * texels / per_texel
        );
    }
    assert_none_failed(&failed);
}

/// Resolution residency: a plane seen from afar with trilinear filtering holds only the mip
/// levels its footprint can sample. The GPU = CPU twin holds from that base level, and the image
/// is the full material's too (the CPU sampling every level at the GPU's level of detail plus
/// the base): no pixel needed a level that was not resident. RGBA and BC1 layers alike.
#[test]
fn a_far_plane_holds_only_the_levels_it_samples() {
    let (material, source) = common::synth(
        MaterialKind::Fabric,
        LayoutSpec::Utia81,
        128,
        Encoding::Srgb8,
    );
    let bc1 = BtfMaterial::encoded("fabric bc1", source.clone(), 2.0, Some(BlockFormat::Bc1));
    let mut renderer = common::renderer();
    let trilinear = filtered(SpatialFilter::Trilinear);
    let mut failed = Vec::new();
    for (m, blocks) in [(&material, None), (&bc1, Some(BlockFormat::Bc1))] {
        let mut cpu = Reference::new(&source, blocks);
        let mut bytes = Vec::new();
        // At 2.5 times the distance, 128 x 128 images need one level less (and the plane still
        // covers over 1000 pixels of the 128 x 96 frame).
        for scale in [1.0f32, 2.5] {
            let mut scene = common::plane_scene(Material::Btf(m.clone()), trilinear);
            let camera = &mut scene.camera;
            camera.position = camera.target + (camera.position - camera.target) * scale;
            // The viewport the resident resolution is chosen for is the last frame's.
            renderer
                .render_pixels(&scene, SIZE.0, SIZE.1, OutputMode::Display)
                .unwrap();
            let a = compare(&mut renderer, &scene, &source, m.id(), &mut cpu, anywhere);
            let report = renderer.residency(m.id()).unwrap();
            a.record(
                &format!("{} at x{scale}, base {}", m.name, report.base_level),
                &mut failed,
            );
            bytes.push((
                report.base_level,
                report.resident_bytes,
                report.resident_lights.len(),
            ));
            // Against the full material: every level the GPU has (its chain stops at 16 texels),
            // at the GPU's level of detail plus the base.
            let levels = renderer.gpu_btf(m.id()).unwrap().levels() as usize;
            let full: HashMap<u32, Vec<LightSlice>> = report
                .resident_lights
                .iter()
                .map(|&l| {
                    let slice = cpu.btf.slice(l).unwrap();
                    let chain = std::iter::once(slice.clone()).chain(build_mips(slice));
                    let chain = chain.take(levels);
                    let levels = match blocks {
                        // The twin of blocks at full resolution: each level encoded alone.
                        Some(f) => chain
                            .map(|s| {
                                btf_core::bc::roundtrip_slice(&s, f, f.upload_effort()).unwrap()
                            })
                            .collect(),
                        None => chain.collect(),
                    };
                    (l, levels)
                })
                .collect();
            let base = report.base_level as f32;
            let maps = renderer.lookup_maps(m.id()).unwrap();
            let light = scene.lights[0];
            let radiance = light.color * light.intensity;
            let btf = &cpu.btf;
            let options = scene.options.sampling;
            let whole = agreement(&mut renderer, &scene, |uv, lod, l, v| {
                let weights = available_weights(&maps, btf.light_layout(), l, v, &options, |l| {
                    btf.slice(l).is_some()
                });
                let rgb = blend(&weights, |li, vi| {
                    let levels: Vec<&LightSlice> = full.get(&li)?.iter().collect();
                    Some(fetch_at_lod(&levels, vi, uv, lod + base, options.spatial))
                });
                [0, 1, 2].map(|k| rgb[k] * radiance[k])
            });
            // BC1's levels decode differently encoded alone than in the layer (blocks straddle
            // the gutters below level 0), so only RGBA layers must match the full material.
            if blocks.is_none() {
                whole.record(
                    &format!("{} at x{scale} against every level", m.name),
                    &mut failed,
                );
            }
        }
        // Streaming frames: nearer is taken at once, farther only after it has lasted.
        let near = common::plane_scene(Material::Btf(m.clone()), trilinear);
        let mut far = near.clone();
        far.camera.position = far.camera.target + (far.camera.position - far.camera.target) * 2.5;
        let mut frame = |scene: &render::Scene| {
            renderer
                .render_image(scene, SIZE.0, SIZE.1, OutputMode::Display, false)
                .unwrap();
            renderer.gpu_btf(m.id()).unwrap().base_level()
        };
        assert_eq!(frame(&near), 0, "finer at once");
        let waited: Vec<u32> = (0..render::COARSER_AFTER_FRAMES)
            .map(|_| frame(&far))
            .collect();
        assert!(
            waited[..waited.len() - 1].iter().all(|&b| b == 0),
            "{waited:?}"
        );
        assert_eq!(
            waited.last(),
            Some(&1),
            "coarser once it lasted: {waited:?}"
        );
        far.options.sampling.spatial = SpatialFilter::Bilinear;
        assert_eq!(frame(&far), 0, "bilinear reads level 0, even from afar");
        let ((near_base, near_bytes, _), (far_base, far_bytes, lights)) = (bytes[0], bytes[1]);
        assert_eq!(near_base, 0, "{}", m.name);
        assert!(far_base >= 1, "{}: base {far_base} from afar", m.name);
        assert!(lights > 0);
        assert!(
            (far_bytes as f64) < near_bytes as f64 / 3.0,
            "{}: {far_bytes} bytes from afar, {near_bytes} near",
            m.name
        );
    }
    assert_none_failed(&failed);
}

/// A block-compressed package (`atlas-cli compress --method bc7`) is drawn from its stored
/// layers, exactly as its source encoded on load; its slices read on the CPU are the blocks
/// decoded.
#[test]
fn block_compressed_packages_draw_as_their_source_encoded_on_load() {
    use btf_core::package::{Package, PackageWriter};
    let (_, source) = common::synth(
        MaterialKind::Fabric,
        LayoutSpec::Utia81,
        16,
        Encoding::Srgb8,
    );
    let tmp = tempfile::tempdir().unwrap();
    let format = BlockFormat::Bc7;
    let writer = PackageWriter::create_block_compressed(
        tmp.path().join("bc7"),
        source.info().clone(),
        format,
        false,
    )
    .unwrap();
    for light in 0..81 {
        writer
            .write_layer(
                light,
                &source.load_slice(light).unwrap(),
                format.upload_effort(),
            )
            .unwrap();
    }
    let package = Arc::new(Package::open(writer.finish().unwrap()).unwrap());
    let stored = BtfMaterial::encoded("stored", package.clone(), 2.0, package.block_format());
    let on_load = BtfMaterial::encoded("on load", source.clone(), 2.0, Some(format));
    let mut renderer = common::renderer();
    let draw = |renderer: &mut Renderer, m: &Arc<BtfMaterial>| {
        let mut scene = common::sphere_scene(Material::Btf(m.clone()), RenderOptions::default());
        // From the camera's side, so that most of the sphere is lit.
        scene.lights = vec![Light::directional_from(40.0, 290.0, 1.0)];
        renderer.prepare(&scene, true);
        let image = renderer
            .render_pixels(&scene, 96, 72, OutputMode::Display)
            .unwrap();
        let report = renderer.residency(m.id()).unwrap();
        assert_eq!(report.gpu_encoding.to_string(), "bc7");
        (image, report)
    };
    let ((a, ra), (b, rb)) = (draw(&mut renderer, &stored), draw(&mut renderer, &on_load));
    assert_eq!(ra.resident_lights, rb.resident_lights);
    assert!(ra.resident_lights.len() > 4);
    assert_eq!(ra.resident_bytes, rb.resident_bytes);
    let (mut lit, mut differ) = (0, 0);
    for y in 0..72 {
        for x in 0..96 {
            lit += a.get(x, y)[..3].iter().any(|&c| c > 0.02) as usize;
            differ += (a.get(x, y) != b.get(x, y)) as usize;
        }
    }
    assert_eq!(differ, 0, "the stored layers are not the encoded ones");
    // The sphere covers about a third of the frame, most of it lit.
    assert!(lit > 1000, "only {lit} pixels lit");
    let atlas = renderer.gpu_btf(stored.id()).unwrap().atlas();
    let slice = package.load_slice(40).unwrap();
    let cells = decode_cells(
        &atlas,
        format,
        slice.views(),
        &package.encoded_layer(40, &atlas, format).unwrap().unwrap(),
    )
    .unwrap();
    assert_eq!(
        slice.texel(7, 3, 5),
        cells[0].texel(7, 3 + atlas.gutter, 5 + atlas.gutter)
    );
}

/// Where the block format cannot be used, the material is stored as RGBA, and the log says why
/// once: a device without BC compression, a format that does not hold the encoding, and images
/// that are not whole blocks.
#[test]
fn block_formats_fall_back_to_rgba_with_a_warning() {
    let plain = {
        let ctx = render::GpuContext::headless().unwrap();
        let descriptor = render::GpuContext::device_descriptor(&ctx.adapter);
        let (device, queue) =
            pollster::block_on(ctx.adapter.request_device(&wgpu::DeviceDescriptor {
                required_features: wgpu::Features::empty(),
                ..descriptor
            }))
            .unwrap();
        assert!(
            !device
                .features()
                .contains(wgpu::Features::TEXTURE_COMPRESSION_BC)
        );
        Renderer::new(render::GpuContext::wrap(ctx.adapter.clone(), device, queue))
    };
    let synth =
        |size, encoding| common::synth(MaterialKind::Fabric, LayoutSpec::Utia81, size, encoding).1;
    let cases = [
        (
            plain,
            synth(32, Encoding::Srgb8),
            BlockFormat::Bc1,
            "rgba8",
            "no BC texture compression",
        ),
        (
            common::renderer(),
            synth(32, Encoding::LinearF16),
            BlockFormat::Bc7,
            "rgba16f",
            "bc7 does not hold",
        ),
        (
            common::renderer(),
            synth(18, Encoding::Srgb8),
            BlockFormat::Bc1,
            "rgba8",
            "18x18 images are not whole 4x4 blocks",
        ),
    ];
    for (mut renderer, source, format, stored, why) in cases {
        let material = BtfMaterial::encoded("fabric", source, 2.0, Some(format));
        let scene = common::plane_scene(Material::Btf(material.clone()), RenderOptions::default());
        let image = renderer
            .render_pixels(&scene, 64, 48, OutputMode::Display)
            .unwrap();
        let _ = renderer
            .render_pixels(&scene, 64, 48, OutputMode::Display)
            .unwrap();
        let report = renderer.residency(material.id()).unwrap();
        assert_eq!(report.gpu_encoding.to_string(), stored, "{why}");
        assert!(!report.resident_lights.is_empty());
        let log = renderer.take_log();
        let warnings: Vec<_> = log
            .iter()
            .filter(|e| e.note.to_string().contains(why))
            .collect();
        assert_eq!(warnings.len(), 1, "{why}: {log:?}");
        assert_eq!(warnings[0].level, log::Level::Warn);
        assert!(log.iter().all(|e| e.level != log::Level::Error), "{log:?}");
        let lit = (0..48)
            .flat_map(|y| (0..64).map(move |x| (x, y)))
            .filter(|&(x, y)| image.get(x, y)[0] > 0.05)
            .count();
        assert!(lit > 64 * 48 / 10, "{why}: only {lit} pixels lit");
    }
}

/// The GGX materials the PBR tests draw: a dielectric, a metal, a rough grey.
const PBR_MATERIALS: [btf_core::pbr::PbrParams; 3] = [
    btf_core::pbr::PbrParams {
        base_color: [0.6, 0.08, 0.05],
        metallic: 0.0,
        roughness: 0.35,
    },
    btf_core::pbr::PbrParams {
        base_color: [0.95, 0.7, 0.3],
        metallic: 1.0,
        roughness: 0.2,
    },
    btf_core::pbr::PbrParams {
        base_color: [0.5, 0.5, 0.5],
        metallic: 0.0,
        roughness: 0.9,
    },
];

fn pbr_material(p: &btf_core::pbr::PbrParams) -> Material {
    Material::Pbr {
        base_color: Vec3::from(p.base_color),
        metallic: p.metallic,
        roughness: p.roughness,
    }
}

/// The GGX reference shader against btf-core's `pbr::ggx`, same inputs and tolerance as above.
#[test]
fn pbr_gpu_equals_cpu() {
    use btf_core::pbr::ggx;
    let mut renderer = common::renderer();
    for p in PBR_MATERIALS {
        let scene = common::sphere_scene(pbr_material(&p), RenderOptions::default());
        let a = agreement(&mut renderer, &scene, |_, _, l, v| ggx(&p, l, v));
        println!("{}", a.line(&format!("pbr {p:?}")));
        assert!(a.passes(), "{}", a.line("pbr"));
    }
}

/// A textured glTF material: every texture, each sampler mode and a `KHR_texture_transform`.
/// `alpha` gives the base colour texture's alpha per texel (for the mask test).
fn textured_pbr(
    alpha: impl Fn(u32, u32) -> u8,
    cutoff: Option<f32>,
) -> btf_core::pbr_texture::TexturedPbr {
    use btf_core::pbr_texture::{
        Filter, PbrFactors, SamplerSpec, TextureImage, TextureRef, TexturedPbr, UvTransform, Wrap,
    };
    let image = |size: u32, srgb: bool, texel: &dyn Fn(u32, u32) -> [u8; 4]| {
        let rgba = (0..size * size)
            .map(|i| texel(i % size, i / size))
            .collect();
        Arc::new(TextureImage::new(size, size, srgb, rgba).unwrap())
    };
    let trilinear = SamplerSpec {
        mip: Some(Filter::Linear),
        ..Default::default()
    };
    let reference = |image, sampler, transform| {
        Some(TextureRef {
            image,
            sampler,
            transform,
        })
    };
    // Gentle bumps: llvmpipe's bilinear weights have 8 fractional bits, so a filtered normal is
    // off by up to 1/256 of its neighbours' difference, which a sharp specular lobe amplifies
    // (strong bumps under roughness 0.4 put 1.4 % of pixels past 2/255, none past 8/255).
    let bump = |x: u32, y: u32| {
        let (a, b) = (x as f32 * 0.7, y as f32 * 0.9);
        let n = Vec3::new(0.35 * a.sin(), 0.35 * b.cos(), 1.0).normalize();
        let e = |c: f32| ((c * 0.5 + 0.5) * 255.0).round() as u8;
        [e(n.x), e(n.y), e(n.z), 255]
    };
    TexturedPbr {
        factors: PbrFactors {
            base_color: [0.9, 0.8, 1.0, 1.0],
            metallic: 1.0,
            roughness: 1.0,
            emissive: [0.3, 0.2, 0.1],
            normal_scale: 0.8,
            occlusion_strength: 1.0,
            alpha_cutoff: cutoff,
        },
        base_color: reference(
            image(32, true, &|x, y| {
                [
                    (x * 8) as u8,
                    (y * 8) as u8,
                    96 + 64 * ((x / 4 + y / 4) % 2) as u8,
                    alpha(x, y),
                ]
            }),
            trilinear,
            UvTransform {
                offset: Vec2::new(0.1, 0.2),
                rotation_rad: 0.4,
                scale: Vec2::new(2.0, 1.5),
            },
        ),
        metallic_roughness: reference(
            // Roughness 0.59 to 0.76, metalness 0.47 to 0.65.
            image(16, false, &|x, y| {
                [0, 150 + (x * 3) as u8, 120 + (y * 3) as u8, 255]
            }),
            SamplerSpec {
                wrap_u: Wrap::MirroredRepeat,
                wrap_v: Wrap::ClampToEdge,
                mag: Filter::Nearest,
                min: Filter::Nearest,
                mip: Some(Filter::Nearest),
            },
            UvTransform::default(),
        ),
        normal: reference(
            image(32, false, &bump),
            SamplerSpec::default(),
            UvTransform::default(),
        ),
        occlusion: reference(
            image(8, false, &|x, _| [(x * 30) as u8, 0, 0, 255]),
            trilinear,
            UvTransform::default(),
        ),
        emissive: reference(
            image(8, true, &|x, y| [(x * 30) as u8, (y * 30) as u8, 40, 255]),
            SamplerSpec {
                wrap_u: Wrap::ClampToEdge,
                wrap_v: Wrap::ClampToEdge,
                ..trilinear
            },
            UvTransform {
                scale: Vec2::splat(1.5),
                ..Default::default()
            },
        ),
    }
}

/// The textured PBR shader against btf-core's `pbr_texture` (textures sampled at the GPU's uv and
/// footprint, the shading frame from the normal texture) and `pbr::ggx`; the tolerance above.
/// With alpha mode MASK, every pixel drawn has the CPU twin's alpha at or above the cutoff and
/// the pixels the mask drops are gone.
#[test]
fn textured_pbr_gpu_equals_cpu() {
    use btf_core::pbr::ggx;
    use render::TexturedMaterial;
    let mut renderer = common::renderer();
    let opaque = textured_pbr(|_, _| 255, None);
    let material = TexturedMaterial::new("textured", opaque.clone());
    let scene = common::sphere_scene(Material::Textured(material), RenderOptions::default());
    let shade =
        |pbr: &btf_core::pbr_texture::TexturedPbr, uv: Vec2, footprint: f32, l: Dir, v: Dir| {
            let s = pbr.surface(uv, footprint);
            let (l, v) = (
                Dir::new(s.frame.to_tangent(l.vec())),
                Dir::new(s.frame.to_tangent(v.vec())),
            );
            let rgb = ggx(&s.params, l, v);
            [0, 1, 2].map(|k| rgb[k] + s.emissive[k])
        };
    // `agreement` hands uv times the BTF's uv scale (2).
    let a = agreement(&mut renderer, &scene, |uv, footprint, l, v| {
        shade(&opaque, uv / 2.0, footprint, l, v)
    });
    println!("{}", a.line("textured pbr"));
    assert!(a.passes(), "{}", a.line("textured pbr"));

    // Stripes of alpha 0 and 255 under a cutoff of 0.5: where the CPU twin's alpha at the front
    // fragment's uv and footprint is under the cutoff, the GPU shows another fragment (the
    // sphere's inside) or nothing; elsewhere the same fragment; and every fragment it draws
    // has the twin's alpha at or above the cutoff. Fragments within 2/255 of it may go either
    // way.
    let masked = textured_pbr(|x, _| if (x / 4) % 2 == 0 { 255 } else { 0 }, Some(0.5));
    let (w, h) = SIZE;
    let uv_lod = |renderer: &mut Renderer, pbr: &btf_core::pbr_texture::TexturedPbr| {
        let material = TexturedMaterial::new("t", pbr.clone());
        let scene = common::sphere_scene(Material::Textured(material), RenderOptions::default());
        renderer
            .render_pixels(&scene, w, h, OutputMode::UvLod)
            .unwrap()
    };
    let (all, kept) = (
        uv_lod(&mut renderer, &opaque),
        uv_lod(&mut renderer, &masked),
    );
    let alpha_at = |g: [f32; 4]| masked.surface(Vec2::new(g[0], g[1]), g[2]).alpha;
    let clear = |alpha: f32| (alpha - 0.5).abs() > 2.0 / 255.0;
    let (mut dropped, mut wrong) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let (front, shown) = (all.get(x, y), kept.get(x, y));
            if front[3] < 0.5 {
                continue;
            }
            let same =
                shown[3] > 0.5 && (front[0] - shown[0]).abs() + (front[1] - shown[1]).abs() < 1e-5;
            let front_alpha = alpha_at(front);
            dropped += !same as usize;
            wrong += (clear(front_alpha) && same != (front_alpha >= 0.5)) as usize;
            let shown_alpha = alpha_at(shown);
            wrong += (shown[3] > 0.5 && clear(shown_alpha) && shown_alpha < 0.5) as usize;
        }
    }
    println!(
        "masked: {dropped} of {} px dropped, {wrong} against the CPU twin",
        a.pixels
    );
    assert_eq!(
        wrong, 0,
        "pixels the mask treats otherwise than the CPU twin"
    );
    assert!(dropped > a.pixels / 10, "only {dropped} pixels dropped");
}

/// Renders `factors` on the plane and the sphere in every angular mode, with the nearest and
/// bilinear spatial filters, against `FactorisedBtf::sample_weighted` with the lookup maps'
/// weights (the shader's CPU twin), recording each case.
fn check_factorised(
    renderer: &mut render::Renderer,
    label: &str,
    factors: Arc<btf_core::factor::FactorisedBtf>,
    failed: &mut Vec<String>,
) {
    use render::FactorisedMaterial;
    let material = FactorisedMaterial::new(label, factors.clone(), 2.0);
    for spatial in [SpatialFilter::Nearest, SpatialFilter::Bilinear] {
        for view_mode in [AngularMode::Nearest, AngularMode::Interpolated] {
            for light_mode in [AngularMode::Nearest, AngularMode::Interpolated] {
                let sample = SampleOptions {
                    view: view_mode,
                    light: light_mode,
                    spatial,
                    ..Default::default()
                };
                let options = RenderOptions {
                    sampling: sample,
                    ..Default::default()
                };
                for (shape, scene) in [
                    (
                        "plane",
                        common::plane_scene(Material::Factorised(material.clone()), options),
                    ),
                    (
                        "sphere",
                        common::sphere_scene(Material::Factorised(material.clone()), options),
                    ),
                ] {
                    renderer.prepare(&scene, true);
                    let maps = renderer.lookup_maps(material.id()).unwrap();
                    let a = agreement(renderer, &scene, |uv, _, l, v| {
                        factors.sample_weighted(uv, &maps.weights(l, v, &sample), sample.spatial)
                    });
                    a.record(
                        &format!(
                            "{label} {shape} view {view_mode:?} light {light_mode:?} {spatial:?}"
                        ),
                        failed,
                    );
                }
            }
        }
    }
    assert!(
        renderer.factorised_bytes(material.id()).is_some(),
        "{label}"
    );
}

/// The factorised shader against its CPU twin: shared terms in both factor spaces, global and
/// clustered (local PCA), and the
/// per-channel terms of Bonn DFMF files in both colour models (the fixtures that
/// tests/dfmf_reference.rs checks against btf-extractor), same tolerance as above.
#[test]
fn factorised_gpu_equals_cpu() {
    use btf_core::factor::{CompressOptions, FactorSpace, Terms, compress};
    let mut renderer = common::renderer();
    let mut failed = Vec::new();
    for (encoding, space) in [
        (Encoding::Srgb8, FactorSpace::Srgb),
        (Encoding::LinearF16, FactorSpace::Linear),
    ] {
        let btf = common::fabric_on_24_lights(encoding);
        // One global basis of 8 terms, and local PCA: 4 clusters of 6 terms (two groups, the
        // second half empty), whose bilinear taps cross clusters' borders.
        for (rank, clusters) in [(8, 1), (6, 4)] {
            let options = CompressOptions {
                rank,
                clusters,
                ..CompressOptions::default()
            };
            let factors = Arc::new(compress(&btf, &options, &|| {}).unwrap());
            assert!(matches!(factors.terms(), Terms::Shared { space: s, .. } if *s == space));
            assert_eq!(factors.clusters(), clusters);
            check_factorised(
                &mut renderer,
                &format!("factorised {space}, {clusters} clusters"),
                factors,
                &mut failed,
            );
        }
    }
    let fixtures = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dfmf");
    for name in ["rgb_f16", "log_yuv_f32"] {
        let factors = btf_core::dfmf::import(fixtures.join(format!("{name}.btf"))).unwrap();
        assert!(matches!(factors.terms(), Terms::PerChannel { .. }));
        check_factorised(
            &mut renderer,
            &format!("dfmf {name}"),
            Arc::new(factors),
            &mut failed,
        );
    }
    assert_none_failed(&failed);
}

/// The quantised terms' shader against their CPU twin (`QuantisedTerms::encoded`): local PCA in
/// the YCbCr basis with a rank per cluster (one of them in a second group), 8-bit and BC5
/// maps, and one global basis in RGB and linear space (8-bit maps: BC5 maps take sRGB factors
/// alone); same tolerance as above.
#[test]
fn quantised_gpu_equals_cpu() {
    use btf_core::factor::{ColorBasis, CompressOptions, MapFormat, Terms, clustered_svd};
    let mut renderer = common::renderer();
    let mut failed = Vec::new();
    let cases = [
        (Encoding::Srgb8, ColorBasis::Ycc, 4, vec![6, 3, 8, 1]),
        (Encoding::LinearF16, ColorBasis::Rgb, 1, vec![5]),
    ];
    for (encoding, basis, clusters, ranks) in cases {
        let btf = common::fabric_on_24_lights(encoding);
        let options = CompressOptions {
            rank: 8,
            clusters,
            basis,
            ..CompressOptions::default()
        };
        let svd = clustered_svd(&btf, &options, &|| {}).unwrap();
        for format in [MapFormat::Unorm8, MapFormat::Bc5] {
            let factors = match svd.quantised(&ranks, format) {
                Err(e) if encoding != Encoding::Srgb8 && format == MapFormat::Bc5 => {
                    assert!(e.to_string().contains("sRGB factors for BC5"), "{e}");
                    continue;
                }
                result => result.unwrap(),
            };
            let Terms::Quantised(q) = factors.terms() else {
                panic!("quantised terms")
            };
            assert_eq!((q.cluster_ranks(), q.map_format()), (&ranks[..], format));
            check_factorised(
                &mut renderer,
                &format!("quantised {encoding:?} {basis:?} {format}, {clusters} clusters"),
                Arc::new(factors),
                &mut failed,
            );
        }
    }
    assert_none_failed(&failed);
}

/// A linear render against `cpu(x, y)` (`None`: background), both through the display
/// encoding, as [`agreement`] compares.
fn linear_agreement(gpu: &render::Pixels, cpu: impl Fn(u32, u32) -> Option<Vec3>) -> Agreement {
    let to_display = |rgb: Vec3| {
        ToneMap::None
            .apply(rgb.to_array(), 1.0)
            .map(|c| (c * 255.0).round() as i32)
    };
    let mut a = Agreement {
        pixels: 0,
        within_2: 0,
        max_diff: 0,
    };
    for y in 0..gpu.height {
        for x in 0..gpu.width {
            let Some(rgb) = cpu(x, y) else { continue };
            let g = gpu.get(x, y);
            let (gpu, cpu) = (to_display(Vec3::new(g[0], g[1], g[2])), to_display(rgb));
            let diff = (0..3)
                .map(|k| (cpu[k] - gpu[k]).unsigned_abs())
                .max()
                .unwrap();
            a.pixels += 1;
            a.within_2 += (diff <= 2) as usize;
            a.max_diff = a.max_diff.max(diff);
        }
    }
    a
}

/// The mean difference of two linear renders' red channel: how much the environment adds (a
/// test of the environment's light must not pass on images it leaves black).
fn mean_added(with: &render::Pixels, without: &render::Pixels) -> f32 {
    let (w, h) = (with.width, with.height);
    let mut sum = 0.0;
    for y in 0..h {
        for x in 0..w {
            sum += with.get(x, y)[0] - without.get(x, y)[0];
        }
    }
    sum / (w * h) as f32
}

/// The GGX shader under the built-in sky (the split sum) and its light against btf-core's
/// `pbr::ggx_environment` plus `pbr::ggx`, same tolerance as above.
#[test]
fn pbr_environment_gpu_equals_cpu() {
    use btf_core::environment::{Environment, EnvironmentLight};
    use btf_core::pbr::{SplitSum, ggx, ggx_environment};
    use render::SceneEnvironment;
    let mut renderer = common::renderer();
    let sky = Arc::new(Environment::sky());
    let split = SplitSum::new(&sky);
    let mut failed = Vec::new();
    for p in PBR_MATERIALS {
        let material = pbr_material(&p);
        let light = EnvironmentLight {
            rotation_deg: -70.0,
            intensity: 0.4,
            ..Default::default()
        };
        let scene = Scene {
            environment: Some(SceneEnvironment {
                light,
                ..SceneEnvironment::new(sky.clone())
            }),
            ..common::sphere_scene(material, RenderOptions::default())
        };
        let inputs = Inputs::of(&mut renderer, &scene);
        let (w, h) = SIZE;
        let gpu = renderer
            .render_pixels(&scene, w, h, OutputMode::Linear)
            .unwrap();
        linear_agreement(&gpu, |x, y| {
            let (_, l, v, frame) = inputs.at(x, y)?;
            let env = ggx_environment(&p, &split, light.rotation_deg, light.intensity, &frame, v);
            Some(Vec3::from(ggx(&p, l, v)) + Vec3::from(env))
        })
        .record(&format!("pbr under the sky {p:?}"), &mut failed);
        let unlit = Scene {
            environment: None,
            ..scene.clone()
        };
        let without = renderer
            .render_pixels(&unlit, w, h, OutputMode::Linear)
            .unwrap();
        let added = mean_added(&gpu, &without);
        assert!(added > 0.02, "the sky adds only {added} to {p:?}");
    }
    assert_none_failed(&failed);
}

/// Per pixel of `scene`: the GPU's display value, and the inputs the CPU twin needs for the
/// environment sum: uv, the first light's and the view direction, and the tangent frame (from
/// three probe renders whose single directional light comes from world +x, +y and +z: the
/// light-in-tangent output of each is a column of the world-to-tangent matrix).
struct Inputs {
    uv_lod: render::Pixels,
    light: render::Pixels,
    view: render::Pixels,
    axes: [render::Pixels; 3],
}

impl Inputs {
    fn of(renderer: &mut Renderer, scene: &Scene) -> Inputs {
        let (w, h) = SIZE;
        let mut render = |scene: &Scene, mode| renderer.render_pixels(scene, w, h, mode).unwrap();
        let probe = |axis: Vec3| Scene {
            lights: vec![Light {
                kind: Emitter::Directional { direction: -axis },
                color: Vec3::ONE,
                intensity: 1.0,
            }],
            ..scene.clone()
        };
        Inputs {
            uv_lod: render(scene, OutputMode::UvLod),
            light: render(scene, OutputMode::LightInTangent),
            view: render(scene, OutputMode::ViewInTangent),
            axes: [Vec3::X, Vec3::Y, Vec3::Z]
                .map(|a| render(&probe(a), OutputMode::LightInTangent)),
        }
    }

    /// (uv times the material's uv scale 2, light, view, frame), or `None` for the background.
    fn at(&self, x: u32, y: u32) -> Option<(Vec2, Dir, Dir, btf_core::frame::TangentFrame)> {
        let g = self.uv_lod.get(x, y);
        if g[3] < 0.5 {
            return None;
        }
        let v3 = |p: &render::Pixels| Vec3::from_slice(&p.get(x, y)[..3]);
        let [ax, ay, az] = self.axes.each_ref().map(v3);
        let frame = btf_core::frame::TangentFrame {
            tangent: Vec3::new(ax.x, ay.x, az.x),
            bitangent: Vec3::new(ax.y, ay.y, az.y),
            normal: Vec3::new(ax.z, ay.z, az.z),
        };
        Some((
            Vec2::new(g[0], g[1]) * 2.0,
            Dir::new(v3(&self.light)),
            Dir::new(v3(&self.view)),
            frame,
        ))
    }
}

/// The factorised shader under an environment against btf-core's twin
/// (`FactorisedBtf::sample_environment` with `environment::energy`), with the scene's
/// directional light too: exact mode every frame, and progressive mode (4 directions per pixel
/// per frame) frame by frame, whose mean after n / 4 frames is exact mode's image. Shared terms
/// in both factor spaces, nearest and bilinear maps, both view modes, plane and sphere; same
/// tolerance as above.
#[test]
fn environment_gpu_equals_cpu() {
    use btf_core::environment::{
        Environment, EnvironmentFit, EnvironmentLight, EnvironmentMode, Quadrature, energy,
    };
    use btf_core::factor::{CompressOptions, compress};
    use render::{FactorisedMaterial, SceneEnvironment};
    let mut renderer = common::renderer();
    let sky = Arc::new(Environment::sky());
    let fit = EnvironmentFit::of(&sky);
    let (w, h) = SIZE;
    let mut failed = Vec::new();
    for encoding in [Encoding::Srgb8, Encoding::LinearF16] {
        let btf = common::fabric_on_24_lights(encoding);
        let options = CompressOptions {
            rank: 8,
            ..CompressOptions::default()
        };
        let factors = Arc::new(compress(&btf, &options, &|| {}).unwrap());
        let quadrature = Quadrature::voronoi(factors.light_layout());
        let order = quadrature.progressive_order();
        let n = order.len() as u32;
        let material = FactorisedMaterial::new("environment", factors.clone(), 2.0);
        for (spatial, view_mode) in [
            (SpatialFilter::Nearest, AngularMode::Nearest),
            (SpatialFilter::Bilinear, AngularMode::Interpolated),
        ] {
            let sample = SampleOptions {
                view: view_mode,
                spatial,
                ..Default::default()
            };
            let options = RenderOptions {
                sampling: sample,
                ..Default::default()
            };
            let environment = |mode| SceneEnvironment {
                light: EnvironmentLight {
                    rotation_deg: 40.0,
                    intensity: 0.5,
                    mode,
                },
                ..SceneEnvironment::new(sky.clone())
            };
            for (shape, scene) in [
                (
                    "plane",
                    common::plane_scene(Material::Factorised(material.clone()), options),
                ),
                (
                    "sphere",
                    common::sphere_scene(Material::Factorised(material.clone()), options),
                ),
            ] {
                let exact = Scene {
                    environment: Some(environment(EnvironmentMode::Exact)),
                    ..scene.clone()
                };
                renderer.prepare(&exact, true);
                let maps = renderer.lookup_maps(material.id()).unwrap();
                // The moments as the renderer packs them (blended over the interpolated map).
                let moments = factors
                    .fitted_moments(&quadrature, maps.view.get(AngularMode::Interpolated))
                    .unwrap();
                let inputs = Inputs::of(&mut renderer, &exact);
                let light = exact.environment.as_ref().unwrap().light;
                let texel_sr = sky.texel_solid_angle_sr();
                // The twin of one frame at pixel (x, y): the directional light's term and the
                // environment's over `slots` of the order, times `scale`.
                let cpu = |x: u32, y: u32, mode: EnvironmentMode, frame_index: u32| {
                    let (uv, l, v, frame) = inputs.at(x, y)?;
                    let weights = maps.weights(l, v, &sample);
                    let punctual = factors.sample_weighted(uv, &weights, spatial);
                    let directional = maps.weights(Dir::NORMAL, v, &sample);
                    let (slots, scale) = mode.slots(n, frame_index, (x, y));
                    let lit: Vec<(u32, Vec3)> = slots
                        .iter()
                        .map(|&k| {
                            let i = order[k as usize];
                            let e = energy(&sky, &light, &quadrature, &frame, i as usize, texel_sr);
                            (i, e)
                        })
                        .collect();
                    let env = factors.sample_environment(
                        uv,
                        &directional.view,
                        directional.scale,
                        &lit,
                        spatial,
                    );
                    // The scene's light has intensity 1 and colour white.
                    Some(Vec3::from(punctual) + Vec3::from(env) * scale)
                };
                let label = format!("{encoding} {shape} {spatial:?} view {view_mode:?}");
                let gpu = renderer
                    .render_pixels(&exact, w, h, OutputMode::Linear)
                    .unwrap();
                linear_agreement(&gpu, |x, y| cpu(x, y, EnvironmentMode::Exact, 0))
                    .record(&format!("{label} exact"), &mut failed);
                let without = renderer
                    .render_pixels(&scene, w, h, OutputMode::Linear)
                    .unwrap();
                let added = mean_added(&gpu, &without);
                assert!(added > 0.02, "{label}: the sky adds only {added}");
                // Fitted: the sun through the light taps, the quadratic against the moments.
                let fitted = Scene {
                    environment: Some(environment(EnvironmentMode::Fitted)),
                    ..scene.clone()
                };
                let bytes = |r: &Renderer| r.residency(material.id()).unwrap().resident_bytes;
                let before = bytes(&renderer);
                let gpu = renderer
                    .render_pixels(&fitted, w, h, OutputMode::Linear)
                    .unwrap();
                // The blended moment map is uploaded when fitted mode first draws interpolated
                // views, and only then.
                let added = bytes(&renderer) - before;
                if view_mode == AngularMode::Interpolated && shape == "plane" {
                    let map = btf_core::gpu::FactorLayout::moment_map_bytes(&factors);
                    assert!(added >= map && map > 0, "{added} for a map of {map}");
                } else {
                    assert_eq!(added, 0, "{label}");
                }
                // The twin of fitted mode at pixel (x, y) with the lookup maps `maps` and the
                // moments blended over them.
                let fitted_cpu = |maps: &btf_core::angular_map::LookupMaps,
                                  moments: &btf_core::factor::FittedMoments,
                                  x: u32,
                                  y: u32| {
                    let (uv, l, v, frame) = inputs.at(x, y)?;
                    let punctual =
                        factors.sample_weighted(uv, &maps.weights(l, v, &sample), spatial);
                    let seen = fit.in_frame(&frame, light.rotation_deg, light.intensity);
                    let towards_sun = maps.weights(Dir::new(seen.sun.0), v, &sample);
                    let sun = factors.sample_weighted(uv, &towards_sun, spatial);
                    let directional = maps.weights(Dir::NORMAL, v, &sample);
                    let at_view = moments.at(v.vec(), view_mode, &directional.view);
                    let dome = factors
                        .sample_fitted(
                            uv,
                            &at_view,
                            directional.scale,
                            &seen.quadratic,
                            &quadrature,
                            spatial,
                        )
                        .unwrap();
                    Some(Vec3::from(punctual) + Vec3::from(sun) * seen.sun.1 + Vec3::from(dome))
                };
                linear_agreement(&gpu, |x, y| fitted_cpu(&maps, &moments, x, y))
                    .record(&format!("{label} fitted"), &mut failed);
                let added = mean_added(&gpu, &without);
                assert!(added > 0.02, "{label}: the fitted sky adds only {added}");
                // A later tap threshold rebakes the lookup maps, and the moment map blended
                // over their view taps with them.
                if view_mode == AngularMode::Interpolated {
                    let thresholded = Scene {
                        options: RenderOptions {
                            tap_threshold: 0.2,
                            ..fitted.options
                        },
                        ..fitted.clone()
                    };
                    let gpu = renderer
                        .render_pixels(&thresholded, w, h, OutputMode::Linear)
                        .unwrap();
                    let maps = renderer.lookup_maps(material.id()).unwrap();
                    let moments = factors
                        .fitted_moments(&quadrature, maps.view.get(AngularMode::Interpolated))
                        .unwrap();
                    linear_agreement(&gpu, |x, y| fitted_cpu(&maps, &moments, x, y))
                        .record(&format!("{label} fitted, tap threshold 0.2"), &mut failed);
                }
                // Progressive: frame 0 alone, then the mean of a whole cycle of the order.
                let mode = EnvironmentMode::Progressive { per_frame: 4 };
                let progressive = Scene {
                    environment: Some(environment(mode)),
                    ..scene.clone()
                };
                let cycle = n / 4;
                for frame in 0..cycle {
                    let gpu = renderer
                        .render_pixels(&progressive, w, h, OutputMode::Linear)
                        .unwrap();
                    assert_eq!(renderer.progressive_frames(), frame + 1);
                    if frame == 0 {
                        linear_agreement(&gpu, |x, y| cpu(x, y, mode, 0))
                            .record(&format!("{label} progressive frame 0"), &mut failed);
                    }
                    if frame + 1 == cycle {
                        linear_agreement(&gpu, |x, y| cpu(x, y, EnvironmentMode::Exact, 0)).record(
                            &format!("{label} progressive mean of {cycle} frames = exact"),
                            &mut failed,
                        );
                    }
                }
                // One direction a frame: the shader's pass without the kept maps.
                let mode = EnvironmentMode::Progressive { per_frame: 1 };
                let progressive = Scene {
                    environment: Some(environment(mode)),
                    ..scene.clone()
                };
                let gpu = renderer
                    .render_pixels(&progressive, w, h, OutputMode::Linear)
                    .unwrap();
                assert_eq!(renderer.progressive_frames(), 1);
                linear_agreement(&gpu, |x, y| cpu(x, y, mode, 0)).record(
                    &format!("{label} progressive, 1 / frame, frame 0"),
                    &mut failed,
                );
            }
        }
    }
    assert_none_failed(&failed);
}
