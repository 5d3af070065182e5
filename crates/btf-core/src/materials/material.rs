//! In-memory BTF materials: the light and view layouts, image size and channel encoding, and the
//! light slices that are resident. A light slice holds every view image for one light direction.
//!
//! Slices are loaded **selectively** from a [`SliceSource`] (a package, a UTIA-style image
//! directory, the generator): a caller asks for the light indices its scene needs and only those
//! are read. Texel data stays in its storage encoding (8-bit sRGB, f16 or f32) and is decoded to
//! linear RGB per fetch, as a GPU's texture unit does.

use crate::error::{BtfError, Problem};
use crate::layout::{Layout, LayoutSpec};
pub use crate::limits::MAX_IMAGE_SIZE;
pub use crate::texels::{Encoding, LightSlice, SliceData};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What a material is, without its texels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialInfo {
    /// A human-readable name.
    pub name: String,
    /// Layout of the light directions (one slice each).
    pub light_layout: LayoutSpec,
    /// Layout of the view directions (one image per slice each).
    pub view_layout: LayoutSpec,
    /// Width of every image, pixels.
    pub image_width: u32,
    /// Height of every image, pixels.
    pub image_height: u32,
    /// Texel encoding.
    pub encoding: Encoding,
}

impl MaterialInfo {
    /// Checks the image size against [`MAX_IMAGE_SIZE`].
    ///
    /// # Errors
    ///
    /// [`Problem::AbsurdDimensions`] when the width or the height is 0 or over
    /// [`MAX_IMAGE_SIZE`].
    pub fn check_dimensions(&self) -> Result<(), Problem> {
        let ok = |s: u32| (1..=MAX_IMAGE_SIZE).contains(&s);
        if ok(self.image_width) && ok(self.image_height) {
            Ok(())
        } else {
            Err(Problem::AbsurdDimensions {
                width: self.image_width,
                height: self.image_height,
            })
        }
    }
}

/// Something that can produce light slices on demand.
pub trait SliceSource {
    /// The material's description.
    fn info(&self) -> &MaterialInfo;
    /// Reads (or computes) the slice of light `light`.
    ///
    /// # Errors
    ///
    /// Whatever keeps the slice from being read or made: typically [`BtfError::Io`] or
    /// [`BtfError::BadInput`] for a file that cannot be read or is bad,
    /// [`BtfError::LightOutOfRange`] for a light beyond the layout, and
    /// [`BtfError::NotResident`] for a [`Btf`] that does not hold the slice.
    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError>;

    /// Light `light`'s GPU layer already block-compressed in `format` on `atlas` (the levels
    /// of `bc::encode_layer`), where this source stores it so (a block-compressed
    /// package); `None`, the default, when the slice is to be encoded.
    fn encoded_layer(
        &self,
        _light: u32,
        _atlas: &crate::atlas::SliceAtlas,
        _format: crate::bc::BlockFormat,
    ) -> Option<Result<Vec<Vec<u8>>, BtfError>> {
        None
    }
}

/// A material in memory is a source of its resident slices (a copy each; others are
/// [`BtfError::NotResident`]).
impl SliceSource for Btf {
    fn info(&self) -> &MaterialInfo {
        &self.info
    }

    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError> {
        self.slice(light)
            .cloned()
            .ok_or(BtfError::NotResident { light })
    }
}

/// A BTF in memory, with some (or all) of its light slices resident.
#[derive(Clone, Debug)]
pub struct Btf {
    info: MaterialInfo,
    light_layout: Arc<Layout>,
    view_layout: Arc<Layout>,
    slices: Vec<Option<LightSlice>>,
}

impl Btf {
    /// A material with no slices resident yet.
    ///
    /// # Errors
    ///
    /// [`BtfError::BadInput`] naming the material: [`Problem::Layout`] when its light or view
    /// layout cannot be built, [`Problem::AbsurdDimensions`] when its image size is out of range
    /// ([`MaterialInfo::check_dimensions`]).
    pub fn new(info: MaterialInfo) -> Result<Btf, BtfError> {
        let name = || std::path::PathBuf::from(&info.name);
        let light_layout = Layout::shared(&info.light_layout)
            .map_err(|e| BtfError::bad(name(), Problem::Layout(e)))?;
        let view_layout = Layout::shared(&info.view_layout)
            .map_err(|e| BtfError::bad(name(), Problem::Layout(e)))?;
        info.check_dimensions()
            .map_err(|p| BtfError::bad(name(), p))?;
        let slices = vec![None; light_layout.len()];
        Ok(Btf {
            info,
            light_layout,
            view_layout,
            slices,
        })
    }

    /// Loads the given light slices from `source` (and nothing else).
    ///
    /// # Errors
    ///
    /// The errors of [`Btf::new`] for `source`'s info, and of [`Btf::load_lights`] for
    /// `lights`.
    pub fn from_source(source: &dyn SliceSource, lights: &[u32]) -> Result<Btf, BtfError> {
        let mut btf = Btf::new(source.info().clone())?;
        btf.load_lights(source, lights)?;
        Ok(btf)
    }

    /// Loads the given slices that are not resident yet.
    ///
    /// # Errors
    ///
    /// [`BtfError::LightOutOfRange`] for a light beyond the light layout; any error
    /// `source.load_slice` returns; and [`BtfError::ShapeMismatch`] when a loaded slice does
    /// not fit the material ([`Btf::insert_slice`]). Slices loaded before the error stay.
    pub fn load_lights(
        &mut self,
        source: &dyn SliceSource,
        lights: &[u32],
    ) -> Result<(), BtfError> {
        for &light in lights {
            self.check_light(light)?;
            if self.slices[light as usize].is_none() {
                let slice = source.load_slice(light)?;
                self.insert_slice(light, slice)?;
            }
        }
        Ok(())
    }

