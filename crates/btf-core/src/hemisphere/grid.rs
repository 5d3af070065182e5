//! The grid of an atlas: equally sized cells, one per direction of a layout, filled in storage
//! order from the **bottom-left** cell, left to right, then the next row up (thesis Figure 5.3).
//! A plain type at the bottom of the crate: layouts give their grid, atlases and files place
//! images by it.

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
