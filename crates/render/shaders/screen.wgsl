// A full-screen triangle for the passes that draw no mesh (the background, the progressive
// resolve): clip-space position and the normalised device coordinates it covers.

struct ScreenOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) ndc: vec2<f32>,
}

@vertex
fn vs_screen(@builtin(vertex_index) index: u32) -> ScreenOut {
    // (-1, -1), (3, -1), (-1, 3): one triangle over the whole target.
    let p = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u)) * 2.0 - vec2<f32>(1.0);
    var out: ScreenOut;
    // At the far plane: the background is drawn after the scene, where the depth test finds
    // nothing in front (the resolve pass has no depth buffer).
    out.clip = vec4<f32>(p, 1.0, 1.0);
    out.ndc = p;
    return out;
}
