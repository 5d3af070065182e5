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

pub use crate::grid::{AtlasCell, AtlasGrid};
use crate::texels::{LightSlice, SliceData};
use glam::Vec2;

/// How the GPU stores one light slice: one texture layer holding every view image as a cell of a
/// grid, each image inside a gutter of its own wrapped texels, so that bilinear and trilinear
/// filtering near an image's edge read what repeat addressing reads, never a neighbour.
///
/// Cells are numbered by view index row-major from the **top-left** of the texture (this is the
/// GPU's private layout, not the file atlas of [`AtlasGrid`]). The mip chain has [`levels`]
/// levels; level `k` is every image's `k`-th mip ([`crate::mip`]) with a gutter of
/// `gutter >> k` texels, exactly the level-0 layout scaled by `2^-k`, so one normalised texture
/// coordinate addresses the same point of an image at every level. The gutter is
/// `2^(levels - 1)` texels, so the last level still has one; the chain stops at
/// [`SliceAtlas::SMALLEST_LEVEL`] texels or where a size would stop halving evenly, and trilinear
/// lookups clamp their level of detail to it.
///
/// [`levels`]: SliceAtlas::levels
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SliceAtlas {
    /// Cells per row and rows of cells (the squarest grid holding every view).
    pub grid: AtlasGrid,
    /// Image width, texels.
    pub image_width: u32,
    /// Image height, texels.
    pub image_height: u32,
    /// Gutter on every side of every image at level 0, texels.
    pub gutter: u32,
    /// Mip levels stored (at least 1).
    pub levels: u32,
}

impl SliceAtlas {
    /// Images are not mip-mapped below this many texels per side.
    pub const SMALLEST_LEVEL: u32 = 16;

    /// The atlas of `views` images of `image_width x image_height` texels.
    pub fn new(views: u32, image_width: u32, image_height: u32) -> SliceAtlas {
        let (w, h) = (image_width.max(1), image_height.max(1));
        let mut levels = 1;
        while levels < 16 {
            let k = levels; // the candidate next level
            let halves_evenly = w % (1 << k) == 0 && h % (1 << k) == 0;
            if !halves_evenly || w.min(h) >> k < Self::SMALLEST_LEVEL {
                break;
            }
            levels += 1;
        }
        SliceAtlas {
            grid: AtlasGrid::squarest(views.max(1)),
            image_width: w,
            image_height: h,
            gutter: 1 << (levels - 1),
            levels,
        }
    }

    /// The atlas of a block-compressed layer ([`crate::bc`]): as [`SliceAtlas::new`], with a
    /// gutter of at least 4 texels, so that with image sides that are multiples of 4 every
    /// level-0 image and gutter is whole 4 x 4 blocks (the gutter's blocks are copies of the
    /// image's edge blocks, and no block mixes opposite edges). `None` for other image sides.
    pub fn block_aligned(views: u32, image_width: u32, image_height: u32) -> Option<SliceAtlas> {
        if image_width == 0
            || image_height == 0
            || !image_width.is_multiple_of(4)
            || !image_height.is_multiple_of(4)
        {
            return None;
        }
        let mut atlas = SliceAtlas::new(views, image_width, image_height);
        // Still a multiple of 2^(levels - 1): levels below 3 have gutters of 1 or 2.
        atlas.gutter = atlas.gutter.max(4);
        Some(atlas)
    }

    /// The atlas from level `level` down: the images' `level`-th mips as its level 0, the same
    /// layout scaled by `2^-level` (what a layer holds when its finer levels are not resident).
    /// `level` is clamped to the last level.
    pub fn starting_at(&self, level: u32) -> SliceAtlas {
        let level = level.min(self.levels - 1);
        SliceAtlas {
            grid: self.grid,
            image_width: self.image_width >> level,
            image_height: self.image_height >> level,
            gutter: self.gutter >> level,
            levels: self.levels - level,
        }
    }

