//! Texels and the images they form: how texel values are stored ([`Encoding`]), one light
//! slice's texels ([`SliceData`], [`LightSlice`]: every view image for one light direction) and
//! one image ([`RgbImage`]). Plain types at the bottom of the crate; materials, atlases, codecs
//! and block compression are built on them. Texel data stays in its storage encoding and is
//! decoded to linear RGB per fetch, as a GPU's texture unit does.

use crate::error::BtfError;
use crate::tonemap::{linear_to_srgb8, srgb8_to_linear_table};
use half::f16;
use serde::{Deserialize, Serialize};
use std::fmt;

/// How texel values are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Encoding {
    /// 8-bit sRGB-encoded RGB (PNG on disk).
    Srgb8,
    /// Linear RGB in IEEE half floats (OpenEXR on disk). Values above 65504 saturate there.
    LinearF16,
    /// Linear RGB in 32-bit floats (OpenEXR on disk).
    LinearF32,
}

impl Encoding {
    /// Bytes per colour channel.
    pub fn bytes_per_channel(self) -> usize {
        match self {
            Encoding::Srgb8 => 1,
            Encoding::LinearF16 => 2,
            Encoding::LinearF32 => 4,
        }
    }
}

impl fmt::Display for Encoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Encoding::Srgb8 => "srgb8",
            Encoding::LinearF16 => "linear_f16",
            Encoding::LinearF32 => "linear_f32",
        })
    }
}

impl std::str::FromStr for Encoding {
    type Err = crate::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "srgb8" => Ok(Encoding::Srgb8),
            "linear_f16" | "f16" => Ok(Encoding::LinearF16),
            "linear_f32" | "f32" => Ok(Encoding::LinearF32),
            _ => Err(crate::UnknownName::new(
                "encoding",
                s,
                "srgb8, linear_f16 or linear_f32",
            )),
        }
    }
}

/// One RGB image, rows top-down.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `[row_from_top][column][rgb]`.
    pub data: SliceData,
}

/// Texel storage of one light slice: `[view][row_from_top][column][rgb]`.
#[derive(Clone, Debug, PartialEq)]
pub enum SliceData {
    /// sRGB-encoded bytes.
    Srgb8(Vec<u8>),
    /// Linear half floats.
    LinearF16(Vec<f16>),
    /// Linear floats.
    LinearF32(Vec<f32>),
}

impl SliceData {
    /// Zeroed storage of `len` channels in `encoding`.
    pub fn zeroed(encoding: Encoding, len: usize) -> SliceData {
        match encoding {
            Encoding::Srgb8 => SliceData::Srgb8(vec![0; len]),
            Encoding::LinearF16 => SliceData::LinearF16(vec![f16::ZERO; len]),
            Encoding::LinearF32 => SliceData::LinearF32(vec![0.0; len]),
        }
    }

    /// The encoding.
    pub fn encoding(&self) -> Encoding {
        match self {
            SliceData::Srgb8(_) => Encoding::Srgb8,
            SliceData::LinearF16(_) => Encoding::LinearF16,
            SliceData::LinearF32(_) => Encoding::LinearF32,
        }
    }

    /// Number of channel values.
    pub fn len(&self) -> usize {
        match self {
            SliceData::Srgb8(d) => d.len(),
            SliceData::LinearF16(d) => d.len(),
            SliceData::LinearF32(d) => d.len(),
        }
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Linear value of channel `i`.
    ///
    /// # Panics
    /// When `i >= self.len()`.
    #[inline]
    pub fn linear(&self, i: usize) -> f32 {
        match self {
            SliceData::Srgb8(d) => srgb8_to_linear_table()[d[i] as usize],
            SliceData::LinearF16(d) => d[i].to_f32(),
            SliceData::LinearF32(d) => d[i],
        }
    }

    /// Stores linear `value` in channel `i`, encoding it (sRGB rounding, f16 saturating at
    /// ±65504 instead of overflowing to infinity; NaN stores 0).
    ///
    /// # Panics
    /// When `i >= self.len()`.
    pub fn set_linear(&mut self, i: usize, value: f32) {
        let value = if value.is_nan() { 0.0 } else { value };
        match self {
            SliceData::Srgb8(d) => d[i] = linear_to_srgb8(value),
            SliceData::LinearF16(d) => d[i] = f16::from_f32(value.clamp(-65504.0, 65504.0)),
            SliceData::LinearF32(d) => d[i] = value,
        }
    }
}

/// Every view image for one light direction.
#[derive(Clone, Debug, PartialEq)]
pub struct LightSlice {
    views: u32,
    width: u32,
    height: u32,
    data: SliceData,
}

impl LightSlice {
    /// A slice of `views` black images.
    pub fn zeroed(encoding: Encoding, views: u32, width: u32, height: u32) -> LightSlice {
        let len = views as usize * width as usize * height as usize * 3;
        LightSlice {
            views,
            width,
            height,
            data: SliceData::zeroed(encoding, len),
        }
    }

