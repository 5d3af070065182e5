//! Spherical triangulation of a layout's directions and barycentric weights over it.
//!
//! Construction: the distinct directions are projected stereographically from the south pole,
//! `(x, y, z) -> (x, y) / (1 + z)`, and triangulated with Delaunay in that plane. The projection
//! maps circles on the sphere to circles in the plane, so this *is* the spherical Delaunay
//! triangulation (the upper faces of the points' convex hull), for any layout.
//!
//! Weights are gnomonic barycentric coordinates: `p = αa + βb + γc` solved on the unit vectors,
//! normalised to sum to 1. They are exact at the vertices, depend only on the two end points along
//! a great-circle edge (so they are continuous across every edge), and are non-negative inside a
//! triangle. No planar approximation of the spherical triangle is made (the thesis's was one).
//!
//! Beyond the hull (past the last ring) the query is moved to the nearest point of the hull's
//! boundary arcs and blended between that arc's two end points: "clamp to the last ring",
//! continuous with the interior because on a hull edge both rules give the same two weights.
//!
//! Point location uses a uniform grid over the stereographic unit disk whose cells list the
//! triangles that may cover them; the candidate whose smallest barycentric coordinate is largest
//! wins. The grid and the per-triangle tables are plain arrays so the GPU can run the same code.
//!
//! The nearest direction is found by a greedy walk on the Delaunay graph from the direction
//! nearest to the query's grid cell: on a Delaunay triangulation a site that is not the nearest
//! always has a neighbour that is nearer, so the walk ends at the nearest site (a few steps
//! instead of a scan of every direction; a property test checks it against the scan).

use glam::{DVec3, Vec3};

use super::AngularWeights;

/// Cells per side of the point-location grid over the stereographic unit disk.
pub const LOCATE_GRID_SIZE: u32 = 64;

/// A query whose smallest barycentric coordinate is above `-INSIDE_TOLERANCE` counts as inside
/// the triangle (rounding of a point on an edge).
pub const INSIDE_TOLERANCE: f32 = 1e-5;

/// Flag in [`Triangulation::cell_seed`]: the seed is the nearest direction in the whole cell.
pub const CELL_CERTAIN: u32 = 1 << 31;
/// Margin of the per-cell nearest shortcut: a cosine must beat its rival by this much on every
/// sampled point of the cell's boundary.
const CELL_MARGIN: f64 = 1e-4;

/// One spherical triangle with the table that turns a direction into its barycentric weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    /// Layout indices of the corners.
    pub vertices: [u32; 3],
    /// Rows of the inverse of the matrix whose columns are the corner vectors:
    /// the barycentric coordinate of corner `k` is `dual[k] · p`.
    pub dual: [Vec3; 3],
}

/// One boundary arc of the triangulated region (between consecutive directions of the hull).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HullEdge {
    /// Layout indices of the end points.
    pub vertices: [u32; 2],
    /// End point vectors.
    pub ends: [Vec3; 2],
}

/// The triangulation of a layout and its point-location grid.
#[derive(Clone, Debug, Default)]
pub struct Triangulation {
    /// The triangles.
    pub triangles: Vec<Triangle>,
    /// The boundary arcs, in hull order.
    pub hull_edges: Vec<HullEdge>,
    /// `cell_start[c]..cell_start[c + 1]` indexes `cell_triangles` for grid cell `c`
    /// (row-major, `LOCATE_GRID_SIZE` cells per side, cell (0, 0) at stereographic (-1, -1)).
    pub cell_start: Vec<u32>,
    /// Triangle indices listed per cell.
    pub cell_triangles: Vec<u32>,
    /// Per grid cell, the direction nearest to the cell's centre: where nearest walks start.
    /// With [`CELL_CERTAIN`] set, that direction is the nearest everywhere in the cell (by a
    /// margin) and no walk is needed.
    pub cell_seed: Vec<u32>,
    /// `neighbor_start[i]..neighbor_start[i + 1]` indexes `neighbors` for layout index `i`
    /// (Delaunay neighbours; empty for duplicates of another direction).
    pub neighbor_start: Vec<u32>,
    /// Neighbour lists.
    pub neighbors: Vec<u32>,
}

/// The grid cell (row-major index) containing the stereographic image of `p` (upper hemisphere).
pub fn locate_cell(p: Vec3) -> u32 {
    let s = stereographic(p);
    let n = LOCATE_GRID_SIZE;
    let to_cell = |c: f32| (((c + 1.0) * 0.5 * n as f32).floor().max(0.0) as u32).min(n - 1);
    to_cell(s.1) * n + to_cell(s.0)
}