    fn check_light(&self, light: u32) -> Result<(), BtfError> {
        if (light as usize) < self.slices.len() {
            Ok(())
        } else {
            Err(BtfError::LightOutOfRange {
                light,
                count: self.slices.len(),
            })
        }
    }

    /// Makes `slice` resident for `light`, checking its shape and encoding.
    ///
    /// # Errors
    ///
    /// [`BtfError::LightOutOfRange`] when `light` is beyond the light layout;
    /// [`BtfError::ShapeMismatch`] when `slice`'s view count, image size or encoding differ
    /// from the material's.
    pub fn insert_slice(&mut self, light: u32, slice: LightSlice) -> Result<(), BtfError> {
        self.check_light(light)?;
        let shape = (slice.views() as usize, slice.width(), slice.height());
        let expected = (
            self.view_layout.len(),
            self.info.image_width,
            self.info.image_height,
        );
        if shape != expected || slice.data().encoding() != self.info.encoding {
            let describe = |(views, w, h): (usize, u32, u32), encoding: Encoding| {
                format!("{views} views of {w}x{h} {encoding}")
            };
            return Err(BtfError::ShapeMismatch {
                expected: format!("the material's {}", describe(expected, self.info.encoding)),
                found: format!(
                    "light {light}'s slice of {}",
                    describe(shape, slice.data().encoding())
                ),
            });
        }
        self.slices[light as usize] = Some(slice);
        Ok(())
    }

    /// Drops a resident slice (no-op when absent).
    pub fn evict(&mut self, light: u32) {
        if let Some(s) = self.slices.get_mut(light as usize) {
            *s = None;
        }
    }

    /// The resident slice of `light`, if any.
    pub fn slice(&self, light: u32) -> Option<&LightSlice> {
        self.slices.get(light as usize).and_then(Option::as_ref)
    }

    /// Indices of the resident slices, ascending.
    pub fn resident_lights(&self) -> Vec<u32> {
        (0..self.slices.len() as u32)
            .filter(|&l| self.slices[l as usize].is_some())
            .collect()
    }

    /// The description.
    pub fn info(&self) -> &MaterialInfo {
        &self.info
    }

    /// The light layout.
    pub fn light_layout(&self) -> &Arc<Layout> {
        &self.light_layout
    }

    /// The view layout.
    pub fn view_layout(&self) -> &Arc<Layout> {
        &self.view_layout
    }

    /// Bytes of one resident slice.
    pub fn bytes_per_slice(&self) -> usize {
        self.view_layout.len()
            * self.info.image_width as usize
            * self.info.image_height as usize
            * 3
            * self.info.encoding.bytes_per_channel()
    }

    /// Bytes of the whole material with every slice resident.
    pub fn full_bytes(&self) -> usize {
        self.bytes_per_slice() * self.light_layout.len()
    }

    /// Bytes of the resident slices.
    pub fn resident_bytes(&self) -> usize {
        self.slices.iter().flatten().map(LightSlice::byte_len).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(encoding: Encoding) -> MaterialInfo {
        MaterialInfo {
            name: "t".into(),
            light_layout: LayoutSpec::Utia81,
            view_layout: LayoutSpec::Utia81,
            image_width: 4,
            image_height: 2,
            encoding,
        }
    }

    #[test]
    fn encodings_round_trip_and_saturate() {
        let mut s = LightSlice::zeroed(Encoding::LinearF16, 1, 1, 1);
        s.set_texel(0, 0, 0, [1e6, 1e-6, f32::NAN]);
        let t = s.texel(0, 0, 0);
        assert_eq!(t[0], 65504.0);
        assert!((t[1] - 1e-6).abs() < 1e-7);
        assert_eq!(t[2], 0.0);
        let mut s = LightSlice::zeroed(Encoding::Srgb8, 1, 1, 1);
        s.set_texel(0, 0, 0, [0.2158605, 2.0, -1.0]);
        assert_eq!(s.data(), &SliceData::Srgb8(vec![128, 255, 0]));
    }

    #[test]
    fn residency_accounting() {
        let mut btf = Btf::new(info(Encoding::Srgb8)).unwrap();
        assert_eq!(btf.bytes_per_slice(), 81 * 4 * 2 * 3);
        assert_eq!(btf.full_bytes(), 81 * btf.bytes_per_slice());
        assert_eq!(btf.resident_bytes(), 0);
        btf.insert_slice(5, LightSlice::zeroed(Encoding::Srgb8, 81, 4, 2))
            .unwrap();
        assert_eq!(btf.resident_lights(), vec![5]);
        assert_eq!(btf.resident_bytes(), btf.bytes_per_slice());
        // Wrong shape, wrong encoding and out-of-range lights are refused.
        assert!(
            btf.insert_slice(6, LightSlice::zeroed(Encoding::Srgb8, 80, 4, 2))
                .is_err()
        );
        assert!(
            btf.insert_slice(6, LightSlice::zeroed(Encoding::LinearF32, 81, 4, 2))
                .is_err()
        );
        assert!(
            btf.insert_slice(81, LightSlice::zeroed(Encoding::Srgb8, 81, 4, 2))
                .is_err()
        );
        btf.evict(5);
        assert!(btf.resident_lights().is_empty());
    }

    #[test]
    fn absurd_dimensions_are_refused() {
        let mut i = info(Encoding::Srgb8);
        i.image_width = 0;
        assert!(matches!(
            Btf::new(i.clone()).unwrap_err().problem(),
            Some(Problem::AbsurdDimensions { .. })
        ));
        i.image_width = 1 << 20;
        assert!(Btf::new(i).is_err());
    }
}
