//! Image files: 8-bit sRGB RGB PNG and JPEG, half/float linear RGB OpenEXR and Radiance RGBE
//! (`.hdr`, read as linear f32), decoded into and encoded from texel buffers, with the checks
//! every reader makes (format, size, finite non-negative values). Decoders work on bytes already
//! in memory so that the same bytes are checksummed and decoded.
//!
//! Radiance files whose resolution line is `+X W -Y H` (ATRIUM's HDR archives write it so) are
//! read as btf-extractor's `AtriumHdr` reads them: as `-Y W +X H` scanlines, flipped upside
//! down (docs/conventions.md).

use crate::error::{BtfError, Problem};
pub use crate::texels::RgbImage;
use crate::texels::{Encoding, SliceData};
use half::f16;
use image::ImageDecoder;
use std::borrow::Cow;
use std::io::Cursor;
use std::path::Path;

/// The largest side of an image file accepted (an atlas of many cells may be large).
pub const MAX_FILE_SIDE: u32 = 65_536;
/// The most bytes an image's decoded pixels may take (UBO2014's largest atlas of 151 views at
/// 400 x 400 in f32 is 290 MB): checked from the header, before anything is allocated.
pub const MAX_DECODED_BYTES: u64 = 2 << 30;

/// The file extension for an encoding: `png` or `exr`.
pub fn file_extension(encoding: Encoding) -> &'static str {
    match encoding {
        Encoding::Srgb8 => "png",
        Encoding::LinearF16 | Encoding::LinearF32 => "exr",
    }
}

const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";
const EXR_MAGIC: &[u8] = &[0x76, 0x2f, 0x31, 0x01];
const JPEG_MAGIC: &[u8] = &[0xff, 0xd8, 0xff];
const HDR_MAGICS: [&[u8]; 2] = [b"#?RADIANCE", b"#?RGBE"];

/// The image formats read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Png,
    Exr,
    Jpeg,
    Radiance,
}

fn format_of(bytes: &[u8]) -> Option<Format> {
    if bytes.starts_with(PNG_MAGIC) {
        Some(Format::Png)
    } else if bytes.starts_with(EXR_MAGIC) {
        Some(Format::Exr)
    } else if bytes.starts_with(JPEG_MAGIC) {
        Some(Format::Jpeg)
    } else if HDR_MAGICS.iter().any(|m| bytes.starts_with(m)) {
        Some(Format::Radiance)
    } else {
        None
    }
}

/// Size and encoding of an image file, from its header only.
///
/// # Errors
///
/// [`BtfError::BadInput`] naming `path`: [`Problem::CorruptImage`] when `bytes` are none of
/// PNG, JPEG, OpenEXR or Radiance or their header cannot be read, [`Problem::PixelFormat`] for
/// a PNG or JPEG that is not 8-bit RGB or an OpenEXR file without R, G and B channels of one
/// float type, [`Problem::AbsurdDimensions`] for a side of 0 or over [`MAX_FILE_SIDE`], and
/// [`Problem::NotBuiltIn`] for OpenEXR in a build without the `exr` feature (JPEG without
/// `archives`).
pub fn read_header(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Encoding), BtfError> {
    let bad = |p| BtfError::bad(path, p);
    let corrupt = |e: image::ImageError| bad(Problem::CorruptImage(e.to_string()));
    let (w, h, encoding) = match format_of(bytes) {
        Some(Format::Png) => {
            let decoder = png_decoder(bytes).map_err(corrupt)?;
            check_8bit_rgb(decoder.color_type()).map_err(bad)?;
            let (w, h) = decoder.dimensions();
            (w, h, Encoding::Srgb8)
        }
        Some(Format::Exr) => exr_header(bytes).map_err(bad)?,
        Some(Format::Jpeg) => {
            let (w, h) = jpeg_header(bytes).map_err(bad)?;
            (w, h, Encoding::Srgb8)
        }
        Some(Format::Radiance) => {
            let decoder = radiance_decoder(bytes).map_err(bad)?.0;
            let (w, h) = decoder.dimensions();
            (w, h, Encoding::LinearF32)
        }
        None => {
            return Err(bad(Problem::CorruptImage(
                "none of PNG, JPEG, OpenEXR or Radiance HDR".into(),
            )));
        }
    };
    if w == 0 || h == 0 || w > MAX_FILE_SIDE || h > MAX_FILE_SIDE {
        return Err(bad(Problem::AbsurdDimensions {
            width: w,
            height: h,
        }));
    }
    Ok((w, h, encoding))
}

