// The GPU twin of btf-core's reference sampler for image materials: the angular weights of
// angular.wgsl on the light and view axes, the horizon policies, and the blend of up to 4 x 4
// images from the resident light slices.
// Keep in sync with btf-core: sampler.rs, atlas.rs, and with crates/render/src/gpu_data.rs
// (BtfParams) and btf_gpu.rs (slots).
#include "angular.wgsl"

struct BtfParams {
    light: LayoutInfo,
    view: LayoutInfo,
    views_per_slot: u32,
    light_mode: u32,
    view_mode: u32,
    spatial: u32,
    light_horizon: u32,
    view_horizon: u32,
    uv_scale: f32,
    slots_per_array: u32,
}

@group(2) @binding(0) var<uniform> btf: BtfParams;
// Both layouts' tables, packed as 32-bit words (floats bit-cast):
// directions: (x, y, z, canonical index); triangles: (v0, v1, v2, -) then the three dual rows;
// cells: cell_start[LOCATE_GRID_SIZE² + 1] then the cell triangle lists, 4 words a vec4;
// hull edges: (v0, v1, -, -) then the two end vectors; walk seeds and covering triangles: one
// word per grid cell; neighbours: start[count + 1] then the lists, as words.
@group(2) @binding(1) var<storage, read> tables: array<vec4<u32>>;
// Slot of each light slice, -1 when not resident. Slot s lives in texture array
// s / slots_per_array, layers (s % slots_per_array) * views_per_slot + view.
@group(2) @binding(2) var<storage, read> slot_of_light: array<i32>;
// Several arrays, since one holds at most max_texture_array_layers (2048 in WebGPU) images.
@group(2) @binding(3) var slices0: texture_2d_array<f32>;
@group(2) @binding(4) var slices1: texture_2d_array<f32>;
@group(2) @binding(5) var slices2: texture_2d_array<f32>;
@group(2) @binding(6) var slices3: texture_2d_array<f32>;
@group(2) @binding(7) var slices4: texture_2d_array<f32>;
@group(2) @binding(8) var slices5: texture_2d_array<f32>;
@group(2) @binding(9) var slices6: texture_2d_array<f32>;
@group(2) @binding(10) var slices7: texture_2d_array<f32>;
@group(2) @binding(11) var slice_sampler: sampler;

// Mip level for trilinear filtering from the uv derivatives (in BTF image texels).
fn mip_lod(uv: vec2<f32>) -> f32 {
    let s = uv * btf.uv_scale * vec2<f32>(textureDimensions(slices0));
    let dx = dpdx(s);
    let dy = dpdy(s);
    let rho = max(dot(dx, dx), dot(dy, dy));
    return max(0.5 * log2(max(rho, 1e-20)), 0.0);
}

// One texel (exact address) of image `layer` of texture array `array`.
fn load_image(array: u32, texel: vec2<i32>, layer: u32) -> vec3<f32> {
    switch array {
        case 0u: { return textureLoad(slices0, texel, layer, 0).rgb; }
        case 1u: { return textureLoad(slices1, texel, layer, 0).rgb; }
        case 2u: { return textureLoad(slices2, texel, layer, 0).rgb; }
        case 3u: { return textureLoad(slices3, texel, layer, 0).rgb; }
        case 4u: { return textureLoad(slices4, texel, layer, 0).rgb; }
        case 5u: { return textureLoad(slices5, texel, layer, 0).rgb; }
        case 6u: { return textureLoad(slices6, texel, layer, 0).rgb; }
        default: { return textureLoad(slices7, texel, layer, 0).rgb; }
    }
}

