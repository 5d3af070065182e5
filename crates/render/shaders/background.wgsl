// The environment behind the scene: each pixel looks the map up along its view ray, at the
// background's mip level, times the intensity, and is tone-mapped like the scene. It is drawn
// after the scene at the far plane, so only pixels no object covers are shaded. Outputs other than the display leave alpha 0 (no object
// covers the pixel).
#include "common.wgsl"
#include "screen.wgsl"

@fragment
fn fs_main(in: ScreenOut) -> @location(0) vec4<f32> {
    let near = frame.inverse_view_proj * vec4<f32>(in.ndc, 0.0, 1.0);
    let far = frame.inverse_view_proj * vec4<f32>(in.ndc, 1.0, 1.0);
    let ray = far.xyz / far.w - near.xyz / near.w;
    var s: Shaded;
    s.radiance = environment_radiance(ray, frame.environment.w) * frame.environment.y;
    let out = finish(s);
    return vec4<f32>(out.rgb, select(0.0, 1.0, OUTPUT == OUTPUT_DISPLAY));
}
