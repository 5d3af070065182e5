// The fallback: paints one loud colour (a material that failed to load, or in place of a shader
// that failed to compile). Nothing here can fail.
#include "common.wgsl"

struct Fallback {
    color: vec4<f32>,
}

@group(2) @binding(0) var<uniform> fallback: Fallback;

fn shaded(in: VertexOut) -> Shaded {
    var s: Shaded;
    s.radiance = fallback.color.rgb;
    s.uv_lod = vec3<f32>(in.uv, 0.0);
    return s;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    // The display output is the colour itself, not tone-mapped.
    if OUTPUT == OUTPUT_DISPLAY {
        return fallback.color;
    }
    return finish(shaded(in));
}

@fragment
fn fs_inspect(in: VertexOut) -> Inspected {
    return inspected(shaded(in));
}
