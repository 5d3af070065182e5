// Factorised BTF materials: the GPU twin of btf_core::factor::FactorisedBtf::sample_weighted with
// the weights of the lookup maps (angular.wgsl). Every light is resident. Terms go in groups of
// four: a group's coefficients are four half floats (two groups to an rgba32uint texel).
// Shared terms (btf-core's factorisation): `rank` RGB spatial maps, a group's twelve channels in
// three rgba16float layers; the coefficients of the pairs the maps choose are blended first (the
// decoding is linear in them), then the group's three layers are fetched once.
// Clustered shared terms (local PCA): each texel's cluster has its own coefficients, so the
// spatial filter blends decoded texels (the CPU's bilinear taps, in its order), each with its
// cluster's blend of coefficients, made again only when the cluster changes from the last tap.
// Quantised terms (QUANTISED, btf_core::factor::quantised): clustered, in a colour basis, with a
// rank per cluster, 8-bit maps with a range per (axis, term) and 8-bit coefficients with a scale
// per (cluster, term); summed as the clustered terms are (sample_quantised).
// Per-channel terms (a Bonn DFMF file's own factors): each channel's groups in turn, one layer per
// group; every layer is fetched once and dotted with each pair's coefficients, then each pair's
// three channel values are decoded by the colour model and the colours blended.
// Under an environment (ENVIRONMENT, global shared terms of rank up to 4 MAX_ENV_GROUPS): the
// sum over the quadrature's directions of E_i B(x, l_i, v) (sample_environment below), or in
// the fitted mode the sun as a light and the quadratic against the moments (per view, or the
// blended map's with interpolated views: sample_fitted). Either sum also takes the scene's
// first light, on the maps it fetches.
// Keep in sync with crates/render/src/gpu_data.rs (FactorParams, the codes) and factored.rs.
#include "shade_entry.wgsl"
#include "angular.wgsl"

const SPACE_SRGB: u32 = 0u;
const SPACE_LINEAR: u32 = 1u;
const SPACE_RGB_CHANNELS: u32 = 2u;
const SPACE_LOG_YUV: u32 = 3u;
// The most (light, view) pairs of a fragment: 4 light taps x 4 view taps.
const MAX_PAIRS: u32 = 16u;
// The reference loader's offset that keeps log-luminance finite at black (btf_core::dfmf).
const DRR_EPS: f32 = 1e-5;
// Texels per row of the coefficient texture (a power of two: addressing by shifts).
const COEFFICIENT_WIDTH: u32 = 2048u;
// The environment sum holds the filtered maps of this many groups (rank 32) in registers.
const MAX_ENV_GROUPS: u32 = 8u;

// Quantised terms' maps: none (half-float factors), bytes (rgba8unorm layers, four terms of an
// axis each) or BC5 (two terms each); their colour basis (btf_core::factor::ColorBasis).
const QUANTISED_NONE: u32 = 0u;
const QUANTISED_UNORM8: u32 = 1u;
const QUANTISED_BC5: u32 = 2u;
const BASIS_RGB: u32 = 0u;
const BASIS_YCC: u32 = 1u;
// ColorBasis::CHROMA_WEIGHT.
const CHROMA_WEIGHT: f32 = 2.5;
// The groups of four terms and the clusters whose ranges and places FactorParams holds.
const QUANTISED_MAX_GROUPS: u32 = 16u;
const QUANTISED_MAX_CLUSTERS: u32 = 256u;

override FACTOR_SPACE: u32 = SPACE_SRGB;
override QUANTISED: u32 = QUANTISED_NONE;
override COLOR_BASIS: u32 = BASIS_RGB;
// Clustered shared terms (factors.clusters > 1): a pipeline of their own, so that the global
// path compiles without the clustered one (llvmpipe pays for the code it carries).
override CLUSTERED: bool = false;

struct FactorParams {
    // Mesh uv times this is BTF uv (tiling).
    uv_scale: f32,
    // Groups of four terms (rank / 4, rounded up; missing terms are zero).
    groups: u32,
    map_resolution: u32,
    // View directions (pairs are numbered light * views + view).
    views: u32,
    image_width: u32,
    image_height: u32,
    // Clusters of texels (1: one global basis); pair p of cluster c is c * pairs + p.
    clusters: u32,
    pairs: u32,
    // Per-channel terms: each channel's groups (w unused); shared terms: 0.
    channel_groups: vec4<u32>,
    // Quantised terms: map layers per axis (yzw unused).
    quantised: vec4<u32>,
    // Quantised terms: axis a's maps of group g decode as offset + scale * stored, the four
    // offsets at 2 (a * groups + g), the scales after them.
    map_ranges: array<vec4<f32>, 6u * QUANTISED_MAX_GROUPS>,
    // Quantised terms: cluster c's first coefficient word * 32 + its groups, at [c / 4][c % 4].
    cluster_words: array<vec4<u32>, QUANTISED_MAX_CLUSTERS / 4u>,
}