fn decoder_limits() -> image::Limits {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_FILE_SIDE);
    limits.max_image_height = Some(MAX_FILE_SIDE);
    limits.max_alloc = Some(MAX_DECODED_BYTES);
    limits
}

#[cfg(feature = "archives")]
fn jpeg_decoder(bytes: &[u8]) -> Result<impl ImageDecoder + '_, Problem> {
    let corrupt = |e: image::ImageError| Problem::CorruptImage(e.to_string());
    let mut decoder = image::codecs::jpeg::JpegDecoder::new(Cursor::new(bytes)).map_err(corrupt)?;
    decoder.set_limits(decoder_limits()).map_err(corrupt)?;
    check_8bit_rgb(decoder.color_type())?;
    Ok(decoder)
}

#[cfg(feature = "archives")]
fn jpeg_header(bytes: &[u8]) -> Result<(u32, u32), Problem> {
    Ok(jpeg_decoder(bytes)?.dimensions())
}

#[cfg(not(feature = "archives"))]
fn jpeg_header(_bytes: &[u8]) -> Result<(u32, u32), Problem> {
    Err(Problem::NotBuiltIn {
        what: "JPEG images",
        feature: "archives",
    })
}

#[cfg(feature = "archives")]
fn decode_jpeg(bytes: &[u8]) -> Result<Vec<u8>, Problem> {
    let decoder = jpeg_decoder(bytes)?;
    let mut buf = vec![0u8; decoder.total_bytes() as usize];
    decoder
        .read_image(&mut buf)
        .map_err(|e| Problem::CorruptImage(e.to_string()))?;
    Ok(buf)
}

#[cfg(not(feature = "archives"))]
fn decode_jpeg(bytes: &[u8]) -> Result<Vec<u8>, Problem> {
    jpeg_header(bytes).map(|_| Vec::new())
}

/// A Radiance decoder over the bytes of a file, as they are or with a line rewritten.
type RadianceDecoder<'a> = image::codecs::hdr::HdrDecoder<Cursor<Cow<'a, [u8]>>>;

/// A Radiance decoder over `bytes` with ATRIUM's `+X W -Y H` resolution line rewritten to
/// `-Y W +X H`, and whether the rows then come bottom first (so the decoded image is to be
/// flipped).
fn radiance_decoder(bytes: &[u8]) -> Result<(RadianceDecoder<'_>, bool), Problem> {
    let (bytes, flip) = match atrium_resolution_line(bytes) {
        Some((at, line)) => {
            let mut fixed = bytes[..at].to_vec();
            fixed.extend_from_slice(&line);
            fixed.extend_from_slice(&bytes[at + line.len()..]);
            (Cow::Owned(fixed), true)
        }
        None => (Cow::Borrowed(bytes), false),
    };
    let decoder = image::codecs::hdr::HdrDecoder::new(Cursor::new(bytes))
        .map_err(|e| Problem::CorruptImage(e.to_string()))?;
    Ok((decoder, flip))
}

/// Where a `+X W -Y H` resolution line starts (after the header's blank line) and the
/// `-Y W +X H` line of the same length that replaces it.
fn atrium_resolution_line(bytes: &[u8]) -> Option<(usize, Vec<u8>)> {
    let head = &bytes[..bytes.len().min(64 << 10)];
    let at = head.windows(2).position(|w| w == b"\n\n")? + 2;
    let end = at + head[at..].iter().position(|&b| b == b'\n')?;
    let line = std::str::from_utf8(&head[at..end]).ok()?;
    let fields: Vec<&str> = line.split_ascii_whitespace().collect();
    let ["+X", w, "-Y", h] = fields.as_slice() else {
        return None;
    };
    let fixed = format!("-Y {w} +X {h}");
    (fixed.len() == end - at).then(|| (at, fixed.into_bytes()))
}

fn decode_radiance(bytes: &[u8], width: u32) -> Result<Vec<f32>, Problem> {
    let corrupt = |e: image::ImageError| Problem::CorruptImage(e.to_string());
    let (mut decoder, flip) = radiance_decoder(bytes)?;
    decoder.set_limits(decoder_limits()).map_err(corrupt)?;
    let mut buf = vec![0u8; decoder.total_bytes() as usize];
    decoder.read_image(&mut buf).map_err(corrupt)?;
    let mut values: Vec<f32> = bytemuck::pod_collect_to_vec(&buf);
    if flip {
        let row = width as usize * 3;
        let rows = values.len() / row.max(1);
        for y in 0..rows / 2 {
            let (top, bottom) = values.split_at_mut((rows - 1 - y) * row);
            top[y * row..(y + 1) * row].swap_with_slice(&mut bottom[..row]);
        }
    }
    Ok(values)
}