fn stereographic(p: Vec3) -> (f32, f32) {
    // p.z >= 0 for clamped queries, so the denominator is at least 1.
    let d = 1.0 + p.z.max(0.0);
    (p.x / d, p.y / d)
}

impl Triangulation {
    /// Triangulates `points` (unit vectors on the upper hemisphere, pairwise distinct, with their
    /// layout indices). Fewer than three points, or all on one great circle, give an empty
    /// triangulation, for which [`Triangulation::weights`] returns `None`.
    pub fn build(points: &[(u32, Vec3)], layout_len: usize) -> Triangulation {
        let planar: Vec<delaunator::Point> = points
            .iter()
            .map(|(_, v)| {
                let v = v.as_dvec3();
                let d = 1.0 + v.z;
                delaunator::Point {
                    x: v.x / d,
                    y: v.y / d,
                }
            })
            .collect();
        if points.len() < 3 {
            return Triangulation::default();
        }
        let delaunay = delaunator::triangulate(&planar);
        let mut triangles = Vec::with_capacity(delaunay.triangles.len() / 3);
        for corner in delaunay.triangles.chunks_exact(3) {
            let ids = [corner[0], corner[1], corner[2]];
            let [a, b, c] = ids.map(|i| points[i].1.as_dvec3());
            let det = a.dot(b.cross(c));
            if det.abs() < 1e-12 {
                continue; // a sliver from collinear input carries no area
            }
            let dual = [b.cross(c) / det, c.cross(a) / det, a.cross(b) / det].map(|r| r.as_vec3());
            triangles.push(Triangle {
                vertices: ids.map(|i| points[i].0),
                dual,
            });
        }
        if triangles.is_empty() {
            return Triangulation::default();
        }
        let hull = &delaunay.hull;
        let hull_edges = (0..hull.len())
            .map(|k| {
                let (i, j) = (hull[k], hull[(k + 1) % hull.len()]);
                HullEdge {
                    vertices: [points[i].0, points[j].0],
                    ends: [points[i].1, points[j].1],
                }
            })
            .collect();
        let (cell_start, cell_triangles) = build_grid(&triangles, points);
        let (neighbor_start, neighbors) = build_neighbors(&triangles, layout_len);
        let cell_seed = build_seeds(points, &neighbor_start, &neighbors);
        Triangulation {
            triangles,
            hull_edges,
            cell_start,
            cell_triangles,
            cell_seed,
            neighbor_start,
            neighbors,
        }
    }

    /// The nearest layout index to unit `p` (upper hemisphere) by the greedy walk, or `None` for
    /// an empty triangulation. Ties go to the lower index.
    pub fn nearest(&self, p: Vec3, vector: impl Fn(u32) -> Vec3) -> Option<u32> {
        if self.triangles.is_empty() {
            return None;
        }
        let better = |a: u32, ca: f32, b: u32, cb: f32| ca > cb || (ca == cb && a < b);
        let seed = self.cell_seed[locate_cell(p) as usize];
        if seed & CELL_CERTAIN != 0 {
            return Some(seed & !CELL_CERTAIN);
        }
        let mut current = seed;
        let mut current_cos = vector(current).dot(p);
        // Each step strictly improves (cos, -index), so the walk ends; the bound is a safeguard.
        for _ in 0..self.neighbor_start.len() {
            let mut best = (current, current_cos);
            let (a, b) = (
                self.neighbor_start[current as usize],
                self.neighbor_start[current as usize + 1],
            );
            for &n in &self.neighbors[a as usize..b as usize] {
                let c = vector(n).dot(p);
                if better(n, c, best.0, best.1) {
                    best = (n, c);
                }
            }
            if best.0 == current {
                break;
            }
            (current, current_cos) = best;
        }
        Some(current)
    }