    /// Where wrapped image uv `uv` (bottom-left origin, in `[0, 1)`) falls in its cell, as a uv
    /// of the whole cell (image and gutters, same origin). The layout scales with the level, so
    /// this is the same at every level: sampling a cell at this uv reads what the GPU reads.
    pub fn cell_uv(&self, uv: Vec2) -> Vec2 {
        let g = self.gutter as f32;
        Vec2::new(
            (g + uv.x * self.image_width as f32) / self.cell_width() as f32,
            (g + uv.y * self.image_height as f32) / self.cell_height() as f32,
        )
    }

    /// Bytes of one RGBA layer ([`SliceAtlas::rgba_level`] of every level) at `texel_bytes`
    /// per texel (4 for sRGB bytes, 8 for half floats).
    pub fn rgba_layer_bytes(&self, texel_bytes: u64) -> u64 {
        (0..self.levels)
            .map(|k| (self.width() >> k) as u64 * (self.height() >> k) as u64 * texel_bytes)
            .sum()
    }

    /// Width of one cell (image and gutters) at level 0.
    pub fn cell_width(&self) -> u32 {
        self.image_width + 2 * self.gutter
    }

    /// Height of one cell at level 0.
    pub fn cell_height(&self) -> u32 {
        self.image_height + 2 * self.gutter
    }

    /// Texture width at level 0.
    pub fn width(&self) -> u32 {
        self.grid.columns * self.cell_width()
    }

    /// Texture height at level 0.
    pub fn height(&self) -> u32 {
        self.grid.rows * self.cell_height()
    }

    /// Texel (column, row from the top) of the texture where view `view`'s image starts (inside
    /// its gutter), at level 0.
    pub fn image_origin(&self, view: u32) -> (u32, u32) {
        let (column, row) = (view % self.grid.columns, view / self.grid.columns);
        (
            column * self.cell_width() + self.gutter,
            row * self.cell_height() + self.gutter,
        )
    }

    /// Level `level` of the layer holding one light slice, as the GPU stores it: `slice_level` is
    /// that level's mip of the slice (images `image_width >> level` wide), and the result its
    /// texels row-major from the top-left, RGBA: for [`crate::Encoding::Srgb8`] four bytes (the sRGB
    /// bytes, alpha 255), for linear encodings four little-endian half floats (f32 values
    /// saturate at ±65504, as [`crate::texels::SliceData::set_linear`] stores them). Unused cells
    /// are zero.
    pub fn rgba_level(&self, slice_level: &LightSlice, level: u32) -> Vec<u8> {
        use half::f16;
        let half = |v: f32| f16::from_f32(v.clamp(-65504.0, 65504.0));
        let halves = |texel: [f16; 4]| texel.map(|h| h.to_le_bytes());
        match slice_level.data() {
            SliceData::Srgb8(d) => self
                .pack_level(slice_level, level, [0u8; 4], |o| {
                    [d[o], d[o + 1], d[o + 2], 255]
                })
                .concat(),
            SliceData::LinearF16(d) => self
                .pack_level(slice_level, level, [[0u8; 2]; 4], |o| {
                    halves([d[o], d[o + 1], d[o + 2], f16::ONE])
                })
                .into_iter()
                .flatten()
                .flatten()
                .collect(),
            SliceData::LinearF32(d) => self
                .pack_level(slice_level, level, [[0u8; 2]; 4], |o| {
                    halves([half(d[o]), half(d[o + 1]), half(d[o + 2]), f16::ONE])
                })
                .into_iter()
                .flatten()
                .flatten()
                .collect(),
        }
    }