fn png_decoder(bytes: &[u8]) -> image::ImageResult<impl ImageDecoder + '_> {
    let mut reader = image::ImageReader::with_format(Cursor::new(bytes), image::ImageFormat::Png);
    reader.limits(decoder_limits());
    reader.into_decoder()
}

fn check_8bit_rgb(color: image::ColorType) -> Result<(), Problem> {
    if color == image::ColorType::Rgb8 {
        Ok(())
    } else {
        Err(Problem::PixelFormat(format!("{color:?}")))
    }
}

/// What an OpenEXR function answers in a build without the `exr` feature.
#[cfg(not(feature = "exr"))]
const NO_EXR: Problem = Problem::NotBuiltIn {
    what: "OpenEXR images",
    feature: "exr",
};

#[cfg(not(feature = "exr"))]
fn exr_header(_bytes: &[u8]) -> Result<(u32, u32, Encoding), Problem> {
    Err(NO_EXR)
}

#[cfg(feature = "exr")]
fn exr_header(bytes: &[u8]) -> Result<(u32, u32, Encoding), Problem> {
    let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
        .map_err(|e| Problem::CorruptImage(e.to_string()))?;
    let header = meta
        .headers
        .first()
        .ok_or_else(|| Problem::CorruptImage("no layer".into()))?;
    let size = header.layer_size;
    let (w, h) = (size.width() as u32, size.height() as u32);
    if w == 0 || h == 0 || w > MAX_FILE_SIDE || h > MAX_FILE_SIDE {
        return Err(Problem::AbsurdDimensions {
            width: w,
            height: h,
        });
    }
    let channel = |name: &str| {
        header
            .channels
            .list
            .iter()
            .find(|c| c.name.eq_case_insensitive(name))
            .map(|c| c.sample_type)
    };
    let types = ["R", "G", "B"].map(channel);
    use exr::meta::attribute::SampleType;
    let encoding = match types {
        [
            Some(SampleType::F16),
            Some(SampleType::F16),
            Some(SampleType::F16),
        ] => Encoding::LinearF16,
        [
            Some(SampleType::F32),
            Some(SampleType::F32),
            Some(SampleType::F32),
        ] => Encoding::LinearF32,
        _ => {
            let names: Vec<String> = header
                .channels
                .list
                .iter()
                .map(|c| format!("{}:{:?}", c.name, c.sample_type))
                .collect();
            return Err(Problem::PixelFormat(format!(
                "EXR channels [{}]",
                names.join(", ")
            )));
        }
    };
    Ok((w, h, encoding))
}

/// Decodes a PNG, JPEG, OpenEXR or Radiance file held in `bytes`, requiring `expected` size and
/// encoding when given, and checking that every value is finite and non-negative.
///
/// # Errors
///
/// [`BtfError::BadInput`] naming `path`: the header errors of [`read_header`];
/// [`Problem::TooLargeDecoded`] when the pixels would take more than [`MAX_DECODED_BYTES`];
/// [`Problem::WrongImageSize`] or [`Problem::WrongEncoding`] when they differ from `expected`;
/// [`Problem::CorruptImage`] when the pixel data cannot be decoded or is truncated; and
/// [`Problem::NonFinite`] or [`Problem::Negative`] for a bad value ([`check_values`]).
pub fn decode_image(
    path: &Path,
    bytes: &[u8],
    expected: Option<(u32, u32, Encoding)>,
) -> Result<RgbImage, BtfError> {
    let bad = |p| BtfError::bad(path, p);
    let (width, height, encoding) = read_header(path, bytes)?;
    // OpenEXR decodes through f32 whatever it stores.
    let per_channel = if encoding == Encoding::Srgb8 { 1 } else { 4 };
    let decoded = width as u64 * height as u64 * 3 * per_channel;
    if decoded > MAX_DECODED_BYTES {
        return Err(bad(Problem::TooLargeDecoded {
            width,
            height,
            bytes: decoded,
            max: MAX_DECODED_BYTES,
        }));
    }
    if let Some((ew, eh, ee)) = expected {
        if (width, height) != (ew, eh) {
            return Err(bad(Problem::WrongImageSize {
                width: ew,
                height: eh,
                found_width: width,
                found_height: height,
            }));
        }
        if encoding != ee {
            return Err(bad(Problem::WrongEncoding {
                expected: ee.to_string(),
                found: encoding.to_string(),
            }));
        }
    }
    let floats = |values: Vec<f32>| {
        if values.len() != width as usize * height as usize * 3 {
            return Err(bad(Problem::CorruptImage("truncated pixel data".into())));
        }
        Ok(if encoding == Encoding::LinearF16 {
            SliceData::LinearF16(values.iter().map(|&v| f16::from_f32(v)).collect())
        } else {
            SliceData::LinearF32(values)
        })
    };
    let data = match format_of(bytes) {
        Some(Format::Png) => {
            let decoder =
                png_decoder(bytes).map_err(|e| bad(Problem::CorruptImage(e.to_string())))?;
            let mut buf = vec![0u8; decoder.total_bytes() as usize];
            decoder
                .read_image(&mut buf)
                .map_err(|e| bad(Problem::CorruptImage(e.to_string())))?;
            SliceData::Srgb8(buf)
        }
        Some(Format::Jpeg) => SliceData::Srgb8(decode_jpeg(bytes).map_err(bad)?),
        Some(Format::Exr) => floats(decode_exr(bytes).map_err(bad)?)?,
        Some(Format::Radiance) => floats(decode_radiance(bytes, width).map_err(bad)?)?,
        // read_header accepted it.
        None => return Err(bad(Problem::CorruptImage("unknown format".into()))),
    };
    let image = RgbImage {
        width,
        height,
        data,
    };
    check_values(&image).map_err(bad)?;
    Ok(image)
}

