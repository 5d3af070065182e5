// The BTF material: per fragment, the tangent frame from the interpolated normal and tangent,
// every light's direction and the view direction in that frame, and the sampled BTF.
#include "shade_entry.wgsl"
#include "btf_sample.wgsl"

fn shade(in: VertexOut) -> Shaded {
    let f = tangent_frame(in.world_normal, in.world_tangent.xyz, in.world_tangent.w);
    let view = to_tangent(f, view_direction(in.world_position));
    var lod = 0.0;
    if SPATIAL == SPATIAL_TRILINEAR {
        lod = mip_lod(in.uv);
    }
    var s: Shaded;
    s.view = view;
    s.uv_lod = vec3<f32>(in.uv, lod);
    for (var i = 0u; i < min(frame.light_count, MAX_LIGHTS); i++) {
        let inc = incoming(lights.items[i], in.world_position);
        let local = to_tangent(f, inc.direction);
        if i == 0u {
            s.light0 = local;
        }
        s.radiance += sample_btf(in.uv, lod, local, view) * inc.radiance;
    }
    return s;
}
