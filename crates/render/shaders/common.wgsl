// Shared by every pipeline: the frame, light and object uniforms and the environment's
// bindings, the vertex stage, and the fragment entry points of the programs that define
// `fn shade(in: VertexOut) -> Shaded`; with its pieces, each the twin of a btf-core module:
// frame.wgsl (tangent frames), light.wgsl (lights), environment.wgsl (the environment's lookup
// and split sum), tonemap.wgsl (tone curves and sRGB).
// Keep in sync with crates/render/src/gpu_data.rs (structs, codes, bindings).

const PI: f32 = 3.14159265358979;
const TAU: f32 = 6.28318530717959;
const MAX_LIGHTS: u32 = 8u;

const OUTPUT_DISPLAY: u32 = 0u;   // tone-mapped, display-encoded
const OUTPUT_LINEAR: u32 = 1u;    // linear radiance (HDR readback)
const OUTPUT_UV_LOD: u32 = 2u;    // (u, v, mip lod, 1) in BTF texture space
const OUTPUT_LIGHT0: u32 = 3u;    // first light's direction in the tangent frame
const OUTPUT_VIEW: u32 = 4u;      // view direction in the tangent frame

const TONE_NONE: u32 = 0u;
const TONE_HEJL: u32 = 1u;
const TONE_ACES: u32 = 2u;

const ENV_NONE: u32 = 0u;        // no environment light
const ENV_EXACT: u32 = 1u;       // every quadrature direction, every frame
const ENV_PROGRESSIVE: u32 = 2u; // a few per pixel per frame, accumulated by the resolve pass
const ENV_FITTED: u32 = 3u;      // the sun as a light, a quadratic for the rest (environment::fit)

// What fs_main writes, how it tone-maps and how materials take the environment's light:
// pipeline-overridable, so only one path is compiled.
override OUTPUT: u32 = OUTPUT_DISPLAY;
override TONE_MAP: u32 = TONE_NONE;
override ENVIRONMENT: u32 = ENV_NONE;

const LIGHT_DIRECTIONAL: u32 = 0u;
const LIGHT_POINT: u32 = 1u;
const LIGHT_SPOT: u32 = 2u;

struct Frame {
    view_proj: mat4x4<f32>,
    // World from clip (the background's rays).
    inverse_view_proj: mat4x4<f32>,
    camera_position: vec4<f32>,
    // Origin of the thesis's "simple view vector" (scene origin); w = 1 when it is on.
    simple_view_origin: vec4<f32>,
    // Rotation (turns), intensity (0 without an environment), a base texel's solid angle at the
    // equator (sr), the background's mip level.
    environment: vec4<f32>,
    exposure: f32,
    light_count: u32,
    // Progressive mode: frames accumulated before this one, and directions per pixel per frame.
    progressive_frame: u32,
    progressive_per_frame: u32,
}

struct Light {
    // Directional: direction the light travels (world). Point/spot: position.
    position_or_direction: vec4<f32>,
    // Spot axis (direction the light travels).
    spot_direction: vec4<f32>,
    // Linear RGB times intensity.
    radiance: vec4<f32>,
    // LIGHT_*.
    kind: u32,
    cos_inner: f32,
    cos_outer: f32,
    _pad: u32,
}

struct Lights {
    items: array<Light, 8>,
}

struct Object {
    model: mat4x4<f32>,
    // Inverse transpose of the model matrix's upper 3x3 (in a mat4 for alignment).
    normal_matrix: mat4x4<f32>,
}

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<uniform> lights: Lights;
// Equirectangular, rows from the zenith, with its mip chain (repeat in u, clamp in v, trilinear).
@group(0) @binding(2) var environment_map: texture_2d<f32>;
@group(0) @binding(3) var environment_sampler: sampler;
// The split-sum approximation's parts (btf-core pbr.rs SplitSum): the GGX-prefiltered map
// (roughness level / (SPECULAR_LEVELS - 1) at mip level), the directional albedo table and the
// irradiance's SH coefficients; with them the fitted mode's sun and quadratic.
@group(0) @binding(4) var specular_map: texture_2d<f32>;
@group(0) @binding(5) var albedo_table: texture_2d<f32>;
@group(0) @binding(6) var<uniform> environment_terms: EnvironmentTerms;

const SPECULAR_LEVELS: u32 = 6u;
const LUT_SIZE: u32 = 32u;

// Map coordinates, without intensity.
struct EnvironmentTerms {
    // Bands 0 to 2, convolved with the cosine lobe; RGB in xyz.
    irradiance_sh: array<vec4<f32>, 9>,
    // environment::Quadratic::coefficients of the radiance without the sun; RGB in xyz.
    radiance_quadratic: array<vec4<f32>, 10>,
    // Towards the sun (unit).
    sun_direction: vec4<f32>,
    // The sun as a directional light's radiance (zero without a sun).
    sun_radiance: vec4<f32>,
}
@group(1) @binding(0) var<uniform> object: Object;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) tangent: vec4<f32>,
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world_position: vec3<f32>,
    @location(1) world_normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) world_tangent: vec4<f32>,
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let world = object.model * vec4<f32>(v.position, 1.0);
    out.clip = frame.view_proj * world;
    out.world_position = world.xyz;
    // Normals with the inverse transpose and w = 0; tangents with the model matrix, w = 0.
    out.world_normal = (object.normal_matrix * vec4<f32>(v.normal, 0.0)).xyz;
    out.world_tangent = vec4<f32>((object.model * vec4<f32>(v.tangent.xyz, 0.0)).xyz, v.tangent.w);
    out.uv = v.uv;
    return out;
}

#include "frame.wgsl"
#include "light.wgsl"
#include "environment.wgsl"
#include "tonemap.wgsl"

// ---- fragment entry points ----

// What a program's `shade` computes for a fragment: the radiance and the inputs of its lookup.
struct Shaded {
    radiance: vec3<f32>,
    // (u, v, mip lod) in BTF texture space.
    uv_lod: vec3<f32>,
    // First light's direction in the tangent frame.
    light0: vec3<f32>,
    // View direction in the tangent frame.
    view: vec3<f32>,
}

// The fragment output for OUTPUT.
fn finish(s: Shaded) -> vec4<f32> {
    if OUTPUT == OUTPUT_LINEAR {
        return vec4<f32>(s.radiance, 1.0);
    }
    if OUTPUT == OUTPUT_UV_LOD {
        return vec4<f32>(s.uv_lod, 1.0);
    }
    if OUTPUT == OUTPUT_LIGHT0 {
        return vec4<f32>(s.light0, 1.0);
    }
    if OUTPUT == OUTPUT_VIEW {
        return vec4<f32>(s.view, 1.0);
    }
    return vec4<f32>(tone_map(s.radiance), 1.0);
}

// Every output of one fragment at once (the pixel inspector's single-pixel pass).
struct Inspected {
    @location(0) radiance: vec4<f32>,
    @location(1) uv_lod: vec4<f32>,
    @location(2) light0: vec4<f32>,
    @location(3) view: vec4<f32>,
}

fn inspected(s: Shaded) -> Inspected {
    return Inspected(
        vec4<f32>(s.radiance, 1.0),
        vec4<f32>(s.uv_lod, 1.0),
        vec4<f32>(s.light0, 1.0),
        vec4<f32>(s.view, 1.0),
    );
}
