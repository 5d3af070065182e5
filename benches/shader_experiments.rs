//! Benchmark (not a test): where the BTF programs' frame time goes, by taking parts out. Each
//! experiment edits the resolved WGSL of a program (a text substitution of the committed
//! shader), times it against the GGX shader as `frame_time` does, and prints a table. The edits
//! drop correctness (constant taps, no fetches): they only locate the cost, and back what
//! `docs/benchmarks.md` says bounds the targets on this adapter.
//!
//! The quantised rows take local PCA's 250:1 form apart: the decode of footprints that cross
//! clusters, and the light axis. The last rows take the environment modes apart under the built-in sky, against the GGX
//! shader under it: fitted mode (its dome, its sun, the scene's light summed in its pass) and
//! progressive mode at one direction per frame (the direction, its radiance, the scene's light;
//! what is left is the material's maps, the sample target and the resolve pass).
//!
//! `cargo bench --bench shader_experiments` (`BTF_BENCH_FRAMES`, default 20). An edit whose text
//! is no longer in the shader is reported and fails the run: update it with the shader.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a benchmark stops at its first failure, and its table of rows reads as one list"
)]

use btf_core::AngularMode;
use btf_core::synth::MaterialKind;
use btf_core::{SampleOptions, SpatialFilter};
use render::demo::builtin_material;
use render::shaders::{Program, program_source};
use render::timing::{FrameTimer, reference_pbr, sphere_scene};
use render::{Material, RenderOptions, Renderer};
use std::sync::Arc;

/// One text substitution.
type Edit = (&'static str, &'static str);

/// A constant tap: index `i`, weight 1 (the map fetch and its unpacking gone).
const NO_LIGHT_MAP: Edit = (
    "let lt = lookup(light, MAP_LAYER_LIGHT + LIGHT_MODE, LIGHT_MODE, btf.map_resolution);",
    "var lt: Taps; lt.index = vec4<u32>(1u); lt.weight = vec4<f32>(1.0, 0.0, 0.0, 0.0); \
     lt.count = 1u; lt.fade = 1.0;",
);
const NO_VIEW_MAP: Edit = (
    "let vt = lookup(view, MAP_LAYER_VIEW + VIEW_MODE, VIEW_MODE, btf.map_resolution);",
    "var vt: Taps; vt.index = vec4<u32>(u32(view.x * 8.0 + 8.0)); \
     vt.weight = vec4<f32>(1.0, 0.0, 0.0, 0.0); vt.count = 1u; vt.fade = 1.0;",
);
const ONE_FIXED_FETCH: Edit = (
    "s.radiance += sample_btf(in.uv, lod, local, view) * inc.radiance;",
    "s.radiance += textureLoad(slices, vec2<u32>(in.uv * 500.0), 0u, 0).rgb * inc.radiance \
     + local * 0.001;",
);
const NO_BILINEAR_TAPS: Edit = (
    "value = textureSampleLevel(slices, slice_sampler, coord, layers[i], 0.0).rgb;",
    "value = vec3<f32>(coord, f32(layers[i]));",
);
const NO_MAP_TAPS: Edit = (
    "return textureSampleLevel(spatial_maps, map_sampler, tex, layer, 0.0);",
    "return vec4<f32>(tex, f32(layer) * 0.01, 0.5);",
);
const NO_COEFFICIENT_LOADS: Edit = (
    "return textureLoad(coefficients, vec2<u32>(t % COEFFICIENT_WIDTH, t / COEFFICIENT_WIDTH), 0);",
    "return vec4<u32>(t * 7u, t * 13u, t, 0x3c003c00u);",
);
/// Quantised terms with every footprint taken as one cluster's (the taps of other clusters
/// skipped), or their coefficients taken as the first texel's cluster's (their maps still read).
const ONE_CLUSTER_FOOTPRINTS: Edit = (
    "            if clusters[t] == clusters[0] {\n                continue;",
    "            if true {\n                continue;",
);
const NO_SECOND_BLEND: Edit = (
    "                other = quantised_blend(clusters[t], g, lt, vt, light_taps, view_taps);",
    "                other = c * 1.01;",
);
/// The factorised program's light lookup replaced by a constant tap (what a light contracted
/// once per frame would leave a fragment: issue 29).
const NO_FACTORISED_LIGHT_MAP: Edit = (
    "let lt = lookup(light, MAP_LAYER_LIGHT + LIGHT_MODE, LIGHT_MODE, factors.map_resolution);",
    "var lt: Taps; lt.index = vec4<u32>(1u); lt.weight = vec4<f32>(1.0, 0.0, 0.0, 0.0); \
     lt.count = 1u; lt.fade = 1.0;",
);
/// Fitted mode without the dome (the moments' sum), the sun, or the scene's first light.
const NO_DOME: [Edit; 2] = [
    (
        "encoded += (p[0] + p[6]) * moment_term(",
        "encoded += vec3<f32>(f32(texel)); /* (p[0] + p[6]) * moment_term(",
    ),
    (
        "moment_term(first + 8u * stride, texel, moment_taps, moment_count, pair);",
        "moment_term(first + 8u * stride, texel, moment_taps, moment_count, pair); */",
    ),
];
const NO_SUN: Edit = (
    "if !any(sun > vec3<f32>(0.0)) || intensity == 0.0 {",
    "if true {",
);
const NO_FIRST_LIGHT: Edit = ("if !any(radiance0 > vec3<f32>(0.0)) {", "if true {");
/// Progressive mode without its direction (the coefficient sum and decode), or that direction's
/// environment radiance (a stand-in); NO_FIRST_LIGHT takes its scene light out.
const NO_DIRECTION: Edit = ("if !(q.w > 0.0) {", "if true {");
const NO_RADIANCE: Edit = (
    "d.energy = environment_radiance(world, environment_lod(cell.y)) * (q.w * intensity);",
    "d.energy = (world + vec3<f32>(cell.y)) * (q.w * intensity);",
);
/// The equirectangular map's direction-to-uv (an atan2 and an acos) replaced by a stand-in.
const NO_EQUIRECT_TRIG: [Edit; 2] = [
    (
        "let azimuth = atan2(-d.z, d.x);",
        "let azimuth = d.x * 3.0 - d.z;",
    ),
    (
        "let v = acos(clamp(d.y, -1.0, 1.0)) / PI;",
        "let v = 0.5 - 0.5 * d.y;",
    ),
];

