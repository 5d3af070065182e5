// The BTF material: per fragment, the tangent frame from the interpolated normal and tangent,
// every light's direction and the view direction in that frame, and the sampled BTF.
#include "common.wgsl"
#include "btf_sample.wgsl"

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let f = tangent_frame(in.world_normal, in.world_tangent.xyz, in.world_tangent.w);
    let view = to_tangent(f, view_direction(in.world_position));
    let lod = mip_lod(in.uv);
    var radiance = vec3<f32>(0.0);
    var light0 = vec3<f32>(0.0);
    for (var i = 0u; i < min(frame.light_count, MAX_LIGHTS); i++) {
        let inc = incoming(lights.items[i], in.world_position);
        let local = to_tangent(f, inc.direction);
        if i == 0u {
            light0 = local;
        }
        radiance += sample_btf(in.uv, lod, local, view) * inc.radiance;
    }
    return finish(radiance, vec3<f32>(in.uv, lod), light0, view);
}
