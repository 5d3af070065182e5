//! A disk cache in front of any slice source: each slice is read (or synthesised) once, then
//! served from an atlas file in a cache directory; block-compressed layers are encoded once and
//! kept there too. Used for the built-in synthetic materials,
//! which are generated on demand, one light slice at a time. Files are written to a temporary
//! name and renamed ([`crate::atomic::write_file`]), so an interrupted run never leaves a
//! half-written slice, and two writers of one entry (the loader thread and another process) leave
//! one whole file.

use crate::codec::{decode_image, encode_image, file_extension};
use crate::error::BtfError;
use crate::layout::Layout;
use crate::material::{LightSlice, MaterialInfo, SliceSource};
use crate::package::{atlas_to_slice, slice_to_atlas};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A [`SliceSource`] that keeps what `inner` produces in `dir`.
pub struct DiskCache {
    inner: Arc<dyn SliceSource + Send + Sync>,
    dir: PathBuf,
    views: u32,
    grid: crate::grid::AtlasGrid,
}

impl DiskCache {
    /// Caches `inner` in `dir` (created when needed). `dir` must be specific to the material,
    /// its layouts, size and encoding, and the generator's version: nothing here checks.
    ///
    /// # Errors
    ///
    /// [`BtfError::Layout`] when `inner`'s view layout cannot be built ([`Layout::shared`]).
    pub fn new(
        inner: Arc<dyn SliceSource + Send + Sync>,
        dir: impl AsRef<Path>,
    ) -> Result<DiskCache, BtfError> {
        let layout = Layout::shared(&inner.info().view_layout)?;
        Ok(DiskCache {
            views: layout.len() as u32,
            grid: layout.atlas_grid(),
            inner,
            dir: dir.as_ref().to_path_buf(),
        })
    }

    /// Where light `light` is cached.
    pub fn slice_path(&self, light: u32) -> PathBuf {
        self.dir.join(format!(
            "light_{light:03}.{}",
            file_extension(self.inner.info().encoding)
        ))
    }

    /// Whether light `light` is cached.
    pub fn contains(&self, light: u32) -> bool {
        self.slice_path(light).is_file()
    }
}

impl SliceSource for DiskCache {
    fn info(&self) -> &MaterialInfo {
        self.inner.info()
    }

    /// The inner source's stored layer; else, with the `bc-encode` feature, the layer encoded
    /// once (at the format's [`crate::bc::BlockFormat::upload_effort`]) and kept beside the
    /// slices as `light_NNN.bc1` (a wrong-sized entry is encoded again).
    fn encoded_layer(
        &self,
        light: u32,
        atlas: &crate::atlas::SliceAtlas,
        format: crate::bc::BlockFormat,
    ) -> Option<Result<Vec<Vec<u8>>, BtfError>> {
        if let Some(stored) = self.inner.encoded_layer(light, atlas, format) {
            return Some(stored);
        }
        #[cfg(feature = "bc-encode")]
        return Some((|| {
            let path = self.dir.join(format!("light_{light:03}.{format}"));
            if let Ok(bytes) = std::fs::read(&path)
                && let Some(layer) = crate::bc::split_layer(atlas, format, &bytes)
            {
                return Ok(layer);
            }
            let slice = self.load_slice(light)?;
            let layer = crate::bc::encode_layer(atlas, &slice, format, format.upload_effort())?;
            crate::atomic::write_file(&path, |out| {
                layer.iter().try_for_each(|level| out.write_all(level))
            })?;
            Ok(layer)
        })());
        #[cfg(not(feature = "bc-encode"))]
        None
    }

    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError> {
        let path = self.slice_path(light);
        let info = self.inner.info();
        let (w, h) = (info.image_width, info.image_height);
        if let Ok(bytes) = std::fs::read(&path) {
            let expected = (self.grid.columns * w, self.grid.rows * h, info.encoding);
            // A damaged cache entry is regenerated, not fatal.
            if let Ok(atlas) = decode_image(&path, &bytes, Some(expected)) {
                return Ok(atlas_to_slice(&atlas, self.grid, self.views, w, h));
            }
        }
        let slice = self.inner.load_slice(light)?;
        std::fs::create_dir_all(&self.dir).map_err(|e| BtfError::io(&self.dir, e))?;
        let bytes = encode_image(&path, &slice_to_atlas(&slice, self.grid))?;
        crate::atomic::write_file(&path, |out| out.write_all(&bytes))?;
        Ok(slice)
    }
}

#[cfg(test)]
#[cfg(feature = "synth")]
mod tests {
    use super::*;
    use crate::synth::{MaterialKind, SynthSource};
    use crate::{Encoding, LayoutSpec};

    #[test]
    fn slices_are_generated_once_and_served_from_disk() {
        let tmp = tempfile::tempdir().unwrap();
        let inner = Arc::new(
            SynthSource::new(
                MaterialKind::Test,
                1,
                LayoutSpec::Utia81,
                LayoutSpec::Utia81,
                8,
                Encoding::Srgb8,
            )
            .unwrap(),
        );
        let cache = DiskCache::new(inner.clone(), tmp.path().join("test")).unwrap();
        assert!(!cache.contains(4));
        let first = cache.load_slice(4).unwrap();
        assert!(cache.contains(4));
        assert_eq!(cache.load_slice(4).unwrap(), first);
        assert_eq!(first, inner.load_slice(4).unwrap());
        // A damaged entry is regenerated.
        std::fs::write(cache.slice_path(4), b"junk").unwrap();
        assert_eq!(cache.load_slice(4).unwrap(), first);
        let names: Vec<_> = std::fs::read_dir(tmp.path().join("test"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }
}
