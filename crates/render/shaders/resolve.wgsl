// The progressive mode's resolve: this frame's linear radiance folded into the running mean of
// the frames before it (frame.progressive_frame of them), written as the next mean and, through
// OUTPUT (tone-mapped, or linear), to the output.
#include "common.wgsl"
#include "screen.wgsl"

@group(2) @binding(0) var frame_sample: texture_2d<f32>;
@group(2) @binding(1) var accumulated: texture_2d<f32>;

struct Resolved {
    @location(0) mean: vec4<f32>,
    @location(1) color: vec4<f32>,
}

@fragment
fn fs_main(in: ScreenOut) -> Resolved {
    let pixel = vec2<u32>(in.clip.xy);
    let current = textureLoad(frame_sample, pixel, 0);
    var mean = current;
    if frame.progressive_frame > 0u {
        let before = textureLoad(accumulated, pixel, 0);
        mean = before + (current - before) / f32(frame.progressive_frame + 1u);
    }
    var s: Shaded;
    s.radiance = mean.rgb;
    let out = finish(s);
    return Resolved(mean, vec4<f32>(out.rgb, select(mean.a, 1.0, OUTPUT == OUTPUT_DISPLAY)));
}
