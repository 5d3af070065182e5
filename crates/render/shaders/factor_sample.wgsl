// Factorised terms at a fragment, the GPU twin of btf-core factor/sample.rs
// (FactorisedBtf::sample_weighted with the weights of the lookup maps): the coefficients, the
// spatial maps, and the sums of shared, clustered, quantised and per-channel terms.

// FactorSpace::decode: the factor space to linear, never negative or NaN.
fn decode_space(x: f32) -> f32 {
    if FACTOR_SPACE == SPACE_SRGB {
        let e = min(sanitize(x), 1.0);
        if e <= 0.04045 {
            return e / 12.92;
        }
        return pow((e + 0.055) / 1.055, 2.4);
    }
    return sanitize(x);
}

// Texel `texel` of `pair` (its groups 2 texel and 2 texel + 1, eight halves).
fn coefficient_texel(pair: u32, texel: u32) -> vec4<u32> {
    let t = pair * ((factors.groups + 1u) / 2u) + texel;
    return textureLoad(coefficients, vec2<u32>(t % COEFFICIENT_WIDTH, t / COEFFICIENT_WIDTH), 0);
}

// The four coefficients of group `group` of `pair`.
fn coefficient_group(pair: u32, group: u32) -> vec4<f32> {
    let packed = coefficient_texel(pair, group / 2u);
    let words = select(packed.xy, packed.zw, group % 2u == 1u);
    return vec4<f32>(unpack2x16float(words.x), unpack2x16float(words.y));
}

// Pair `pair`'s coefficient texel `texel` (groups 2 texel and 2 texel + 1), times `w`, added to
// `c` and `c2`.
fn add_texel(pair: u32, texel: u32, w: f32, c: ptr<function, vec4<f32>>, c2: ptr<function, vec4<f32>>) {
    let packed = coefficient_texel(pair, texel);
    *c += w * vec4<f32>(unpack2x16float(packed.x), unpack2x16float(packed.y));
    *c2 += w * vec4<f32>(unpack2x16float(packed.z), unpack2x16float(packed.w));
}

// Layer `layer` of the maps at the fragment (factor space).
fn spatial(layer: u32, tex: vec2<f32>, texel: vec2<u32>) -> vec4<f32> {
    if SPATIAL == SPATIAL_NEAREST {
        return textureLoad(spatial_maps, texel, layer, 0);
    }
    return textureSampleLevel(spatial_maps, map_sampler, tex, layer, 0.0);
}

// ColorModel::to_rgb followed by the clamp at zero.
fn decode_color(c: vec3<f32>) -> vec3<f32> {
    if FACTOR_SPACE == SPACE_LOG_YUV {
        let y = exp(min(c.x, 80.0)) - DRR_EPS;
        let u = c.y * y + DRR_EPS;
        let v = c.z * y + DRR_EPS;
        let rgb = vec3<f32>(y + 1.13983 * v, y - 0.39465 * u - 0.5806 * v, y + 2.03211 * u);
        return vec3<f32>(
            sanitize(min(rgb.x, 1.0)),
            sanitize(min(rgb.y, 1.0)),
            sanitize(min(rgb.z, 1.0))
        );
    }
    return vec3<f32>(sanitize(c.x), sanitize(c.y), sanitize(c.z));
}

// The channel group `group` belongs to, as a one-hot RGB mask.
fn channel_mask(group: u32) -> vec3<f32> {
    let g = factors.channel_groups;
    if group < g.x {
        return vec3<f32>(1.0, 0.0, 0.0);
    }
    if group < g.x + g.y {
        return vec3<f32>(0.0, 1.0, 0.0);
    }
    return vec3<f32>(0.0, 0.0, 1.0);
}