struct Experiment {
    what: &'static str,
    edits: &'static [Edit],
}

fn main() {
    let frames: usize = std::env::var("BTF_BENCH_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let mut renderer = Renderer::headless()
        .expect("a GPU adapter (lavapipe: apt-get install mesa-vulkan-drivers)");
    let timer = FrameTimer::new(&mut renderer, 1280, 720);
    println!(
        "shader experiments at 1280x720, {} ({}), fastest of {frames} frames interleaved with \
         the GGX shader's, sphere covering the frame",
        renderer.context().describe(),
        FrameTimer::clock(&renderer)
    );
    println!("| program and mode | experiment | ms | x PBR |");
    println!("|---|---|---:|---:|");
    let fabric = Material::Btf(builtin_material(MaterialKind::Fabric, 128).expect("built-in"));
    let mode = |a, spatial| RenderOptions {
        sampling: SampleOptions {
            view: a,
            light: a,
            spatial,
            ..Default::default()
        },
        ..Default::default()
    };
    let nearest = mode(AngularMode::Nearest, SpatialFilter::Nearest);
    let full = mode(AngularMode::Interpolated, SpatialFilter::Bilinear);
    let mut stale = Vec::new();
    // The environment modes' rows: both sides under the built-in sky (the GGX shader's split
    // sum; exact mode for it, which progressive mode would otherwise accumulate).
    use btf_core::environment::EnvironmentMode;
    let sky = Arc::new(btf_core::environment::Environment::sky());
    let under = |mut scene: render::Scene, mode: Option<EnvironmentMode>| {
        if let Some(mode) = mode {
            scene.environment = Some(render::SceneEnvironment {
                light: btf_core::environment::EnvironmentLight {
                    mode,
                    ..Default::default()
                },
                ..render::SceneEnvironment::new(sky.clone())
            });
        }
        scene
    };
    let mut run = |renderer: &mut Renderer,
                   label: &str,
                   program: Program,
                   material: &Material,
                   (options, mode): (RenderOptions, Option<EnvironmentMode>),
                   experiments: &[Experiment]| {
        let scene = under(sphere_scene(material.clone(), options), mode);
        let exact = mode.map(|_| EnvironmentMode::Exact);
        let reference = under(sphere_scene(reference_pbr(), options), exact);
        let original = program_source(program).expect("the program resolves");
        for e in experiments {
            let mut source = original.clone();
            for (from, to) in e.edits {
                if !source.contains(from) {
                    stale.push(format!("{}: '{from}'", e.what));
                }
                source = source.replace(from, to);
            }
            renderer.override_shader(program, source);
            let (ms, pbr) = timer
                .interleaved_ms(renderer, &scene, &reference, frames)
                .expect("frame");
            for l in renderer.take_log() {
                stale.push(format!("{}: {}", e.what, l.note));
            }
            println!("| {label} | {} | {ms:.2} | {:.2} |", e.what, ms / pbr);
        }
        renderer.override_shader(program, original);
    };
    run(
        &mut renderer,
        "image BTF, nearest / nearest / nearest",
        Program::Btf,
        &fabric,
        (nearest, None),
        &[
            Experiment {
                what: "as committed",
                edits: &[],
            },
            Experiment {
                what: "light lookup replaced by a constant tap",
                edits: &[NO_LIGHT_MAP],
            },
            Experiment {
                what: "both lookups replaced by constant taps",
                edits: &[NO_LIGHT_MAP, NO_VIEW_MAP],
            },
            Experiment {
                what: "the whole lookup replaced by one fixed texel fetch",
                edits: &[ONE_FIXED_FETCH],
            },
        ],
    );
    run(
        &mut renderer,
        "image BTF, interpolated / interpolated / bilinear",
        Program::Btf,
        &fabric,
        (full, None),
        &[
            Experiment {
                what: "as committed",
                edits: &[],
            },
            Experiment {
                what: "no texture taps (the blend of the lookup's coordinates)",
                edits: &[NO_BILINEAR_TAPS],
            },
        ],
    );
    let factorised = factorised_fabric(16);
    for (label, options) in [
        ("factorised rank 16, nearest / nearest / nearest", nearest),
        (
            "factorised rank 16, interpolated / interpolated / bilinear",
            full,
        ),
    ] {
        run(
            &mut renderer,
            label,
            Program::Factorised,
            &factorised,
            (options, None),
            &[
                Experiment {
                    what: "as committed",
                    edits: &[],
                },
                Experiment {
                    what: "no spatial map taps",
                    edits: &[NO_MAP_TAPS],
                },
                Experiment {
                    what: "no coefficient loads",
                    edits: &[NO_COEFFICIENT_LOADS],
                },
                Experiment {
                    what: "neither",
                    edits: &[NO_MAP_TAPS, NO_COEFFICIENT_LOADS],
                },
            ],
        );
    }
    // Quantised local PCA, the frontier's 250:1 form (64 clusters of rank 8, 8-bit maps): where
    // its full interpolation goes.
    run(
        &mut renderer,
        "quantised 64 x 8, interpolated / interpolated / bilinear",
        Program::Factorised,
        &quantised_fabric(),
        (full, None),
        &[
            Experiment {
                what: "as committed",
                edits: &[],
            },
            Experiment {
                what: "footprints of other clusters' texels: coefficients not blended again",
                edits: &[NO_SECOND_BLEND],
            },
            Experiment {
                what: "every footprint taken as one cluster's",
                edits: &[ONE_CLUSTER_FOOTPRINTS],
            },
            Experiment {
                what: "light lookup replaced by a constant tap",
                edits: &[NO_FACTORISED_LIGHT_MAP],
            },
            Experiment {
                what: "one cluster's footprints and a constant light tap",
                edits: &[ONE_CLUSTER_FOOTPRINTS, NO_FACTORISED_LIGHT_MAP],
            },
        ],
    );
    // The environment modes as the frame-time bench's environment rows take them: interpolated
    // light taps.
    let light = |view, spatial| RenderOptions {
        sampling: SampleOptions {
            view,
            light: AngularMode::Interpolated,
            spatial,
            ..Default::default()
        },
        ..Default::default()
    };
    let fitted: &[Experiment] = &[
        Experiment {
            what: "as committed",
            edits: &[],
        },
        Experiment {
            what: "no dome (the moments' sum)",
            edits: &NO_DOME,
        },
        Experiment {
            what: "no sun",
            edits: &[NO_SUN],
        },
        Experiment {
            what: "no scene light",
            edits: &[NO_FIRST_LIGHT],
        },
        Experiment {
            what: "none of the three",
            edits: &[NO_DOME[0], NO_DOME[1], NO_SUN, NO_FIRST_LIGHT],
        },
    ];
    let progressive: &[Experiment] = &[
        Experiment {
            what: "as committed",
            edits: &[],
        },
        Experiment {
            what: "no environment radiance read (a stand-in from the direction)",
            edits: &[NO_RADIANCE],
        },
        Experiment {
            what: "its direction to the map's uv without trigonometry",
            edits: &NO_EQUIRECT_TRIG,
        },
        Experiment {
            what: "no direction",
            edits: &[NO_DIRECTION],
        },
        Experiment {
            what: "no scene light",
            edits: &[NO_FIRST_LIGHT],
        },
        Experiment {
            what: "neither the direction nor the scene light",
            edits: &[NO_DIRECTION, NO_FIRST_LIGHT],
        },
    ];
    for (name, mode, experiments) in [
        ("fitted", EnvironmentMode::Fitted, fitted),
        (
            "progressive, 1 / frame,",
            EnvironmentMode::Progressive { per_frame: 1 },
            progressive,
        ),
    ] {
        for (sampling, view, spatial) in [
            (
                "nearest / interpolated / nearest",
                AngularMode::Nearest,
                SpatialFilter::Nearest,
            ),
            (
                "interpolated / interpolated / bilinear",
                AngularMode::Interpolated,
                SpatialFilter::Bilinear,
            ),
        ] {
            run(
                &mut renderer,
                &format!("factorised rank 16 {name} under the sky (x GGX under it), {sampling}"),
                Program::Factorised,
                &factorised,
                (light(view, spatial), Some(mode)),
                experiments,
            );
        }
    }
    if !stale.is_empty() {
        eprintln!("stale experiments (update them with the shaders):");
        for s in &stale {
            eprintln!("  {s}");
        }
        std::process::exit(1);
    }
}

/// Fabric at 128 x 128 on UTIA 81 x 81, captured whole (once).
fn fabric_128() -> &'static btf_core::Btf {
    use btf_core::synth::{SynthSource, capture};
    static FABRIC: std::sync::OnceLock<btf_core::Btf> = std::sync::OnceLock::new();
    FABRIC.get_or_init(|| {
        let source = SynthSource::new(
            MaterialKind::Fabric,
            1,
            btf_core::LayoutSpec::Utia81,
            btf_core::LayoutSpec::Utia81,
            128,
            btf_core::Encoding::Srgb8,
        )
        .expect("synthetic fabric");
        let all: Vec<u32> = (0..81).collect();
        capture(&source, &all).expect("capture")
    })
}

/// [`fabric_128`] quantised: 64 clusters of rank 8, 8-bit maps.
fn quantised_fabric() -> Material {
    use btf_core::factor::{QuantiseOptions, quantise};
    let factors = quantise(fabric_128(), &QuantiseOptions::default(), &|| {}).expect("quantise");
    Material::Factorised(render::FactorisedMaterial::new(
        "fabric q8 64x8",
        Arc::new(factors),
        2.0,
    ))
}

/// [`fabric_128`] factorised at `rank`.
fn factorised_fabric(rank: u32) -> Material {
    use btf_core::factor::{CompressOptions, compress};
    let options = CompressOptions {
        rank,
        ..CompressOptions::default()
    };
    let factors = Arc::new(compress(fabric_128(), &options, &|| {}).expect("compress"));
    Material::Factorised(render::FactorisedMaterial::new(
        format!("fabric k{rank}"),
        factors,
        2.0,
    ))
}
