// The GPU twin of btf-core's sampler for image materials: the taps of both axes from the lookup
// maps (angular.wgsl), the streaming rule over the resident light slices (sampler::with_stand_in),
// and the blend of up to 4 x 4 images. Each resident light slice is one layer of `slices`: its
// view images are the cells of an atlas with gutters (atlas::SliceAtlas), so bilinear and
// trilinear filtering never bleed between images.
// Keep in sync with btf-core: sampler.rs, atlas.rs, and with crates/render/src/gpu_data.rs
// (BtfParams, SlotTable, the codes) and btf_gpu.rs.
#include "angular.wgsl"

// Slot table entries (16 bits per light slice).
const SLOT_RESIDENT: u32 = 0x8000u;
const SLOT_INDEX: u32 = 0x7fffu;
const SLOT_NONE: u32 = 0x7fffu;

struct BtfParams {
    // 1 / the atlas texture's size at level 0, texels.
    inv_atlas_size: vec2<f32>,
    // Mesh uv times this is BTF uv (tiling).
    uv_scale: f32,
    // Trilinear lookups clamp their level of detail to this (the atlas's last level).
    max_lod: f32,
    map_resolution: u32,
    atlas_columns: u32,
    // 1 / atlas_columns (the cell row comes from a float multiply: an integer division is eight
    // scalar divisions per vector on a CPU rasteriser).
    inv_atlas_columns: f32,
    image_width: u32,
    image_height: u32,
    cell_width: u32,
    cell_height: u32,
    gutter: u32,
}

// Per light slice, 16 bits, two to a u32: SLOT_RESIDENT | its layer in `slices`, or the layer of
// the resident slice standing in for it without SLOT_RESIDENT, or SLOT_NONE.
struct SlotTable {
    entries: array<vec4<u32>, 1024>,
}

@group(2) @binding(0) var<uniform> btf: BtfParams;
@group(2) @binding(1) var<uniform> slot_table: SlotTable;
@group(2) @binding(2) var lookup_maps: texture_2d_array<u32>;
@group(2) @binding(3) var slices: texture_2d_array<f32>;
@group(2) @binding(4) var slice_sampler: sampler;

fn slot_entry(light: u32) -> u32 {
    let word = slot_table.entries[light / 8u][(light / 2u) % 4u];
    return (word >> ((light % 2u) * 16u)) & 0xffffu;
}

// Mip level for trilinear filtering from the uv derivatives (in BTF image texels).
fn mip_lod(uv: vec2<f32>) -> f32 {
    let s = uv * btf.uv_scale * vec2<f32>(f32(btf.image_width), f32(btf.image_height));
    let dx = dpdx(s);
    let dy = dpdy(s);
    let rho = max(dot(dx, dx), dot(dy, dy));
    return max(0.5 * log2(max(rho, 1e-20)), 0.0);
}

// btf_core::sampler::available_weights, then blend: the BTF's linear RGB at `uv_mesh` for
// tangent-frame light and view directions, blending the resident light slices (weights
// renormalised over them; when none of the chosen ones is resident, the stand-in of the heaviest).
// Loops run over the taps with weight, so the work follows the taps, not the layout; in nearest
// modes their count is the constant 1, which lets the compiler unroll them.
fn sample_btf(uv_mesh: vec2<f32>, lod: f32, light: vec3<f32>, view: vec3<f32>) -> vec3<f32> {
    let lt = lookup(light, MAP_LAYER_LIGHT + LIGHT_MODE, LIGHT_MODE, btf.map_resolution);
    let vt = lookup(view, MAP_LAYER_VIEW + VIEW_MODE, VIEW_MODE, btf.map_resolution);
    let scale = horizon_scale(light, lt, vt);
    let light_taps = select(lt.count, 1u, LIGHT_MODE == MODE_NEAREST);
    let view_taps = select(vt.count, 1u, VIEW_MODE == MODE_NEAREST);
    // Each light tap's layer (its own, or its stand-in's); the weights of taps that are not
    // resident are dropped. (Written per component, not compacted: fixed indices stay in
    // registers.)
    var layers = vec4<u32>(0u);
    var weights = vec4<f32>(0.0);
    for (var i = 0u; i < select(4u, 1u, LIGHT_MODE == MODE_NEAREST); i++) {
        let e = slot_entry(lt.index[i]);
        layers[i] = e & SLOT_INDEX;
        weights[i] = select(0.0, lt.weight[i], (e & SLOT_RESIDENT) != 0u);
    }
    var resident = weights.x + weights.y + weights.z + weights.w;
    if resident == 0.0 {
        // None resident: the heaviest tap's stand-in takes all the light weight.
        weights = vec4<f32>(select(0.0, 1.0, layers.x != SLOT_NONE), 0.0, 0.0, 0.0);
        resident = weights.x;
    }
    if resident == 0.0 || scale == 0.0 {
        return vec3<f32>(0.0);
    }
    let uv = uv_mesh * btf.uv_scale;
    // BTF uv has its origin at the bottom-left, textures at the top-left.
    let wrapped = vec2<f32>(wrap_unit(uv.x), wrap_unit(uv.y));
    let size = vec2<f32>(f32(btf.image_width), f32(btf.image_height));
    let in_image = vec2<f32>(wrapped.x, 1.0 - wrapped.y) * size;
    // Nearest texels are addressed exactly (btf-core atlas::nearest_texel), not through the
    // sampler's fixed-point coordinates, so both sides pick the same texel.
    let column = min(u32(wrapped.x * size.x), btf.image_width - 1u);
    let row_from_bottom = min(u32(wrapped.y * size.y), btf.image_height - 1u);
    let texel = vec2<u32>(column, btf.image_height - 1u - row_from_bottom);
    let level = min(lod, btf.max_lod);
    var acc = vec3<f32>(0.0);
    for (var j = 0u; j < view_taps; j++) {
        let v = vt.index[j];
        let row = u32((f32(v) + 0.5) * btf.inv_atlas_columns);
        let cell = vec2<u32>(v - row * btf.atlas_columns, row);
        let origin = cell * vec2<u32>(btf.cell_width, btf.cell_height) + vec2<u32>(btf.gutter);
        let coord = (vec2<f32>(origin) + in_image) * btf.inv_atlas_size;
        for (var i = 0u; i < light_taps; i++) {
            var value: vec3<f32>;
            if SPATIAL == SPATIAL_NEAREST {
                value = textureLoad(slices, origin + texel, layers[i], 0).rgb;
            } else if SPATIAL == SPATIAL_BILINEAR {
                value = textureSampleLevel(slices, slice_sampler, coord, layers[i], 0.0).rgb;
            } else {
                value = textureSampleLevel(slices, slice_sampler, coord, layers[i], level).rgb;
            }
            acc += (weights[i] * vt.weight[j]) * value;
        }
    }
    return acc * (scale / resident);
}
