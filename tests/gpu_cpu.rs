//! GPU = CPU: the BTF shader against btf-core's reference sampler, for every sampling mode, on a
//! plane and on a sphere.
//!
//! The GPU renders the display image and, per pixel, the inputs of its BTF lookup (uv and mip
//! level, light and view directions in the tangent frame). btf-core evaluates the same lookup
//! from those inputs; the two must agree to >= 99.9 % of pixels within 2/255 and none beyond
//! 8/255 (sRGB). Why these numbers: the inputs are bit-identical, so the only differences are the
//! GPU's fixed-point bilinear and mip weights (llvmpipe: 8 fractional bits, at most ~1/255 of a
//! neighbouring texel's contrast), transcendental functions in the weights (~1e-6 relative) and
//! 8-bit rounding (1/255): 2/255 covers them; 8/255 would mean a different image was chosen.

mod common;

use btf_core::mip::{build_mips, fetch_trilinear};
use btf_core::sampler::{AngularMode, SpatialFilter, available_weights, blend, fetch};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::tonemap::ToneMap;
use btf_core::{
    Btf, Dir, Encoding, LayoutSpec, LightSlice, SampleOptions, SliceSource, UniformGrid,
};
use glam::{Vec2, Vec3};
use render::{Material, OutputMode, RenderOptions, Renderer, Scene, Spatial};
use std::collections::HashMap;

const SIZE: (u32, u32) = (128, 96);

struct Agreement {
    pixels: usize,
    within_2: usize,
    max_diff: u32,
}

/// The CPU twin's copy of the material: the slices (and their mips) the GPU has held so far.
struct Reference {
    btf: Btf,
    mips: HashMap<u32, Vec<LightSlice>>,
}

