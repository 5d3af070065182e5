//! Block compression of slice images: BC1 and BC7 for 8-bit sRGB materials, BC6H (unsigned) for
//! HDR ones. Each 4 x 4 texel block becomes 8 (BC1) or 16 bytes, which GPUs with
//! `TEXTURE_COMPRESSION_BC` sample directly. Decoding (`bcdec_rs`) is here so that the reference
//! sampler can read what the GPU reads. Encoding (`block_compression`'s CPU port of Intel's ISPC
//! texture compressor, pure Rust) is the `bc-encode` feature. Its decoder is not used: decoding
//! goes through an independent implementation, so that a round trip checks the encoder.
//!
//! Images are RGBA, rows top-down, with sides that are multiples of 4 (what a block-compressed
//! texture's level 0 must be). `roundtrip_slice` pads view images of other sizes by repeating
//! their edges, as they are wrapped in the atlas's gutters anyway.

use crate::error::BtfError;
use crate::material::{Encoding, LightSlice, SliceData};
use half::f16;

/// A block-compressed format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BlockFormat {
    /// 8 bytes per block: two RGB565 endpoints and 2-bit indices (6:1 against RGB8).
    Bc1,
    /// 16 bytes per block: eight modes with partitions and finer endpoints (3:1 against RGB8).
    Bc7,
    /// 16 bytes per block: half-float RGB endpoints, unsigned (6:1 against RGB16F).
    Bc6h,
}

impl BlockFormat {
    /// Every format.
    pub const ALL: [BlockFormat; 3] = [BlockFormat::Bc1, BlockFormat::Bc7, BlockFormat::Bc6h];

    /// Bytes per 4 x 4 block.
    pub const fn block_bytes(self) -> usize {
        match self {
            BlockFormat::Bc1 => 8,
            BlockFormat::Bc7 | BlockFormat::Bc6h => 16,
        }
    }

    /// Bytes of a `width x height` image's blocks.
    pub fn encoded_bytes(self, width: u32, height: u32) -> usize {
        width.div_ceil(4) as usize * height.div_ceil(4) as usize * self.block_bytes()
    }

    /// Whether this format holds a material stored in `encoding`: BC1 and BC7 hold sRGB bytes,
    /// BC6H holds linear floats (f32 materials saturate at 65504, as on upload).
    pub fn holds(self, encoding: Encoding) -> bool {
        match self {
            BlockFormat::Bc1 | BlockFormat::Bc7 => encoding == Encoding::Srgb8,
            BlockFormat::Bc6h => encoding != Encoding::Srgb8,
        }
    }
}

impl std::fmt::Display for BlockFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BlockFormat::Bc1 => "bc1",
            BlockFormat::Bc7 => "bc7",
            BlockFormat::Bc6h => "bc6h",
        })
    }
}

impl std::str::FromStr for BlockFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        BlockFormat::ALL
            .into_iter()
            .find(|f| f.to_string() == s.to_ascii_lowercase())
            .ok_or_else(|| format!("'{s}' is not a block format (bc1, bc7, bc6h)"))
    }
}

/// RGBA texels, rows top-down: bytes for BC1 and BC7, half floats for BC6H.
#[derive(Clone, Debug, PartialEq)]
pub enum Texels {
    /// Four bytes per texel.
    Rgba8(Vec<u8>),
    /// Four half floats per texel (alpha is ignored by BC6H).
    RgbaF16(Vec<f16>),
}

/// An image for the block coders.
#[derive(Clone, Debug, PartialEq)]
pub struct TexelImage {
    /// Width, texels.
    pub width: u32,
    /// Height, texels.
    pub height: u32,
    /// `width * height * 4` values.
    pub texels: Texels,
}

/// How hard the encoder searches (Intel's profiles; BC1 has only one).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Effort {
    /// `opaque_very_fast` (BC7), `very_fast` (BC6H).
    VeryFast,
    /// `opaque_fast`, `fast`.
    Fast,
    /// `opaque_basic`, `basic`.
    Basic,
}

fn mismatch(expected: impl Into<String>, found: impl Into<String>) -> BtfError {
    BtfError::ShapeMismatch {
        expected: expected.into(),
        found: found.into(),
    }
}

/// Checks that a `w x h` image has sides that are multiples of 4 (and not 0).
fn check_sides(format: BlockFormat, w: u32, h: u32) -> Result<(), BtfError> {
    if !w.is_multiple_of(4) || !h.is_multiple_of(4) || w == 0 || h == 0 {
        return Err(mismatch(
            format!("{format} blocks (sides that are multiples of 4)"),
            format!("a {w}x{h} image"),
        ));
    }
    Ok(())
}