    /// Wraps existing texel data, checking its length.
    ///
    /// # Errors
    ///
    /// [`BtfError::ShapeMismatch`] when `data` does not hold `views * width * height * 3`
    /// values.
    pub fn from_data(
        data: SliceData,
        views: u32,
        width: u32,
        height: u32,
    ) -> Result<LightSlice, BtfError> {
        let expected = views as usize * width as usize * height as usize * 3;
        if data.len() != expected {
            return Err(BtfError::ShapeMismatch {
                expected: format!("{views} views of {width}x{height} RGB ({expected} values)"),
                found: format!("slice data of {} values", data.len()),
            });
        }
        Ok(LightSlice {
            views,
            width,
            height,
            data,
        })
    }

    /// Number of view images.
    pub fn views(&self) -> u32 {
        self.views
    }

    /// Image width.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The texel storage.
    pub fn data(&self) -> &SliceData {
        &self.data
    }

    /// Mutable texel storage.
    pub fn data_mut(&mut self) -> &mut SliceData {
        &mut self.data
    }

    /// Index of the red channel of texel `(column, row_from_top)` of view `view`.
    #[inline]
    pub fn offset(&self, view: u32, column: u32, row_from_top: u32) -> usize {
        ((view as usize * self.height as usize + row_from_top as usize) * self.width as usize
            + column as usize)
            * 3
    }

    /// Linear RGB of a texel.
    ///
    /// # Panics
    /// When the view or the texel is outside the slice.
    #[inline]
    pub fn texel(&self, view: u32, column: u32, row_from_top: u32) -> [f32; 3] {
        let o = self.offset(view, column, row_from_top);
        [
            self.data.linear(o),
            self.data.linear(o + 1),
            self.data.linear(o + 2),
        ]
    }

    /// Stores linear RGB in a texel (encoding it).
    ///
    /// # Panics
    /// When the view or the texel is outside the slice.
    pub fn set_texel(&mut self, view: u32, column: u32, row_from_top: u32, rgb: [f32; 3]) {
        let o = self.offset(view, column, row_from_top);
        for (c, v) in rgb.into_iter().enumerate() {
            self.data.set_linear(o + c, v);
        }
    }

    /// A copy of view image `view`.
    ///
    /// # Panics
    /// When `view >= self.views()`.
    pub fn view_image(&self, view: u32) -> RgbImage {
        let range = self.view_range(view);
        let data = match &self.data {
            SliceData::Srgb8(d) => SliceData::Srgb8(d[range].to_vec()),
            SliceData::LinearF16(d) => SliceData::LinearF16(d[range].to_vec()),
            SliceData::LinearF32(d) => SliceData::LinearF32(d[range].to_vec()),
        };
        RgbImage {
            width: self.width,
            height: self.height,
            data,
        }
    }

    /// Replaces view image `view` (same size and encoding, else an error).
    ///
    /// # Errors
    ///
    /// [`BtfError::ShapeMismatch`] when `image`'s encoding differs from the slice's or it does
    /// not hold one view image's `width * height * 3` values.
    pub fn set_view_image(&mut self, view: u32, image: &RgbImage) -> Result<(), BtfError> {
        let range = self.view_range(view);
        match (&mut self.data, &image.data) {
            (SliceData::Srgb8(d), SliceData::Srgb8(s)) if s.len() == range.len() => {
                d[range].copy_from_slice(s)
            }
            (SliceData::LinearF16(d), SliceData::LinearF16(s)) if s.len() == range.len() => {
                d[range].copy_from_slice(s)
            }
            (SliceData::LinearF32(d), SliceData::LinearF32(s)) if s.len() == range.len() => {
                d[range].copy_from_slice(s)
            }
            _ => {
                return Err(BtfError::ShapeMismatch {
                    expected: format!(
                        "a {}x{} {} slice",
                        self.width,
                        self.height,
                        self.data.encoding()
                    ),
                    found: format!(
                        "a {}x{} {} image",
                        image.width,
                        image.height,
                        image.data.encoding()
                    ),
                });
            }
        }
        Ok(())
    }

    fn view_range(&self, view: u32) -> std::ops::Range<usize> {
        let per_view = self.width as usize * self.height as usize * 3;
        view as usize * per_view..(view as usize + 1) * per_view
    }

    /// Bytes of texel data.
    pub fn byte_len(&self) -> usize {
        self.data.len() * self.data.encoding().bytes_per_channel()
    }

    /// Smallest and largest linear channel value.
    pub fn value_range(&self) -> (f32, f32) {
        let fold = |it: &mut dyn Iterator<Item = f32>| {
            it.fold((f32::MAX, f32::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)))
        };
        match &self.data {
            // sRGB decoding is monotonic: take the extreme codes, then decode two values.
            SliceData::Srgb8(d) => {
                let (lo, hi) = d
                    .iter()
                    .fold((u8::MAX, u8::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
                let table = srgb8_to_linear_table();
                (table[lo as usize], table[hi as usize])
            }
            SliceData::LinearF16(d) => fold(&mut d.iter().map(|v| v.to_f32())),
            SliceData::LinearF32(d) => fold(&mut d.iter().copied()),
        }
    }
}