fn compare(
    renderer: &mut Renderer,
    scene: &Scene,
    source: &SynthSource,
    material_id: u64,
    cpu: &mut Reference,
) -> Agreement {
    let (w, h) = SIZE;
    let display = renderer
        .render_pixels(scene, w, h, OutputMode::Display)
        .unwrap();
    let uv_lod = renderer
        .render_pixels(scene, w, h, OutputMode::UvLod)
        .unwrap();
    let light = renderer
        .render_pixels(scene, w, h, OutputMode::LightInTangent)
        .unwrap();
    let view = renderer
        .render_pixels(scene, w, h, OutputMode::ViewInTangent)
        .unwrap();
    // The CPU twin holds exactly the slices the GPU holds.
    let report = renderer.residency(material_id).unwrap();
    for l in cpu.btf.resident_lights() {
        if !report.resident_lights.contains(&l) {
            cpu.btf.evict(l);
        }
    }
    cpu.btf
        .load_lights(source, &report.resident_lights)
        .unwrap();
    for &l in &report.resident_lights {
        if !cpu.mips.contains_key(&l) {
            let mips = build_mips(cpu.btf.slice(l).unwrap());
            cpu.mips.insert(l, mips);
        }
    }
    let (btf, mips) = (&cpu.btf, &cpu.mips);
    let o = scene.options;
    let options = SampleOptions {
        view: o.view_mode,
        light: o.light_mode,
        spatial: if o.spatial == Spatial::Nearest {
            SpatialFilter::Nearest
        } else {
            SpatialFilter::Bilinear
        },
        view_horizon: o.view_horizon,
        light_horizon: o.light_horizon,
    };
    let uv_scale = 2.0;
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
            let uv = Vec2::new(g[0], g[1]) * uv_scale;
            let l = Dir::new(Vec3::from_slice(&light.get(x, y)[..3]));
            let v = Dir::new(Vec3::from_slice(&view.get(x, y)[..3]));
            let weights = available_weights(btf, l, v, &options);
            let rgb = blend(&weights, |li, vi| {
                let slice = btf.slice(li)?;
                Some(if o.spatial == Spatial::Trilinear {
                    let levels: Vec<&LightSlice> =
                        std::iter::once(slice).chain(mips[&li].iter()).collect();
                    fetch_trilinear(&levels, vi, uv, g[2])
                } else {
                    fetch(slice, vi, uv, options.spatial)
                })
            });
            let cpu = ToneMap::None
                .apply(rgb, 1.0)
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

fn run_modes(kind: MaterialKind, layout: LayoutSpec) {
    let mut renderer = common::renderer();
    let (material, source) = common::synth(kind, layout.clone(), 32, Encoding::Srgb8);
    let mut cpu = Reference {
        btf: Btf::new(source.info().clone()).unwrap(),
        mips: HashMap::new(),
    };
    let mut report = Vec::new();
    let mut failed = Vec::new();
    // Geometry does not depend on the sampling mode: every mode covers the same pixels.
    let mut coverage: HashMap<&str, usize> = HashMap::new();
    for spatial in [Spatial::Nearest, Spatial::Bilinear, Spatial::Trilinear] {
        for view_mode in [AngularMode::Nearest, AngularMode::Interpolated] {
            for light_mode in [AngularMode::Nearest, AngularMode::Interpolated] {
                let options = RenderOptions {
                    view_mode,
                    light_mode,
                    spatial,
                    ..Default::default()
                };
                for (shape, scene) in [
                    (
                        "plane",
                        common::plane_scene(Material::Btf(material.clone()), options),
                    ),
                    (
                        "sphere",
                        common::sphere_scene(Material::Btf(material.clone()), options),
                    ),
                ] {
                    let a = compare(&mut renderer, &scene, &source, material.id(), &mut cpu);
                    let share = a.within_2 as f64 / a.pixels.max(1) as f64;
                    let line = format!(
                        "{kind} {layout} {shape} view {view_mode:?} light {light_mode:?} {spatial:?}: {} px, {:.4} % within 2/255, max {}/255",
                        a.pixels,
                        share * 100.0,
                        a.max_diff
                    );
                    let first = *coverage.entry(shape).or_insert(a.pixels);
                    if a.pixels < 1000 || a.pixels != first || share < 0.999 || a.max_diff > 8 {
                        failed.push(line.clone());
                    }
                    report.push(line);
                }
            }
        }
    }
    println!("{}", report.join("\n"));
    assert!(
        failed.is_empty(),
        "GPU and CPU disagree:\n{}",
        failed.join("\n")
    );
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

/// The GGX reference shader against btf-core's `pbr::ggx`, same inputs and tolerance as above.
#[test]
fn pbr_gpu_equals_cpu() {
    use btf_core::pbr::{PbrParams, ggx};
    let mut renderer = common::renderer();
    let (w, h) = SIZE;
    for p in [
        PbrParams {
            base_color: [0.6, 0.08, 0.05],
            metallic: 0.0,
            roughness: 0.35,
        },
        PbrParams {
            base_color: [0.95, 0.7, 0.3],
            metallic: 1.0,
            roughness: 0.2,
        },
    ] {
        let material = Material::Pbr {
            base_color: Vec3::from(p.base_color),
            metallic: p.metallic,
            roughness: p.roughness,
        };
        let scene = common::sphere_scene(material, RenderOptions::default());
        let display = renderer
            .render_pixels(&scene, w, h, OutputMode::Display)
            .unwrap();
        let light = renderer
            .render_pixels(&scene, w, h, OutputMode::LightInTangent)
            .unwrap();
        let view = renderer
            .render_pixels(&scene, w, h, OutputMode::ViewInTangent)
            .unwrap();
        let (mut pixels, mut within_2, mut max_diff) = (0, 0, 0);
        for y in 0..h {
            for x in 0..w {
                if light.get(x, y)[3] < 0.5 {
                    continue;
                }
                let l = Dir::new(Vec3::from_slice(&light.get(x, y)[..3]));
                let v = Dir::new(Vec3::from_slice(&view.get(x, y)[..3]));
                let cpu = ToneMap::None
                    .apply(ggx(&p, l, v), 1.0)
                    .map(|c| (c * 255.0).round() as i32);
                let gpu = display.get(x, y).map(|c| (c * 255.0).round() as i32);
                let diff = (0..3)
                    .map(|k| (cpu[k] - gpu[k]).unsigned_abs())
                    .max()
                    .unwrap();
                pixels += 1;
                within_2 += (diff <= 2) as usize;
                max_diff = max_diff.max(diff);
            }
        }
        println!(
            "pbr {p:?}: {pixels} px, {:.4} % within 2/255, max {max_diff}/255",
            100.0 * within_2 as f64 / pixels as f64
        );
        assert!(pixels > 1000 && within_2 as f64 >= 0.999 * pixels as f64 && max_diff <= 8);
    }
}

/// The factorised shader against `FactorisedBtf::sample`, in both factor spaces, for every
/// angular mode and the nearest and bilinear spatial filters, same tolerance as above.
#[test]
fn factored_gpu_equals_cpu() {
    use btf_core::factor::{CompressOptions, FactorSpace, compress};
    use btf_core::synth::capture;
    use render::FactoredMaterial;
    use std::sync::Arc;
    let mut renderer = common::renderer();
    let (w, h) = SIZE;
    let lights = LayoutSpec::Uniform(UniformGrid {
        azimuth_steps: 8,
        polar_steps: 3,
        max_polar_deg: 70.0,
    });
    let mut failed = Vec::new();
    for (encoding, space) in [
        (Encoding::Srgb8, FactorSpace::Srgb),
        (Encoding::LinearF16, FactorSpace::Linear),
    ] {
        let source = SynthSource::new(
            MaterialKind::Fabric,
            1,
            lights.clone(),
            LayoutSpec::Utia81,
            32,
            encoding,
        )
        .unwrap();
        let all: Vec<u32> = (0..24).collect();
        let btf = capture(&source, &all).unwrap();
        let options = CompressOptions {
            rank: 8,
            ..CompressOptions::default()
        };
        let factors = Arc::new(compress(&btf, &options, &|| {}).unwrap());
        assert_eq!(factors.space(), space);
        let material = FactoredMaterial::new("fabric k8", factors.clone(), 2.0);
        for spatial in [Spatial::Nearest, Spatial::Bilinear] {
            for view_mode in [AngularMode::Nearest, AngularMode::Interpolated] {
                for light_mode in [AngularMode::Nearest, AngularMode::Interpolated] {
                    let options = RenderOptions {
                        view_mode,
                        light_mode,
                        spatial,
                        ..Default::default()
                    };
                    let sample = SampleOptions {
                        view: view_mode,
                        light: light_mode,
                        spatial: if spatial == Spatial::Nearest {
                            SpatialFilter::Nearest
                        } else {
                            SpatialFilter::Bilinear
                        },
                        view_horizon: options.view_horizon,
                        light_horizon: options.light_horizon,
                    };
                    for (shape, scene) in [
                        (
                            "plane",
                            common::plane_scene(Material::Factored(material.clone()), options),
                        ),
                        (
                            "sphere",
                            common::sphere_scene(Material::Factored(material.clone()), options),
                        ),
                    ] {
                        let display = renderer
                            .render_pixels(&scene, w, h, OutputMode::Display)
                            .unwrap();
                        let uv_lod = renderer
                            .render_pixels(&scene, w, h, OutputMode::UvLod)
                            .unwrap();
                        let light = renderer
                            .render_pixels(&scene, w, h, OutputMode::LightInTangent)
                            .unwrap();
                        let view = renderer
                            .render_pixels(&scene, w, h, OutputMode::ViewInTangent)
                            .unwrap();
                        let (mut pixels, mut within_2, mut max_diff) = (0usize, 0usize, 0u32);
                        for y in 0..h {
                            for x in 0..w {
                                let g = uv_lod.get(x, y);
                                if g[3] < 0.5 {
                                    continue;
                                }
                                let uv = Vec2::new(g[0], g[1]) * 2.0;
                                let l = Dir::new(Vec3::from_slice(&light.get(x, y)[..3]));
                                let v = Dir::new(Vec3::from_slice(&view.get(x, y)[..3]));
                                let cpu = ToneMap::None
                                    .apply(factors.sample(uv, l, v, &sample), 1.0)
                                    .map(|c| (c * 255.0).round() as i32);
                                let gpu = display.get(x, y).map(|c| (c * 255.0).round() as i32);
                                let diff = (0..3)
                                    .map(|k| (cpu[k] - gpu[k]).unsigned_abs())
                                    .max()
                                    .unwrap();
                                pixels += 1;
                                within_2 += (diff <= 2) as usize;
                                max_diff = max_diff.max(diff);
                            }
                        }
                        let share = within_2 as f64 / pixels.max(1) as f64;
                        let line = format!(
                            "factored {space} {shape} view {view_mode:?} light {light_mode:?} {spatial:?}: {pixels} px, {:.4} % within 2/255, max {max_diff}/255",
                            share * 100.0
                        );
                        println!("{line}");
                        if pixels < 1000 || share < 0.999 || max_diff > 8 {
                            failed.push(line);
                        }
                    }
                }
            }
        }
        assert!(renderer.factored_bytes(material.id()).is_some());
    }
    assert!(
        failed.is_empty(),
        "GPU and CPU disagree:\n{}",
        failed.join("\n")
    );
}