#[cfg(not(feature = "exr"))]
fn decode_exr(_bytes: &[u8]) -> Result<Vec<f32>, Problem> {
    Err(NO_EXR)
}

#[cfg(feature = "exr")]
fn decode_exr(bytes: &[u8]) -> Result<Vec<f32>, Problem> {
    use exr::prelude::{ReadChannels as _, ReadLayers as _};
    struct Pixels {
        width: usize,
        values: Vec<f32>,
    }
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |size, _| Pixels {
                width: size.width(),
                values: vec![0.0; size.width() * size.height() * 3],
            },
            // f16 -> f32 -> f16 is exact, so reading as f32 loses nothing.
            |p: &mut Pixels, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                let o = (pos.y() * p.width + pos.x()) * 3;
                p.values[o..o + 3].copy_from_slice(&[r, g, b]);
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| Problem::CorruptImage(e.to_string()))?;
    Ok(image.layer_data.channel_data.pixels.values)
}

/// Every value finite and non-negative (only float data can fail).
///
/// # Errors
///
/// [`Problem::NonFinite`] for the first NaN or infinite value, [`Problem::Negative`] for the
/// first negative one, each with its pixel's position.
pub fn check_values(image: &RgbImage) -> Result<(), Problem> {
    let check = |i: usize, v: f32| {
        let pixel = (i / 3) as u32;
        let (x, y) = (pixel % image.width, pixel / image.width);
        if !v.is_finite() {
            Err(Problem::NonFinite { x, y, value: v })
        } else if v < 0.0 {
            Err(Problem::Negative { x, y, value: v })
        } else {
            Ok(())
        }
    };
    match &image.data {
        SliceData::Srgb8(_) => Ok(()),
        SliceData::LinearF16(d) => d
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| check(i, v.to_f32())),
        SliceData::LinearF32(d) => d.iter().enumerate().try_for_each(|(i, v)| check(i, *v)),
    }
}

/// Encodes an image as PNG (8-bit sRGB) or OpenEXR (half or float, lossless compression).
///
/// # Errors
///
/// [`BtfError::BadInput`] naming `path` with [`Problem::CorruptImage`] ("cannot encode") when
/// the PNG or OpenEXR encoder reports a failure, or for OpenEXR in a build without the `exr`
/// feature.
pub fn encode_image(path: &Path, image: &RgbImage) -> Result<Vec<u8>, BtfError> {
    let fail =
        |e: String| BtfError::bad(path, Problem::CorruptImage(format!("cannot encode: {e}")));
    let (w, h) = (image.width as usize, image.height as usize);
    let mut out = Vec::new();
    match &image.data {
        SliceData::Srgb8(d) => {
            use image::ImageEncoder;
            let encoder = image::codecs::png::PngEncoder::new_with_quality(
                &mut out,
                image::codecs::png::CompressionType::Fast,
                image::codecs::png::FilterType::Adaptive,
            );
            encoder
                .write_image(d, image.width, image.height, image::ExtendedColorType::Rgb8)
                .map_err(|e| fail(e.to_string()))?;
        }
        SliceData::LinearF16(d) => {
            write_exr(&mut out, w, h, |i| d[i]).map_err(|p| BtfError::bad(path, p))?;
        }
        SliceData::LinearF32(d) => {
            write_exr(&mut out, w, h, |i| d[i]).map_err(|p| BtfError::bad(path, p))?;
        }
    }
    Ok(out)
}

