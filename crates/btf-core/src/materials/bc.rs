//! Block compression of slice images: BC1 and BC7 for 8-bit sRGB materials, BC6H (unsigned) for
//! HDR ones. Each 4 x 4 texel block becomes 8 (BC1) or 16 bytes, which GPUs with
//! `TEXTURE_COMPRESSION_BC` sample directly. The GPU's layers of blocks are laid out here
//! (`encode_layer`, with the `bc-encode` feature, and [`layer_level_size`]). Decoding (`bcdec_rs`, the `bc` feature) is here so
//! that the reference sampler can read what the GPU reads. Encoding (`block_compression`'s CPU port of Intel's ISPC
//! texture compressor, pure Rust) is the `bc-encode` feature. Its decoder is not used: decoding
//! goes through an independent implementation, so that a round trip checks the encoder.
//!
//! Images are RGBA, rows top-down, with sides that are multiples of 4 (what a block-compressed
//! texture's level 0 must be). `roundtrip_slice` pads view images of other sizes by repeating
//! their edges, as they are wrapped in the atlas's gutters anyway.

use crate::atlas::SliceAtlas;
#[cfg(feature = "bc")]
use crate::error::BtfError;
use crate::texels::{Encoding, LightSlice, SliceData};
use half::f16;

/// A block-compressed format (`bc1`, `bc7`, `bc6h` in files and on the command line).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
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

    /// The effort a renderer encodes slices with as it loads them (docs/compression.md: the
    /// slower efforts gain at most 0.7 dB in BC7 for 2 to 4 times the time; BC6H's "fast" gains
    /// 3 dB over "very fast").
    pub const fn upload_effort(self) -> Effort {
        match self {
            BlockFormat::Bc1 | BlockFormat::Bc7 => Effort::VeryFast,
            BlockFormat::Bc6h => Effort::Fast,
        }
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
    type Err = crate::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        BlockFormat::ALL
            .into_iter()
            .find(|f| f.to_string() == s.to_ascii_lowercase())
            .ok_or_else(|| crate::UnknownName::new("block format", s, "bc1, bc7 or bc6h"))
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

#[cfg(feature = "bc")]
fn mismatch(expected: impl Into<String>, found: impl Into<String>) -> BtfError {
    BtfError::ShapeMismatch {
        expected: expected.into(),
        found: found.into(),
    }
}

/// The error for a slice that `format` cannot hold.
#[cfg(feature = "bc-encode")]
fn refused(format: BlockFormat, encoding: Encoding) -> BtfError {
    let holds = if format == BlockFormat::Bc6h {
        "linear floats"
    } else {
        "sRGB bytes"
    };
    mismatch(
        format!("{format} (which holds {holds})"),
        format!("a {encoding} slice"),
    )
}

#[cfg(feature = "bc")]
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
///
/// # Errors
///
/// [`BtfError::ShapeMismatch`] when `image`'s sides are 0 or not multiples of 4, its texels
/// are not the type `format` takes (bytes for BC1 and BC7, half floats for BC6H), or there
/// are not `width * height * 4` of them.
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
    // Bands of block rows are encoded in parallel; blocks are row-major, so the bands' blocks
    // concatenate to the image's.
    const BAND_ROWS: u32 = 16;
    let (w, h) = (image.width, image.height);
    let bands: Vec<u32> = (0..h.div_ceil(4 * BAND_ROWS)).collect();
    let blocks = crate::parallel::try_map(&bands, |&band| {
        let (y0, y1) = (band * 4 * BAND_ROWS, ((band + 1) * 4 * BAND_ROWS).min(h));
        let texels = (y0 * w * 4) as usize..(y1 * w * 4) as usize;
        let mut blocks = vec![0; format.encoded_bytes(w, y1 - y0)];
        match &image.texels {
            Texels::Rgba8(t) => {
                encode::compress_rgba8(variant, &t[texels], &mut blocks, w, y1 - y0, w * 4)
            }
            Texels::RgbaF16(t) => {
                encode::compress_rgba16(variant, &t[texels], &mut blocks, w, y1 - y0, w * 4)
            }
        }
        Ok::<_, BtfError>(blocks)
    })?;
    Ok(blocks.concat())
}

