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

use glam::{DVec3, Vec3};

use super::AngularWeights;

/// Cells per side of the point-location grid over the stereographic unit disk.
pub const LOCATE_GRID_SIZE: u32 = 32;

/// A query whose smallest barycentric coordinate is above `-INSIDE_TOLERANCE` counts as inside
/// the triangle (rounding of a point on an edge).
pub const INSIDE_TOLERANCE: f32 = 1e-5;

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
    pub fn build(points: &[(u32, Vec3)]) -> Triangulation {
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
        Triangulation {
            triangles,
            hull_edges,
            cell_start,
            cell_triangles,
        }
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
