// The GPU twin of btf-core's angular interpolation: nearest, barycentric over the spherical
// triangulation, bilinear on uniform grids, and the horizon fade, reading one layout's tables
// from `tables` (declared, with its binding, by the including program).
// Keep in sync with btf-core: layout/mod.rs, layout/triangulation.rs, and with
// crates/render/src/gpu_data.rs (LayoutInfo) and btf_gpu.rs (table packing).

const LOCATE_GRID_SIZE: u32 = 64u;
const INSIDE_TOLERANCE: f32 = 1e-5;
const FRAC_PI_2: f32 = 1.5707963267949;

const CELL_CERTAIN: u32 = 0x80000000u;
const NO_TRIANGLE: u32 = 0xffffffffu;

const LAYOUT_TRIANGULATED: u32 = 0u;
const LAYOUT_UNIFORM_GRID: u32 = 1u;

const MODE_NEAREST: u32 = 0u;
const MODE_INTERPOLATED: u32 = 1u;

const SPATIAL_NEAREST: u32 = 0u;
const SPATIAL_BILINEAR: u32 = 1u;
const SPATIAL_TRILINEAR: u32 = 2u;

const HORIZON_CLAMP: u32 = 0u;
const HORIZON_FADE: u32 = 1u;

// Where one layout's tables sit in `tables` (offsets in vec4 units).
struct LayoutInfo {
    count: u32,
    kind: u32,
    triangle_count: u32,
    hull_count: u32,
    directions_offset: u32,
    triangles_offset: u32,
    cells_offset: u32,
    hull_offset: u32,
    seeds_offset: u32,
    covers_offset: u32,
    neighbors_offset: u32,
    grid_azimuth_steps: u32,
    grid_polar_steps: u32,
    grid_polar_step_rad: f32,
    max_polar_rad: f32,
    _pad: u32,
}


// Vectors, not arrays: llvmpipe keeps them in registers (arrays indexed at run time go to
// memory and cost ~20 % of a frame).
struct Weights {
    index: vec4<u32>,
    weight: vec4<f32>,
    len: u32,
}

fn push(w: ptr<function, Weights>, index: u32, weight: f32) {
    if !(weight > 0.0) {
        return;
    }
    for (var k = 0u; k < (*w).len; k++) {
        if (*w).index[k] == index {
            (*w).weight[k] += weight;
            return;
        }
    }
    (*w).index[(*w).len] = index;
    (*w).weight[(*w).len] = weight;
    (*w).len += 1u;
}

fn single(index: u32) -> Weights {
    var w: Weights;
    push(&w, index, 1.0);
    return w;
}

fn table_vec3(i: u32) -> vec3<f32> {
    return bitcast<vec3<f32>>(tables[i].xyz);
}

fn table_word(base: u32, i: u32) -> u32 {
    let v = tables[base + i / 4u];
    switch i % 4u {
        case 0u: { return v.x; }
        case 1u: { return v.y; }
        case 2u: { return v.z; }
        default: { return v.w; }
    }
}

// Dir::clamped_to_hemisphere: below the horizon, straight up onto it; straight down -> tangent.
fn clamp_to_hemisphere(p: vec3<f32>) -> vec3<f32> {
    if p.z >= 0.0 {
        return p;
    }
    if p.x == 0.0 && p.y == 0.0 {
        return vec3<f32>(1.0, 0.0, 0.0);
    }
    return normalize(vec3<f32>(p.x, p.y, 0.0));
}

fn polar_of(p: vec3<f32>) -> f32 {
    return atan2(length(p.xy), p.z);
}

fn azimuth_of(p: vec3<f32>) -> f32 {
    if p.x == 0.0 && p.y == 0.0 {
        return 0.0;
    }
    var a = atan2(p.y, p.x);
    if a < 0.0 {
        a += TAU;
    }
    if a >= TAU {
        a = 0.0;
    }
    return a;
}