/// BC5 blocks (row-major, each row of blocks top-down) of a two-channel `width x height` image:
/// `rg` holds two bytes per texel, rows top-down. Quantised factor maps use it, two maps to a
/// layer.
///
/// # Errors
///
/// [`BtfError::ShapeMismatch`] when a side is 0 or not a multiple of 4, or `rg` does not hold
/// exactly two bytes for each of the `width * height` texels.
#[cfg(feature = "bc-encode")]
pub fn encode_bc5(width: u32, height: u32, rg: &[u8]) -> Result<Vec<u8>, BtfError> {
    use block_compression::{CompressionVariant, encode};
    check_bc5(width, height, rg.len() / 2, rg.len() % 2)?;
    let rgba: Vec<u8> = rg
        .chunks_exact(2)
        .flat_map(|p| [p[0], p[1], 0, 255])
        .collect();
    let variant = CompressionVariant::BC5;
    let mut blocks = vec![0; variant.blocks_byte_size(width, height)];
    encode::compress_rgba8(variant, &rgba, &mut blocks, width, height, width * 4);
    Ok(blocks)
}

/// The two channels of a `width x height` image that BC5 `blocks` hold, as a texture unit
/// decodes them (`[0, 1]`, texel after texel, rows top-down).
///
/// # Errors
///
/// [`BtfError::ShapeMismatch`] when a side is 0 or not a multiple of 4, or `blocks` is not 16
/// bytes for each 4 x 4 block of the image.
#[cfg(feature = "bc")]
pub fn decode_bc5(width: u32, height: u32, blocks: &[u8]) -> Result<Vec<[f32; 2]>, BtfError> {
    let (bw, bh) = (width as usize / 4, height as usize / 4);
    check_bc5(width, height, width as usize * height as usize, 0)?;
    if blocks.len() != bw * bh * 16 {
        return Err(mismatch(
            format!("{} bytes of BC5 blocks for {width}x{height}", bw * bh * 16),
            format!("{} bytes", blocks.len()),
        ));
    }
    let mut out = vec![[0.0f32; 2]; width as usize * height as usize];
    let mut block = [0.0f32; 32];
    for (b, data) in blocks.chunks_exact(16).enumerate() {
        let (bx, by) = (b % bw, b / bw);
        bcdec_rs::bc5_float(data, &mut block, 8, false);

        for i in 0..16 {
            out[(by * 4 + i / 4) * width as usize + bx * 4 + i % 4] =
                [block[2 * i], block[2 * i + 1]];
        }
    }
    Ok(out)
}

/// Checks a BC5 image's sides (multiples of 4) and its texel count.
#[cfg(feature = "bc")]
fn check_bc5(width: u32, height: u32, texels: usize, odd: usize) -> Result<(), BtfError> {
    if !width.is_multiple_of(4) || !height.is_multiple_of(4) || width == 0 || height == 0 {
        return Err(mismatch(
            "BC5 blocks (sides that are multiples of 4)",
            format!("a {width}x{height} image"),
        ));
    }
    if texels != width as usize * height as usize || odd != 0 {
        return Err(mismatch(
            format!("two channels of {width}x{height} texels"),
            format!("{} values", 2 * texels + odd),
        ));
    }
    Ok(())
}

