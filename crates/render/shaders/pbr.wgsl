// The reference material: GGX metallic-roughness (Lambert diffuse, Smith height-correlated
// masking-shadowing, Schlick Fresnel), lit like the BTF so the two compare, with glTF's
// textures (base colour, metallic-roughness, normal, occlusion, emissive), each with its
// sampler and KHR_texture_transform, and alpha mode MASK. Shaded in the shading frame: the
// normal texture's normal in the fragment's tangent frame. Under an environment, the split-sum
// approximation, times the occlusion.
// Keep in sync with btf-core pbr.rs (lighting) and pbr_texture.rs (textures).
#include "shade_entry.wgsl"

struct PbrMaterial {
    base_color: vec4<f32>,
    emissive: vec4<f32>,
    metallic: f32,
    roughness: f32,
    normal_scale: f32,
    occlusion_strength: f32,
    alpha_cutoff: f32,
    textured: u32,
    _pad0: f32,
    _pad1: f32,
    // Texture k: rows 2k = (a, b, c, stretch) and 2k + 1 = (d, e, f, 0).
    uv_transforms: array<vec4<f32>, 10>,
}

// 1: textures, emission and the mask are read; 0: the constant GGX reference, whose pipeline
// then compiles none of that (gpu_data.rs Specialisation::pbr_textured).
override PBR_TEXTURED: u32 = 1u;

// Texture indices (gpu_data.rs PBR_TEXTURE_NAMES).
const TEX_BASE_COLOR: u32 = 0u;
const TEX_METALLIC_ROUGHNESS: u32 = 1u;
const TEX_NORMAL: u32 = 2u;
const TEX_OCCLUSION: u32 = 3u;
const TEX_EMISSIVE: u32 = 4u;

@group(2) @binding(0) var<uniform> material: PbrMaterial;
@group(2) @binding(1) var base_color_texture: texture_2d<f32>;
@group(2) @binding(2) var metallic_roughness_texture: texture_2d<f32>;
@group(2) @binding(3) var normal_texture: texture_2d<f32>;
@group(2) @binding(4) var occlusion_texture: texture_2d<f32>;
@group(2) @binding(5) var emissive_texture: texture_2d<f32>;
@group(2) @binding(6) var base_color_sampler: sampler;
@group(2) @binding(7) var metallic_roughness_sampler: sampler;
@group(2) @binding(8) var normal_sampler: sampler;
@group(2) @binding(9) var occlusion_sampler: sampler;
@group(2) @binding(10) var emissive_sampler: sampler;

// What the material is at a fragment (btf-core pbr_texture.rs Surface).
struct Ggx {
    base: vec3<f32>,
    metallic: f32,
    roughness: f32,
}

fn has_texture(k: u32) -> bool {
    return (material.textured & (1u << k)) != 0u;
}

// btf-core pbr_texture.rs lod: log2(footprint * stretch * max(width, height)), never NaN.
fn texture_lod(footprint: f32, stretch: f32, size: vec2<u32>) -> f32 {
    let texels = footprint * stretch * f32(max(size.x, size.y));
    if texels > 0.0 && texels <= 3.0e38 {
        return max(log2(texels), -64.0);
    }
    if texels <= 3.0e38 {
        return -64.0;
    }
    return 64.0;
}

// Texture k at glTF uv `uv` (TextureRef::sample): its transform, then its sampler at the level
// of detail of a pixel spanning `footprint` mesh uv units.
fn sample_texture(t: texture_2d<f32>, s: sampler, k: u32, uv: vec2<f32>, footprint: f32) -> vec4<f32> {
    let r0 = material.uv_transforms[2u * k];
    let r1 = material.uv_transforms[2u * k + 1u];
    let at = vec2<f32>(dot(r0.xy, uv) + r0.z, dot(r1.xy, uv) + r1.z);
    // Beyond a million tiles f32 has no fraction of a texel left (TextureImage::sample).
    let bounded = clamp(at, vec2<f32>(-1.0e6), vec2<f32>(1.0e6));
    return textureSampleLevel(t, s, bounded, texture_lod(footprint, r0.w, textureDimensions(t)));
}

// Radiance towards `v` for unit radiance arriving from `l`, cosine included; both in the shading
// frame, normal = +z (btf-core pbr.rs ggx).
fn ggx(m: Ggx, l: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    let n_dot_l = l.z;
    let n_dot_v = v.z;
    if n_dot_l <= 0.0 || n_dot_v <= 0.0 {
        return vec3<f32>(0.0);
    }
    let alpha = max(m.roughness * m.roughness, 0.002);
    let a2 = alpha * alpha;
    let h = normalize(l + v);
    let n_dot_h = max(h.z, 0.0);
    let d_denom = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    let d = a2 / (PI * d_denom * d_denom);
    let lambda_l = 0.5 * (-1.0 + sqrt(1.0 + a2 * (1.0 - n_dot_l * n_dot_l) / (n_dot_l * n_dot_l)));
    let lambda_v = 0.5 * (-1.0 + sqrt(1.0 + a2 * (1.0 - n_dot_v * n_dot_v) / (n_dot_v * n_dot_v)));
    let g = 1.0 / (1.0 + lambda_l + lambda_v);
    let f0 = vec3<f32>(0.04) + (m.base - vec3<f32>(0.04)) * m.metallic;
    let schlick = pow(1.0 - clamp(dot(v, h), 0.0, 1.0), 5.0);
    let f = f0 + (vec3<f32>(1.0) - f0) * schlick;
    let specular = d * g * f / (4.0 * n_dot_l * n_dot_v);
    let diffuse = (vec3<f32>(1.0) - f) * (1.0 - m.metallic) * m.base / PI;
    return (diffuse + specular) * PI * n_dot_l;
}

