// The reference material: GGX metallic-roughness (Lambert diffuse, Smith height-correlated
// masking-shadowing, Schlick Fresnel), lit like the BTF so the two compare. Shaded in the
// tangent frame (normal = +z). Under an environment, the split-sum approximation.
// Keep in sync with btf-core pbr.rs.
#include "shade_entry.wgsl"

struct PbrMaterial {
    base_color: vec4<f32>,
    metallic: f32,
    roughness: f32,
    _pad0: f32,
    _pad1: f32,
}

@group(2) @binding(0) var<uniform> material: PbrMaterial;

// Radiance towards `v` for unit radiance arriving from `l`, cosine included; both in the tangent
// frame, normal = +z (btf-core pbr.rs).
fn ggx(l: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    let n_dot_l = l.z;
    let n_dot_v = v.z;
    if n_dot_l <= 0.0 || n_dot_v <= 0.0 {
        return vec3<f32>(0.0);
    }
    let alpha = max(material.roughness * material.roughness, 0.002);
    let a2 = alpha * alpha;
    let h = normalize(l + v);
    let n_dot_h = max(h.z, 0.0);
    let d_denom = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    let d = a2 / (PI * d_denom * d_denom);
    let lambda_l = 0.5 * (-1.0 + sqrt(1.0 + a2 * (1.0 - n_dot_l * n_dot_l) / (n_dot_l * n_dot_l)));
    let lambda_v = 0.5 * (-1.0 + sqrt(1.0 + a2 * (1.0 - n_dot_v * n_dot_v) / (n_dot_v * n_dot_v)));
    let g = 1.0 / (1.0 + lambda_l + lambda_v);
    let base = material.base_color.rgb;
    let f0 = vec3<f32>(0.04) + (base - vec3<f32>(0.04)) * material.metallic;
    let schlick = pow(1.0 - clamp(dot(v, h), 0.0, 1.0), 5.0);
    let f = f0 + (vec3<f32>(1.0) - f0) * schlick;
    let specular = d * g * f / (4.0 * n_dot_l * n_dot_v);
    let diffuse = (vec3<f32>(1.0) - f) * (1.0 - material.metallic) * base / PI;
    return (diffuse + specular) * PI * n_dot_l;
}

// btf-core pbr.rs ggx_environment: the split-sum approximation, `v` in the tangent frame `f`.
fn ggx_environment(v: vec3<f32>, f: TangentFrame) -> vec3<f32> {
    let n_dot_v = v.z;
    let intensity = frame.environment.y;
    if n_dot_v <= 0.0 || !(intensity > 0.0) {
        return vec3<f32>(0.0);
    }
    let reflected = vec3<f32>(-v.x, -v.y, v.z);
    let roughness = clamp(material.roughness, 0.0, 1.0);
    let lod = roughness * f32(SPECULAR_LEVELS - 1u);
    let prefiltered = specular_radiance(f.t * reflected.x + f.b * reflected.y + f.n * reflected.z, lod);
    let e = environment_irradiance(f.n);
    let ab = specular_albedo(n_dot_v, roughness);
    let base = material.base_color.rgb;
    let f0 = vec3<f32>(0.04) + (base - vec3<f32>(0.04)) * material.metallic;
    let albedo = f0 * ab.x + vec3<f32>(ab.y);
    let diffuse = (1.0 - material.metallic) * base * (vec3<f32>(1.0) - albedo) * e / PI;
    let value = (diffuse + prefiltered * albedo) * intensity;
    return vec3<f32>(sanitize(value.r), sanitize(value.g), sanitize(value.b));
}

fn shade(in: VertexOut) -> Shaded {
    // Shaded in the tangent frame like the BTF, so the debug outputs mean the same thing.
    let f = tangent_frame(in.world_normal, in.world_tangent.xyz, in.world_tangent.w);
    var s: Shaded;
    s.view = to_tangent(f, view_direction(in.world_position));
    s.uv_lod = vec3<f32>(in.uv, 0.0);
    for (var i = 0u; i < min(frame.light_count, MAX_LIGHTS); i++) {
        let inc = incoming(lights.items[i], in.world_position);
        let l = to_tangent(f, inc.direction);
        if i == 0u {
            s.light0 = l;
        }
        s.radiance += ggx(l, s.view) * inc.radiance;
    }
    if ENVIRONMENT != ENV_NONE {
        s.radiance += ggx_environment(s.view, f);
    }
    return s;
}