    /// The texels of one level, each made by `texel` from the index of its source texel's red
    /// channel in the slice's data.
    fn pack_level<T: Copy>(
        &self,
        slice_level: &LightSlice,
        level: u32,
        empty: T,
        texel: impl Fn(usize) -> T,
    ) -> Vec<T> {
        let (w, h) = (slice_level.width(), slice_level.height());
        let g = self.gutter >> level;
        let (cw, ch) = (w + 2 * g, h + 2 * g);
        let (tw, th) = (self.grid.columns * cw, self.grid.rows * ch);
        let mut out = vec![empty; tw as usize * th as usize];
        for view in 0..slice_level.views().min(self.grid.capacity()) {
            let (x0, y0) = (
                (view % self.grid.columns) * cw,
                (view / self.grid.columns) * ch,
            );
            for y in 0..ch {
                // The gutter wraps: row (y - g) mod h of the image, and likewise columns.
                let row = (y + h - g % h) % h;
                let start = (y0 + y) as usize * tw as usize + x0 as usize;
                for x in 0..cw {
                    let column = (x + w - g % w) % w;
                    out[start + x as usize] = texel(slice_level.offset(view, column, row));
                }
            }
        }
        out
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
        // Read at run time: the table is the workspace's, outside this crate's package.
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/data/utia-atlas-layout.csv"
        );
        let csv = std::fs::read_to_string(path).unwrap();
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
    fn an_atlas_from_a_level_is_that_level_of_the_whole() {
        let whole = SliceAtlas::new(81, 128, 64);
        assert_eq!((whole.levels, whole.gutter), (3, 4));
        let from = whole.starting_at(2);
        assert_eq!(
            (
                from.image_width,
                from.image_height,
                from.gutter,
                from.levels
            ),
            (32, 16, 1, 1)
        );
        assert_eq!(from.width(), whole.width() >> 2);
        assert_eq!(
            from.cell_uv(Vec2::new(0.3, 0.7)),
            whole.cell_uv(Vec2::new(0.3, 0.7))
        );
        assert_eq!(whole.starting_at(9), from);
        assert_eq!(whole.starting_at(0), whole);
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
    }

    #[test]
    fn slice_atlases_keep_a_gutter_at_every_level() {
        let a = SliceAtlas::new(81, 128, 128);
        assert_eq!((a.levels, a.gutter, a.grid), (4, 8, AtlasGrid::new(9, 9)));
        assert_eq!((a.width(), a.height()), (9 * 144, 9 * 144));
        assert_eq!(a.image_origin(10), (144 + 8, 144 + 8));
        for level in 0..a.levels {
            assert!(a.gutter >> level >= 1 && (a.image_width >> level) >= 16);
            assert_eq!(a.width() >> level, 9 * (a.cell_width() >> level));
        }
        assert_eq!(SliceAtlas::new(81, 16, 16).levels, 1);
        assert_eq!(SliceAtlas::new(81, 32, 32).gutter, 2);
        // 400 halves evenly four times (25 texels), then stops.
        assert_eq!(SliceAtlas::new(151, 400, 400).levels, 5);
        assert_eq!(SliceAtlas::new(3, 100, 48).levels, 2);
        assert_eq!(SliceAtlas::new(1, 7, 5).gutter, 1);
    }

    #[test]
    fn gutters_hold_the_wrapped_image() {
        let mut s = LightSlice::zeroed(crate::Encoding::LinearF32, 2, 4, 3);
        for v in 0..2 {
            for r in 0..3 {
                for c in 0..4 {
                    s.set_texel(v, c, r, [v as f32, c as f32, r as f32]);
                }
            }
        }
        let a = SliceAtlas::new(2, 4, 3);
        assert_eq!(a.gutter, 1);
        let bytes = a.rgba_level(&s, 0);
        assert_eq!(bytes.len() as u32, a.width() * a.height() * 8);
        let at = |x: u32, y: u32| {
            let i = ((y * a.width() + x) * 8) as usize;
            [0, 2, 4].map(|k| half::f16::from_le_bytes([bytes[i + k], bytes[i + k + 1]]).to_f32())
        };
        let (x0, y0) = a.image_origin(1);
        assert_eq!(at(x0, y0), [1.0, 0.0, 0.0]);
        assert_eq!(
            at(x0 - 1, y0 - 1),
            [1.0, 3.0, 2.0],
            "top-left gutter wraps to the far corner"
        );
        assert_eq!(
            at(x0 + 4, y0 + 1),
            [1.0, 0.0, 1.0],
            "right gutter is the first column"
        );
        assert_eq!(
            at(x0 + 2, y0 + 3),
            [1.0, 2.0, 0.0],
            "bottom gutter is the first row"
        );
        assert_eq!(a.grid, AtlasGrid::new(2, 1));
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
