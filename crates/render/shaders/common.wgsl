// Shared by every pipeline: frame and light uniforms, the environment's lookup, the vertex
// stage, tangent frames, tone mapping and the sRGB encoding, and the fragment entry points of
// the programs that define `fn shade(in: VertexOut) -> Shaded`.
// Keep in sync with crates/render/src/gpu_data.rs (structs, codes, bindings), btf-core frame.rs
// (tangent frame), btf-core environment.rs (the lookup, the pixel hash) and btf-core
// tonemap.rs (curves).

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

// ---- tangent frames (btf-core frame.rs) ----

struct TangentFrame {
    t: vec3<f32>,
    b: vec3<f32>,
    n: vec3<f32>,
}

fn try_normalize(v: vec3<f32>) -> vec4<f32> {
    // Returns (unit vector, 1) or (0, 0) when v is zero or not finite.
    let scale = max(max(abs(v.x), abs(v.y)), abs(v.z));
    if !(scale > 0.0) || scale > 3.0e38 {
        return vec4<f32>(0.0);
    }
    let s = v / scale;
    return vec4<f32>(s / length(s), 1.0);
}

fn fallback_tangent(n: vec3<f32>) -> vec3<f32> {
    var sign = 1.0;
    if n.z < 0.0 {
        sign = -1.0;
    }
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
}

fn tangent_frame(normal: vec3<f32>, tangent: vec3<f32>, bitangent_sign: f32) -> TangentFrame {
    var f: TangentFrame;
    let nn = try_normalize(normal);
    f.n = select(vec3<f32>(0.0, 0.0, 1.0), nn.xyz, nn.w > 0.5);
    let tt = try_normalize(tangent);
    var t = fallback_tangent(f.n);
    if tt.w > 0.5 {
        let ortho = tt.xyz - f.n * dot(f.n, tt.xyz);
        if dot(ortho, ortho) > 1e-6 {
            t = normalize(ortho);
        }
    }
    f.t = t;
    var sign = 1.0;
    if bitangent_sign < 0.0 {
        sign = -1.0;
    }
    f.b = cross(f.n, t) * sign;
    return f;
}

fn to_tangent(f: TangentFrame, world: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(world, f.t), dot(world, f.b), dot(world, f.n));
}

// ---- lights ----

// Direction towards the light from `p` (world, unit) and the radiance arriving there.
struct Incoming {
    direction: vec3<f32>,
    radiance: vec3<f32>,
}

fn incoming(light: Light, p: vec3<f32>) -> Incoming {
    var i: Incoming;
    if light.kind == LIGHT_DIRECTIONAL {
        i.direction = normalize(-light.position_or_direction.xyz);
        i.radiance = light.radiance.rgb;
        return i;
    }
    let to_light = light.position_or_direction.xyz - p;
    let d2 = max(dot(to_light, to_light), 1e-8);
    i.direction = to_light * inverseSqrt(d2);
    var falloff = 1.0 / d2;
    if light.kind == LIGHT_SPOT {
        let c = dot(-i.direction, normalize(light.spot_direction.xyz));
        falloff = falloff * smoothstep(light.cos_outer, light.cos_inner, c);
    }
    i.radiance = light.radiance.rgb * falloff;
    return i;
}

fn view_direction(world_position: vec3<f32>) -> vec3<f32> {
    var origin = world_position;
    if frame.simple_view_origin.w > 0.5 {
        origin = frame.simple_view_origin.xyz;
    }
    return normalize(frame.camera_position.xyz - origin);
}

// ---- the environment (btf-core environment.rs) ----

// environment::direction_to_uv with the frame's rotation.
fn environment_uv(world: vec3<f32>) -> vec2<f32> {
    let nd = try_normalize(world);
    let d = select(vec3<f32>(0.0, 1.0, 0.0), nd.xyz, nd.w > 0.5);
    let azimuth = atan2(-d.z, d.x);
    let u = wrap_unit(azimuth / TAU + frame.environment.x);
    let v = acos(clamp(d.y, -1.0, 1.0)) / PI;
    return vec2<f32>(u, v);
}

