//! Atlas indexing: where each measured direction's image sits in a light slice, and how a
//! texture-space uv maps to texels, to atlas coordinates, and to texture-array layers.
//!
//! Conventions, used by the sampler, the package files and the shaders alike:
//! - BTF texture space: uv origin at the **bottom-left** of an image, u to the right, v up (the
//!   OpenGL convention the thesis uses). `u` runs along the tangent, `v` along the bitangent, so
//!   an image file seen as displayed is the surface seen from above.
//! - Texel `(column, row_from_bottom)` of a `width x height` image has its centre at
//!   `((column + 0.5) / width, (row_from_bottom + 0.5) / height)`.
//! - Image files and GPU textures store rows top-down: `row_from_top = height - 1 - row_from_bottom`,
//!   and a GPU texture coordinate is `(u, 1 - v)` ([`to_top_left_origin`]).
//! - Atlas cells are filled in storage order from the **bottom-left** cell, left to right, then the
//!   next row up (thesis Figure 5.3).

use glam::Vec2;
use serde::{Deserialize, Serialize};

/// A grid of equally sized cells, one per view direction, filled from the bottom-left.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AtlasGrid {
    /// Cells per row.
    pub columns: u32,
    /// Rows of cells.
    pub rows: u32,
}

/// One cell of an atlas.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AtlasCell {
    /// Column, from the left.
    pub column: u32,
    /// Row, counted from the bottom.
    pub row_from_bottom: u32,
}

impl AtlasGrid {
    /// A grid of `columns x rows` cells.
    pub fn new(columns: u32, rows: u32) -> AtlasGrid {
        AtlasGrid { columns, rows }
    }

    /// The squarest grid holding `count` cells: `ceil(sqrt(count))` columns (9 x 9 for 81).
    pub fn squarest(count: u32) -> AtlasGrid {
        let columns = (count as f64).sqrt().ceil().max(1.0) as u32;
        AtlasGrid::new(columns, count.div_ceil(columns).max(1))
    }

    /// Number of cells.
    pub fn capacity(&self) -> u32 {
        self.columns * self.rows
    }

    /// The cell of storage index `index`, or `None` past the last cell.
    pub fn cell(&self, index: u32) -> Option<AtlasCell> {
        (index < self.capacity()).then(|| AtlasCell {
            column: index % self.columns,
            row_from_bottom: index / self.columns,
        })
    }

    /// The storage index of `cell`, or `None` outside the grid.
    pub fn index(&self, cell: AtlasCell) -> Option<u32> {
        (cell.column < self.columns && cell.row_from_bottom < self.rows)
            .then(|| cell.row_from_bottom * self.columns + cell.column)
    }

    /// Atlas uv (same bottom-left convention) of `uv` inside `cell`. `uv` is used as given, so
    /// wrap it to `[0, 1)` first for tiling.
    pub fn atlas_uv(&self, cell: AtlasCell, uv: Vec2) -> Vec2 {
        Vec2::new(
            (cell.column as f32 + uv.x) / self.columns as f32,
            (cell.row_from_bottom as f32 + uv.y) / self.rows as f32,
        )
    }

    /// The top-left pixel of `cell` in an atlas image file of `cell_width x cell_height` cells
    /// (rows stored top-down).
    pub fn cell_origin_in_file(
        &self,
        cell: AtlasCell,
        cell_width: u32,
        cell_height: u32,
    ) -> (u32, u32) {
        (
            cell.column * cell_width,
            (self.rows - 1 - cell.row_from_bottom) * cell_height,
        )
    }
}

/// Texture arrays hold one image per layer: the view images of each resident light slice in
/// storage order, slice after slice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextureArrayLayout {
    /// Views per light slice (layers per slice).
    pub views_per_light: u32,
}

impl TextureArrayLayout {
    /// Layer of view `view` of the light slice held in slot `slot`.
    pub fn layer(&self, slot: u32, view: u32) -> u32 {
        slot * self.views_per_light + view
    }
}

/// Wraps a texture coordinate to `[0, 1)` (repeat addressing). Total: non-finite input gives 0,
/// and the result is never 1 even when `x - floor(x)` rounds up to it.
pub fn wrap_unit(x: f32) -> f32 {
    if !x.is_finite() {
        return 0.0;
    }
    let f = x - x.floor();
    if f >= 1.0 { 0.0 } else { f }
}

/// Converts a bottom-left-origin uv to the top-left-origin coordinate that image files and GPU
/// textures use.
pub fn to_top_left_origin(uv: Vec2) -> Vec2 {
    Vec2::new(uv.x, 1.0 - uv.y)
}

/// The texel containing wrapped `uv` in a `width x height` image: `(column, row_from_top)`.
pub fn nearest_texel(uv: Vec2, width: u32, height: u32) -> (u32, u32) {
    let column = ((wrap_unit(uv.x) * width as f32) as u32).min(width - 1);
    let row_from_bottom = ((wrap_unit(uv.y) * height as f32) as u32).min(height - 1);
    (column, height - 1 - row_from_bottom)
}