/// Checks `image`'s sides, the texels its size implies, and the texel type `format` takes.
#[cfg(feature = "bc-encode")]
fn check(format: BlockFormat, image: &TexelImage) -> Result<(), BtfError> {
    let (w, h) = (image.width, image.height);
    check_sides(format, w, h)?;
    let len = match &image.texels {
        Texels::Rgba8(t) if format != BlockFormat::Bc6h => t.len(),
        Texels::RgbaF16(t) if format == BlockFormat::Bc6h => t.len(),
        _ => {
            return Err(mismatch(
                format!("{format}'s texels"),
                "the other texel type",
            ));
        }
    };
    let expected = w as usize * h as usize * 4;
    if len != expected {
        return Err(mismatch(
            format!("{expected} RGBA values of a {w}x{h} image"),
            format!("{len} values"),
        ));
    }
    Ok(())
}

/// The blocks of `image` (row-major blocks, each row of blocks top-down).
#[cfg(feature = "bc-encode")]
pub fn encode(
    format: BlockFormat,
    image: &TexelImage,
    effort: Effort,
) -> Result<Vec<u8>, BtfError> {
    use block_compression::{BC6HSettings, BC7Settings, CompressionVariant, encode};
    check(format, image)?;
    let variant = match (format, effort) {
        (BlockFormat::Bc1, _) => CompressionVariant::BC1,
        (BlockFormat::Bc7, Effort::VeryFast) => {
            CompressionVariant::BC7(BC7Settings::opaque_very_fast())
        }
        (BlockFormat::Bc7, Effort::Fast) => CompressionVariant::BC7(BC7Settings::opaque_fast()),
        (BlockFormat::Bc7, Effort::Basic) => CompressionVariant::BC7(BC7Settings::opaque_basic()),
        (BlockFormat::Bc6h, Effort::VeryFast) => {
            CompressionVariant::BC6H(BC6HSettings::very_fast())
        }
        (BlockFormat::Bc6h, Effort::Fast) => CompressionVariant::BC6H(BC6HSettings::fast()),
        (BlockFormat::Bc6h, Effort::Basic) => CompressionVariant::BC6H(BC6HSettings::basic()),
    };
    let (w, h) = (image.width, image.height);
    let mut blocks = vec![0; format.encoded_bytes(w, h)];
    match &image.texels {
        Texels::Rgba8(t) => encode::compress_rgba8(variant, t, &mut blocks, w, h, w * 4),
        Texels::RgbaF16(t) => encode::compress_rgba16(variant, t, &mut blocks, w, h, w * 4),
    }
    Ok(blocks)
}

/// The `width x height` image that `blocks` hold (as `encode` lays them out). The size is
/// checked against the blocks before anything is allocated, so the image is at most 8 times the
/// blocks' bytes.
pub fn decode(
    format: BlockFormat,
    width: u32,
    height: u32,
    blocks: &[u8],
) -> Result<TexelImage, BtfError> {
    check_sides(format, width, height)?;
    let expected = format.encoded_bytes(width, height);
    if blocks.len() != expected {
        return Err(mismatch(
            format!("{expected} bytes of {format} blocks for {width}x{height}"),
            format!("{} bytes", blocks.len()),
        ));
    }
    let texels = width as usize * height as usize * 4;
    let mut image = TexelImage {
        width,
        height,
        texels: if format == BlockFormat::Bc6h {
            Texels::RgbaF16(vec![f16::ZERO; texels])
        } else {
            Texels::Rgba8(vec![0; texels])
        },
    };
    let (bw, bh) = (width as usize / 4, height as usize / 4);
    let size = format.block_bytes();
    for by in 0..bh {
        for bx in 0..bw {
            let block = &blocks[(by * bw + bx) * size..][..size];
            match &mut image.texels {
                Texels::Rgba8(t) => {
                    let pitch = width as usize * 4;
                    let out = &mut t[by * 4 * pitch + bx * 16..];
                    match format {
                        BlockFormat::Bc1 => bcdec_rs::bc1(block, out, pitch),
                        _ => bcdec_rs::bc7(block, out, pitch),
                    }
                }
                Texels::RgbaF16(t) => {
                    // bcdec writes RGB half floats; spread them into RGBA.
                    let mut rgb = [0u16; 48];
                    bcdec_rs::bc6h_half(block, &mut rgb, 12, false);
                    for y in 0..4 {
                        for x in 0..4 {
                            let o = ((by * 4 + y) * width as usize + bx * 4 + x) * 4;
                            for c in 0..3 {
                                t[o + c] = f16::from_bits(rgb[y * 12 + x * 3 + c]);
                            }
                            t[o + 3] = f16::ONE;
                        }
                    }
                }
            }
        }
    }
    Ok(image)
}

