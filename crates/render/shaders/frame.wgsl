// Tangent frames, the GPU twin of btf-core frame.rs (hemisphere/frame.rs): the frame of a
// fragment from its interpolated normal and tangent, with the same fallbacks.

struct TangentFrame {
    t: vec3<f32>,
    b: vec3<f32>,
    n: vec3<f32>,
}

fn try_normalize(v: vec3<f32>) -> vec4<f32> {
    // Returns (unit vector, 1) or (0, 0) when v is zero or not finite.
    let scale = max(max(abs(v.x), abs(v.y)), abs(v.z));
    if !(scale > 0.0) || scale > 3.0e38 {
        return vec4<f32>(0.0);
    }
    let s = v / scale;
    return vec4<f32>(s / length(s), 1.0);
}

fn fallback_tangent(n: vec3<f32>) -> vec3<f32> {
    var sign = 1.0;
    if n.z < 0.0 {
        sign = -1.0;
    }
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
}

fn tangent_frame(normal: vec3<f32>, tangent: vec3<f32>, bitangent_sign: f32) -> TangentFrame {
    var f: TangentFrame;
    let nn = try_normalize(normal);
    f.n = select(vec3<f32>(0.0, 0.0, 1.0), nn.xyz, nn.w > 0.5);
    let tt = try_normalize(tangent);
    var t = fallback_tangent(f.n);
    if tt.w > 0.5 {
        let ortho = tt.xyz - f.n * dot(f.n, tt.xyz);
        if dot(ortho, ortho) > 1e-6 {
            t = normalize(ortho);
        }
    }
    f.t = t;
    var sign = 1.0;
    if bitangent_sign < 0.0 {
        sign = -1.0;
    }
    f.b = cross(f.n, t) * sign;
    return f;
}

fn to_tangent(f: TangentFrame, world: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(world, f.t), dot(world, f.b), dot(world, f.n));
}
