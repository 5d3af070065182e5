// A factorised material under the environment, the GPU twin of btf-core factor/environment.rs:
// the sum over the quadrature's directions (exact and progressive) and the fitted mode.

// FactorisedBtf::sample_environment with the energies of btf_core::environment::energy, for
// the quadrature slots this frame takes (all of them in exact mode; in progressive mode
// `progressive_per_frame` consecutive slots from a per-pixel start, scaled by n / count).
// Each direction's value is decoded and clamped by itself (why: FactorisedBtf::
// sample_environment). Plus the scene's first light (`light0` in the tangent frame,
// `radiance0`; zero for none), as sample_factorised would give it, on the same view taps.
//
// One pass over the groups, two at a time with their maps fetched for the pass (as in
// sample_fitted), sums the first light and the first direction; it also keeps the maps, which
// further directions read back (llvmpipe holds that indexed array in memory; the first light
// and the first direction do not read it).
fn sample_environment(uv_mesh: vec2<f32>, view: vec3<f32>, f: TangentFrame, pixel: vec2<u32>, light0: vec3<f32>, radiance0: vec3<f32>) -> vec3<f32> {
    let vt = lookup(view, MAP_LAYER_VIEW + VIEW_MODE, VIEW_MODE, factors.map_resolution);
    var view_scale = 1.0;
    if VIEW_HORIZON == HORIZON_FADE {
        view_scale = vt.fade;
    }
    if view_scale == 0.0 {
        return vec3<f32>(0.0);
    }
    let view_taps = select(vt.count, 1u, VIEW_MODE == MODE_NEAREST);
    let groups = min(factors.groups, MAX_ENV_GROUPS);
    let at = map_point(uv_mesh);
    // The scene's first light.
    let lt0 = lookup(light0, MAP_LAYER_LIGHT + LIGHT_MODE, LIGHT_MODE, factors.map_resolution);
    var scale0 = horizon_scale(light0, lt0, vt);
    if !any(radiance0 > vec3<f32>(0.0)) {
        scale0 = 0.0;
    }
    let light0_taps = select(select(lt0.count, 1u, LIGHT_MODE == MODE_NEAREST), 0u, scale0 == 0.0);
    // Light directions (one global basis: pairs are lights x views); none without intensity.
    let intensity = frame.environment.y;
    let n = factors.pairs / factors.views;
    var count = select(0u, n, intensity > 0.0);
    var first = 0u;
    var scale = 1.0;
    if ENVIRONMENT == ENV_PROGRESSIVE {
        count = select(0u, clamp(frame.progressive_per_frame, 1u, n), intensity > 0.0);
        first = ((frame.progressive_frame % n) * count + pixel_offset(pixel) % n) % n;
        scale = f32(n) / f32(max(count, 1u));
    }
    var d = environment_direction(first, count > 0u, f, intensity);
    var maps: array<vec4<f32>, 24>;
    var lit0 = vec3<f32>(0.0);
    var lit = vec3<f32>(0.0);
    for (var g = 0u; g < groups; g += 2u) {
        let pair = pair_maps(g, groups, at);
        let texel = g / 2u;
        lit0 += pass_sum(lt0, light0_taps, vt, view_taps, texel, pair);
        lit += pass_sum(d.taps, d.count, vt, view_taps, texel, pair);
        for (var i = 0u; i < 3u; i++) {
            maps[3u * g + i] = pair.a[i];
            maps[3u * g + 3u + i] = pair.b[i];
        }
    }
    var acc = vec3<f32>(0.0);
    if d.count > 0u {
        acc = d.energy * decode_rgb(lit);
    }
    for (var j = 1u; j < count; j++) {
        d = environment_direction((first + j) % n, true, f, intensity);
        if d.count > 0u {
            acc += d.energy * decode_rgb(cached_sum(d.taps, 1u, vt, view_taps, groups, &maps));
        }
    }
    var direct = vec3<f32>(0.0);
    if scale0 > 0.0 {
        direct = decode_rgb(lit0) * (radiance0 * scale0);
    }
    return acc * (scale * view_scale) + direct;
}

// Quadrature slot `k`'s direction as one light tap (its cell, weight 1) and its energy: no tap
// when `taken` is false or the cell has no weight.
struct EnvironmentDirection {
    taps: Taps,
    count: u32,
    energy: vec3<f32>,
}

fn environment_direction(k: u32, taken: bool, f: TangentFrame, intensity: f32) -> EnvironmentDirection {
    var d: EnvironmentDirection;
    d.taps.weight = vec4<f32>(1.0, 0.0, 0.0, 0.0);
    d.count = 0u;
    d.energy = vec3<f32>(0.0);
    if !taken {
        return d;
    }
    let q = textureLoad(quadrature, vec2<u32>(k, 0u), 0);
    if !(q.w > 0.0) {
        return d;
    }
    let cell = textureLoad(quadrature, vec2<u32>(k, 1u), 0);
    let world = f.t * q.x + f.b * q.y + f.n * q.z;
    d.energy = environment_radiance(world, environment_lod(cell.y)) * (q.w * intensity);
    d.taps.index = vec4<u32>(u32(cell.x), 0u, 0u, 0u);
    d.count = 1u;
    return d;
}