@group(2) @binding(0) var<uniform> factors: FactorParams;
@group(2) @binding(1) var lookup_maps: texture_2d_array<u32>;
// Pair p's groups 2t and 2t + 1 at texel t' = p * ceil(groups / 2) + t, (t' % COEFFICIENT_WIDTH,
// t' / COEFFICIENT_WIDTH): xy the first group's four halves, zw the second's. One global basis
// of shared terms has the fitted mode's moments after the pairs (FittedMoments): monomial m
// (of the nine but z², environment::moment_monomials) at view v is pair
// factors.pairs + m * views + v, and at texel t of the blended map
// factors.pairs + MOMENTS * views + t * MOMENTS + m.
// Quantised terms hold words instead (texel t's four words are 4t .. 4t + 3;
// btf_core::gpu::FactorLayout::coefficient_bytes): texel c * groups + g is cluster c's group
// g's four coefficient scales; word first + pair * (its groups) + g its pair's four snorm
// coefficients (first and its groups: factors.cluster_words).
@group(2) @binding(2) var coefficients: texture_2d<u32>;
// Group g's maps in layers 3g .. 3g + 2: term 4g + j's RGB are channels 3j .. 3j + 2.
@group(2) @binding(3) var spatial_maps: texture_2d_array<f32>;
@group(2) @binding(4) var map_sampler: sampler;
// Each texel's cluster (rows from the top); one texel without clusters.
@group(2) @binding(5) var cluster_map: texture_2d<u32>;
// The environment's table (btf_core::gpu::environment_table_texels). Rows 0 and 1, the
// quadrature's directions in progressive order: column k, row 0: direction in the tangent frame
// and weight; row 1: light index, cell (sr). Row TABLE_MOMENTS_ROW: Quadrature::moments in
// texels 0 to 2.
@group(2) @binding(6) var quadrature: texture_2d<f32>;
const TABLE_MOMENTS_ROW: u32 = 2u;
// Monomials the fitted mode's moments are taken of (all but z²), and the side of their map
// blended over the interpolated view taps (btf_core::factor::FittedMoments).
const MOMENTS: u32 = 9u;
const MOMENT_MAP_RESOLUTION: u32 = 64u;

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

fn sample_factored(uv_mesh: vec2<f32>, light: vec3<f32>, view: vec3<f32>) -> vec3<f32> {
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

// FactorisedBtf::sample_environment with the energies of btf_core::environment::energy, for
// the quadrature slots this frame takes (all of them in exact mode; in progressive mode
// `progressive_per_frame` consecutive slots from a per-pixel start, scaled by n / count).
// Each direction's value is decoded and clamped by itself (why: FactorisedBtf::
// sample_environment). Plus the scene's first light (`light0` in the tangent frame,
// `radiance0`; zero for none), as sample_factored would give it, on the same view taps.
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

// The fitted mode: the sun as a directional light (sample_factored's sum) and
// FactorisedBtf::sample_fitted for the quadratic, times the intensity; plus the scene's first
// light (`light0` in the tangent frame, `radiance0`; zero for none), as sample_factored would
// give it. All in one pass over the groups: the view's taps and each group's maps are fetched
// once for the three (further lights take their own sample_factored).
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

fn shade(in: VertexOut) -> Shaded {
    let f = tangent_frame(in.world_normal, in.world_tangent.xyz, in.world_tangent.w);
    var s: Shaded;
    s.view = to_tangent(f, view_direction(in.world_position));
    s.uv_lod = vec3<f32>(in.uv, 0.0);
    // Under an environment the first light is summed by its sum, on the maps it fetches.
    var first = 0u;
    var light0 = vec3<f32>(0.0, 0.0, 1.0);
    var radiance0 = vec3<f32>(0.0);
    if ENVIRONMENT != ENV_NONE && frame.light_count > 0u {
        let inc = incoming(lights.items[0], in.world_position);
        light0 = to_tangent(f, inc.direction);
        radiance0 = inc.radiance;
        s.light0 = light0;
        first = 1u;
    }
    for (var i = first; i < min(frame.light_count, MAX_LIGHTS); i++) {
        let inc = incoming(lights.items[i], in.world_position);
        let local = to_tangent(f, inc.direction);
        if i == 0u {
            s.light0 = local;
        }
        s.radiance += sample_factored(in.uv, local, s.view) * inc.radiance;
    }
    // The renderer sets ENVIRONMENT only for global shared terms of rank <= 4 MAX_ENV_GROUPS.
    if ENVIRONMENT == ENV_FITTED {
        s.radiance += sample_fitted(in.uv, s.view, f, light0, radiance0);
    } else if ENVIRONMENT != ENV_NONE {
        s.radiance += sample_environment(in.uv, s.view, f, vec2<u32>(in.clip.xy), light0, radiance0);
    }
    return s;
}