// A filtered lookup (the sampler decides bilinear or trilinear) in image `layer` of `array`.
fn sample_image(array: u32, tex: vec2<f32>, layer: u32, level: f32) -> vec3<f32> {
    switch array {
        case 0u: { return textureSampleLevel(slices0, slice_sampler, tex, layer, level).rgb; }
        case 1u: { return textureSampleLevel(slices1, slice_sampler, tex, layer, level).rgb; }
        case 2u: { return textureSampleLevel(slices2, slice_sampler, tex, layer, level).rgb; }
        case 3u: { return textureSampleLevel(slices3, slice_sampler, tex, layer, level).rgb; }
        case 4u: { return textureSampleLevel(slices4, slice_sampler, tex, layer, level).rgb; }
        case 5u: { return textureSampleLevel(slices5, slice_sampler, tex, layer, level).rgb; }
        case 6u: { return textureSampleLevel(slices6, slice_sampler, tex, layer, level).rgb; }
        default: { return textureSampleLevel(slices7, slice_sampler, tex, layer, level).rgb; }
    }
}

// btf_core::sampler::nearest_resident: the nearest light direction whose slice is resident.
fn nearest_resident(info: LayoutInfo, dir: vec3<f32>) -> i32 {
    let p = clamp_to_hemisphere(dir);
    var best = -1;
    var best_cos = -3.0e38;
    for (var i = 0u; i < info.count; i++) {
        let c = dot(table_vec3(info.directions_offset + i), p);
        if slot_of_light[i] >= 0 && (best < 0 || c > best_cos) {
            best = i32(i);
            best_cos = c;
        }
    }
    return best;
}

// btf_core::sampler::sample_available: the BTF's linear RGB at `uv` for tangent-frame light and
// view directions, blending only resident light slices (weights renormalised over them; when none
// of the chosen ones is resident, the nearest resident slice stands in).
fn sample_btf(uv_mesh: vec2<f32>, lod: f32, light: vec3<f32>, view: vec3<f32>) -> vec3<f32> {
    if !(light.z > 0.0) {
        return vec3<f32>(0.0);
    }
    var scale = 1.0;
    if btf.light_horizon == HORIZON_FADE {
        scale *= horizon_fade(btf.light, light);
    }
    if btf.view_horizon == HORIZON_FADE {
        scale *= horizon_fade(btf.view, view);
    }
    if scale == 0.0 {
        return vec3<f32>(0.0);
    }
    var lw = axis_weights(btf.light, light, btf.light_mode);
    var any_resident = false;
    for (var i = 0u; i < lw.len; i++) {
        any_resident = any_resident || slot_of_light[lw.index[i]] >= 0;
    }
    if !any_resident {
        let stand_in = nearest_resident(btf.light, light);
        if stand_in >= 0 {
            lw = single(u32(stand_in));
        }
    }
    let vw = axis_weights(btf.view, view, btf.view_mode);
    let uv = uv_mesh * btf.uv_scale;
    // BTF uv has its origin at the bottom-left; textures at the top-left.
    let tex = vec2<f32>(wrap_unit(uv.x), 1.0 - wrap_unit(uv.y));
    var level = 0.0;
    if btf.spatial == SPATIAL_TRILINEAR {
        level = lod;
    }
    // Nearest texels are addressed exactly (btf-core atlas::nearest_texel), not through the
    // sampler's fixed-point coordinates, so both sides pick the same texel.
    let size = textureDimensions(slices0);
    let column = min(u32(wrap_unit(uv.x) * f32(size.x)), size.x - 1u);
    let row_from_bottom = min(u32(wrap_unit(uv.y) * f32(size.y)), size.y - 1u);
    let texel = vec2<i32>(i32(column), i32(size.y - 1u - row_from_bottom));
    var acc = vec3<f32>(0.0);
    var resident = 0.0;
    for (var i = 0u; i < lw.len; i++) {
        let slot = slot_of_light[lw.index[i]];
        if slot < 0 {
            continue;
        }
        resident += lw.weight[i];
        for (var j = 0u; j < vw.len; j++) {
            let array = u32(slot) / btf.slots_per_array;
            let layer = (u32(slot) % btf.slots_per_array) * btf.views_per_slot + vw.index[j];
            var value: vec3<f32>;
            if btf.spatial == SPATIAL_NEAREST {
                value = load_image(array, texel, layer);
            } else {
                value = sample_image(array, tex, layer, level);
            }
            acc += lw.weight[i] * vw.weight[j] * value;
        }
    }
    if resident <= 0.0 {
        return vec3<f32>(0.0);
    }
    return acc * (scale / resident);
}
