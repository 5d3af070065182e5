//! Benchmark (not a test): frame time of each BTF sampling mode against the GGX PBR shader, same
//! mesh, camera and adapter, in one run: fabric at 128 x 128 on UTIA 81 x 81 in every mode, on
//! the dense 32 x 16 grid in the two extreme modes, factorised fabric (all 81 light slices
//! resident) at ranks 8, 16 and 32, local PCA in half floats against its quantised forms
//! (`quantised`: 8-bit and BC5 maps, issue 28), a Bonn DFMF file at UBO2014's real size drawn from its own
//! per-channel factors (`common/ubo2014.rs`); BC1 and BC7 slices against RGBA8 ones; the
//! resident BTF bytes of each demo scene; and under the built-in sky (`environment`): the GGX
//! shader's split sum, and factorised fabric at rank 16 (sRGB and linear factors) in exact,
//! progressive and fitted mode against it (and fitted mode with the sky alone, no light on
//! either side), with progressive mode's ΔE2000 against exact mode after 1, 4, 16 and 64
//! frames and fitted mode's; and a scene of several measured materials (`scene`, issue 31): the
//! showroom's four built-ins (64 x 64, a budget that holds every slice they need) beside its two
//! textured PBR objects, against the same meshes with one measured material for all four; and
//! the showroom under a budget a quarter of what its materials need: what the shared budget's
//! rule chose for each material and the ΔE2000 it costs on that material's pixels against
//! everything resident.
//!
//! `cargo bench --bench frame_time`. `BTF_BENCH_FRAMES` frames per row (default 30),
//! `BTF_BENCH_ROWS=images|dense|blocks|factorised|quantised|dfmf|residency|environment|scene` runs
//! only those rows,
//! `BTF_BENCH_SIZE=1920x1080`
//! changes the frame (default 1280x720).
//!
//! Every row is timed interleaved with the GGX shader (one frame of each in turn); `ms` is the
//! fastest frame and `x PBR` the ratio of the two fastest: a shared machine speeds up and slows
//! down, both sides of a ratio must see the same machine, and other work only ever adds time
//! (see `FrameTimer::interleaved_ms`). The `GGX PBR` row is the median of the rows' GGX times.
//! GPU time comes from timestamp queries when the adapter has them; otherwise it is the wall
//! time of submitting the frame and waiting for it (on lavapipe the GPU is the CPU).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a benchmark stops at its first failure, and its table of rows reads as one list"
)]

#[path = "common/ubo2014.rs"]
mod ubo2014;

use btf_core::layout::{LayoutSpec, UniformGrid};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::{AngularMode, SampleOptions, SpatialFilter};
use render::demo::{DemoScene, builtin_material, scene};
use render::timing::{FrameTimer, reference_pbr, sphere_scene};
use render::{BtfMaterial, Material, RenderOptions, Renderer};
use std::sync::Arc;

struct Bench {
    renderer: Renderer,
    timer: FrameTimer,
    frames: usize,
    pbr: Vec<f64>,
}

impl Bench {
    /// Times `material` on the sphere under `options` against the GGX shader and prints a row.
    fn row(&mut self, label: &str, material: Material, options: RenderOptions) {
        let scene = sphere_scene(material, options);
        let reference = sphere_scene(reference_pbr(), options);
        let (ms, pbr_ms) = self
            .timer
            .interleaved_ms(&mut self.renderer, &scene, &reference, self.frames)
            .expect("frame");
        self.pbr.push(pbr_ms);
        println!(
            "| {label} | {:?} | {:?} | {:?} | {ms:.2} | {:.2} |",
            options.sampling.view,
            options.sampling.light,
            options.sampling.spatial,
            ms / pbr_ms
        );
    }
}

impl Bench {
    /// A factorised material's two extreme rows: nearest everywhere, and full interpolation
    /// with bilinear texels.
    fn extreme_rows(&mut self, label: &str, material: &Arc<render::FactorisedMaterial>) {
        for (mode, spatial) in [
            (AngularMode::Nearest, SpatialFilter::Nearest),
            (AngularMode::Interpolated, SpatialFilter::Bilinear),
        ] {
            self.row(
                label,
                Material::Factorised(material.clone()),
                options(mode, mode, spatial),
            );
        }
    }
}