// Per-channel terms at texel `tex`: every pair's channel values, then the blend of their colours.
// Two groups at a time, so each coefficient texel is fetched once per pair.
fn sample_per_channel(lt: Taps, vt: Taps, light_taps: u32, view_taps: u32, tex: vec2<f32>, texel: vec2<u32>) -> vec3<f32> {
    var values: array<vec3<f32>, MAX_PAIRS>;
    let texels_per_pair = (factors.groups + 1u) / 2u;
    for (var t = 0u; t < texels_per_pair; t++) {
        let first = 2u * t;
        let second = min(first + 1u, factors.groups - 1u);
        let sa = spatial(first, tex, texel);
        // A missing second group (odd group count) has zero coefficients: any layer will do.
        let sb = spatial(second, tex, texel);
        let ma = channel_mask(first);
        let mb = channel_mask(second);
        for (var i = 0u; i < light_taps; i++) {
            for (var j = 0u; j < view_taps; j++) {
                let packed = coefficient_texel(lt.index[i] * factors.views + vt.index[j], t);
                let ca = vec4<f32>(unpack2x16float(packed.x), unpack2x16float(packed.y));
                let cb = vec4<f32>(unpack2x16float(packed.z), unpack2x16float(packed.w));
                values[i * 4u + j] += dot(ca, sa) * ma + dot(cb, sb) * mb;
            }
        }
    }
    var rgb = vec3<f32>(0.0);
    for (var i = 0u; i < light_taps; i++) {
        for (var j = 0u; j < view_taps; j++) {
            rgb += (lt.weight[i] * vt.weight[j]) * decode_color(values[i * 4u + j]);
        }
    }
    return rgb;
}

// Clustered shared terms at the fragment, in the factor space: btf_core's bilinear_texels (or
// the nearest texel), each tap decoded with its cluster's coefficients.
fn sample_clustered(lt: Taps, vt: Taps, light_taps: u32, view_taps: u32, wrapped: vec2<f32>, texel: vec2<u32>) -> vec3<f32> {
    let spatial_taps = bilinear_taps(wrapped, texel);
    var taps = spatial_taps.texels;
    let weights = spatial_taps.weights;
    let count = spatial_taps.count;
    var clusters: array<u32, 4>;
    for (var i = 0u; i < count; i++) {
        clusters[i] = textureLoad(cluster_map, taps[i], 0).x;
    }
    var encoded = vec3<f32>(0.0);
    for (var group = 0u; group < factors.groups; group++) {
        var blended_for = 0xffffffffu;
        var c = vec4<f32>(0.0);
        for (var t = 0u; t < count; t++) {
            let cluster = clusters[t];
            if cluster != blended_for {
                c = vec4<f32>(0.0);
                for (var i = 0u; i < light_taps; i++) {
                    for (var j = 0u; j < view_taps; j++) {
                        let pair = cluster * factors.pairs + lt.index[i] * factors.views + vt.index[j];
                        c += (lt.weight[i] * vt.weight[j]) * coefficient_group(pair, group);
                    }
                }
                blended_for = cluster;
            }
            let a = textureLoad(spatial_maps, taps[t], 3u * group, 0);
            let b = textureLoad(spatial_maps, taps[t], 3u * group + 1u, 0);
            let d = textureLoad(spatial_maps, taps[t], 3u * group + 2u, 0);
            encoded += weights[t] * (c.x * a.xyz + c.y * vec3<f32>(a.w, b.xy) + c.z * vec3<f32>(b.zw, d.x)
                + c.w * d.yzw);
        }
    }
    return encoded;
}

// Texel `t` of the coefficient texture (row-major, COEFFICIENT_WIDTH a row).
fn coefficient_at(t: u32) -> vec4<u32> {
    return textureLoad(coefficients, vec2<u32>(t % COEFFICIENT_WIDTH, t / COEFFICIENT_WIDTH), 0);
}

// ColorBasis::inverse: factor-space RGB of the basis's values.
fn from_basis(c: vec3<f32>) -> vec3<f32> {
    if COLOR_BASIS == BASIS_YCC {
        let y = c.x;
        let b = y + c.y * (1.8556 / CHROMA_WEIGHT);
        let r = y + c.z * (1.5748 / CHROMA_WEIGHT);
        return vec3<f32>(r, (y - 0.2126 * r - 0.0722 * b) / 0.7152, b);
    }
    return c;
}