#[cfg(not(feature = "exr"))]
fn write_exr<T>(
    _out: &mut Vec<u8>,
    _w: usize,
    _h: usize,
    _value: impl Fn(usize) -> T + Sync,
) -> Result<(), Problem> {
    Err(NO_EXR)
}

#[cfg(feature = "exr")]
fn write_exr<T: exr::prelude::IntoSample + Copy>(
    out: &mut Vec<u8>,
    w: usize,
    h: usize,
    value: impl Fn(usize) -> T + Sync,
) -> Result<(), Problem> {
    use exr::prelude::*;
    let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
        let o = (pos.y() * w + pos.x()) * 3;
        (value(o), value(o + 1), value(o + 2))
    });
    let mut image = Image::from_channels((w, h), channels);
    image.layer_data.encoding = exr::image::Encoding::SMALL_LOSSLESS;
    image
        .write()
        .non_parallel()
        .to_buffered(Cursor::new(out))
        .map_err(|e| Problem::CorruptImage(format!("cannot encode: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(encoding: Encoding) -> RgbImage {
        let mut data = SliceData::zeroed(encoding, 5 * 3 * 3);
        for i in 0..data.len() {
            data.set_linear(i, i as f32 * 0.37 + 1e-6);
        }
        RgbImage {
            width: 5,
            height: 3,
            data,
        }
    }

    #[test]
    fn png_and_exr_round_trip_exactly() {
        let path = Path::new("x");
        for encoding in [Encoding::Srgb8, Encoding::LinearF16, Encoding::LinearF32] {
            let img = image(encoding);
            let bytes = encode_image(path, &img).unwrap();
            let back = decode_image(path, &bytes, Some((5, 3, encoding))).unwrap();
            assert_eq!(back, img, "{encoding}");
        }
    }

    #[test]
    fn decoder_rejects_bad_files() {
        let path = Path::new("bad.png");
        let err = decode_image(path, b"not an image", None).unwrap_err();
        assert!(err.to_string().starts_with("bad.png: corrupt"), "{err}");
        let bytes = encode_image(path, &image(Encoding::Srgb8)).unwrap();
        let truncated = decode_image(path, &bytes[..bytes.len() / 2], None).unwrap_err();
        assert!(
            matches!(truncated.problem(), Some(Problem::CorruptImage(_))),
            "{truncated}"
        );
        let wrong = decode_image(path, &bytes, Some((4, 3, Encoding::Srgb8))).unwrap_err();
        assert!(matches!(
            wrong.problem(),
            Some(Problem::WrongImageSize { .. })
        ));
        let wrong = decode_image(path, &bytes, Some((5, 3, Encoding::LinearF16))).unwrap_err();
        assert!(matches!(
            wrong.problem(),
            Some(Problem::WrongEncoding { .. })
        ));
    }

    #[test]
    fn non_rgb_png_and_non_finite_exr_are_refused() {
        use image::ImageEncoder as _;
        let path = Path::new("grey.png");
        let mut grey = Vec::new();
        image::codecs::png::PngEncoder::new(&mut grey)
            .write_image(&[1, 2, 3, 4], 2, 2, image::ExtendedColorType::L8)
            .unwrap();
        let err = decode_image(path, &grey, None).unwrap_err();
        assert!(
            matches!(err.problem(), Some(Problem::PixelFormat(_))),
            "{err}"
        );

        let mut img = image(Encoding::LinearF32);
        if let SliceData::LinearF32(d) = &mut img.data {
            d[7] = f32::NAN;
        }
        let bytes = encode_image(path, &img).unwrap();
        let err = decode_image(Path::new("nan.exr"), &bytes, None).unwrap_err();
        assert!(
            matches!(err.problem(), Some(Problem::NonFinite { x: 2, y: 0, .. })),
            "{err}"
        );
        if let SliceData::LinearF32(d) = &mut img.data {
            d[7] = -1.0;
        }
        let bytes = encode_image(path, &img).unwrap();
        let err = decode_image(Path::new("neg.exr"), &bytes, None).unwrap_err();
        assert!(
            matches!(err.problem(), Some(Problem::Negative { .. })),
            "{err}"
        );
    }
}