    /// Barycentric weights of `p` (a unit vector with `p.z >= 0`), or `None` for a degenerate
    /// (empty) triangulation.
    pub fn weights(&self, p: Vec3) -> Option<AngularWeights> {
        if self.triangles.is_empty() {
            return None;
        }
        let cell = locate_cell(p) as usize;
        let candidates = &self.cell_triangles
            [self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize];
        let mut best: Option<(usize, [f32; 3], f32)> = None;
        for &t in candidates {
            let tri = &self.triangles[t as usize];
            let bary = tri.dual.map(|row| row.dot(p));
            let min = bary[0].min(bary[1]).min(bary[2]);
            if best.is_none_or(|(_, _, m)| min > m) {
                best = Some((t as usize, bary, min));
            }
        }
        if let Some((t, bary, min)) = best
            && min >= -INSIDE_TOLERANCE
        {
            let clamped = bary.map(|b| b.max(0.0));
            let sum = clamped[0] + clamped[1] + clamped[2];
            let mut w = AngularWeights::default();
            for (k, &b) in clamped.iter().enumerate() {
                w.push(self.triangles[t].vertices[k], b / sum);
            }
            return Some(w);
        }
        Some(self.beyond_hull(p))
    }

    /// Weights of the point of the boundary arcs nearest to `p`.
    fn beyond_hull(&self, p: Vec3) -> AngularWeights {
        let mut best: Option<(f32, AngularWeights)> = None;
        for edge in &self.hull_edges {
            let (closeness, w) = arc_weights(p, edge);
            if best.as_ref().is_none_or(|(c, _)| closeness > *c) {
                best = Some((closeness, w));
            }
        }
        best.map(|(_, w)| w).unwrap_or_default()
    }
}

/// Projects `p` onto the great-circle arc of `edge`, clamped to its end points. Returns the cosine
/// of the angle between `p` and that nearest point, and the end points' weights.
fn arc_weights(p: Vec3, edge: &HullEdge) -> (f32, AngularWeights) {
    let [a, b] = edge.ends;
    let ab = a.dot(b);
    let (pa, pb) = (p.dot(a), p.dot(b));
    let denom = 1.0 - ab * ab;
    let (alpha, beta) = if denom > 1e-12 {
        ((pa - ab * pb) / denom, (pb - ab * pa) / denom)
    } else {
        (1.0, 0.0)
    };
    let mut w = AngularWeights::default();
    if alpha <= 0.0 || beta <= 0.0 {
        // The nearest point is an end point.
        if (beta <= 0.0 && alpha > 0.0) || (alpha <= 0.0 && beta <= 0.0 && pa >= pb) {
            w.push(edge.vertices[0], 1.0);
            return (pa, w);
        }
        w.push(edge.vertices[1], 1.0);
        return (pb, w);
    }
    let q = a * alpha + b * beta;
    let closeness = p.dot(q) / q.length();
    let sum = alpha + beta;
    w.push(edge.vertices[0], alpha / sum);
    w.push(edge.vertices[1], beta / sum);
    (closeness, w)
}

/// Delaunay neighbours of every layout index (from the triangles' edges), as CSR lists.
fn build_neighbors(triangles: &[Triangle], layout_len: usize) -> (Vec<u32>, Vec<u32>) {
    let mut lists: Vec<Vec<u32>> = vec![Vec::new(); layout_len];
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t.vertices[k], t.vertices[(k + 1) % 3]);
            for (x, y) in [(a, b), (b, a)] {
                if !lists[x as usize].contains(&y) {
                    lists[x as usize].push(y);
                }
            }
        }
    }
    let mut start = Vec::with_capacity(layout_len + 1);
    let mut flat = Vec::new();
    for mut l in lists {
        l.sort_unstable();
        start.push(flat.len() as u32);
        flat.extend(l);
    }
    start.push(flat.len() as u32);
    (start, flat)
}

/// Points on the boundary of grid cell `cell`, on the sphere (the extremes of a linear function
/// over the cell lie on its boundary).
fn cell_boundary(cell: usize) -> Vec<DVec3> {
    const PER_EDGE: usize = 16;
    let n = LOCATE_GRID_SIZE as usize;
    let (cx, cy) = ((cell % n) as f64, (cell / n) as f64);
    let corner = |fx: f64, fy: f64| {
        glam::DVec2::new(
            (cx + fx) / n as f64 * 2.0 - 1.0,
            (cy + fy) / n as f64 * 2.0 - 1.0,
        )
    };
    let mut out = Vec::with_capacity(4 * PER_EDGE + 1);
    for k in 0..=4 * PER_EDGE {
        let t = (k % PER_EDGE) as f64 / PER_EDGE as f64;
        let s = match k / PER_EDGE {
            0 => corner(t, 0.0),
            1 => corner(1.0, t),
            2 => corner(1.0 - t, 1.0),
            3 => corner(0.0, 1.0 - t),
            _ => corner(0.0, 0.0),
        };
        out.push(unproject(s));
    }
    out.push(unproject(corner(0.5, 0.5)));
    out
}