// btf-core Triangulation::nearest: a greedy walk on the Delaunay graph from the cell's seed
// (equal to scanning every direction; the scan remains for layouts with no triangles).
fn nearest(info: LayoutInfo, dir: vec3<f32>) -> u32 {
    let p = clamp_to_hemisphere(dir);
    if info.triangle_count == 0u {
        var best = 0u;
        var best_cos = -3.0e38;
        for (var i = 0u; i < info.count; i++) {
            let c = dot(table_vec3(info.directions_offset + i), p);
            if c > best_cos {
                best = i;
                best_cos = c;
            }
        }
        return tables[info.directions_offset + best].w;
    }
    let seed = table_word(info.seeds_offset, locate_cell(p));
    if (seed & CELL_CERTAIN) != 0u {
        return seed & ~CELL_CERTAIN;
    }
    var current = seed;
    var current_cos = dot(table_vec3(info.directions_offset + current), p);
    for (var step = 0u; step < info.count; step++) {
        let first = table_word(info.neighbors_offset, current);
        let last = table_word(info.neighbors_offset, current + 1u);
        var best = current;
        var best_cos = current_cos;
        for (var k = first; k < last; k++) {
            let n = table_word(info.neighbors_offset, info.count + 1u + k);
            let c = dot(table_vec3(info.directions_offset + n), p);
            if c > best_cos || (c == best_cos && n < best) {
                best = n;
                best_cos = c;
            }
        }
        if best == current {
            break;
        }
        current = best;
        current_cos = best_cos;
    }
    return current;
}

fn locate_cell(p: vec3<f32>) -> u32 {
    let d = 1.0 + max(p.z, 0.0);
    let s = vec2<f32>(p.x / d, p.y / d);
    let n = f32(LOCATE_GRID_SIZE);
    let cx = min(u32(max(floor((s.x + 1.0) * 0.5 * n), 0.0)), LOCATE_GRID_SIZE - 1u);
    let cy = min(u32(max(floor((s.y + 1.0) * 0.5 * n), 0.0)), LOCATE_GRID_SIZE - 1u);
    return cy * LOCATE_GRID_SIZE + cx;
}

// The point of hull edge `e` nearest to `p`: (closeness, weights).
struct ArcHit {
    closeness: f32,
    weights: Weights,
}

fn arc_weights(info: LayoutInfo, e: u32, p: vec3<f32>) -> ArcHit {
    let base = info.hull_offset + 3u * e;
    let ids = tables[base];
    let a = table_vec3(base + 1u);
    let b = table_vec3(base + 2u);
    let ab = dot(a, b);
    let pa = dot(p, a);
    let pb = dot(p, b);
    let denom = 1.0 - ab * ab;
    var alpha = 1.0;
    var beta = 0.0;
    if denom > 1e-12 {
        alpha = (pa - ab * pb) / denom;
        beta = (pb - ab * pa) / denom;
    }
    if alpha <= 0.0 || beta <= 0.0 {
        if (beta <= 0.0 && alpha > 0.0) || (alpha <= 0.0 && beta <= 0.0 && pa >= pb) {
            return ArcHit(pa, single(ids.x));
        }
        return ArcHit(pb, single(ids.y));
    }
    let q = a * alpha + b * beta;
    let sum = alpha + beta;
    // (A pointer into a struct member here trips naga 30's SPIR-V writer: use a local.)
    var w: Weights;
    push(&w, ids.x, alpha / sum);
    push(&w, ids.y, beta / sum);
    return ArcHit(dot(p, q) / length(q), w);
}