// FactorSpace::decode of each channel.
fn decode_rgb(encoded: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(decode_space(encoded.r), decode_space(encoded.g), decode_space(encoded.b));
}

// The coefficients blended over `light_taps` light taps x `view_taps` view taps, dotted with
// the first `groups` groups' filtered `maps` (encoded, in the factor space). Two groups per
// coefficient texel: each texel fetched once per pair of taps.
fn cached_sum(lt: Taps, light_taps: u32, vt: Taps, view_taps: u32, groups: u32, maps: ptr<function, array<vec4<f32>, 24>>) -> vec3<f32> {
    var encoded = vec3<f32>(0.0);
    for (var g = 0u; g < groups; g += 2u) {
        var c = vec4<f32>(0.0);
        var c2 = vec4<f32>(0.0);
        for (var i = 0u; i < light_taps; i++) {
            for (var t = 0u; t < view_taps; t++) {
                add_texel(lt.index[i] * factors.views + vt.index[t], g / 2u, lt.weight[i] * vt.weight[t], &c, &c2);
            }
        }
        encoded += combine_group(c, g, maps);
        if g + 1u < groups {
            encoded += combine_group(c2, g + 1u, maps);
        }
    }
    return encoded;
}

// The moments of coefficient texel `texel` (groups 2 texel and 2 texel + 1) at pairs `first`
// plus each tap's index, blended by the taps and dotted with the groups' filtered maps `pair`.
fn moment_term(first: u32, texel: u32, taps: Taps, count: u32, pair: PairMaps) -> vec3<f32> {
    var c = vec4<f32>(0.0);
    var c2 = vec4<f32>(0.0);
    for (var k = 0u; k < count; k++) {
        add_texel(first + taps.index[k], texel, taps.weight[k], &c, &c2);
    }
    return combine_pair(c, c2, pair);
}

// A light's share of one pass: coefficient texel `texel` blended over `light_taps` light taps x
// `view_taps` view taps, dotted with the pass's maps.
fn pass_sum(lt: Taps, light_taps: u32, vt: Taps, view_taps: u32, texel: u32, pair: PairMaps) -> vec3<f32> {
    var c = vec4<f32>(0.0);
    var c2 = vec4<f32>(0.0);
    for (var i = 0u; i < light_taps; i++) {
        for (var j = 0u; j < view_taps; j++) {
            add_texel(lt.index[i] * factors.views + vt.index[j], texel, lt.weight[i] * vt.weight[j], &c, &c2);
        }
    }
    return combine_pair(c, c2, pair);
}

// The texel of the blended moment map containing `view` (FittedMoments::at), row-major.
fn moment_map_texel(view: vec3<f32>) -> u32 {
    let t = map_uv(view) * f32(MOMENT_MAP_RESOLUTION);
    let texel = min(vec2<u32>(max(t, vec2<f32>(0.0))), vec2<u32>(MOMENT_MAP_RESOLUTION - 1u));
    return texel.y * MOMENT_MAP_RESOLUTION + texel.x;
}