// Quantised maps of axis `axis`, terms 4g .. 4g + 3, decoded from their stored values `v`.
fn map_range(axis: u32, g: u32, v: vec4<f32>) -> vec4<f32> {
    let at = 2u * (axis * factors.groups + g);
    return factors.map_ranges[at] + factors.map_ranges[at + 1u] * v;
}

// The stored values of quantised maps (axis `axis`, terms 4g .. 4g + 3) at `texel`, in [0, 1].
fn quantised_maps(axis: u32, g: u32, texel: vec2<u32>) -> vec4<f32> {
    let per_axis = factors.quantised.x;
    if QUANTISED == QUANTISED_BC5 {
        let first = axis * per_axis + 2u * g;
        let a = textureLoad(spatial_maps, texel, first, 0).xy;
        var b = vec2<f32>(0.0);
        if 2u * g + 1u < per_axis {
            b = textureLoad(spatial_maps, texel, first + 1u, 0).xy;
        }
        return map_range(axis, g, vec4<f32>(a, b));
    }
    return map_range(axis, g, textureLoad(spatial_maps, texel, axis * per_axis + g, 0));
}

// The same, filtered by the sampler at `tex`.
fn quantised_maps_filtered(axis: u32, g: u32, tex: vec2<f32>) -> vec4<f32> {
    let per_axis = factors.quantised.x;
    if QUANTISED == QUANTISED_BC5 {
        let first = axis * per_axis + 2u * g;
        let a = textureSampleLevel(spatial_maps, map_sampler, tex, first, 0.0).xy;
        var b = vec2<f32>(0.0);
        if 2u * g + 1u < per_axis {
            b = textureSampleLevel(spatial_maps, map_sampler, tex, first + 1u, 0.0).xy;
        }
        return map_range(axis, g, vec4<f32>(a, b));
    }
    return map_range(axis, g, textureSampleLevel(spatial_maps, map_sampler, tex, axis * per_axis + g, 0.0));
}

// Cluster `cluster`'s group `g` of coefficients blended over the taps, scaled (zero past its
// rank).
fn quantised_blend(cluster: u32, g: u32, lt: Taps, vt: Taps, light_taps: u32, view_taps: u32) -> vec4<f32> {
    let info = factors.cluster_words[cluster / 4u][cluster % 4u];
    let groups = info & 31u;
    let first = info >> 5u;
    if g >= groups {
        return vec4<f32>(0.0);
    }
    var c = vec4<f32>(0.0);
    for (var i = 0u; i < light_taps; i++) {
        for (var j = 0u; j < view_taps; j++) {
            let pair = lt.index[i] * factors.views + vt.index[j];
            let word = first + pair * groups + g;
            c += (lt.weight[i] * vt.weight[j]) * unpack4x8snorm(coefficient_at(word / 4u)[word % 4u]);
        }
    }
    return c * bitcast<vec4<f32>>(coefficient_at(cluster * factors.groups + g));
}

// Quantised terms at the fragment, in the factor space: QuantisedTerms::encoded, the sum over
// btf_core's bilinear_texels (or the nearest texel) of each texel's maps dotted with its
// cluster's coefficients, in another order: the first texel's cluster's coefficients with the
// sampler's filtered maps, then each texel of another cluster corrected by its own.
fn sample_quantised(lt: Taps, vt: Taps, light_taps: u32, view_taps: u32, wrapped: vec2<f32>, texel: vec2<u32>) -> vec3<f32> {
    var taps = bilinear_taps(wrapped, texel);
    var clusters: array<u32, 4>;
    for (var t = 0u; t < taps.count; t++) {
        clusters[t] = textureLoad(cluster_map, taps.texels[t], 0).x;
    }
    let tex = vec2<f32>(wrapped.x, 1.0 - wrapped.y);
    var encoded = vec3<f32>(0.0);
    for (var g = 0u; g < factors.groups; g++) {
        let c = quantised_blend(clusters[0], g, lt, vt, light_taps, view_taps);
        var y: vec4<f32>;
        var cb: vec4<f32>;
        var cr: vec4<f32>;
        if SPATIAL == SPATIAL_NEAREST {
            y = quantised_maps(0u, g, taps.texels[0]);
            cb = quantised_maps(1u, g, taps.texels[0]);
            cr = quantised_maps(2u, g, taps.texels[0]);
        } else {
            y = quantised_maps_filtered(0u, g, tex);
            cb = quantised_maps_filtered(1u, g, tex);
            cr = quantised_maps_filtered(2u, g, tex);
        }
        encoded += vec3<f32>(dot(c, y), dot(c, cb), dot(c, cr));
        // Texels of other clusters: their coefficients instead of the first texel's, blended
        // again only when the cluster changes.
        var blended_for = clusters[0];
        var other = c;
        for (var t = 1u; t < taps.count; t++) {
            if clusters[t] == clusters[0] {
                continue;
            }
            if clusters[t] != blended_for {
                other = quantised_blend(clusters[t], g, lt, vt, light_taps, view_taps);
                blended_for = clusters[t];
            }
            let d = other - c;
            let at = taps.texels[t];
            let v = vec3<f32>(dot(d, quantised_maps(0u, g, at)), dot(d, quantised_maps(1u, g, at)), dot(d, quantised_maps(2u, g, at)));
            encoded += taps.weights[t] * v;
        }
    }
    return from_basis(encoded);
}

