// The fragment entry points of a program that defines `fn shade(in: VertexOut) -> Shaded`.
#include "common.wgsl"

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    return finish(shade(in));
}

@fragment
fn fs_inspect(in: VertexOut) -> Inspected {
    return inspected(shade(in));
}