fn barycentric(info: LayoutInfo, dir: vec3<f32>) -> Weights {
    let p = clamp_to_hemisphere(dir);
    if info.triangle_count == 0u {
        return single(nearest(info, dir));
    }
    let cell = locate_cell(p);
    // A triangle covering the whole cell needs no search.
    let cover = table_word(info.covers_offset, cell);
    var first = table_word(info.cells_offset, cell);
    var last = table_word(info.cells_offset, cell + 1u);
    if cover != NO_TRIANGLE {
        first = 0u;
        last = 1u;
    }
    let lists = LOCATE_GRID_SIZE * LOCATE_GRID_SIZE + 1u;
    var best_t = 0u;
    var best_min = -3.0e38;
    var best_bary = vec3<f32>(0.0);
    var found = false;
    for (var k = first; k < last; k++) {
        var t = cover;
        if cover == NO_TRIANGLE {
            t = table_word(info.cells_offset, lists + k);
        }
        let base = info.triangles_offset + 4u * t;
        let bary = vec3<f32>(
            dot(table_vec3(base + 1u), p),
            dot(table_vec3(base + 2u), p),
            dot(table_vec3(base + 3u), p),
        );
        let m = min(min(bary.x, bary.y), bary.z);
        if !found || m > best_min {
            found = true;
            best_t = t;
            best_min = m;
            best_bary = bary;
        }
    }
    if found && best_min >= -INSIDE_TOLERANCE {
        let c = max(best_bary, vec3<f32>(0.0));
        let sum = c.x + c.y + c.z;
        let ids = tables[info.triangles_offset + 4u * best_t];
        var w: Weights;
        push(&w, ids.x, c.x / sum);
        push(&w, ids.y, c.y / sum);
        push(&w, ids.z, c.z / sum);
        return w;
    }
    // Past the last ring: the nearest point of the boundary arcs.
    var best_hit: ArcHit;
    var have = false;
    for (var e = 0u; e < info.hull_count; e++) {
        let hit = arc_weights(info, e, p);
        if !have || hit.closeness > best_hit.closeness {
            have = true;
            best_hit = hit;
        }
    }
    return best_hit.weights;
}

fn bilinear(info: LayoutInfo, dir: vec3<f32>) -> Weights {
    let p = clamp_to_hemisphere(dir);
    let rows = info.grid_polar_steps;
    let cols = info.grid_azimuth_steps;
    let row = clamp(polar_of(p) / info.grid_polar_step_rad, 0.0, f32(rows - 1u));
    var row0 = u32(floor(row));
    if rows >= 2u {
        row0 = min(row0, rows - 2u);
    } else {
        row0 = 0u;
    }
    let row_frac = clamp(row - f32(row0), 0.0, 1.0);
    let row1 = min(row0 + 1u, rows - 1u);
    let col = azimuth_of(p) / (TAU / f32(cols));
    let col_floor = floor(col);
    let col0 = u32(col_floor) % cols;
    let col1 = (col0 + 1u) % cols;
    let col_frac = clamp(col - col_floor, 0.0, 1.0);
    let d = info.directions_offset;
    var w: Weights;
    push(&w, tables[d + row0 * cols + col0].w, (1.0 - row_frac) * (1.0 - col_frac));
    push(&w, tables[d + row0 * cols + col1].w, (1.0 - row_frac) * col_frac);
    push(&w, tables[d + row1 * cols + col0].w, row_frac * (1.0 - col_frac));
    push(&w, tables[d + row1 * cols + col1].w, row_frac * col_frac);
    return w;
}

fn axis_weights(info: LayoutInfo, dir: vec3<f32>, mode: u32) -> Weights {
    if mode == MODE_NEAREST {
        return single(nearest(info, dir));
    }
    if info.kind == LAYOUT_UNIFORM_GRID {
        return bilinear(info, dir);
    }
    return barycentric(info, dir);
}

fn horizon_fade(info: LayoutInfo, dir: vec3<f32>) -> f32 {
    let polar = polar_of(dir);
    if polar <= info.max_polar_rad {
        return 1.0;
    }
    let span = FRAC_PI_2 - info.max_polar_rad;
    if span <= 1e-6 {
        return select(0.0, 1.0, polar < FRAC_PI_2);
    }
    let t = clamp((polar - info.max_polar_rad) / span, 0.0, 1.0);
    return 1.0 - t * t * (3.0 - 2.0 * t);
}

fn wrap_unit(x: f32) -> f32 {
    let f = x - floor(x);
    return select(f, 0.0, f >= 1.0);
}