fn options(view: AngularMode, light: AngularMode, spatial: SpatialFilter) -> RenderOptions {
    RenderOptions {
        sampling: SampleOptions {
            view,
            light,
            spatial,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn main() {
    let frames: usize = std::env::var("BTF_BENCH_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let (width, height) = std::env::var("BTF_BENCH_SIZE")
        .ok()
        .and_then(|s| {
            let (w, h) = s.split_once('x')?;
            Some((w.parse().ok()?, h.parse().ok()?))
        })
        .unwrap_or((1280u32, 720u32));
    let rows = std::env::var("BTF_BENCH_ROWS").unwrap_or_default();
    let mut renderer = Renderer::headless()
        .expect("a GPU adapter (lavapipe: apt-get install mesa-vulkan-drivers)");
    let timer = FrameTimer::new(&mut renderer, width, height);
    println!(
        "frame time at {width}x{height}, {} ({}), fastest of {frames} frames per row, interleaved \
         with the GGX shader's, sphere covering the frame",
        renderer.context().describe(),
        FrameTimer::clock(&renderer)
    );
    println!("| material | view | light | spatial | ms | x PBR |");
    println!("|---|---|---|---|---:|---:|");
    let mut bench = Bench {
        renderer,
        timer,
        frames,
        pbr: Vec::new(),
    };
    let all = rows.is_empty();
    if all || rows == "images" {
        image_rows(&mut bench);
    }
    if all || rows == "dense" || rows == "images" {
        dense_rows(&mut bench);
    }
    if all || rows == "blocks" {
        block_rows(&mut bench);
    }
    if all || rows == "factorised" {
        factorised_rows(&mut bench);
    }
    if all || rows == "dfmf" {
        dfmf_rows(&mut bench);
    }
    if all || rows == "quantised" {
        quantised_rows(&mut bench);
    }
    let mut pbr = bench.pbr.clone();
    pbr.sort_by(f64::total_cmp);
    if let Some(m) = pbr.get(pbr.len() / 2) {
        println!("| GGX PBR | - | - | - | {m:.2} | 1.00 |");
    }
    if all || rows == "residency" {
        residency_rows(&mut bench.renderer);
    }
    if all || rows == "environment" {
        environment_rows(&mut bench, width, height);
    }
    if all || rows == "scene" {
        scene_rows(&mut bench);
    }
}

/// The showroom in its four measured materials against the same showroom with fabric for all
/// four (the textured PBR objects in both), every needed slice resident in both: frame cost
/// should follow the pixels drawn, not the number of materials.
fn scene_rows(bench: &mut Bench) {
    use render::demo::scene_with;
    // 64 x 64: every slice the four need fits a 1 GiB budget (at 128 x 128 they would take
    // about 2.3 GiB, lavapipe's "GPU" memory being the process's).
    let builtins: Vec<(MaterialKind, Material)> = MaterialKind::ALL
        .into_iter()
        .map(|k| (k, Material::Btf(builtin_material(k, 64).unwrap())))
        .collect();
    let options = RenderOptions {
        slice_budget_bytes: 1 << 30,
        ..Default::default()
    };
    let showroom = |pick: &dyn Fn(MaterialKind) -> MaterialKind| {
        let (scene, problems) = scene_with(
            &DemoScene::Showroom,
            Material::Missing("not drawn".into()),
            options,
            &mut |kind| {
                let kind = pick(kind);
                builtins.iter().find(|(k, _)| *k == kind).unwrap().1.clone()
            },
        );
        assert!(problems.is_empty(), "{problems:?}");
        scene
    };
    let four = showroom(&|k| k);
    let one = showroom(&|_| MaterialKind::Fabric);
    let (ms, one_ms) = bench
        .timer
        .interleaved_ms(&mut bench.renderer, &four, &one, bench.frames)
        .expect("frame");
    for (_, m) in &builtins {
        if let Material::Btf(b) = m {
            let r = bench.renderer.residency(b.id()).unwrap();
            assert_eq!(
                r.over_budget, 0,
                "{}: the budget holds every needed slice",
                b.name
            );
        }
    }
    println!();
    println!("| scene | ms | x one material |");
    println!("|---|---:|---:|");
    println!("| showroom, one measured material (fabric) for all four | {one_ms:.2} | 1.00 |");
    println!(
        "| showroom, four measured materials (grass, fabric, leather, test) | {ms:.2} | {:.2} |",
        ms / one_ms
    );
    budget_rows(bench, &builtins, &four);
}

/// The showroom with every needed slice resident, then under a quarter of that budget: each
/// material's share, slices needed and held, and ΔE2000 (display images, the pixels the
/// material covers when drawn alone) against everything resident.
fn budget_rows(bench: &mut Bench, builtins: &[(MaterialKind, Material)], full: &render::Scene) {
    use btf_core::metrics::{ImageRef, delta_e2000_stats};
    use render::OutputMode;
    let (w, h) = (640, 360);
    let pixels = |renderer: &mut Renderer, scene: &render::Scene, mode| {
        let p = renderer.render_pixels(scene, w, h, mode).unwrap();
        (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| p.get(x, y))
            .collect::<Vec<[f32; 4]>>()
    };
    let id = |m: &Material| match m {
        Material::Btf(b) => b.id(),
        _ => unreachable!("built-ins are image BTFs"),
    };
    let everything = pixels(&mut bench.renderer, full, OutputMode::Display);
    let needs: Vec<render::ResidencyReport> = builtins
        .iter()
        .map(|(_, m)| bench.renderer.residency(id(m)).unwrap())
        .collect();
    let needed: u64 = needs.iter().map(|r| r.resident_bytes).sum();
    let mut tight = full.clone();
    tight.options.slice_budget_bytes = needed / 4;
    let mut renderer = Renderer::headless().unwrap();
    let squeezed = pixels(&mut renderer, &tight, OutputMode::Display);
    println!();
    println!(
        "Showroom (640 x 360) under a budget of {:.1} MiB, a quarter of the {:.1} MiB its four \
         materials' needed slices take (btf-core residency::share_budget):",
        tight.options.slice_budget_bytes as f64 / 1048576.0,
        needed as f64 / 1048576.0
    );
    println!(
        "| material | slices held with room for all | share MiB | slices held | over budget (stand-ins) | mean ΔE2000 | p95 ΔE2000 |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for ((kind, m), need) in builtins.iter().zip(&needs) {
        let r = renderer.residency(id(m)).unwrap();
        // The material's pixels: where it alone covers the frame.
        let mut alone = full.clone();
        alone
            .objects
            .retain(|o| matches!(&o.material, Material::Btf(b) if b.id() == id(m)));
        let covered = pixels(&mut bench.renderer, &alone, OutputMode::UvLod);
        let pick = |image: &[[f32; 4]]| -> Vec<[f32; 3]> {
            image
                .iter()
                .zip(&covered)
                .filter(|(_, c)| c[3] > 0.5)
                .map(|(p, _)| [p[0], p[1], p[2]])
                .collect()
        };
        let (a, b) = (pick(&everything), pick(&squeezed));
        let (mean, p95) = delta_e2000_stats(
            ImageRef {
                width: a.len(),
                height: 1,
                pixels: &a,
            },
            ImageRef {
                width: b.len(),
                height: 1,
                pixels: &b,
            },
        );
        println!(
            "| {kind} | {} | {:.1} | {} | {} | {mean:.3} | {p95:.3} |",
            need.resident_lights.len(),
            r.budget_bytes as f64 / 1048576.0,
            r.resident_lights.len(),
            r.over_budget,
        );
    }
}

/// Synthetic fabric at 128 x 128, every UTIA light captured (once per run).
fn fabric_128() -> &'static btf_core::Btf {
    static FABRIC: std::sync::OnceLock<btf_core::Btf> = std::sync::OnceLock::new();
    FABRIC.get_or_init(|| {
        let source = SynthSource::new(
            MaterialKind::Fabric,
            1,
            LayoutSpec::Utia81,
            LayoutSpec::Utia81,
            128,
            btf_core::Encoding::Srgb8,
        )
        .expect("synthetic fabric");
        let all: Vec<u32> = (0..81).collect();
        btf_core::synth::capture(&source, &all).expect("capture")
    })
}

/// Under the built-in sky (with the scene's light): GGX (the split sum) against GGX without it,
/// then factorised fabric at rank 16 in exact, progressive and fitted mode against GGX under
/// the sky (sRGB factors; linear ones in exact and fitted mode); and the error against exact
/// mode of progressive mode after 1, 4, 16 and 64 frames and of fitted mode.
fn environment_rows(bench: &mut Bench, width: u32, height: u32) {
    use btf_core::environment::{Environment, EnvironmentLight, EnvironmentMode};
    use btf_core::factor::{CompressOptions, compress};
    use btf_core::metrics::{ImageRef, delta_e2000_stats};
    use render::{OutputMode, PixelData, SceneEnvironment};
    let sky = Arc::new(Environment::sky());
    let under = |material: Material, options: RenderOptions, mode: EnvironmentMode| {
        let mut scene = sphere_scene(material, options);
        scene.environment = Some(SceneEnvironment {
            light: EnvironmentLight {
                mode,
                ..Default::default()
            },
            ..SceneEnvironment::new(sky.clone())
        });
        scene
    };
    println!();
    println!("Under the built-in sky, against the first row:");
    println!("| material | view | spatial | environment | ms | x GGX under the sky |");
    println!("|---|---|---|---|---:|---:|");
    let defaults = RenderOptions::default();
    let pbr_sky = under(reference_pbr(), defaults, EnvironmentMode::Exact);
    let pbr = sphere_scene(reference_pbr(), defaults);
    let (sky_ms, plain_ms) = bench
        .timer
        .interleaved_ms(&mut bench.renderer, &pbr_sky, &pbr, bench.frames)
        .expect("frame");
    println!(
        "| GGX PBR (split sum) | - | - | sky | {sky_ms:.2} | 1.00 ({:.2} x GGX without) |",
        sky_ms / plain_ms
    );
    let rank_16 = CompressOptions {
        rank: 16,
        ..CompressOptions::default()
    };
    let factors = Arc::new(compress(fabric_128(), &rank_16, &|| {}).expect("compress"));
    let material = render::FactorisedMaterial::new("fabric k16", factors, 2.0);
    let linear_16 = CompressOptions {
        space: Some(btf_core::factor::FactorSpace::Linear),
        ..rank_16
    };
    let linear = Arc::new(compress(fabric_128(), &linear_16, &|| {}).expect("compress"));
    let linear = render::FactorisedMaterial::new("fabric k16 linear", linear, 2.0);
    let (exact, fitted) = (EnvironmentMode::Exact, EnvironmentMode::Fitted);
    let progressive = |per_frame| EnvironmentMode::Progressive { per_frame };
    let rows = [
        ("sRGB", &material, "exact (81 directions)", exact),
        ("sRGB", &material, "progressive, 1 / frame", progressive(1)),
        ("sRGB", &material, "progressive, 4 / frame", progressive(4)),
        ("sRGB", &material, "fitted (sun + quadratic)", fitted),
        ("linear", &linear, "exact (81 directions)", exact),
        ("linear", &linear, "fitted (sun + quadratic)", fitted),
    ];
    for (view, spatial) in [
        (AngularMode::Nearest, SpatialFilter::Nearest),
        (AngularMode::Interpolated, SpatialFilter::Bilinear),
    ] {
        for (space, material, label, mode) in rows {
            let sampling = options(view, AngularMode::Interpolated, spatial);
            let scene = under(Material::Factorised(material.clone()), sampling, mode);
            let reference = under(reference_pbr(), sampling, EnvironmentMode::Exact);
            let (ms, pbr_ms) = bench
                .timer
                .interleaved_ms(&mut bench.renderer, &scene, &reference, bench.frames)
                .expect("frame");
            println!(
                "| factorised fabric 128, rank 16, {space} space | {view:?} | {spatial:?} | {label} | {ms:.2} | {:.2} |",
                ms / pbr_ms
            );
        }
    }
    // The environment alone: neither side has the scene's light.
    for (view, spatial) in [
        (AngularMode::Nearest, SpatialFilter::Nearest),
        (AngularMode::Interpolated, SpatialFilter::Bilinear),
    ] {
        let sampling = options(view, AngularMode::Interpolated, spatial);
        let mut scene = under(Material::Factorised(material.clone()), sampling, fitted);
        let mut reference = under(reference_pbr(), sampling, EnvironmentMode::Exact);
        scene.lights.clear();
        reference.lights.clear();
        let (ms, pbr_ms) = bench
            .timer
            .interleaved_ms(&mut bench.renderer, &scene, &reference, bench.frames)
            .expect("frame");
        println!(
            "| factorised fabric 128, rank 16, sRGB space | {view:?} | {spatial:?} | fitted, the sky alone (no light either side) | {ms:.2} | {:.2} |",
            ms / pbr_ms
        );
    }
    // Progressive against exact, full interpolation: the display images' ΔE2000.
    let display = |renderer: &mut Renderer, scene: &render::Scene| {
        let pixels = renderer
            .render_pixels(scene, width, height, OutputMode::Display)
            .expect("frame");
        let PixelData::Rgba8(bytes) = pixels.data else {
            panic!("display output is 8-bit")
        };
        bytes
            .chunks_exact(4)
            .map(|p| [0, 1, 2].map(|c| p[c] as f32 / 255.0))
            .collect::<Vec<[f32; 3]>>()
    };
    let full = options(
        AngularMode::Interpolated,
        AngularMode::Interpolated,
        SpatialFilter::Bilinear,
    );
    let exact = display(
        &mut bench.renderer,
        &under(
            Material::Factorised(material.clone()),
            full,
            EnvironmentMode::Exact,
        ),
    );
    fn image(pixels: &[[f32; 3]], width: u32, height: u32) -> ImageRef<'_> {
        ImageRef {
            width: width as usize,
            height: height as usize,
            pixels,
        }
    }
    println!();
    println!(
        "Progressive mode against exact mode (factorised fabric 128, rank 16, full interpolation, display images):"
    );
    println!("| directions / frame | frames | mean ΔE2000 | p95 ΔE2000 |");
    println!("|---:|---:|---:|---:|");
    for per_frame in [1, 4] {
        let scene = under(
            Material::Factorised(material.clone()),
            full,
            EnvironmentMode::Progressive { per_frame },
        );
        for frame in 1..=64u32 {
            let shown = display(&mut bench.renderer, &scene);
            assert_eq!(bench.renderer.progressive_frames(), frame);
            if [1, 4, 16, 64].contains(&frame) {
                let (mean, p95) =
                    delta_e2000_stats(image(&exact, width, height), image(&shown, width, height));
                println!("| {per_frame} | {frame} | {mean:.3} | {p95:.3} |");
            }
        }
    }
    println!();
    println!("Fitted mode against exact mode (rank 16, full interpolation, display images):");
    println!("| factor space | mean ΔE2000 | p95 ΔE2000 |");
    println!("|---|---:|---:|");
    for (space, material) in [("sRGB", &material), ("linear", &linear)] {
        let scene = |mode| under(Material::Factorised(material.clone()), full, mode);
        let exact = display(&mut bench.renderer, &scene(EnvironmentMode::Exact));
        let fitted = display(&mut bench.renderer, &scene(EnvironmentMode::Fitted));
        let (mean, p95) =
            delta_e2000_stats(image(&exact, width, height), image(&fitted, width, height));
        println!("| {space} | {mean:.3} | {p95:.3} |");
    }
}

fn image_rows(bench: &mut Bench) {
    let fabric = builtin_material(MaterialKind::Fabric, 128).expect("built-in");
    for spatial in [
        SpatialFilter::Nearest,
        SpatialFilter::Bilinear,
        SpatialFilter::Trilinear,
    ] {
        for (view, light) in [
            (AngularMode::Nearest, AngularMode::Nearest),
            (AngularMode::Interpolated, AngularMode::Nearest),
            (AngularMode::Nearest, AngularMode::Interpolated),
            (AngularMode::Interpolated, AngularMode::Interpolated),
        ] {
            bench.row(
                "BTF fabric 128",
                Material::Btf(fabric.clone()),
                options(view, light, spatial),
            );
        }
    }
    // The tap threshold (an approximation: fewer taps, error in docs/tradeoff).
    for tap_threshold in [0.1, 0.2] {
        let o = RenderOptions {
            tap_threshold,
            ..options(
                AngularMode::Interpolated,
                AngularMode::Interpolated,
                SpatialFilter::Bilinear,
            )
        };
        bench.row(
            &format!("BTF fabric 128, tap threshold {tap_threshold}"),
            Material::Btf(fabric.clone()),
            o,
        );
    }
}

/// Block-compressed slices against RGBA8 ones: each block format's frame timed interleaved with
/// the same frame on RGBA8 slices (the ratio is the one the target names), in the two
/// filtered modes of full interpolation.
fn block_rows(bench: &mut Bench) {
    use btf_core::bc::BlockFormat;
    let fabric = builtin_material(MaterialKind::Fabric, 128).expect("built-in");
    let mut lines = Vec::new();
    for format in [BlockFormat::Bc1, BlockFormat::Bc7] {
        let encoded = BtfMaterial::encoded(
            "fabric",
            fabric.source.clone(),
            fabric.uv_scale,
            Some(format),
        );
        for spatial in [SpatialFilter::Bilinear, SpatialFilter::Trilinear] {
            let o = options(
                AngularMode::Interpolated,
                AngularMode::Interpolated,
                spatial,
            );
            let scene = sphere_scene(Material::Btf(encoded.clone()), o);
            let rgba = sphere_scene(Material::Btf(fabric.clone()), o);
            let (ms, rgba_ms) = bench
                .timer
                .interleaved_ms(&mut bench.renderer, &scene, &rgba, bench.frames)
                .expect("frame");
            let report = bench.renderer.residency(encoded.id()).expect("drawn");
            assert_eq!(
                report.gpu_encoding,
                render::GpuEncoding::Block(format),
                "not a silent fallback"
            );
            lines.push(format!(
                "| fabric 128, {format} | {spatial:?} | {ms:.2} | {rgba_ms:.2} | {:.2} |",
                ms / rgba_ms
            ));
        }
    }
    println!("\n| slices | spatial (ii) | ms | RGBA8 ms | x RGBA8 |\n|---|---|---:|---:|---:|");
    println!("{}\n", lines.join("\n"));
}

/// The 512-direction grid of the trade study: the lookup's cost must not grow with the layout.
fn dense_rows(bench: &mut Bench) {
    let grid = LayoutSpec::Uniform(UniformGrid {
        azimuth_steps: 32,
        polar_steps: 16,
        max_polar_deg: 90.0,
    });
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        grid.clone(),
        grid,
        128,
        btf_core::Encoding::Srgb8,
    )
    .expect("synthetic fabric");
    let material = BtfMaterial::new("fabric 32x16", Arc::new(source), 2.0);
    for (mode, spatial) in [
        (AngularMode::Nearest, SpatialFilter::Nearest),
        (AngularMode::Interpolated, SpatialFilter::Bilinear),
    ] {
        bench.row(
            "BTF fabric 128, 32 x 16 grid",
            Material::Btf(material.clone()),
            options(mode, mode, spatial),
        );
    }
}

/// The local PCA row: (rank, clusters), the trade study's Pareto point.
const LPCA_ROW: (u32, u32) = (8, 16);

/// Fabric at 128 x 128 on UTIA 81 x 81, captured whole and factorised: every light resident.
fn factorised_rows(bench: &mut Bench) {
    use btf_core::factor::{CompressOptions, compress};
    let btf = fabric_128();
    // One global basis at three ranks, and local PCA (clusters of texels, a basis each).
    for (rank, clusters) in [(8, 1), (16, 1), (32, 1), LPCA_ROW] {
        let compress_options = CompressOptions {
            rank,
            clusters,
            ..CompressOptions::default()
        };
        let factors = Arc::new(compress(btf, &compress_options, &|| {}).expect("compress"));
        let material =
            render::FactorisedMaterial::new(format!("fabric k{rank} c{clusters}"), factors, 2.0);
        let mib = uploaded_mib(bench, &material);
        let form = match clusters {
            1 => format!("rank {rank}"),
            c => format!("local PCA {c} clusters x rank {rank}"),
        };
        let label = format!("factorised fabric 128, {form}, 81/81 lights resident ({mib:.1} MiB)");
        bench.extreme_rows(&label, &material);
    }
}

/// Uploads `material` (drawn on the sphere) and returns its GPU MiB, so that a row's label can
/// say how much it takes.
fn uploaded_mib(bench: &mut Bench, material: &Arc<render::FactorisedMaterial>) -> f64 {
    bench.renderer.prepare(
        &sphere_scene(
            Material::Factorised(material.clone()),
            RenderOptions::default(),
        ),
        true,
    );
    bench
        .renderer
        .factorised_bytes(material.id())
        .expect("uploaded") as f64
        / 1048576.0
}

/// The quantised forms of the trade study's frontier (issue 28: about 500:1 and 250:1 at
/// 256 x 256), and the local PCA row's shape: (clusters, rank, maps), YCbCr basis.
const QUANTISED_ROWS: [(u32, u32, btf_core::factor::MapFormat); 3] = [
    (16, 8, btf_core::factor::MapFormat::Unorm8),
    (64, 8, btf_core::factor::MapFormat::Unorm8),
    (32, 8, btf_core::factor::MapFormat::Bc5),
];

/// Fabric at 128 x 128 quantised ([`QUANTISED_ROWS`]), every light resident, after the local
/// PCA row they compete with.
fn quantised_rows(bench: &mut Bench) {
    use btf_core::factor::{CompressOptions, QuantiseOptions, compress, quantise};
    let btf = fabric_128();
    let mut draw = |label: String, factors| {
        let material = render::FactorisedMaterial::new(label.clone(), Arc::new(factors), 2.0);
        let mib = uploaded_mib(bench, &material);
        bench.extreme_rows(&format!("{label} ({mib:.1} MiB)"), &material);
    };
    let (rank, clusters) = LPCA_ROW;
    let lpca = CompressOptions {
        rank,
        clusters,
        ..CompressOptions::default()
    };
    draw(
        format!("fabric 128, local PCA {clusters} x {rank}, half floats"),
        compress(btf, &lpca, &|| {}).expect("compress"),
    );
    for (clusters, rank, map_format) in QUANTISED_ROWS {
        let options = QuantiseOptions {
            clusters,
            rank,
            map_format,
            ..QuantiseOptions::default()
        };
        draw(
            format!("fabric 128, quantised {clusters} x {rank}, {map_format} maps"),
            quantise(btf, &options, &|| {}).expect("quantise"),
        );
    }
}

fn dfmf_rows(bench: &mut Bench) {
    let factors = Arc::new(ubo2014::factors());
    let material = render::FactorisedMaterial::new("ubo2014-shaped", factors, 1.0);
    let label = format!(
        "UBO2014-shaped DFMF (151 x 151, {0}x{0}, ranks {1:?} log-YUV), 151/151 lights resident",
        ubo2014::SIZE,
        ubo2014::RANKS
    );
    bench.extreme_rows(&label, &material);
}

fn residency_rows(renderer: &mut Renderer) {
    println!();
    println!(
        "resident BTF bytes per demo scene (fabric, UTIA 81 x 81, 128 x 128, RGBA8 atlases with \
         gutters and mips on the GPU, default budget):"
    );
    println!("| scene | slices resident | resident MiB | full material MiB | share |");
    println!("|---|---:|---:|---:|---:|");
    for which in [DemoScene::Plane, DemoScene::Object] {
        let material = builtin_material(MaterialKind::Fabric, 128).expect("built-in");
        let (s, _) = scene(
            &which,
            Material::Btf(material.clone()),
            RenderOptions::default(),
        );
        renderer.prepare(&s, true);
        let r = renderer.residency(material.id()).expect("seen");
        let mib = |b: u64| b as f64 / 1048576.0;
        println!(
            "| {} | {} of 81 ({} needed) | {:.1} | {:.1} | {:.1} % |",
            which.name(),
            r.resident_lights.len(),
            r.resident_lights.len() + r.over_budget,
            mib(r.resident_bytes),
            mib(r.full_bytes),
            100.0 * r.resident_bytes as f64 / r.full_bytes as f64
        );
    }
    // Resolution residency: trilinear filtering reads only the levels the footprint needs.
    println!();
    println!(
        "the plane scene with trilinear filtering, camera at two distances from the plane's \
         centre (1280 x 720, fov 45°): only the mip levels the view can sample are resident"
    );
    println!("| camera distance | images resident at | slices | resident MiB | share of full |");
    println!("|---:|---|---:|---:|---:|");
    let material = builtin_material(MaterialKind::Fabric, 128).expect("built-in");
    let trilinear = options(
        AngularMode::Interpolated,
        AngularMode::Interpolated,
        SpatialFilter::Trilinear,
    );
    for scale in [1.0f32, 8.0] {
        let (mut s, _) = scene(
            &DemoScene::Plane,
            Material::Btf(material.clone()),
            trilinear,
        );
        s.camera.position = s.camera.target + (s.camera.position - s.camera.target) * scale;
        renderer.prepare(&s, true);
        let r = renderer.residency(material.id()).expect("seen");
        let (w, h) = r.resident_image_size;
        println!(
            "| {:.1} | {w}x{h} (mip {}) | {} | {:.1} | {:.1} % |",
            s.camera.position.distance(s.camera.target),
            r.base_level,
            r.resident_lights.len(),
            r.resident_bytes as f64 / 1048576.0,
            100.0 * r.resident_bytes as f64 / r.full_bytes as f64
        );
    }
}
