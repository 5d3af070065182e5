// Factorised BTF materials: the GPU twin of btf_core::factor::FactorisedBtf::sample_weighted with
// the weights of the lookup maps (angular.wgsl). Every light is resident: `rank` RGB spatial maps
// and `rank` angular coefficients per (light, view) pair. Terms go in groups of four: a group's
// coefficients are four half floats (two groups to an rgba32uint texel) and its maps' twelve
// channels fill three rgba16float layers. The coefficients of the pairs the maps choose are
// blended first (the decoding is linear in them), then the group's three layers are fetched once.
// Keep in sync with crates/render/src/gpu_data.rs (FactorParams, the codes) and factored.rs.
#include "shade_entry.wgsl"
#include "angular.wgsl"

const SPACE_SRGB: u32 = 0u;
const SPACE_LINEAR: u32 = 1u;
// Texels per row of the coefficient texture (a power of two: addressing by shifts).
const COEFFICIENT_WIDTH: u32 = 2048u;

override FACTOR_SPACE: u32 = SPACE_SRGB;

struct FactorParams {
    // Mesh uv times this is BTF uv (tiling).
    uv_scale: f32,
    // Groups of four terms (rank / 4, rounded up; missing terms are zero).
    groups: u32,
    map_resolution: u32,
    // View directions (pairs are numbered light * views + view).
    views: u32,
    image_width: u32,
    image_height: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(2) @binding(0) var<uniform> factors: FactorParams;
@group(2) @binding(1) var lookup_maps: texture_2d_array<u32>;
// Pair p's groups 2t and 2t + 1 at texel t' = p * ceil(groups / 2) + t, (t' % COEFFICIENT_WIDTH,
// t' / COEFFICIENT_WIDTH): xy the first group's four halves, zw the second's.
@group(2) @binding(2) var coefficients: texture_2d<u32>;
// Group g's maps in layers 3g .. 3g + 2: term 4g + j's RGB are channels 3j .. 3j + 2.
@group(2) @binding(3) var spatial_maps: texture_2d_array<f32>;
@group(2) @binding(4) var map_sampler: sampler;

// FactorSpace::decode: the factor space to linear, never negative or NaN.
fn decode_space(x: f32) -> f32 {
    if FACTOR_SPACE == SPACE_SRGB {
        let e = min(sanitize(x), 1.0);
        if e <= 0.04045 {
            return e / 12.92;
        }
        return pow((e + 0.055) / 1.055, 2.4);
    }
    return sanitize(x);
}

// The four coefficients of group `group` of `pair`.
fn coefficient_group(pair: u32, group: u32) -> vec4<f32> {
    let t = pair * ((factors.groups + 1u) / 2u) + group / 2u;
    let packed = textureLoad(coefficients, vec2<u32>(t % COEFFICIENT_WIDTH, t / COEFFICIENT_WIDTH), 0);
    let words = select(packed.xy, packed.zw, group % 2u == 1u);
    return vec4<f32>(unpack2x16float(words.x), unpack2x16float(words.y));
}

// Layer `layer` of the maps at the fragment (factor space).
fn spatial(layer: u32, tex: vec2<f32>, texel: vec2<u32>) -> vec4<f32> {
    if SPATIAL == SPATIAL_NEAREST {
        return textureLoad(spatial_maps, texel, layer, 0);
    }
    return textureSampleLevel(spatial_maps, map_sampler, tex, layer, 0.0);
}

fn sample_factored(uv_mesh: vec2<f32>, light: vec3<f32>, view: vec3<f32>) -> vec3<f32> {
    let lt = lookup(light, MAP_LAYER_LIGHT + LIGHT_MODE, LIGHT_MODE, factors.map_resolution);
    let vt = lookup(view, MAP_LAYER_VIEW + VIEW_MODE, VIEW_MODE, factors.map_resolution);
    let scale = horizon_scale(light, lt, vt);
    if scale == 0.0 {
        return vec3<f32>(0.0);
    }
    let uv = uv_mesh * factors.uv_scale;
    let wrapped = vec2<f32>(wrap_unit(uv.x), wrap_unit(uv.y));
    let tex = vec2<f32>(wrapped.x, 1.0 - wrapped.y);
    let column = min(u32(wrapped.x * f32(factors.image_width)), factors.image_width - 1u);
    let row_from_bottom = min(u32(wrapped.y * f32(factors.image_height)), factors.image_height - 1u);
    let texel = vec2<u32>(column, factors.image_height - 1u - row_from_bottom);
    // In nearest modes the tap counts are the constant 1 (the loops unroll).
    let light_taps = select(lt.count, 1u, LIGHT_MODE == MODE_NEAREST);
    let view_taps = select(vt.count, 1u, VIEW_MODE == MODE_NEAREST);
    var encoded = vec3<f32>(0.0);
    for (var group = 0u; group < factors.groups; group++) {
        var c = vec4<f32>(0.0);
        for (var i = 0u; i < light_taps; i++) {
            for (var j = 0u; j < view_taps; j++) {
                let pair = lt.index[i] * factors.views + vt.index[j];
                c += (lt.weight[i] * vt.weight[j]) * coefficient_group(pair, group);
            }
        }
        let a = spatial(3u * group, tex, texel);
        let b = spatial(3u * group + 1u, tex, texel);
        let d = spatial(3u * group + 2u, tex, texel);
        encoded += c.x * a.xyz + c.y * vec3<f32>(a.w, b.xy) + c.z * vec3<f32>(b.zw, d.x)
            + c.w * d.yzw;
    }
    let rgb = vec3<f32>(decode_space(encoded.r), decode_space(encoded.g), decode_space(encoded.b));
    return rgb * scale;
}

fn shade(in: VertexOut) -> Shaded {
    let f = tangent_frame(in.world_normal, in.world_tangent.xyz, in.world_tangent.w);
    var s: Shaded;
    s.view = to_tangent(f, view_direction(in.world_position));
    s.uv_lod = vec3<f32>(in.uv, 0.0);
    for (var i = 0u; i < min(frame.light_count, MAX_LIGHTS); i++) {
        let inc = incoming(lights.items[i], in.world_position);
        let local = to_tangent(f, inc.direction);
        if i == 0u {
            s.light0 = local;
        }
        s.radiance += sample_factored(in.uv, local, s.view) * inc.radiance;
    }
    return s;
}