/// View `view` of `slice` as RGBA for the coders, padded to multiples of 4 by repeating its last
/// column and row.
pub fn view_texels(slice: &LightSlice, view: u32, format: BlockFormat) -> TexelImage {
    let (w, h) = (slice.width(), slice.height());
    let (pw, ph) = (w.div_ceil(4) * 4, h.div_ceil(4) * 4);
    let texel = |x: u32, y: u32| slice.offset(view, x.min(w - 1), y.min(h - 1));
    let texels = match (slice.data(), format) {
        (SliceData::Srgb8(bytes), BlockFormat::Bc1 | BlockFormat::Bc7) => Texels::Rgba8(
            (0..ph)
                .flat_map(|y| (0..pw).map(move |x| (x, y)))
                .flat_map(|(x, y)| {
                    let o = texel(x, y);
                    [bytes[o], bytes[o + 1], bytes[o + 2], 255]
                })
                .collect(),
        ),
        (data, _) => Texels::RgbaF16(
            (0..ph)
                .flat_map(|y| (0..pw).map(move |x| (x, y)))
                .flat_map(|(x, y)| {
                    let o = texel(x, y);
                    // Unsigned BC6H: negative and beyond-half values are clamped, as on upload.
                    let c = |k| f16::from_f32(data.linear(o + k).clamp(0.0, 65504.0));
                    [c(0), c(1), c(2), f16::ONE]
                })
                .collect(),
        ),
    };
    TexelImage {
        width: pw,
        height: ph,
        texels,
    }
}

/// `slice` as the GPU samples it block-compressed in `format`: every view image encoded and
/// decoded again (the CPU twin of a block-compressed slice). Refuses a format that does not
/// hold the slice's encoding.
#[cfg(feature = "bc-encode")]
pub fn roundtrip_slice(
    slice: &LightSlice,
    format: BlockFormat,
    effort: Effort,
) -> Result<LightSlice, BtfError> {
    let encoding = slice.data().encoding();
    if !format.holds(encoding) {
        return Err(mismatch(
            format!(
                "{format} (which holds {})",
                if format == BlockFormat::Bc6h {
                    "linear floats"
                } else {
                    "sRGB bytes"
                }
            ),
            format!("a {encoding} slice"),
        ));
    }
    let (w, h) = (slice.width(), slice.height());
    let views: Vec<u32> = (0..slice.views()).collect();
    let decoded = crate::parallel::try_map(&views, |&view| {
        let image = view_texels(slice, view, format);
        let blocks = encode(format, &image, effort)?;
        decode(format, image.width, image.height, &blocks)
    })?;
    let mut out = LightSlice::zeroed(encoding, slice.views(), w, h);
    for (view, image) in views.iter().zip(decoded) {
        for y in 0..h {
            for x in 0..w {
                let i = (y * image.width + x) as usize * 4;
                let rgb = match &image.texels {
                    Texels::Rgba8(t) => [0, 1, 2]
                        .map(|c| crate::tonemap::srgb8_to_linear_table()[t[i + c] as usize]),
                    Texels::RgbaF16(t) => [0, 1, 2].map(|c| t[i + c].to_f32()),
                };
                out.set_texel(*view, x, y, rgb);
            }
        }
    }
    Ok(out)
}

#[cfg(all(test, feature = "bc-encode"))]
mod tests {
    use super::*;

    /// Two thread colours meeting at a sharp edge inside a block, each shaded by a smooth
    /// gradient (a line through colour space per colour, as in a fabric): BC7's partitions
    /// keep both, BC1's one line per block cannot.
    fn test_slice(encoding: Encoding) -> LightSlice {
        let (w, h) = (18, 10);
        let mut s = LightSlice::zeroed(encoding, 2, w, h);
        let scale = if encoding == Encoding::Srgb8 {
            1.0
        } else {
            40.0
        };
        for view in 0..2 {
            for y in 0..h {
                for x in 0..w {
                    let shade = 0.15 + 0.5 * x as f32 / w as f32 + 0.2 * y as f32 / h as f32;
                    let colour = if x > 9 {
                        [0.3, 0.5, 0.9]
                    } else {
                        [0.9, 0.45, 0.2 + 0.1 * view as f32]
                    };
                    s.set_texel(view, x, y, colour.map(|c| c * shade * scale));
                }
            }
        }
        s
    }