// btf-core pbr.rs ggx_environment: the split-sum approximation, `v` in the tangent frame `f`.
fn ggx_environment(m: Ggx, v: vec3<f32>, f: TangentFrame) -> vec3<f32> {
    let n_dot_v = v.z;
    let intensity = frame.environment.y;
    if n_dot_v <= 0.0 || !(intensity > 0.0) {
        return vec3<f32>(0.0);
    }
    let reflected = vec3<f32>(-v.x, -v.y, v.z);
    let roughness = clamp(m.roughness, 0.0, 1.0);
    let lod = roughness * f32(SPECULAR_LEVELS - 1u);
    let prefiltered = specular_radiance(f.t * reflected.x + f.b * reflected.y + f.n * reflected.z, lod);
    let e = environment_irradiance(f.n);
    let ab = specular_albedo(n_dot_v, roughness);
    let f0 = vec3<f32>(0.04) + (m.base - vec3<f32>(0.04)) * m.metallic;
    let albedo = f0 * ab.x + vec3<f32>(ab.y);
    let diffuse = (1.0 - m.metallic) * m.base * (vec3<f32>(1.0) - albedo) * e / PI;
    let value = (diffuse + prefiltered * albedo) * intensity;
    return vec3<f32>(sanitize(value.r), sanitize(value.g), sanitize(value.b));
}

// The constant GGX reference: the material's factors, shaded in the fragment's tangent frame.
fn shade_constant(in: VertexOut) -> Shaded {
    let m = Ggx(material.base_color.rgb, material.metallic, material.roughness);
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
        s.radiance += ggx(m, l, s.view) * inc.radiance;
    }
    if ENVIRONMENT != ENV_NONE {
        s.radiance += ggx_environment(m, s.view, f);
    }
    return s;
}

fn shade(in: VertexOut) -> Shaded {
    if PBR_TEXTURED == 0u {
        return shade_constant(in);
    }
    return shade_textured(in);
}

fn shade_textured(in: VertexOut) -> Shaded {
    // Derivatives first, in uniform control flow: mesh uv units a pixel spans.
    let footprint = max(length(dpdx(in.uv)), length(dpdy(in.uv)));
    // Textures take glTF's uv (v down); meshes carry v up (mesh.rs).
    let uv = vec2<f32>(in.uv.x, 1.0 - in.uv.y);
    // btf-core pbr_texture.rs TexturedPbr::surface.
    var base = material.base_color;
    if has_texture(TEX_BASE_COLOR) {
        base *= sample_texture(base_color_texture, base_color_sampler, TEX_BASE_COLOR, uv, footprint);
    }
    if base.a < material.alpha_cutoff {
        discard;
    }
    var mr = vec4<f32>(1.0);
    if has_texture(TEX_METALLIC_ROUGHNESS) {
        mr = sample_texture(metallic_roughness_texture, metallic_roughness_sampler, TEX_METALLIC_ROUGHNESS, uv, footprint);
    }
    let m = Ggx(base.rgb, clamp(material.metallic * mr.b, 0.0, 1.0), clamp(material.roughness * mr.g, 0.0, 1.0));
    var emissive = material.emissive.rgb;
    if has_texture(TEX_EMISSIVE) {
        emissive *= sample_texture(emissive_texture, emissive_sampler, TEX_EMISSIVE, uv, footprint).rgb;
    }
    var occlusion = 1.0;
    if has_texture(TEX_OCCLUSION) {
        let o = sample_texture(occlusion_texture, occlusion_sampler, TEX_OCCLUSION, uv, footprint).r;
        occlusion = 1.0 + material.occlusion_strength * (o - 1.0);
    }
    var n = vec3<f32>(0.0, 0.0, 1.0);
    if has_texture(TEX_NORMAL) {
        let t = sample_texture(normal_texture, normal_sampler, TEX_NORMAL, uv, footprint).xyz * 2.0 - vec3<f32>(1.0);
        n = vec3<f32>(t.xy * material.normal_scale, t.z);
    }
    // The fragment's tangent frame (the debug outputs' frame, as the BTF's) and the shading
    // frame in it (pbr_texture.rs shading_frame).
    let f = tangent_frame(in.world_normal, in.world_tangent.xyz, in.world_tangent.w);
    let sf = tangent_frame(n, vec3<f32>(1.0, 0.0, 0.0), 1.0);
    var s: Shaded;
    s.view = to_tangent(f, view_direction(in.world_position));
    s.uv_lod = vec3<f32>(in.uv, footprint);
    let v = to_tangent(sf, s.view);
    for (var i = 0u; i < min(frame.light_count, MAX_LIGHTS); i++) {
        let inc = incoming(lights.items[i], in.world_position);
        let l = to_tangent(f, inc.direction);
        if i == 0u {
            s.light0 = l;
        }
        s.radiance += ggx(m, to_tangent(sf, l), v) * inc.radiance;
    }
    if ENVIRONMENT != ENV_NONE {
        var world: TangentFrame;
        world.t = f.t * sf.t.x + f.b * sf.t.y + f.n * sf.t.z;
        world.b = f.t * sf.b.x + f.b * sf.b.y + f.n * sf.b.z;
        world.n = f.t * sf.n.x + f.b * sf.n.y + f.n * sf.n.z;
        s.radiance += ggx_environment(m, v, world) * occlusion;
    }
    s.radiance += emissive;
    return s;
}
