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
// This file holds the program's codes, parameters and bindings and its `shade`; the sums are in
// factor_sample.wgsl and factor_environment.wgsl, the twins of btf-core factor/sample.rs and
// factor/environment.rs.
// Keep in sync with crates/render/src/gpu_data.rs (FactorParams, the codes) and factorised.rs.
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

#include "factor_sample.wgsl"
#include "factor_environment.wgsl"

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
        s.radiance += sample_factorised(in.uv, local, s.view) * inc.radiance;
    }
    // The renderer sets ENVIRONMENT only for global shared terms of rank <= 4 MAX_ENV_GROUPS.
    if ENVIRONMENT == ENV_FITTED {
        s.radiance += sample_fitted(in.uv, s.view, f, light0, radiance0);
    } else if ENVIRONMENT != ENV_NONE {
        s.radiance += sample_environment(in.uv, s.view, f, vec2<u32>(in.clip.xy), light0, radiance0);
    }
    return s;
}
