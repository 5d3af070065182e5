// The fallback: paints one loud colour (a material that failed to load, or in place of a shader
// that failed to compile). Nothing here can fail.
#include "common.wgsl"

struct Fallback {
    colour: vec4<f32>,
}

@group(2) @binding(0) var<uniform> fallback: Fallback;

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    if frame.output_mode == OUTPUT_DISPLAY {
        return fallback.colour;
    }
    return finish(fallback.colour.rgb, vec3<f32>(in.uv, 0.0), vec3<f32>(0.0), vec3<f32>(0.0));
}