    /// Mean error of `b` against `a`: in 8-bit levels for sRGB slices, relative for HDR ones.
    fn mean_error(a: &LightSlice, b: &LightSlice) -> f32 {
        let srgb = a.data().encoding() == Encoding::Srgb8;
        let (mut sum, mut n) = (0.0f32, 0);
        for view in 0..a.views() {
            for y in 0..a.height() {
                for x in 0..a.width() {
                    let (p, q) = (a.texel(view, x, y), b.texel(view, x, y));
                    for c in 0..3 {
                        sum += if srgb {
                            let level = crate::tonemap::linear_to_srgb8;
                            (level(p[c]) as f32 - level(q[c]) as f32).abs()
                        } else {
                            // Relative, floored at 1 (the test values reach 40).
                            (p[c] - q[c]).abs() / p[c].abs().max(1.0)
                        };
                        n += 1;
                    }
                }
            }
        }
        sum / n as f32
    }

    #[test]
    fn every_format_round_trips_close_to_its_input() {
        let srgb = test_slice(Encoding::Srgb8);
        let hdr = test_slice(Encoding::LinearF16);
        let mut errors = Vec::new();
        for (format, slice, bound) in [
            // Measured: 2.0 and 0.41 levels, 0.95 %.
            (BlockFormat::Bc1, &srgb, 4.0),
            (BlockFormat::Bc7, &srgb, 1.0),
            (BlockFormat::Bc6h, &hdr, 0.02),
        ] {
            let back = roundtrip_slice(slice, format, Effort::Fast).unwrap();
            assert_eq!((back.width(), back.height(), back.views()), (18, 10, 2));
            let error = mean_error(slice, &back);
            assert!(error < bound, "{format}: mean error {error}");
            assert!(
                error > 0.0 || format == BlockFormat::Bc7,
                "{format}: lossless?"
            );
            assert!(back.value_range().1.is_finite());
            errors.push(error);
        }
        // BC7 beats BC1 on the same image.
        assert!(
            errors[1] < errors[0],
            "bc7 {} vs bc1 {}",
            errors[1],
            errors[0]
        );
    }

    #[test]
    fn decode_reads_what_encode_wrote_block_by_block() {
        // A constant image decodes exactly in every format (one colour is always representable).
        for format in BlockFormat::ALL {
            let image = TexelImage {
                width: 8,
                height: 4,
                texels: if format == BlockFormat::Bc6h {
                    Texels::RgbaF16([2.0f32, 0.5, 0.25, 1.0].map(f16::from_f32).repeat(32))
                } else {
                    Texels::Rgba8([255u8, 0, 0, 255].repeat(32))
                },
            };
            let blocks = encode(format, &image, Effort::Fast).unwrap();
            assert_eq!(blocks.len(), format.encoded_bytes(8, 4));
            let back = decode(format, 8, 4, &blocks).unwrap();
            match (&back.texels, &image.texels) {
                (Texels::RgbaF16(b), Texels::RgbaF16(a)) => {
                    for (x, y) in b.iter().zip(a) {
                        let (x, y) = (x.to_f32(), y.to_f32());
                        assert!((x - y).abs() <= 5e-3 * y, "{format}: {x} vs {y}");
                    }
                }
                (Texels::Rgba8(b), Texels::Rgba8(a)) => {
                    let worst = b.iter().zip(a).map(|(x, y)| x.abs_diff(*y)).max();
                    let allowed = if format == BlockFormat::Bc1 { 0 } else { 1 };
                    assert!(worst <= Some(allowed), "{format}: {worst:?} levels off");
                }
                _ => panic!("{format}: texel type changed"),
            }
        }
    }

    #[test]
    fn wrong_shapes_and_formats_are_refused() {
        let odd = TexelImage {
            width: 6,
            height: 4,
            texels: Texels::Rgba8(vec![0; 96]),
        };
        assert!(encode(BlockFormat::Bc1, &odd, Effort::Fast).is_err());
        assert!(decode(BlockFormat::Bc7, 8, 4, &[0; 31]).is_err());
        // A size the blocks cannot hold is refused before the image is allocated.
        assert!(decode(BlockFormat::Bc1, 60000, 60000, &[0; 8]).is_err());
        let hdr = test_slice(Encoding::LinearF32);
        assert!(roundtrip_slice(&hdr, BlockFormat::Bc1, Effort::Fast).is_err());
        assert!(
            roundtrip_slice(
                &test_slice(Encoding::Srgb8),
                BlockFormat::Bc6h,
                Effort::Fast
            )
            .is_err()
        );
        assert_eq!("BC7".parse::<BlockFormat>(), Ok(BlockFormat::Bc7));
        assert!("bc2".parse::<BlockFormat>().is_err());
    }
}
