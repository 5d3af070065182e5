// The GPU twin of btf-core's angular_map: the measured directions around a direction and their
// weights, read from one texel of a lookup map (no search, no loop over directions). The maps of
// both axes and both angular modes are the layers of `lookup_maps`, declared (with its binding)
// by the including program.
// Keep in sync with btf-core angular_map.rs (parameterisation and texel format) and with
// crates/render/src/gpu_data.rs (the codes below).

const WEIGHT_ONE: u32 = 65535u;

// Layers of `lookup_maps`: the light axis's maps, then the view axis's, each in MODE_* order.
const MAP_LAYER_LIGHT: u32 = 0u;
const MAP_LAYER_VIEW: u32 = 2u;

const MODE_NEAREST: u32 = 0u;
const MODE_INTERPOLATED: u32 = 1u;

const SPATIAL_NEAREST: u32 = 0u;
const SPATIAL_BILINEAR: u32 = 1u;
const SPATIAL_TRILINEAR: u32 = 2u;

const HORIZON_CLAMP: u32 = 0u;
const HORIZON_FADE: u32 = 1u;

// Specialisation of the BTF programs (pipeline-overridable, so the modes not in use compile away).
override LIGHT_MODE: u32 = MODE_INTERPOLATED;
override VIEW_MODE: u32 = MODE_INTERPOLATED;
override SPATIAL: u32 = SPATIAL_BILINEAR;
override LIGHT_HORIZON: u32 = HORIZON_FADE;
override VIEW_HORIZON: u32 = HORIZON_CLAMP;

// Up to four (index, weight) taps, heaviest first; taps count.. have weight 0.
struct Taps {
    index: vec4<u32>,
    weight: vec4<f32>,
    count: u32,
    fade: f32,
}

// angular_map::hemi_oct_uv.
fn map_uv(dir: vec3<f32>) -> vec2<f32> {
    let p = vec3<f32>(dir.x, dir.y, max(dir.z, 0.0));
    let n = abs(p.x) + abs(p.y) + p.z;
    var a = vec2<f32>(1.0, 0.0);
    // NaN and infinity fail this and go to the tangent, as on the CPU.
    if n > 0.0 && n < 3.0e38 {
        a = p.xy * (1.0 / n);
    }
    return vec2<f32>(a.x + a.y, a.x - a.y) * 0.5 + vec2<f32>(0.5);
}

// AngularMap::lookup: the taps of the texel containing `dir` in map layer `layer`, whose mode is
// `mode` (a nearest map's texel holds one tap of weight 1: nothing else to unpack).
fn lookup(dir: vec3<f32>, layer: u32, mode: u32, resolution: u32) -> Taps {
    let t = map_uv(dir) * f32(resolution);
    let texel = min(vec2<u32>(max(t, vec2<f32>(0.0))), vec2<u32>(resolution - 1u));
    let packed = textureLoad(lookup_maps, texel, layer, 0);
    var taps: Taps;
    taps.fade = f32(packed.w >> 16u) * (1.0 / f32(WEIGHT_ONE));
    if mode == MODE_NEAREST {
        taps.index = vec4<u32>(packed.x & 0xffffu, 0u, 0u, 0u);
        taps.weight = vec4<f32>(1.0, 0.0, 0.0, 0.0);
        taps.count = 1u;
        return taps;
    }
    let q = vec3<u32>(packed.z & 0xffffu, packed.z >> 16u, packed.w & 0xffffu);
    let used = q.x + q.y + q.z;
    let q3 = select(0u, WEIGHT_ONE - used, used < WEIGHT_ONE);
    taps.index = vec4<u32>(packed.x & 0xffffu, packed.x >> 16u, packed.y & 0xffffu, packed.y >> 16u);
    taps.weight = vec4<f32>(vec4<u32>(q, q3)) * (1.0 / f32(WEIGHT_ONE));
    taps.count = 1u + u32(q.y > 0u) + u32(q.z > 0u) + u32(q3 > 0u);
    return taps;
}

// The horizon scale of both axes: 0 for a light at or below the horizon, times each baked fade
// whose policy is HORIZON_FADE (LookupMaps::weights).
fn horizon_scale(light: vec3<f32>, light_taps: Taps, view_taps: Taps) -> f32 {
    var scale = select(0.0, 1.0, light.z > 0.0);
    if LIGHT_HORIZON == HORIZON_FADE {
        scale *= light_taps.fade;
    }
    if VIEW_HORIZON == HORIZON_FADE {
        scale *= view_taps.fade;
    }
    return scale;
}
