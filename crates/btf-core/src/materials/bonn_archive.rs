//! Writes a material as Bonn's UBO2003 / ATRIUM archives are laid out: one zip entry per
//! (light, view) pair, `UBO2003/MANYFILES/tv{θ}_pv{φ}/{n:05} tl{θ} pl{φ} tv{θ} pv{φ}.jpg` (or
//! `.hdr`, RGBE with ATRIUM's `+X W -Y H` resolution line). The reader is [`crate::utia_dir`];
//! this is what the tests, the check against btf-extractor and the real-size benchmark read.

use crate::atomic;
use crate::direction::Spherical;
use crate::error::BtfError;
use crate::material::SliceSource;
use crate::texels::{RgbImage, SliceData};
use std::io::Write;
use std::path::Path;

/// How each image is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// 8-bit sRGB JPEG of this quality (1 to 100), as UBO2003 and ATRIUM ship.
    Jpeg {
        /// The encoder's quality.
        quality: u8,
    },
    /// Radiance RGBE with ATRIUM HDR's header (its resolution line `+X W -Y H`, rows stored
    /// bottom first), the layout btf-extractor's `AtriumHdr` reads.
    AtriumHdr,
}

/// Bonn's name of the (light, view) image, angles rounded to whole degrees, with the running
/// number `n` as its prefix (the archives number their images).
pub fn bonn_file_name(n: usize, light: Spherical, view: Spherical, format: ImageFormat) -> String {
    let ext = match format {
        ImageFormat::Jpeg { .. } => "jpg",
        ImageFormat::AtriumHdr => "hdr",
    };
    let stem = crate::utia_dir::utia_file_stem(light, view).replace('_', " ");
    // The view's folder, as the archives have it: tv030_pv030.
    let folder = &crate::utia_dir::utia_file_stem(view, view)[12..];
    format!("UBO2003/MANYFILES/{folder}/{n:05} {stem}.{ext}")
}

/// Writes every light slice of `source` to the zip archive `path` (atomically: a failure
/// leaves no file), entries deflated; returns the number of images written.
///
/// # Errors
///
/// The errors of [`SliceSource::load_slice`]; [`BtfError::ShapeMismatch`] for an image the
/// format cannot hold (JPEG of linear data); [`BtfError::Io`] naming `path` when it cannot be
/// written.
pub fn write_bonn_archive(
    path: &Path,
    source: &dyn SliceSource,
    format: ImageFormat,
) -> Result<usize, BtfError> {
    let info = source.info();
    let lights = crate::layout::Layout::shared(&info.light_layout)?;
    let views = crate::layout::Layout::shared(&info.view_layout)?;
    let mut count = 0;
    let mut failure = None;
    atomic::write_file(path, |out| {
        let mut zip = zip::ZipWriter::new(out);
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default());
        for (l, light) in lights.directions().iter().enumerate() {
            let slice = match source.load_slice(l as u32) {
                Ok(slice) => slice,
                Err(e) => {
                    failure = Some(e);
                    return Err(std::io::Error::other("a light slice could not be read"));
                }
            };
            // Encoded in parallel, written in turn.
            let indices: Vec<u32> = (0..views.len() as u32).collect();
            let encoded =
                crate::parallel::try_map(&indices, |&v| encode(&slice.view_image(v), format));
            let encoded = match encoded {
                Ok(encoded) => encoded,
                Err(e) => {
                    failure = Some(e);
                    return Err(std::io::Error::other("an image could not be encoded"));
                }
            };
            for (view, bytes) in views.directions().iter().zip(encoded) {
                zip.start_file(bonn_file_name(count, *light, *view, format), options)
                    .map_err(std::io::Error::other)?;
                zip.write_all(&bytes)?;
                count += 1;
            }
        }
        zip.finish().map_err(std::io::Error::other)?;
        Ok(())
    })
    .map_err(|e| failure.take().unwrap_or(e))?;
    Ok(count)
}

fn encode(image: &RgbImage, format: ImageFormat) -> Result<Vec<u8>, BtfError> {
    let mut out = Vec::new();
    match (format, &image.data) {
        (ImageFormat::Jpeg { quality }, SliceData::Srgb8(rgb)) => {
            use image::ImageEncoder;
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality.clamp(1, 100))
                .write_image(
                    rgb,
                    image.width,
                    image.height,
                    image::ExtendedColorType::Rgb8,
                )
                .map_err(|e| BtfError::ShapeMismatch {
                    expected: "an image the JPEG encoder takes".into(),
                    found: e.to_string(),
                })?;
        }
        (ImageFormat::Jpeg { .. }, _) => {
            return Err(BtfError::ShapeMismatch {
                expected: "8-bit sRGB texels (JPEG)".into(),
                found: "linear texels".into(),
            });
        }
        (ImageFormat::AtriumHdr, data) => {
            // ATRIUM's header: 53 bytes before the resolution line (btf-extractor relies on it).
            out.extend_from_slice(b"#?RADIANCE\nSOFTWARE=btf-core\nFORMAT=32-bit_rle_rgbe\n\n");
            out.extend_from_slice(format!("+X {} -Y {}\n", image.height, image.width).as_bytes());
            let row = image.width as usize * 3;
            for y in (0..image.height as usize).rev() {
                for x in 0..image.width as usize {
                    let o = y * row + x * 3;
                    out.extend_from_slice(&rgbe([
                        data.linear(o),
                        data.linear(o + 1),
                        data.linear(o + 2),
                    ]));
                }
            }
        }
    }
    Ok(out)
}

/// Radiance's shared-exponent encoding of a linear RGB value (Greg Ward's `float2rgbe`).
fn rgbe(rgb: [f32; 3]) -> [u8; 4] {
    let v = rgb[0].max(rgb[1]).max(rgb[2]);
    if v.is_nan() || v < 1e-32 || v.is_infinite() {
        return [0; 4];
    }
    // v = m * 2^e with m in [0.5, 1).
    let e = v.log2().floor() as i32 + 1;
    let scale = 256.0 / 2f32.powi(e);
    let byte = |c: f32| (c * scale).clamp(0.0, 255.0) as u8;
    [
        byte(rgb[0]),
        byte(rgb[1]),
        byte(rgb[2]),
        (e + 128).clamp(0, 255) as u8,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_bonns_archives() {
        let name = bonn_file_name(
            8,
            Spherical::from_deg(0.0, 0.0),
            Spherical::from_deg(30.0, 30.0),
            ImageFormat::Jpeg { quality: 90 },
        );
        assert_eq!(
            name,
            "UBO2003/MANYFILES/tv030_pv030/00008 tl000 pl000 tv030 pv030.jpg"
        );
    }

    #[test]
    fn rgbe_keeps_the_mantissa_of_the_largest_channel() {
        assert_eq!(rgbe([1.0, 0.5, 0.0]), [128, 64, 0, 129]);
        assert_eq!(rgbe([0.0; 3]), [0; 4]);
        assert_eq!(rgbe([f32::NAN; 3]), [0; 4]);
    }
}