/// The four texels and weights of a bilinear lookup at `uv` with repeat wrapping, texel centres
/// at +0.5: `[(column, row_from_top, weight); 4]`.
pub fn bilinear_texels(uv: Vec2, width: u32, height: u32) -> [(u32, u32, f32); 4] {
    let x = wrap_unit(uv.x) * width as f32 - 0.5;
    let y = wrap_unit(uv.y) * height as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let wrap = |i: i64, n: u32| i.rem_euclid(n as i64) as u32;
    let (c0, c1) = (wrap(x0 as i64, width), wrap(x0 as i64 + 1, width));
    let (r0, r1) = (wrap(y0 as i64, height), wrap(y0 as i64 + 1, height));
    let top = |row_from_bottom: u32| height - 1 - row_from_bottom;
    [
        (c0, top(r0), (1.0 - fx) * (1.0 - fy)),
        (c1, top(r0), fx * (1.0 - fy)),
        (c0, top(r1), (1.0 - fx) * fy),
        (c1, top(r1), fx * fy),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{Layout, LayoutSpec};
    use proptest::prelude::*;

    /// `tests/data/utia-atlas-layout.csv` is the thesis's Figure 5.3, transcribed.
    #[test]
    fn utia_atlas_matches_the_thesis_table() {
        let csv = include_str!("../../../tests/data/utia-atlas-layout.csv");
        let layout = Layout::new(LayoutSpec::Utia81).unwrap();
        let grid = layout.atlas_grid();
        assert_eq!(grid, AtlasGrid::new(9, 9));
        let mut lines = csv.lines();
        assert_eq!(
            lines.next(),
            Some("index,column,row_from_bottom,azimuth_deg,polar_deg")
        );
        let mut rows = 0;
        for line in lines {
            let f: Vec<f32> = line.split(',').map(|x| x.parse().unwrap()).collect();
            let index = f[0] as u32;
            let cell = grid.cell(index).unwrap();
            assert_eq!(cell.column, f[1] as u32, "column of {index}");
            assert_eq!(cell.row_from_bottom, f[2] as u32, "row of {index}");
            assert_eq!(grid.index(cell), Some(index));
            let d = layout.directions()[index as usize];
            assert!((d.azimuth_deg() - f[3]).abs() < 1e-3, "azimuth of {index}");
            assert!((d.polar_deg() - f[4]).abs() < 1e-3, "polar of {index}");
            rows += 1;
        }
        assert_eq!(rows, 81);
    }

    #[test]
    fn cells_fill_from_the_bottom_left() {
        let grid = AtlasGrid::new(9, 9);
        let first = grid.cell(0).unwrap();
        assert_eq!(grid.cell_origin_in_file(first, 128, 128), (0, 8 * 128));
        let last = grid.cell(80).unwrap();
        assert_eq!(grid.cell_origin_in_file(last, 128, 128), (8 * 128, 0));
        assert_eq!(grid.cell(81), None);
        // Texel centre of the bottom-left texel of cell 10 (column 1, row 1).
        let uv = grid.atlas_uv(grid.cell(10).unwrap(), Vec2::new(0.5 / 128.0, 0.5 / 128.0));
        assert!((uv.x * 9.0 * 128.0 - 128.5).abs() < 1e-3);
        assert!((uv.y * 9.0 * 128.0 - 128.5).abs() < 1e-3);
        assert_eq!(AtlasGrid::squarest(151), AtlasGrid::new(13, 12));
    }

    #[test]
    fn texel_centres_and_wrapping() {
        assert_eq!(nearest_texel(Vec2::new(0.0, 0.0), 4, 4), (0, 3));
        assert_eq!(nearest_texel(Vec2::new(0.999, 0.999), 4, 4), (3, 0));
        assert_eq!(nearest_texel(Vec2::new(-0.01, 1.0), 4, 4), (3, 3));
        // At a texel centre bilinear puts all weight on that texel.
        let t = bilinear_texels(Vec2::new(1.5 / 4.0, 2.5 / 4.0), 4, 4);
        assert_eq!((t[0].0, t[0].1, t[0].2), (1, 1, 1.0));
        // Between the last and first column it wraps.
        let t = bilinear_texels(Vec2::new(0.0, 0.5 / 4.0), 4, 4);
        assert_eq!((t[0].0, t[1].0), (3, 0));
        assert!((t[0].2 - 0.5).abs() < 1e-6 && (t[1].2 - 0.5).abs() < 1e-6);
        assert_eq!(wrap_unit(-1e-9), 0.0);
        assert_eq!(
            TextureArrayLayout {
                views_per_light: 81
            }
            .layer(2, 3),
            165
        );
    }

    proptest! {
        #[test]
        fn any_uv_gives_valid_texels(u in prop_oneof![-1e7f32..1e7, Just(1e6), Just(-1e-9), Just(f32::MAX)],
                                     v in prop_oneof![-1e7f32..1e7, Just(1e6), Just(1.0)]) {
            let (c, r) = nearest_texel(Vec2::new(u, v), 7, 5);
            prop_assert!(c < 7 && r < 5);
            let t = bilinear_texels(Vec2::new(u, v), 7, 5);
            let sum: f32 = t.iter().map(|x| x.2).sum();
            prop_assert!((sum - 1.0).abs() < 1e-5);
            for (c, r, w) in t {
                prop_assert!(c < 7 && r < 5 && (0.0..=1.0).contains(&w));
            }
        }
    }
}
