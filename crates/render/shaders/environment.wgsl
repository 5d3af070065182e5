// The environment, the GPU twin of btf-core environment/ (mod.rs, pbr.rs, fit.rs): its lookup,
// the split sum's parts, the fitted quadratic, levels of detail and the pixel hash.

// environment::direction_to_uv with the frame's rotation.
fn environment_uv(world: vec3<f32>) -> vec2<f32> {
    let nd = try_normalize(world);
    let d = select(vec3<f32>(0.0, 1.0, 0.0), nd.xyz, nd.w > 0.5);
    let azimuth = atan2(-d.z, d.x);
    let u = wrap_unit(azimuth / TAU + frame.environment.x);
    let v = acos(clamp(d.y, -1.0, 1.0)) / PI;
    return vec2<f32>(u, v);
}

// Environment::radiance: the map towards world direction `world` at `lod`, without intensity.
fn environment_radiance(world: vec3<f32>, lod: f32) -> vec3<f32> {
    return textureSampleLevel(environment_map, environment_sampler, environment_uv(world), max(lod, 0.0)).rgb;
}

// SplitSum::specular's radiance.
fn specular_radiance(world: vec3<f32>, lod: f32) -> vec3<f32> {
    return textureSampleLevel(specular_map, environment_sampler, environment_uv(world), max(lod, 0.0)).rgb;
}

// SplitSum::irradiance: at world normal `n`, for the environment as turned.
fn environment_irradiance(n: vec3<f32>) -> vec3<f32> {
    let nn = try_normalize(n);
    let d = to_map(select(vec3<f32>(0.0, 1.0, 0.0), nn.xyz, nn.w > 0.5));
    let basis = array<f32, 9>(
        0.282095,
        0.488603 * d.y,
        0.488603 * d.z,
        0.488603 * d.x,
        1.092548 * d.x * d.y,
        1.092548 * d.y * d.z,
        0.315392 * (3.0 * d.z * d.z - 1.0),
        1.092548 * d.x * d.z,
        0.546274 * (d.x * d.x - d.y * d.y),
    );
    var e = vec3<f32>(0.0);
    for (var k = 0u; k < 9u; k++) {
        e += basis[k] * environment_terms.irradiance_sh[k].xyz;
    }
    return max(e, vec3<f32>(0.0));
}

// pbr::rotate_azimuth by the frame's rotation: world to the map's (unrotated) coordinates.
fn to_map(d: vec3<f32>) -> vec3<f32> {
    let angle = frame.environment.x * TAU;
    let s = sin(angle);
    let c = cos(angle);
    return vec3<f32>(d.x * c + d.z * s, d.y, d.z * c - d.x * s);
}

// aᵀ M e for the symmetric M whose entries are `xx .. yz` (RGB each).
fn symmetric_form(a: vec3<f32>, e: vec3<f32>, xx: vec3<f32>, yy: vec3<f32>, zz: vec3<f32>, xy: vec3<f32>, xz: vec3<f32>, yz: vec3<f32>) -> vec3<f32> {
    return a.x * (e.x * xx + e.y * xy + e.z * xz) + a.y * (e.x * xy + e.y * yy + e.z * yz)
        + a.z * (e.x * xz + e.y * yz + e.z * zz);
}

// environment::Quadratic::in_frame of the fitted radiance, for the frame with map-coordinate
// columns `t, b, n` (unit), without intensity. Written out: no index is dynamic.
fn quadratic_in_frame(t: vec3<f32>, b: vec3<f32>, n: vec3<f32>) -> array<vec3<f32>, 10> {
    let q = environment_terms.radiance_quadratic;
    let lx = q[1].xyz;
    let ly = q[2].xyz;
    let lz = q[3].xyz;
    // M of dᵀ M d: the squares' coefficients, and half the cross terms'.
    let xx = q[4].xyz;
    let yy = q[5].xyz;
    let zz = q[6].xyz;
    let xy = q[7].xyz * 0.5;
    let xz = q[8].xyz * 0.5;
    let yz = q[9].xyz * 0.5;
    return array<vec3<f32>, 10>(
        q[0].xyz,
        lx * t.x + ly * t.y + lz * t.z,
        lx * b.x + ly * b.y + lz * b.z,
        lx * n.x + ly * n.y + lz * n.z,
        symmetric_form(t, t, xx, yy, zz, xy, xz, yz),
        symmetric_form(b, b, xx, yy, zz, xy, xz, yz),
        symmetric_form(n, n, xx, yy, zz, xy, xz, yz),
        2.0 * symmetric_form(t, b, xx, yy, zz, xy, xz, yz),
        2.0 * symmetric_form(t, n, xx, yy, zz, xy, xz, yz),
        2.0 * symmetric_form(b, n, xx, yy, zz, xy, xz, yz),
    );
}

// SplitSum::albedo: (A, B) at (n.v, roughness), kept inside the table's texel centres.
fn specular_albedo(n_dot_v: f32, roughness: f32) -> vec2<f32> {
    let half = 0.5 / f32(LUT_SIZE);
    let uv = vec2<f32>(clamp(n_dot_v, half, 1.0 - half), clamp(roughness, half, 1.0 - half));
    return textureSampleLevel(albedo_table, environment_sampler, uv, 0.0).xy;
}

// Into [0, 1) (btf-core's wrap of texture coordinates).
fn wrap_unit(x: f32) -> f32 {
    let f = x - floor(x);
    return select(f, 0.0, f >= 1.0);
}

// environment::lod_for: the level whose texels cover a cell of `solid_angle_sr`.
fn environment_lod(solid_angle_sr: f32) -> f32 {
    let ratio = solid_angle_sr / frame.environment.z;
    return select(0.0, 0.5 * log2(ratio), ratio > 0.0);
}

// environment::pixel_offset.
fn pixel_offset(pixel: vec2<u32>) -> u32 {
    var h = (pixel.x * 0x8da6b343u) ^ (pixel.y * 0xd8163841u);
    h ^= h >> 15u;
    h *= 0x2c1b3c6du;
    h ^= h >> 12u;
    return h;
}