// Environment::radiance: the map towards world direction `world` at `lod`, without intensity.
fn environment_radiance(world: vec3<f32>, lod: f32) -> vec3<f32> {
    return textureSampleLevel(environment_map, environment_sampler, environment_uv(world), max(lod, 0.0)).rgb;
}

// SplitSum::specular's radiance.
fn specular_radiance(world: vec3<f32>, lod: f32) -> vec3<f32> {
    return textureSampleLevel(specular_map, environment_sampler, environment_uv(world), max(lod, 0.0)).rgb;
}

// SplitSum::irradiance: at world normal `n`, for the environment as turned.
fn environment_irradiance(n: vec3<f32>) -> vec3<f32> {
    let nn = try_normalize(n);
    let d = to_map(select(vec3<f32>(0.0, 1.0, 0.0), nn.xyz, nn.w > 0.5));
    let basis = array<f32, 9>(
        0.282095,
        0.488603 * d.y,
        0.488603 * d.z,
        0.488603 * d.x,
        1.092548 * d.x * d.y,
        1.092548 * d.y * d.z,
        0.315392 * (3.0 * d.z * d.z - 1.0),
        1.092548 * d.x * d.z,
        0.546274 * (d.x * d.x - d.y * d.y),
    );
    var e = vec3<f32>(0.0);
    for (var k = 0u; k < 9u; k++) {
        e += basis[k] * environment_terms.irradiance_sh[k].xyz;
    }
    return max(e, vec3<f32>(0.0));
}

// pbr::rotate_azimuth by the frame's rotation: world to the map's (unrotated) coordinates.
fn to_map(d: vec3<f32>) -> vec3<f32> {
    let angle = frame.environment.x * TAU;
    let s = sin(angle);
    let c = cos(angle);
    return vec3<f32>(d.x * c + d.z * s, d.y, d.z * c - d.x * s);
}

// aᵀ M e for the symmetric M whose entries are `xx .. yz` (RGB each).
fn symmetric_form(a: vec3<f32>, e: vec3<f32>, xx: vec3<f32>, yy: vec3<f32>, zz: vec3<f32>, xy: vec3<f32>, xz: vec3<f32>, yz: vec3<f32>) -> vec3<f32> {
    return a.x * (e.x * xx + e.y * xy + e.z * xz) + a.y * (e.x * xy + e.y * yy + e.z * yz)
        + a.z * (e.x * xz + e.y * yz + e.z * zz);
}

// environment::Quadratic::in_frame of the fitted radiance, for the frame with map-coordinate
// columns `t, b, n` (unit), without intensity. Written out: no index is dynamic.
fn quadratic_in_frame(t: vec3<f32>, b: vec3<f32>, n: vec3<f32>) -> array<vec3<f32>, 10> {
    let q = environment_terms.radiance_quadratic;
    let lx = q[1].xyz;
    let ly = q[2].xyz;
    let lz = q[3].xyz;
    // M of dᵀ M d: the squares' coefficients, and half the cross terms'.
    let xx = q[4].xyz;
    let yy = q[5].xyz;
    let zz = q[6].xyz;
    let xy = q[7].xyz * 0.5;
    let xz = q[8].xyz * 0.5;
    let yz = q[9].xyz * 0.5;
    return array<vec3<f32>, 10>(
        q[0].xyz,
        lx * t.x + ly * t.y + lz * t.z,
        lx * b.x + ly * b.y + lz * b.z,
        lx * n.x + ly * n.y + lz * n.z,
        symmetric_form(t, t, xx, yy, zz, xy, xz, yz),
        symmetric_form(b, b, xx, yy, zz, xy, xz, yz),
        symmetric_form(n, n, xx, yy, zz, xy, xz, yz),
        2.0 * symmetric_form(t, b, xx, yy, zz, xy, xz, yz),
        2.0 * symmetric_form(t, n, xx, yy, zz, xy, xz, yz),
        2.0 * symmetric_form(b, n, xx, yy, zz, xy, xz, yz),
    );
}