// The texels a spatial filter reads (btf_core's bilinear_texels, or the nearest texel), rows
// from the top, and their weights.
struct SpatialTaps {
    texels: array<vec2<u32>, 4>,
    weights: vec4<f32>,
    count: u32,
}

fn bilinear_taps(wrapped: vec2<f32>, texel: vec2<u32>) -> SpatialTaps {
    var s: SpatialTaps;
    s.weights = vec4<f32>(1.0, 0.0, 0.0, 0.0);
    s.count = 1u;
    s.texels[0] = texel;
    if SPATIAL != SPATIAL_NEAREST {
        let size = vec2<i32>(i32(factors.image_width), i32(factors.image_height));
        let p = wrapped * vec2<f32>(size) - 0.5;
        let p0 = floor(p);
        let f = p - p0;
        let c0 = ((i32(p0.x) % size.x) + size.x) % size.x;
        let c1 = (c0 + 1) % size.x;
        let r0 = ((i32(p0.y) % size.y) + size.y) % size.y;
        let r1 = (r0 + 1) % size.y;
        // Rows from the bottom to rows from the top.
        let t0 = u32(size.y - 1 - r0);
        let t1 = u32(size.y - 1 - r1);
        s.texels[0] = vec2<u32>(u32(c0), t0);
        s.texels[1] = vec2<u32>(u32(c1), t0);
        s.texels[2] = vec2<u32>(u32(c0), t1);
        s.texels[3] = vec2<u32>(u32(c1), t1);
        s.weights = vec4<f32>((1.0 - f.x) * (1.0 - f.y), f.x * (1.0 - f.y), (1.0 - f.x) * f.y, f.x * f.y);
        s.count = 4u;
    }
    return s;
}

fn sample_factorised(uv_mesh: vec2<f32>, light: vec3<f32>, view: vec3<f32>) -> vec3<f32> {
    let lt = lookup(light, MAP_LAYER_LIGHT + LIGHT_MODE, LIGHT_MODE, factors.map_resolution);
    let vt = lookup(view, MAP_LAYER_VIEW + VIEW_MODE, VIEW_MODE, factors.map_resolution);
    let scale = horizon_scale(light, lt, vt);
    if scale == 0.0 {
        return vec3<f32>(0.0);
    }
    let p = map_point(uv_mesh);
    let wrapped = p.wrapped;
    let tex = p.tex;
    let texel = p.texel;
    // In nearest modes the tap counts are the constant 1 (the loops unroll).
    let light_taps = select(lt.count, 1u, LIGHT_MODE == MODE_NEAREST);
    let view_taps = select(vt.count, 1u, VIEW_MODE == MODE_NEAREST);
    if FACTOR_SPACE >= SPACE_RGB_CHANNELS {
        return sample_per_channel(lt, vt, light_taps, view_taps, tex, texel) * scale;
    }
    if QUANTISED != QUANTISED_NONE {
        return decode_rgb(sample_quantised(lt, vt, light_taps, view_taps, wrapped, texel)) * scale;
    }
    var encoded = vec3<f32>(0.0);
    if CLUSTERED {
        encoded = sample_clustered(lt, vt, light_taps, view_taps, wrapped, texel);
    }
    for (var group = 0u; group < factors.groups && !CLUSTERED; group++) {
        var c = vec4<f32>(0.0);
        for (var i = 0u; i < light_taps; i++) {
            for (var j = 0u; j < view_taps; j++) {
                let pair = lt.index[i] * factors.views + vt.index[j];
                c += (lt.weight[i] * vt.weight[j]) * coefficient_group(pair, group);
            }
        }
        let a = spatial(3u * group, tex, texel);
        let b = spatial(3u * group + 1u, tex, texel);
        let d = spatial(3u * group + 2u, tex, texel);
        encoded += c.x * a.xyz + c.y * vec3<f32>(a.w, b.xy) + c.z * vec3<f32>(b.zw, d.x)
            + c.w * d.yzw;
    }
    return decode_rgb(encoded) * scale;
}