// The fitted mode: the sun as a directional light (sample_factorised's sum) and
// FactorisedBtf::sample_fitted for the quadratic, times the intensity; plus the scene's first
// light (`light0` in the tangent frame, `radiance0`; zero for none), as sample_factorised would
// give it. All in one pass over the groups: the view's taps and each group's maps are fetched
// once for the three (further lights take their own sample_factorised).
fn sample_fitted(uv_mesh: vec2<f32>, view: vec3<f32>, f: TangentFrame, light0: vec3<f32>, radiance0: vec3<f32>) -> vec3<f32> {
    // Not above zero (or NaN): the environment adds nothing; the first light still shades.
    let intensity = select(0.0, frame.environment.y, frame.environment.y > 0.0);
    // The frame in map coordinates: the fit's are.
    let t = to_map(f.t);
    let b = to_map(f.b);
    let n = to_map(f.n);
    let vt = lookup(view, MAP_LAYER_VIEW + VIEW_MODE, VIEW_MODE, factors.map_resolution);
    let view_taps = select(vt.count, 1u, VIEW_MODE == MODE_NEAREST);
    // The sun's taps; none without a sun, or with it below the horizon.
    let sun = environment_terms.sun_radiance.xyz;
    let d = environment_terms.sun_direction.xyz;
    let sun_local = vec3<f32>(dot(t, d), dot(b, d), dot(n, d));
    let lt = lookup(sun_local, MAP_LAYER_LIGHT + LIGHT_MODE, LIGHT_MODE, factors.map_resolution);
    var sun_scale = horizon_scale(sun_local, lt, vt);
    if !any(sun > vec3<f32>(0.0)) || intensity == 0.0 {
        sun_scale = 0.0;
    }
    let light_taps = select(select(lt.count, 1u, LIGHT_MODE == MODE_NEAREST), 0u, sun_scale == 0.0);
    let lt0 = lookup(light0, MAP_LAYER_LIGHT + LIGHT_MODE, LIGHT_MODE, factors.map_resolution);
    var scale0 = horizon_scale(light0, lt0, vt);
    if !any(radiance0 > vec3<f32>(0.0)) {
        scale0 = 0.0;
    }
    let light0_taps = select(select(lt0.count, 1u, LIGHT_MODE == MODE_NEAREST), 0u, scale0 == 0.0);
    var view_scale = 1.0;
    if VIEW_HORIZON == HORIZON_FADE {
        view_scale = vt.fade;
    }
    let groups = min(factors.groups, MAX_ENV_GROUPS);
    let at = map_point(uv_mesh);
    let p = quadratic_in_frame(t, b, n);
    // The dome's moments: monomial m's at pair first + m * stride + the tap's index. With
    // interpolated views, the blended map's texel (one read: FittedMoments); else the view's
    // own, blended by the lookup's taps.
    var moment_taps = vt;
    var moment_count = view_taps;
    var first = factors.pairs;
    var stride = factors.views;
    if VIEW_MODE == MODE_INTERPOLATED {
        moment_taps.index = vec4<u32>(moment_map_texel(view) * MOMENTS, 0u, 0u, 0u);
        moment_taps.weight = vec4<f32>(1.0, 0.0, 0.0, 0.0);
        moment_count = 1u;
        first = factors.pairs + MOMENTS * factors.views;
        stride = 1u;
    }
    var lit = vec3<f32>(0.0);
    var lit0 = vec3<f32>(0.0);
    var encoded = vec3<f32>(0.0);
    // Two groups at a time, their maps fetched for this pass only, and monomial by monomial,
    // each written out: every index is a constant, so nothing lives in an indexed array
    // (llvmpipe keeps one in memory; with loops over monomials the frame took twice as long).
    for (var g = 0u; g < groups; g += 2u) {
        let pair = pair_maps(g, groups, at);
        let texel = g / 2u;
        lit += pass_sum(lt, light_taps, vt, view_taps, texel, pair);
        lit0 += pass_sum(lt0, light0_taps, vt, view_taps, texel, pair);
        // The moments leave out z² (1 - x² - y² on the sphere): its coefficient folds into
        // those of 1, x² and y² (Quadratic::folded).
        encoded += (p[0] + p[6]) * moment_term(first, texel, moment_taps, moment_count, pair)
            + p[1] * moment_term(first + stride, texel, moment_taps, moment_count, pair)
            + p[2] * moment_term(first + 2u * stride, texel, moment_taps, moment_count, pair)
            + p[3] * moment_term(first + 3u * stride, texel, moment_taps, moment_count, pair)
            + (p[4] - p[6]) * moment_term(first + 4u * stride, texel, moment_taps, moment_count, pair)
            + (p[5] - p[6]) * moment_term(first + 5u * stride, texel, moment_taps, moment_count, pair)
            + p[7] * moment_term(first + 6u * stride, texel, moment_taps, moment_count, pair)
            + p[8] * moment_term(first + 7u * stride, texel, moment_taps, moment_count, pair)
            + p[9] * moment_term(first + 8u * stride, texel, moment_taps, moment_count, pair);
    }
    var rgb = vec3<f32>(0.0);
    if sun_scale > 0.0 {
        rgb = decode_rgb(lit) * (sun * sun_scale);
    }
    var direct = vec3<f32>(0.0);
    if scale0 > 0.0 {
        direct = decode_rgb(lit0) * (radiance0 * scale0);
    }
    var dome = vec3<f32>(sanitize(encoded.r), sanitize(encoded.g), sanitize(encoded.b));
    if FACTOR_SPACE == SPACE_SRGB {
        // W = Σ_m P_m Q_m; the energy-weighted mean decoded once (environment::fit).
        let q0 = textureLoad(quadrature, vec2<u32>(0u, TABLE_MOMENTS_ROW), 0);
        let q1 = textureLoad(quadrature, vec2<u32>(1u, TABLE_MOMENTS_ROW), 0);
        let q2 = textureLoad(quadrature, vec2<u32>(2u, TABLE_MOMENTS_ROW), 0);
        let total = p[0] * q0.x + p[1] * q0.y + p[2] * q0.z + p[3] * q0.w + p[4] * q1.x
            + p[5] * q1.y + p[6] * q1.z + p[7] * q1.w + p[8] * q2.x + p[9] * q2.y;
        dome = vec3<f32>(0.0);
        for (var c = 0u; c < 3u; c++) {
            if total[c] > 0.0 {
                dome[c] = total[c] * decode_space(encoded[c] / total[c]);
            }
        }
    }
    return (rgb + dome * view_scale) * intensity + direct;
}
