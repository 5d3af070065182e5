//! Image files: 8-bit sRGB RGB PNG and half/float linear RGB OpenEXR, decoded into and encoded
//! from texel buffers, with the checks every reader makes (format, size, finite non-negative
//! values). Decoders work on bytes already in memory so that the same bytes are checksummed and
//! decoded.

use crate::error::{BtfError, Problem};
pub use crate::texels::RgbImage;
use crate::texels::{Encoding, SliceData};
use half::f16;
use image::ImageDecoder;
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

/// Size and encoding of an image file, from its header only.
///
/// # Errors
///
/// [`BtfError::BadInput`] naming `path`: [`Problem::CorruptImage`] when `bytes` are neither a
/// PNG nor an OpenEXR file or their header cannot be read, [`Problem::PixelFormat`] for a PNG
/// that is not 8-bit RGB or an OpenEXR file without R, G and B channels of one float type,
/// [`Problem::AbsurdDimensions`] for an OpenEXR side of 0 or over [`MAX_FILE_SIDE`], and
/// [`Problem::NotBuiltIn`] for OpenEXR in a build without the `exr` feature.
pub fn read_header(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Encoding), BtfError> {
    let bad = |p| BtfError::bad(path, p);
    if bytes.starts_with(PNG_MAGIC) {
        let decoder = png_decoder(bytes).map_err(|e| bad(Problem::CorruptImage(e.to_string())))?;
        let (w, h) = decoder.dimensions();
        check_png_color(decoder.color_type()).map_err(bad)?;
        Ok((w, h, Encoding::Srgb8))
    } else if bytes.starts_with(EXR_MAGIC) {
        let (w, h, encoding) = exr_header(bytes).map_err(bad)?;
        Ok((w, h, encoding))
    } else {
        Err(bad(Problem::CorruptImage(
            "neither a PNG nor an OpenEXR file".into(),
        )))
    }
}

fn png_decoder(bytes: &[u8]) -> image::ImageResult<impl ImageDecoder + '_> {
    let mut reader = image::ImageReader::with_format(Cursor::new(bytes), image::ImageFormat::Png);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_FILE_SIDE);
    limits.max_image_height = Some(MAX_FILE_SIDE);
    limits.max_alloc = Some(4 << 30);
    reader.limits(limits);
    reader.into_decoder()
}

fn check_png_color(color: image::ColorType) -> Result<(), Problem> {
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

/// Decodes a PNG or OpenEXR file held in `bytes`, requiring `expected` size and encoding when
/// given, and checking that every value is finite and non-negative.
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
    let data = match encoding {
        Encoding::Srgb8 => {
            let decoder =
                png_decoder(bytes).map_err(|e| bad(Problem::CorruptImage(e.to_string())))?;
            let mut buf = vec![0u8; decoder.total_bytes() as usize];
            decoder
                .read_image(&mut buf)
                .map_err(|e| bad(Problem::CorruptImage(e.to_string())))?;
            SliceData::Srgb8(buf)
        }
        Encoding::LinearF16 | Encoding::LinearF32 => {
            let values = decode_exr(bytes).map_err(bad)?;
            if values.len() != width as usize * height as usize * 3 {
                return Err(bad(Problem::CorruptImage("truncated pixel data".into())));
            }
            if encoding == Encoding::LinearF16 {
                SliceData::LinearF16(values.iter().map(|&v| f16::from_f32(v)).collect())
            } else {
                SliceData::LinearF32(values)
            }
        }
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

const HDR_MAGICS: [&[u8]; 2] = [b"#?RADIANCE", b"#?RGBE"];

/// Decodes an environment map held in `bytes`: a Radiance `.hdr` file (RGBE, read as linear
/// f32) or any image [`decode_image`] reads, with the same size limit and value checks.
///
/// # Errors
///
/// For a Radiance file, [`BtfError::BadInput`] naming `path`: [`Problem::CorruptImage`] when
/// it cannot be decoded, [`Problem::TooLargeDecoded`] when it is empty or its pixels would
/// take more than [`MAX_DECODED_BYTES`], and [`Problem::NonFinite`] or [`Problem::Negative`]
/// for a bad value. Any other file fails as [`decode_image`] does.
pub fn decode_environment(path: &Path, bytes: &[u8]) -> Result<RgbImage, BtfError> {
    if !HDR_MAGICS.iter().any(|m| bytes.starts_with(m)) {
        return decode_image(path, bytes, None);
    }
    let bad = |p| BtfError::bad(path, p);
    let corrupt = |e: image::ImageError| bad(Problem::CorruptImage(e.to_string()));
    let decoder = image::codecs::hdr::HdrDecoder::new(Cursor::new(bytes)).map_err(corrupt)?;
    let (width, height) = decoder.dimensions();
    let decoded = decoder.total_bytes();
    if decoded > MAX_DECODED_BYTES || width == 0 || height == 0 {
        return Err(bad(Problem::TooLargeDecoded {
            width,
            height,
            bytes: decoded,
            max: MAX_DECODED_BYTES,
        }));
    }
    let mut buf = vec![0u8; decoded as usize];
    decoder.read_image(&mut buf).map_err(corrupt)?;
    let image = RgbImage {
        width,
        height,
        data: SliceData::LinearF32(bytemuck::pod_collect_to_vec(&buf)),
    };
    check_values(&image).map_err(bad)?;
    Ok(image)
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
