// Factorised BTF materials: the GPU twin of btf_core::factor::FactorisedBtf::sample. Every
// light is resident: `rank` spatial maps (one texture-array layer each) and `rank` angular
// coefficients per (light, view) pair. The coefficients of the pairs the angular weights choose
// are blended first (the decoding is linear in them), then each map is fetched once.
// Keep in sync with crates/render/src/gpu_data.rs (FactorParams) and factored.rs.
#include "common.wgsl"
#include "angular.wgsl"

const SPACE_SRGB: u32 = 0u;
const SPACE_LINEAR: u32 = 1u;

struct FactorParams {
    light: LayoutInfo,
    view: LayoutInfo,
    rank: u32,
    space: u32,
    light_mode: u32,
    view_mode: u32,
    spatial: u32,
    light_horizon: u32,
    view_horizon: u32,
    uv_scale: f32,
}

@group(2) @binding(0) var<uniform> factors: FactorParams;
// Both layouts' tables, packed as in btf_sample.wgsl.
@group(2) @binding(1) var<storage, read> tables: array<vec4<u32>>;
// [light][view][k].
@group(2) @binding(2) var<storage, read> coefficients: array<f32>;
// Layer k is spatial map k (RGB; alpha unused).
@group(2) @binding(3) var spatial_maps: texture_2d_array<f32>;
@group(2) @binding(4) var map_sampler: sampler;

// FactorSpace::decode: the factor space to linear, never negative or NaN.
fn decode_space(x: f32) -> f32 {
    if factors.space == SPACE_SRGB {
        let e = min(sanitize(x), 1.0);
        if e <= 0.04045 {
            return e / 12.92;
        }
        return pow((e + 0.055) / 1.055, 2.4);
    }
    return sanitize(x);
}

fn sample_factored(uv_mesh: vec2<f32>, light: vec3<f32>, view: vec3<f32>) -> vec3<f32> {
    if !(light.z > 0.0) {
        return vec3<f32>(0.0);
    }
    var scale = 1.0;
    if factors.light_horizon == HORIZON_FADE {
        scale *= horizon_fade(factors.light, light);
    }
    if factors.view_horizon == HORIZON_FADE {
        scale *= horizon_fade(factors.view, view);
    }
    if scale == 0.0 {
        return vec3<f32>(0.0);
    }
    let lw = axis_weights(factors.light, light, factors.light_mode);
    let vw = axis_weights(factors.view, view, factors.view_mode);
    let uv = uv_mesh * factors.uv_scale;
    let tex = vec2<f32>(wrap_unit(uv.x), 1.0 - wrap_unit(uv.y));
    let size = textureDimensions(spatial_maps);
    let column = min(u32(wrap_unit(uv.x) * f32(size.x)), size.x - 1u);
    let row_from_bottom = min(u32(wrap_unit(uv.y) * f32(size.y)), size.y - 1u);
    let texel = vec2<i32>(i32(column), i32(size.y - 1u - row_from_bottom));
    let views = factors.view.count;
    var encoded = vec3<f32>(0.0);
    for (var k = 0u; k < factors.rank; k++) {
        var c = 0.0;
        for (var i = 0u; i < lw.len; i++) {
            for (var j = 0u; j < vw.len; j++) {
                let pair = lw.index[i] * views + vw.index[j];
                c += lw.weight[i] * vw.weight[j] * coefficients[pair * factors.rank + k];
            }
        }
        var map: vec3<f32>;
        if factors.spatial == SPATIAL_NEAREST {
            map = textureLoad(spatial_maps, texel, k, 0).rgb;
        } else {
            map = textureSampleLevel(spatial_maps, map_sampler, tex, k, 0.0).rgb;
        }
        encoded += c * map;
    }
    let rgb = vec3<f32>(decode_space(encoded.r), decode_space(encoded.g), decode_space(encoded.b));
    return rgb * scale;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let f = tangent_frame(in.world_normal, in.world_tangent.xyz, in.world_tangent.w);
    let view = to_tangent(f, view_direction(in.world_position));
    var radiance = vec3<f32>(0.0);
    var light0 = vec3<f32>(0.0);
    for (var i = 0u; i < min(frame.light_count, MAX_LIGHTS); i++) {
        let inc = incoming(lights.items[i], in.world_position);
        let local = to_tangent(f, inc.direction);
        if i == 0u {
            light0 = local;
        }
        radiance += sample_factored(in.uv, local, view) * inc.radiance;
    }
    return finish(radiance, vec3<f32>(in.uv, 0.0), light0, view);
}