/// Inverse stereographic projection from the south pole, clamped to the unit disk (the upper
/// hemisphere).
fn unproject(mut s: glam::DVec2) -> DVec3 {
    if s.length() > 1.0 {
        s = s.normalize();
    }
    let r2 = s.length_squared();
    DVec3::new(2.0 * s.x, 2.0 * s.y, 1.0 - r2) / (1.0 + r2)
}

/// The point nearest to each grid cell's centre, flagged [`CELL_CERTAIN`] when it beats every
/// Delaunay neighbour on the whole cell boundary by [`CELL_MARGIN`]: a Voronoi cell is bounded
/// by the bisectors with its Delaunay neighbours only, so the grid cell then lies inside it.
fn build_seeds(points: &[(u32, Vec3)], neighbor_start: &[u32], neighbors: &[u32]) -> Vec<u32> {
    let n = LOCATE_GRID_SIZE as usize;
    let vectors: Vec<(u32, DVec3)> = points.iter().map(|(i, v)| (*i, v.as_dvec3())).collect();
    let vector_of = |i: u32| {
        vectors
            .iter()
            .find(|(j, _)| *j == i)
            .map(|(_, v)| *v)
            .unwrap_or(DVec3::Z)
    };
    (0..n * n)
        .map(|cell| {
            let boundary = cell_boundary(cell);
            // The boundary ends at its centre (never empty: 4 x 16 edge points come first).
            let centre = boundary[boundary.len() - 1];
            let (seed, seed_v, _) =
                vectors
                    .iter()
                    .fold((0, DVec3::ZERO, f64::MIN), |best, (i, v)| {
                        let c = v.dot(centre);
                        if c > best.2 { (*i, *v, c) } else { best }
                    });
            let rivals: Vec<DVec3> = neighbors[neighbor_start[seed as usize] as usize
                ..neighbor_start[seed as usize + 1] as usize]
                .iter()
                .map(|&r| vector_of(r))
                .collect();
            let certain = boundary.iter().all(|q| {
                let own = seed_v.dot(*q);
                rivals.iter().all(|v| own - v.dot(*q) > CELL_MARGIN)
            });
            if certain { seed | CELL_CERTAIN } else { seed }
        })
        .collect()
}

/// Lists, for every grid cell, the triangles whose stereographic image may overlap it. The image
/// of a spherical triangle is bounded by the images of its three arcs, so the bounding box of
/// densely sampled arc points (padded) is conservative.
fn build_grid(triangles: &[Triangle], points: &[(u32, Vec3)]) -> (Vec<u32>, Vec<u32>) {
    const ARC_SAMPLES: usize = 32;
    const PAD: f64 = 2e-3;
    let n = LOCATE_GRID_SIZE as usize;
    let position = |index: u32| {
        points
            .iter()
            .find(|(i, _)| *i == index)
            .map(|(_, v)| v.as_dvec3())
            .unwrap_or(DVec3::Z)
    };
    let mut per_cell: Vec<Vec<u32>> = vec![Vec::new(); n * n];
    for (t, tri) in triangles.iter().enumerate() {
        let corners = tri.vertices.map(position);
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for k in 0..3 {
            let (u, v) = (corners[k], corners[(k + 1) % 3]);
            for s in 0..=ARC_SAMPLES {
                let f = s as f64 / ARC_SAMPLES as f64;
                let q = (u * (1.0 - f) + v * f).normalize();
                let d = 1.0 + q.z;
                let xy = [q.x / d, q.y / d];
                for c in 0..2 {
                    lo[c] = lo[c].min(xy[c]);
                    hi[c] = hi[c].max(xy[c]);
                }
            }
        }
        let to_cell = |c: f64| (((c + 1.0) * 0.5 * n as f64).floor().max(0.0) as usize).min(n - 1);
        for cy in to_cell(lo[1] - PAD)..=to_cell(hi[1] + PAD) {
            for cx in to_cell(lo[0] - PAD)..=to_cell(hi[0] + PAD) {
                per_cell[cy * n + cx].push(t as u32);
            }
        }
    }
    let mut cell_start = Vec::with_capacity(n * n + 1);
    let mut cell_triangles = Vec::new();
    for list in per_cell {
        cell_start.push(cell_triangles.len() as u32);
        cell_triangles.extend(list);
    }
    cell_start.push(cell_triangles.len() as u32);
    (cell_start, cell_triangles)
}