// A group's four terms (its three layers `a`, `b`, `d`) times coefficients `c`.
fn combine(c: vec4<f32>, a: vec4<f32>, b: vec4<f32>, d: vec4<f32>) -> vec3<f32> {
    return c.x * a.xyz + c.y * vec3<f32>(a.w, b.xy) + c.z * vec3<f32>(b.zw, d.x) + c.w * d.yzw;
}

// Group `g`'s four terms at the fragment (its three layers in `maps`) times coefficients `c`.
fn combine_group(c: vec4<f32>, g: u32, maps: ptr<function, array<vec4<f32>, 24>>) -> vec3<f32> {
    return combine(c, (*maps)[3u * g], (*maps)[3u * g + 1u], (*maps)[3u * g + 2u]);
}

// The texel and the sampler coordinate of BTF uv `uv` (wrapped).
struct MapPoint {
    wrapped: vec2<f32>,
    tex: vec2<f32>,
    texel: vec2<u32>,
}

// The maps of groups `g` and `g + 1` at `at`, three layers each (zero for a second group past
// `groups`): one pass's, fetched for that pass only.
struct PairMaps {
    a: array<vec4<f32>, 3>,
    b: array<vec4<f32>, 3>,
}

fn pair_maps(g: u32, groups: u32, at: MapPoint) -> PairMaps {
    var m: PairMaps;
    m.a = array<vec4<f32>, 3>(
        spatial(3u * g, at.tex, at.texel),
        spatial(3u * g + 1u, at.tex, at.texel),
        spatial(3u * g + 2u, at.tex, at.texel),
    );
    if g + 1u < groups {
        m.b = array<vec4<f32>, 3>(
            spatial(3u * g + 3u, at.tex, at.texel),
            spatial(3u * g + 4u, at.tex, at.texel),
            spatial(3u * g + 5u, at.tex, at.texel),
        );
    }
    return m;
}

// Coefficients `c` (group 2 texel's four terms) and `c2` (the next group's) dotted with the
// pair's maps.
fn combine_pair(c: vec4<f32>, c2: vec4<f32>, pair: PairMaps) -> vec3<f32> {
    return combine(c, pair.a[0], pair.a[1], pair.a[2]) + combine(c2, pair.b[0], pair.b[1], pair.b[2]);
}

fn map_point(uv_mesh: vec2<f32>) -> MapPoint {
    let uv = uv_mesh * factors.uv_scale;
    var p: MapPoint;
    p.wrapped = vec2<f32>(wrap_unit(uv.x), wrap_unit(uv.y));
    p.tex = vec2<f32>(p.wrapped.x, 1.0 - p.wrapped.y);
    let column = min(u32(p.wrapped.x * f32(factors.image_width)), factors.image_width - 1u);
    let row_from_bottom = min(u32(p.wrapped.y * f32(factors.image_height)), factors.image_height - 1u);
    p.texel = vec2<u32>(column, factors.image_height - 1u - row_from_bottom);
    return p;
}