#[cfg(feature = "bc")]
/// The `width x height` image that `blocks` hold (as `encode` lays them out). The size is
/// checked against the blocks before anything is allocated, so the image is at most 8 times the
/// blocks' bytes.
///
/// # Errors
///
/// [`BtfError::ShapeMismatch`] when a side is 0 or not a multiple of 4, or the length of
/// `blocks` is not [`BlockFormat::encoded_bytes`] of the image in `format`.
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
                    // Unsigned BC6H: negative and beyond-half values are clamped, as on upload,
                    // and a NaN is 0.
                    let c = |k| {
                        let v = data.linear(o + k);
                        f16::from_f32(if v.is_nan() {
                            0.0
                        } else {
                            v.clamp(0.0, 65504.0)
                        })
                    };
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
///
/// # Errors
///
/// [`BtfError::ShapeMismatch`] when `format` does not hold the slice's encoding (BC1 and BC7
/// hold sRGB bytes, BC6H linear floats), or when the slice's images have a side of 0.
#[cfg(feature = "bc-encode")]
pub fn roundtrip_slice(
    slice: &LightSlice,
    format: BlockFormat,
    effort: Effort,
) -> Result<LightSlice, BtfError> {
    let encoding = slice.data().encoding();
    if !format.holds(encoding) {
        return Err(refused(format, encoding));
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

/// The texels of level `level` of a block-compressed layer: the level's texture size
/// (`atlas.width() >> level`, as the GPU sizes mips) rounded up to whole blocks.
pub fn layer_level_size(atlas: &SliceAtlas, level: u32) -> (u32, u32) {
    let side = |s: u32| (s >> level).max(1).div_ceil(4) * 4;
    (side(atlas.width()), side(atlas.height()))
}

/// Bytes of one block-compressed layer of `atlas` in `format`, every level.
pub fn layer_bytes(atlas: &SliceAtlas, format: BlockFormat) -> u64 {
    (0..atlas.levels)
        .map(|k| {
            let (w, h) = layer_level_size(atlas, k);
            format.encoded_bytes(w, h) as u64
        })
        .sum()
}

/// The GPU's layer for `slice` in `format`: level `k` of the chain is [`SliceAtlas::rgba_level`]
/// of the slice's `k`-th mip ([`crate::mip::build_mips`]), gutters included, padded to
/// [`layer_level_size`] by repeating the last column and row, and encoded. On a
/// [`SliceAtlas::block_aligned`] atlas the level-0 blocks of an image are those of the image
/// alone; smaller levels' blocks may straddle an image and its gutter, which
/// [`decode_cells`] reproduces.
///
/// # Errors
///
/// [`BtfError::ShapeMismatch`] when `format` does not hold the slice's encoding (BC1 and BC7
/// hold sRGB bytes, BC6H linear floats).
///
/// # Panics
///
/// If `slice`'s images are smaller than `atlas`'s (`slice` is not one `atlas` was laid out
/// for): a packed level is then smaller than the level it pads, and indexing it goes out of
/// bounds. The `unwrap` is on a four-byte slice and never fails.
#[cfg(feature = "bc-encode")]
pub fn encode_layer(
    atlas: &SliceAtlas,
    slice: &LightSlice,
    format: BlockFormat,
    effort: Effort,
) -> Result<Vec<Vec<u8>>, BtfError> {
    if !format.holds(slice.data().encoding()) {
        return Err(refused(format, slice.data().encoding()));
    }
    let mips = crate::mip::build_mips(slice);
    let levels: Vec<(u32, &LightSlice)> = std::iter::once(slice)
        .chain(mips.iter())
        .take(atlas.levels as usize)
        .enumerate()
        .map(|(k, s)| (k as u32, s))
        .collect();
    crate::parallel::try_map(&levels, |&(level, data)| {
        let (w, h) = (atlas.width() >> level, atlas.height() >> level);
        let (pw, ph) = layer_level_size(atlas, level);
        let packed = atlas.rgba_level(data, level);
        // The padded texel at (x, y) repeats the level's texel at (min(x, w-1), min(y, h-1)).
        let source = move |i: usize| {
            let (x, y) = ((i as u32 % pw).min(w - 1), (i as u32 / pw).min(h - 1));
            (y * w + x) as usize
        };
        let count = pw as usize * ph as usize;
        let texels = if format == BlockFormat::Bc6h {
            let halves: Vec<f16> = packed
                .chunks_exact(2)
                .map(|b| f16::from_le_bytes([b[0], b[1]]))
                .collect();
            // Unsigned BC6H holds no negative values (they read as 0); a NaN is stored as 0 too,
            // so no block decodes to one.
            Texels::RgbaF16(
                (0..count)
                    .flat_map(|i| {
                        let t = &halves[source(i) * 4..][..4];
                        [0, 1, 2, 3].map(|c| {
                            if t[c].is_sign_negative() || t[c].is_nan() {
                                f16::ZERO
                            } else {
                                t[c]
                            }
                        })
                    })
                    .collect(),
            )
        } else {
            Texels::Rgba8(
                (0..count)
                    .flat_map(|i| packed[source(i) * 4..][..4].iter().copied())
                    .collect(),
            )
        };
        let image = TexelImage {
            width: pw,
            height: ph,
            texels,
        };
        encode(format, &image, effort)
    })
}

#[cfg(feature = "bc")]
/// The CPU twin of a block-compressed layer: per level, every view's whole cell (image and
/// gutters, `atlas.cell_width() >> level` wide) decoded from `layer` as the GPU decodes it, in
/// an sRGB slice for BC1 and BC7 and a half-float one for BC6H. Sample a cell at
/// [`SliceAtlas::cell_uv`] of the image uv to read what the GPU reads, gutters included.
///
/// # Errors
///
/// [`BtfError::ShapeMismatch`] when `layer` does not have `atlas.levels` levels, or a level's
/// length is not that of its [`layer_level_size`] image's blocks in `format`.
pub fn decode_cells(
    atlas: &SliceAtlas,
    format: BlockFormat,
    views: u32,
    layer: &[Vec<u8>],
) -> Result<Vec<LightSlice>, BtfError> {
    if layer.len() != atlas.levels as usize {
        return Err(mismatch(
            format!("a layer of {} levels", atlas.levels),
            format!("{} levels", layer.len()),
        ));
    }
    (0..atlas.levels)
        .zip(layer)
        .map(|(level, blocks)| decode_level(atlas, format, views, level, blocks, 0))
        .collect()
}

#[cfg(feature = "bc")]
/// The images of the light slice that a layer's level 0 holds (its cells without their
/// gutters), as the GPU reads them, stored in `encoding`: a block-compressed package's slice.
///
/// # Errors
///
/// [`BtfError::ShapeMismatch`] when the length of `level0` is not that of the blocks of
/// `atlas`'s level 0 in `format`.
pub fn decode_images(
    atlas: &SliceAtlas,
    format: BlockFormat,
    views: u32,
    encoding: Encoding,
    level0: &[u8],
) -> Result<LightSlice, BtfError> {
    let images = decode_level(atlas, format, views, 0, level0, atlas.gutter)?;
    Ok(match (images.data(), encoding) {
        (SliceData::LinearF16(h), Encoding::LinearF32) => LightSlice::from_data(
            SliceData::LinearF32(h.iter().map(|v| v.to_f32()).collect()),
            images.views(),
            images.width(),
            images.height(),
        )?,
        _ => images,
    })
}

#[cfg(feature = "bc")]
/// Level `level` of a layer decoded, every view's cell less `crop` texels on each side.
fn decode_level(
    atlas: &SliceAtlas,
    format: BlockFormat,
    views: u32,
    level: u32,
    blocks: &[u8],
    crop: u32,
) -> Result<LightSlice, BtfError> {
    let (pw, ph) = layer_level_size(atlas, level);
    let image = decode(format, pw, ph, blocks)?;
    let views = views.min(atlas.grid.capacity());
    let (cw, ch) = (atlas.cell_width() >> level, atlas.cell_height() >> level);
    let (w, h) = (cw - 2 * crop, ch - 2 * crop);
    let texel = move |view: u32, i: usize| {
        let (x, y) = (crop + i as u32 % w, crop + i as u32 / w);
        let (x0, y0) = (
            (view % atlas.grid.columns) * cw,
            (view / atlas.grid.columns) * ch,
        );
        ((y0 + y) * pw + x0 + x) as usize * 4
    };
    let per_view = w as usize * h as usize;
    let offsets = (0..views).flat_map(|v| (0..per_view).map(move |i| texel(v, i)));
    let data = match &image.texels {
        Texels::Rgba8(t) => {
            SliceData::Srgb8(offsets.flat_map(|o| [t[o], t[o + 1], t[o + 2]]).collect())
        }
        Texels::RgbaF16(t) => {
            SliceData::LinearF16(offsets.flat_map(|o| [t[o], t[o + 1], t[o + 2]]).collect())
        }
    };
    LightSlice::from_data(data, views, w, h)
}

/// A layer stored as one byte string (its levels in order) split into its levels; `None` when
/// the length is not the layer's.
pub fn split_layer(atlas: &SliceAtlas, format: BlockFormat, bytes: &[u8]) -> Option<Vec<Vec<u8>>> {
    if bytes.len() as u64 != layer_bytes(atlas, format) {
        return None;
    }
    let mut rest = bytes;
    Some(
        (0..atlas.levels)
            .map(|k| {
                let (w, h) = layer_level_size(atlas, k);
                let (level, tail) = rest.split_at(format.encoded_bytes(w, h));
                rest = tail;
                level.to_vec()
            })
            .collect(),
    )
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
                    let color = if x > 9 {
                        [0.3, 0.5, 0.9]
                    } else {
                        [0.9, 0.45, 0.2 + 0.1 * view as f32]
                    };
                    s.set_texel(view, x, y, color.map(|c| c * shade * scale));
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

    /// A 32 x 32 slice of three views: two thread colours in stripes, shaded across.
    fn striped_slice(encoding: Encoding) -> LightSlice {
        let mut s = LightSlice::zeroed(encoding, 3, 32, 32);
        let scale = if encoding == Encoding::Srgb8 {
            1.0
        } else {
            40.0
        };
        for view in 0..3 {
            for y in 0..32 {
                for x in 0..32 {
                    let shade = 0.1 + 0.6 * x as f32 / 32.0 + 0.1 * view as f32;
                    let color = if (x / 3 + y / 5) % 2 == 0 {
                        [0.8, 0.3, 0.2]
                    } else {
                        [0.2, 0.4, 0.9]
                    };
                    s.set_texel(view, x, y, color.map(|c| c * shade * scale));
                }
            }
        }
        s
    }

    #[test]
    fn aligned_layers_hold_each_image_alone_at_level_0_and_its_wrapped_edges_in_the_gutters() {
        for (format, encoding) in [
            (BlockFormat::Bc1, Encoding::Srgb8),
            (BlockFormat::Bc7, Encoding::Srgb8),
            (BlockFormat::Bc6h, Encoding::LinearF16),
        ] {
            let slice = striped_slice(encoding);
            let atlas = SliceAtlas::block_aligned(3, 32, 32).unwrap();
            assert_eq!((atlas.levels, atlas.gutter), (2, 4));
            assert_eq!((atlas.width() % 4, atlas.height() % 4), (0, 0));
            let layer = encode_layer(&atlas, &slice, format, Effort::Fast).unwrap();
            assert_eq!(layer.len(), 2);
            for (level, blocks) in layer.iter().enumerate() {
                let (w, h) = layer_level_size(&atlas, level as u32);
                assert_eq!(blocks.len(), format.encoded_bytes(w, h));
            }
            let cells = decode_cells(&atlas, format, 3, &layer).unwrap();
            assert_eq!((cells[0].width(), cells[1].width()), (40, 20));
            // Level 0: the image is its own blocks, so it decodes as the image encoded alone.
            let alone = roundtrip_slice(&slice, format, Effort::Fast).unwrap();
            let g = atlas.gutter;
            for view in 0..3 {
                for y in 0..40 {
                    for x in 0..40 {
                        // The gutter wraps: cell texel (x, y) shows image texel (x - g, y - g) mod 32.
                        let (ix, iy) = ((x + 32 - g) % 32, (y + 32 - g) % 32);
                        assert_eq!(
                            cells[0].texel(view, x, y),
                            alone.texel(view, ix, iy),
                            "{format}: view {view} cell texel ({x}, {y})"
                        );
                    }
                }
            }
            // Level 1 straddles blocks at the gutters; it is still close to the mip (the mean
            // error relative to the mean value).
            let mip = crate::mip::build_mips(&slice).remove(0);
            let g1 = g / 2;
            let (mut error, mut total) = (0.0f32, 0.0f32);
            for y in 0..16 {
                for x in 0..16 {
                    let (a, b) = (mip.texel(1, x, y), cells[1].texel(1, x + g1, y + g1));
                    for c in 0..3 {
                        error += (a[c] - b[c]).abs();
                        total += a[c].abs();
                    }
                }
            }
            // Measured: 0.167, 0.042, 0.064 (the 1.5-texel stripes blend into more colours than
            // a block's line holds in BC1).
            let bound = match format {
                BlockFormat::Bc1 => 0.25,
                BlockFormat::Bc7 => 0.08,
                BlockFormat::Bc6h => 0.1,
            };
            let off = error / total;
            assert!(off < bound, "{format}: level 1 is {off} off");
        }
    }

    #[test]
    fn non_finite_and_negative_hdr_values_encode_to_finite_blocks() {
        let mut slice = striped_slice(Encoding::LinearF32);
        if let SliceData::LinearF32(v) = slice.data_mut() {
            for (i, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -3.0, 1e30]
                .into_iter()
                .enumerate()
            {
                v[i * 97] = bad;
            }
        }
        // Every value, not a range: a NaN would pass a min/max fold.
        let check = |s: &LightSlice, what: &str| {
            let d = s.data();
            let bad = (0..d.len()).find(|&i| !(0.0..=65504.0).contains(&d.linear(i)));
            assert_eq!(bad.map(|i| d.linear(i)), None, "{what}");
        };
        let atlas = SliceAtlas::block_aligned(3, 32, 32).unwrap();
        let layer = encode_layer(&atlas, &slice, BlockFormat::Bc6h, Effort::Fast).unwrap();
        for cells in decode_cells(&atlas, BlockFormat::Bc6h, 3, &layer).unwrap() {
            check(&cells, "a layer's cells");
        }
        check(
            &roundtrip_slice(&slice, BlockFormat::Bc6h, Effort::Fast).unwrap(),
            "the round trip",
        );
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
        let atlas = SliceAtlas::block_aligned(2, 16, 16).unwrap();
        assert!(encode_layer(&atlas, &hdr, BlockFormat::Bc7, Effort::Fast).is_err());
        assert!(decode_cells(&atlas, BlockFormat::Bc1, 2, &[]).is_err());
        assert!(decode_cells(&atlas, BlockFormat::Bc1, 2, &[vec![0; 8]]).is_err());
        assert_eq!(SliceAtlas::block_aligned(2, 18, 16), None);
        assert_eq!("BC7".parse::<BlockFormat>(), Ok(BlockFormat::Bc7));
        assert!("bc2".parse::<BlockFormat>().is_err());
    }
}