// SplitSum::albedo: (A, B) at (n.v, roughness), kept inside the table's texel centres.
fn specular_albedo(n_dot_v: f32, roughness: f32) -> vec2<f32> {
    let half = 0.5 / f32(LUT_SIZE);
    let uv = vec2<f32>(clamp(n_dot_v, half, 1.0 - half), clamp(roughness, half, 1.0 - half));
    return textureSampleLevel(albedo_table, environment_sampler, uv, 0.0).xy;
}

// Into [0, 1) (btf-core's wrap of texture coordinates).
fn wrap_unit(x: f32) -> f32 {
    let f = x - floor(x);
    return select(f, 0.0, f >= 1.0);
}

// environment::lod_for: the level whose texels cover a cell of `solid_angle_sr`.
fn environment_lod(solid_angle_sr: f32) -> f32 {
    let ratio = solid_angle_sr / frame.environment.z;
    return select(0.0, 0.5 * log2(ratio), ratio > 0.0);
}

// environment::pixel_offset.
fn pixel_offset(pixel: vec2<u32>) -> u32 {
    var h = (pixel.x * 0x8da6b343u) ^ (pixel.y * 0xd8163841u);
    h ^= h >> 15u;
    h *= 0x2c1b3c6du;
    h ^= h >> 12u;
    return h;
}

// ---- tone mapping (btf-core tonemap.rs) ----

fn sanitize(x: f32) -> f32 {
    // NaN fails both comparisons and becomes 0.
    if x > 0.0 {
        return min(x, 3.0e38);
    }
    return 0.0;
}

fn srgb_encode(linear: f32) -> f32 {
    let x = min(sanitize(linear), 1.0);
    if x <= 0.0031308 {
        return 12.92 * x;
    }
    return 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

fn hejl_burgess_dawson(x: f32) -> f32 {
    let c = max(sanitize(x) - 0.004, 0.0);
    if c > 1e6 {
        return 1.0;
    }
    return clamp(c * (6.2 * c + 0.5) / (c * (6.2 * c + 1.7) + 0.06), 0.0, 1.0);
}

fn rrt_odt(v: f32) -> f32 {
    if v > 1e6 {
        return 1.0 / 0.983729;
    }
    let a = v * (v + 0.0245786) - 0.000090537;
    let b = v * (0.983729 * v + 0.432951) + 0.238081;
    return a / b;
}

fn aces_fitted(rgb: vec3<f32>) -> vec3<f32> {
    let c = vec3<f32>(sanitize(rgb.r), sanitize(rgb.g), sanitize(rgb.b));
    let v = vec3<f32>(
        0.59719 * c.r + 0.35458 * c.g + 0.04823 * c.b,
        0.07600 * c.r + 0.90834 * c.g + 0.01566 * c.b,
        0.02840 * c.r + 0.13383 * c.g + 0.83777 * c.b,
    );
    let w = vec3<f32>(rrt_odt(v.r), rrt_odt(v.g), rrt_odt(v.b));
    let o = vec3<f32>(
        1.60475 * w.r - 0.53108 * w.g - 0.07367 * w.b,
        -0.10208 * w.r + 1.10813 * w.g - 0.00605 * w.b,
        -0.00327 * w.r - 0.07276 * w.g + 1.07602 * w.b,
    );
    return vec3<f32>(min(sanitize(o.r), 1.0), min(sanitize(o.g), 1.0), min(sanitize(o.b), 1.0));
}

fn tone_map(rgb: vec3<f32>) -> vec3<f32> {
    let e = sanitize(frame.exposure);
    let s = vec3<f32>(sanitize(sanitize(rgb.r) * e), sanitize(sanitize(rgb.g) * e), sanitize(sanitize(rgb.b) * e));
    if TONE_MAP == TONE_HEJL {
        return vec3<f32>(hejl_burgess_dawson(s.r), hejl_burgess_dawson(s.g), hejl_burgess_dawson(s.b));
    }
    var m = s;
    if TONE_MAP == TONE_ACES {
        m = aces_fitted(s);
    }
    return vec3<f32>(srgb_encode(m.r), srgb_encode(m.g), srgb_encode(m.b));
}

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
