//! Material packages on disk: a directory holding `material.json` and one atlas image per light
//! slice (PNG for 8-bit sRGB, OpenEXR for linear half/float). Read selectively (only the slices
//! asked for are opened), written atomically (into a hidden sibling directory that is renamed into
//! place when complete, and removed if the writer is dropped unfinished).
//!
//! `material.json`, format version 1:
//! ```json
//! { "format_version": 1, "name": "fabric",
//!   "light_layout": {"kind": "utia81"}, "view_layout": {"kind": "utia81"},
//!   "image_width": 128, "image_height": 128, "encoding": "srgb8",
//!   "atlas": {"columns": 9, "rows": 9, "cell_order": "bottom_left_row_major"},
//!   "slices": [{"light": 0, "file": "light_000.png", "sha256": "…", "bytes": 123456}],
//!   "value_range": {"min": 0.0, "max": 0.93} }
//! ```
//! `slices` may list a subset of the lights (a capture of only the lights a scene needs).
//!
//! Format version 2 is the block-compressed variant: `"block_format": "bc1" | "bc7" | "bc6h"`,
//! and each slice file (`light_000.bc1`) is the GPU's layer of that light as
//! `bc::encode_layer` (the `bc-encode` feature) makes it on [`SliceAtlas::block_aligned`] (its levels in order),
//! which a renderer uploads as it is ([`SliceSource::encoded_layer`]). Its slices read as the GPU
//! reads them (the blocks decoded). Version 1 readers refuse it, as they should.
//!
//! A package's files may also be bytes in memory ([`Package::from_files`]: a browser, which has
//! no file system, downloads them), checked exactly as files are.

use crate::atlas::{AtlasGrid, SliceAtlas};
#[cfg(feature = "checksums")]
use crate::atomic::AtomicDir;
use crate::bc::BlockFormat;
use crate::codec::{RgbImage, decode_image};
#[cfg(feature = "checksums")]
use crate::codec::{encode_image, file_extension};
use crate::error::{BtfError, Problem};
use crate::layout::Layout;
use crate::material::{Btf, LightSlice, MaterialInfo, SliceData, SliceSource};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
#[cfg(feature = "checksums")]
use std::sync::Mutex;

/// The `kind` a factorised package's `material.json` declares (an image package declares
/// none).
pub const FACTORISED_KIND: &str = "factorised";
/// The format version of packages of images (read and written).
pub const FORMAT_VERSION: u32 = 1;
/// The format version of block-compressed packages (read and written).
pub const BLOCK_FORMAT_VERSION: u32 = 2;
/// The description file inside a package directory.
pub const MANIFEST_FILE: &str = "material.json";
/// The most cells per atlas side accepted.
const MAX_ATLAS_CELLS_PER_SIDE: u32 = 1024;

/// How atlas cells are ordered; only the thesis's order exists.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellOrder {
    /// Storage order from the bottom-left cell, left to right, then rows upward.
    #[default]
    BottomLeftRowMajor,
}

/// The atlas description in `material.json`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AtlasSpec {
    /// Cells per row.
    pub columns: u32,
    /// Rows of cells.
    pub rows: u32,
    /// Cell order.
    #[serde(default)]
    pub cell_order: CellOrder,
}

/// One slice file in `material.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SliceEntry {
    /// Light index (storage order of the light layout).
    pub light: u32,
    /// File name, relative to the package directory.
    pub file: String,
    /// SHA-256 of the file, lowercase hex.
    pub sha256: String,
    /// File size.
    pub bytes: u64,
}

/// Range of the linear values stored.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValueRange {
    /// Smallest channel value.
    pub min: f32,
    /// Largest channel value.
    pub max: f32,
}

/// The content of `material.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// Name, layouts, image size, encoding.
    #[serde(flatten)]
    pub info: MaterialInfo,
    /// Atlas grid of every slice file.
    pub atlas: AtlasSpec,
    /// The slices present, ascending by light.
    pub slices: Vec<SliceEntry>,
    /// Value range over all slices written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value_range: Option<ValueRange>,
    /// The slice files are the GPU's layers in this block format (format version 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub block_format: Option<BlockFormat>,
}

impl Manifest {
    /// The format version a manifest with these contents has.
    pub fn version_for(block_format: Option<BlockFormat>) -> u32 {
        match block_format {
            Some(_) => BLOCK_FORMAT_VERSION,
            None => FORMAT_VERSION,
        }
    }
}

/// The largest `material.json` read (a measured layout of 100 000 directions takes about 5 MB).
pub const MAX_MANIFEST_BYTES: u64 = 64 << 20;

/// The text of the manifest at `path`, refusing one larger than [`MAX_MANIFEST_BYTES`] before
/// reading it.
pub(crate) fn read_manifest(path: &Path) -> Result<String, BtfError> {
    let len = std::fs::metadata(path)
        .map_err(|e| BtfError::io(path, e))?
        .len();
    check_manifest_size(path, len)?;
    std::fs::read_to_string(path).map_err(|e| BtfError::io(path, e))
}

/// The text of the manifest among a package's `files` in memory (taken out of them), refused as
/// [`read_manifest`] refuses one on disk; `dir` names the package in errors.
pub(crate) fn take_manifest(
    dir: &Path,
    files: &mut HashMap<String, Vec<u8>>,
) -> Result<String, BtfError> {
    let path = dir.join(MANIFEST_FILE);
    let bytes = files
        .remove(MANIFEST_FILE)
        .ok_or_else(|| BtfError::io(&path, std::io::ErrorKind::NotFound.into()))?;
    check_manifest_size(&path, bytes.len() as u64)?;
    String::from_utf8(bytes)
        .map_err(|_| BtfError::bad(&path, Problem::Manifest("not UTF-8 text".into())))
}

/// The data files a package's manifest lists (every `"file"` it names, at any depth: an image
/// package's slices, a factorised package's factors; an array's in its order), for a reader that
/// must fetch them before opening it ([`Package::from_files`], [`FactorisedBtf::from_files`]).
/// Text that is not JSON lists none; opening the package then says what is wrong with it.
///
/// [`FactorisedBtf::from_files`]: crate::factor::FactorisedBtf::from_files
pub fn listed_files(manifest: &str) -> Vec<String> {
    fn collect(value: &serde_json::Value, out: &mut Vec<String>) {
        match value {
            serde_json::Value::Object(fields) => {
                for (key, field) in fields {
                    match (key.as_str(), field) {
                        ("file", serde_json::Value::String(name)) => out.push(name.clone()),
                        _ => collect(field, out),
                    }
                }
            }
            serde_json::Value::Array(items) => items.iter().for_each(|item| collect(item, out)),
            _ => {}
        }
    }
    let mut out = Vec::new();
    if let Ok(value) = serde_json::from_str::<serde_json::Value>(manifest) {
        collect(&value, &mut out);
    }
    out
}

fn check_manifest_size(path: &Path, len: u64) -> Result<(), BtfError> {
    if len > MAX_MANIFEST_BYTES {
        return Err(BtfError::bad(
            path,
            Problem::Manifest(format!(
                "{len} bytes, more than the {MAX_MANIFEST_BYTES} accepted"
            )),
        ));
    }
    Ok(())
}

/// The SHA-256 of `bytes`, as lowercase hex (the manifests' `sha256`).
#[cfg(feature = "checksums")]
pub(crate) fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Checks `bytes`, read from `path`, against the manifest's `expected` SHA-256 (with the
/// `checksums` feature; without it there is nothing to check against and this accepts).
pub(crate) fn verify_checksum(path: &Path, bytes: &[u8], expected: &str) -> Result<(), BtfError> {
    #[cfg(feature = "checksums")]
    {
        let actual = sha256_hex(bytes);
        if actual != expected {
            return Err(BtfError::bad(
                path,
                Problem::Checksum {
                    expected: expected.to_string(),
                    actual,
                },
            ));
        }
    }
    #[cfg(not(feature = "checksums"))]
    let _ = (path, bytes, expected);
    Ok(())
}

/// The rows to copy between a slice (`[view][row][column]`) and its atlas image:
/// `(offset in slice, offset in atlas, length)`, in channel values.
fn cell_rows(
    grid: AtlasGrid,
    views: u32,
    w: u32,
    h: u32,
) -> impl Iterator<Item = (usize, usize, usize)> {
    let (wu, hu) = (w as usize, h as usize);
    let atlas_width = grid.columns as usize * wu;
    (0..views)
        .filter_map(move |v| grid.cell(v).map(|c| (v, c)))
        .flat_map(move |(view, cell)| {
            let (x0, y0) = grid.cell_origin_in_file(cell, w, h);
            (0..hu).map(move |row| {
                let s = (view as usize * hu + row) * wu * 3;
                let a = ((y0 as usize + row) * atlas_width + x0 as usize) * 3;
                (s, a, wu * 3)
            })
        })
}

macro_rules! copy_rows {
    ($src:expr, $dst:expr, $rows:expr, $to_atlas:expr) => {
        for (s, a, n) in $rows {
            if $to_atlas {
                $dst[a..a + n].copy_from_slice(&$src[s..s + n]);
            } else {
                $dst[s..s + n].copy_from_slice(&$src[a..a + n]);
            }
        }
    };
}

/// Copies rows from `src` to `dst` (slice to atlas when `to_atlas`, else atlas to slice).
fn transfer(
    src: &SliceData,
    dst: &mut SliceData,
    grid: AtlasGrid,
    views: u32,
    (w, h): (u32, u32),
    to_atlas: bool,
) {
    let rows = cell_rows(grid, views, w, h);
    match (src, dst) {
        (SliceData::Srgb8(s), SliceData::Srgb8(d)) => copy_rows!(s, d, rows, to_atlas),
        (SliceData::LinearF16(s), SliceData::LinearF16(d)) => copy_rows!(s, d, rows, to_atlas),
        (SliceData::LinearF32(s), SliceData::LinearF32(d)) => copy_rows!(s, d, rows, to_atlas),
        _ => unreachable!("slice and atlas share one encoding"),
    }
}

/// Lays a slice's view images out as an atlas image (empty cells black).
pub fn slice_to_atlas(slice: &LightSlice, grid: AtlasGrid) -> RgbImage {
    let (w, h) = (slice.width(), slice.height());
    let (aw, ah) = (grid.columns * w, grid.rows * h);
    let mut atlas = SliceData::zeroed(slice.data().encoding(), aw as usize * ah as usize * 3);
    transfer(slice.data(), &mut atlas, grid, slice.views(), (w, h), true);
    RgbImage {
        width: aw,
        height: ah,
        data: atlas,
    }
}

/// Cuts an atlas image into a slice of `views` images of `w x h`.
pub fn atlas_to_slice(atlas: &RgbImage, grid: AtlasGrid, views: u32, w: u32, h: u32) -> LightSlice {
    let mut slice = LightSlice::zeroed(atlas.data.encoding(), views, w, h);
    transfer(&atlas.data, slice.data_mut(), grid, views, (w, h), false);
    slice
}

/// A file name that stays inside the package: relative, only normal components.
fn is_contained(file: &str) -> bool {
    let path = Path::new(file);
    !file.is_empty() && path.components().all(|c| matches!(c, Component::Normal(_)))
}

/// A package opened for reading; slices are read on demand.
#[derive(Debug)]
pub struct Package {
    dir: PathBuf,
    /// The files' bytes by name, when they are in memory rather than in `dir`.
    files: Option<HashMap<String, Vec<u8>>>,
    manifest: Manifest,
    grid: AtlasGrid,
    views: u32,
    /// The layers' atlas, for a block-compressed package.
    layer_atlas: Option<SliceAtlas>,
}

impl Package {
    /// Reads and checks `material.json` (layouts, sizes, atlas, slice list); no image is read.
    ///
    /// # Errors
    ///
    /// [`BtfError::Io`] when `material.json` cannot be read. [`BtfError::BadInput`] naming it:
    /// [`Problem::WrongPackageKind`] for a factorised package, [`Problem::Version`] for an
    /// unsupported `format_version`, [`Problem::Manifest`] when it is too large, not valid JSON
    /// of a manifest, or has a block format this build cannot read or the images cannot take;
    /// [`Problem::AbsurdDimensions`], [`Problem::Layout`] or [`Problem::BadAtlas`] for a bad
    /// image size, layout or atlas; and [`Problem::LightOutOfRange`],
    /// [`Problem::DuplicateSlice`] or [`Problem::PathEscapes`] for a bad slice entry.
    pub fn open(dir: impl AsRef<Path>) -> Result<Package, BtfError> {
        let dir = dir.as_ref().to_path_buf();
        let text = read_manifest(&dir.join(MANIFEST_FILE))?;
        Package::parse(dir, None, &text)
    }

    /// A package whose files are bytes in memory, by their names in the package (`material.json`
    /// and the slice files it lists; a browser's download), named `dir` in errors. Checked as
    /// [`Package::open`] checks a directory; a listed file that is missing fails when read.
    ///
    /// # Errors
    ///
    /// [`BtfError::Io`] (not found) when `files` holds no `material.json`;
    /// [`BtfError::BadInput`] with [`Problem::Manifest`] when it is not UTF-8 text; otherwise
    /// the manifest errors of [`Package::open`].
    pub fn from_files(
        dir: &Path,
        mut files: HashMap<String, Vec<u8>>,
    ) -> Result<Package, BtfError> {
        let text = take_manifest(dir, &mut files)?;
        Package::parse(dir.to_path_buf(), Some(files), &text)
    }

    fn parse(
        dir: PathBuf,
        files: Option<HashMap<String, Vec<u8>>>,
        text: &str,
    ) -> Result<Package, BtfError> {
        let manifest_path = dir.join(MANIFEST_FILE);
        let bad = |p| BtfError::bad(&manifest_path, p);
        // Check the kind and version before the rest, so a factorised or newer package says
        // so instead of giving a field error.
        let value = serde_json::from_str::<serde_json::Value>(text)
            .map_err(|e| bad(Problem::Manifest(e.to_string())))?;
        if value.get("kind").and_then(serde_json::Value::as_str) == Some(FACTORISED_KIND) {
            return Err(bad(Problem::WrongPackageKind {
                found: "factorised".into(),
                hint: "it holds factors, not images".into(),
            }));
        }
        let version = value
            .get("format_version")
            .and_then(serde_json::Value::as_u64);
        match version {
            Some(v) if v == FORMAT_VERSION as u64 || v == BLOCK_FORMAT_VERSION as u64 => {}
            Some(v) => {
                return Err(bad(Problem::Version {
                    found: v.min(u32::MAX as u64) as u32,
                    supported: BLOCK_FORMAT_VERSION,
                }));
            }
            None => return Err(bad(Problem::Manifest("missing format_version".into()))),
        }
        let manifest: Manifest =
            serde_json::from_str(text).map_err(|e| bad(Problem::Manifest(e.to_string())))?;
        if manifest.format_version != Manifest::version_for(manifest.block_format) {
            return Err(bad(Problem::Manifest(match manifest.block_format {
                Some(f) => format!(
                    "format version {} has no block_format (a {f} package is version {})",
                    manifest.format_version, BLOCK_FORMAT_VERSION
                ),
                None => format!(
                    "format version {} needs a block_format",
                    manifest.format_version
                ),
            })));
        }
        manifest.info.check_dimensions().map_err(bad)?;
        let light_layout =
            Layout::shared(&manifest.info.light_layout).map_err(|e| bad(Problem::Layout(e)))?;
        let view_layout =
            Layout::shared(&manifest.info.view_layout).map_err(|e| bad(Problem::Layout(e)))?;
        let AtlasSpec { columns, rows, .. } = manifest.atlas;
        let grid = AtlasGrid::new(columns, rows);
        let atlas_ok = columns <= MAX_ATLAS_CELLS_PER_SIDE
            && rows <= MAX_ATLAS_CELLS_PER_SIDE
            && grid.capacity() as usize >= view_layout.len()
            && columns * manifest.info.image_width <= crate::codec::MAX_FILE_SIDE
            && rows * manifest.info.image_height <= crate::codec::MAX_FILE_SIDE;
        if !atlas_ok {
            return Err(bad(Problem::BadAtlas {
                columns,
                rows,
                views: view_layout.len(),
            }));
        }
        let views = view_layout.len() as u32;
        let (width, height) = (manifest.info.image_width, manifest.info.image_height);
        let layer_atlas = match manifest.block_format {
            None => None,
            Some(f) if !cfg!(feature = "bc") => {
                return Err(bad(Problem::Manifest(format!(
                    "{f} slices need btf-core's `bc` feature to be read"
                ))));
            }
            Some(f) if !f.holds(manifest.info.encoding) => {
                return Err(bad(Problem::Manifest(format!(
                    "{f} cannot hold {} slices",
                    manifest.info.encoding
                ))));
            }
            Some(f) => Some(
                SliceAtlas::block_aligned(views, width, height).ok_or_else(|| {
                    bad(Problem::Manifest(format!(
                        "{f} slices of {width}x{height} images: sides must be multiples of 4"
                    )))
                })?,
            ),
        };
        let mut seen = vec![false; light_layout.len()];
        for entry in &manifest.slices {
            let Some(slot) = seen.get_mut(entry.light as usize) else {
                return Err(bad(Problem::LightOutOfRange {
                    light: entry.light,
                    count: light_layout.len(),
                }));
            };
            if std::mem::replace(slot, true) {
                return Err(bad(Problem::DuplicateSlice(entry.light)));
            }
            if !is_contained(&entry.file) {
                return Err(bad(Problem::PathEscapes(entry.file.clone())));
            }
        }
        Ok(Package {
            dir,
            files,
            views,
            manifest,
            grid,
            layer_atlas,
        })
    }

    /// The package directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The parsed `material.json`.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The atlas grid of the slice files.
    pub fn atlas_grid(&self) -> AtlasGrid {
        self.grid
    }

    /// Light indices that have a slice file, ascending.
    pub fn available_lights(&self) -> Vec<u32> {
        let mut lights: Vec<u32> = self.manifest.slices.iter().map(|s| s.light).collect();
        lights.sort_unstable();
        lights
    }

    /// Total size of the slice files according to `material.json`.
    pub fn bytes_on_disk(&self) -> u64 {
        self.manifest.slices.iter().map(|s| s.bytes).sum()
    }

    /// The raw bytes (checksum-verified with the `checksums` feature) of light `light`'s atlas file, and its path.
    ///
    /// # Errors
    ///
    /// [`BtfError::BadInput`] naming the manifest with [`Problem::MissingSlice`] when it lists
    /// no file for `light`, or with [`Problem::PathEscapes`] when the file resolves (through a
    /// link) outside the package; [`BtfError::Io`] when the file is missing or cannot be read;
    /// [`BtfError::BadInput`] with [`Problem::Checksum`] (with the `checksums` feature) when
    /// its SHA-256 is not the manifest's.
    pub fn read_slice_file(&self, light: u32) -> Result<(PathBuf, Vec<u8>), BtfError> {
        let manifest_path = self.dir.join(MANIFEST_FILE);
        let entry = self
            .manifest
            .slices
            .iter()
            .find(|s| s.light == light)
            .ok_or_else(|| BtfError::bad(&manifest_path, Problem::MissingSlice(light)))?;
        let path = self.dir.join(&entry.file);
        if let Some(files) = &self.files {
            let bytes = files
                .get(&entry.file)
                .ok_or_else(|| BtfError::io(&path, std::io::ErrorKind::NotFound.into()))?;
            verify_checksum(&path, bytes, &entry.sha256)?;
            return Ok((path, bytes.clone()));
        }
        // A symbolic link may still lead outside the package.
        let real = path.canonicalize().map_err(|e| BtfError::io(&path, e))?;
        let root = self
            .dir
            .canonicalize()
            .map_err(|e| BtfError::io(&self.dir, e))?;
        if !real.starts_with(&root) {
            return Err(BtfError::bad(
                &manifest_path,
                Problem::PathEscapes(entry.file.clone()),
            ));
        }
        let bytes = std::fs::read(&path).map_err(|e| BtfError::io(&path, e))?;
        verify_checksum(&path, &bytes, &entry.sha256)?;
        Ok((path, bytes))
    }

    /// The stored layer of `light` (a block-compressed package), split into its levels.
    fn read_layer(
        &self,
        light: u32,
        atlas: &SliceAtlas,
        format: BlockFormat,
    ) -> Result<Vec<Vec<u8>>, BtfError> {
        let (path, bytes) = self.read_slice_file(light)?;
        crate::bc::split_layer(atlas, format, &bytes).ok_or_else(|| {
            BtfError::bad(
                &path,
                Problem::BlockLayerSize {
                    format: format.to_string(),
                    expected: crate::bc::layer_bytes(atlas, format),
                    found: bytes.len() as u64,
                },
            )
        })
    }

    /// The block format of the slice files (a version 2 package), if any.
    pub fn block_format(&self) -> Option<BlockFormat> {
        self.manifest.block_format
    }

    /// Loads the given slices into a new [`Btf`].
    ///
    /// # Errors
    ///
    /// [`BtfError::LightOutOfRange`] for a light beyond the light layout; the errors of
    /// [`Package::read_slice_file`] for a light's file; and [`BtfError::BadInput`] naming the
    /// file when it does not decode to the package's atlas (the errors of
    /// [`decode_image`], or [`Problem::BlockLayerSize`] for a layer of the wrong length).
    pub fn load(&self, lights: &[u32]) -> Result<Btf, BtfError> {
        Btf::from_source(self, lights)
    }

    /// Reads every slice and reports every problem found (empty when the package is sound).
    pub fn validate(&self) -> Vec<BtfError> {
        self.available_lights()
            .into_iter()
            .filter_map(|l| self.load_slice(l).err())
            .collect()
    }
}

impl SliceSource for Package {
    fn info(&self) -> &MaterialInfo {
        &self.manifest.info
    }

    fn encoded_layer(
        &self,
        light: u32,
        atlas: &SliceAtlas,
        format: BlockFormat,
    ) -> Option<Result<Vec<Vec<u8>>, BtfError>> {
        let stored = self.manifest.block_format == Some(format) && self.layer_atlas == Some(*atlas);
        stored.then(|| self.read_layer(light, atlas, format))
    }

    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError> {
        let info = &self.manifest.info;
        #[cfg(feature = "bc")]
        if let (Some(atlas), Some(format)) = (self.layer_atlas, self.manifest.block_format) {
            let layer = self.read_layer(light, &atlas, format)?;
            return crate::bc::decode_images(&atlas, format, self.views, info.encoding, &layer[0]);
        }
        let (path, bytes) = self.read_slice_file(light)?;
        let expected = (
            self.grid.columns * info.image_width,
            self.grid.rows * info.image_height,
            info.encoding,
        );
        let atlas = decode_image(&path, &bytes, Some(expected))?;
        Ok(atlas_to_slice(
            &atlas,
            self.grid,
            self.views,
            info.image_width,
            info.image_height,
        ))
    }
}

/// Writes a package atomically ([`AtomicDir`]). Slices may be written from several threads.
/// Needs the `checksums` feature (the manifest records each file's SHA-256).
#[cfg(feature = "checksums")]
#[derive(Debug)]
pub struct PackageWriter {
    dir: AtomicDir,
    info: MaterialInfo,
    grid: AtlasGrid,
    views: u32,
    block_format: Option<BlockFormat>,
    state: Mutex<WriterState>,
}

#[cfg(feature = "checksums")]
#[derive(Debug, Default)]
struct WriterState {
    entries: Vec<SliceEntry>,
    range: Option<ValueRange>,
}

#[cfg(feature = "checksums")]
impl PackageWriter {
    /// Starts a package at `out`. Fails if `out` exists unless `force`.
    ///
    /// # Errors
    ///
    /// [`BtfError::BadInput`] naming the material when `info`'s layouts or image size are bad
    /// ([`Btf::new`]); then the errors of [`AtomicDir::create`]: [`Problem::OutputExists`]
    /// when `out` exists and `force` is not set, [`BtfError::Io`] when the temporary directory
    /// cannot be created.
    pub fn create(
        out: impl AsRef<Path>,
        info: MaterialInfo,
        force: bool,
    ) -> Result<PackageWriter, BtfError> {
        // Validate the description before creating anything.
        let btf = Btf::new(info.clone())?;
        let views = btf.view_layout().len() as u32;
        let grid = btf.view_layout().atlas_grid();
        Ok(PackageWriter {
            dir: AtomicDir::create(out, force)?,
            info,
            grid,
            views,
            block_format: None,
            state: Mutex::new(WriterState::default()),
        })
    }

    /// Starts a block-compressed package (format version 2) at `out`: its slice files are
    /// written by `PackageWriter::write_layer` (the `bc-encode` feature).
    ///
    /// # Errors
    ///
    /// [`BtfError::ShapeMismatch`] when `format` does not hold `info.encoding` or the image
    /// sides are not multiples of 4; otherwise the errors of [`PackageWriter::create`].
    pub fn create_block_compressed(
        out: impl AsRef<Path>,
        info: MaterialInfo,
        format: BlockFormat,
        force: bool,
    ) -> Result<PackageWriter, BtfError> {
        let (w, h) = (info.image_width, info.image_height);
        if !format.holds(info.encoding) || !w.is_multiple_of(4) || !h.is_multiple_of(4) {
            return Err(BtfError::ShapeMismatch {
                expected: format!("{format} slices (whole 4x4 blocks of the encoding it holds)"),
                found: format!("{w}x{h} {} images", info.encoding),
            });
        }
        let mut writer = PackageWriter::create(out, info, force)?;
        writer.block_format = Some(format);
        Ok(writer)
    }

    /// The atlas of the layers a block-compressed package stores.
    pub fn layer_atlas(&self) -> Option<SliceAtlas> {
        self.block_format?;
        SliceAtlas::block_aligned(self.views, self.info.image_width, self.info.image_height)
    }

    /// Encodes `slice` as the GPU's layer in the package's block format and writes it.
    ///
    /// # Errors
    ///
    /// [`BtfError::ShapeMismatch`] when the package is not block-compressed or `slice`'s
    /// views, image size or encoding are not the package's; otherwise the errors of
    /// [`PackageWriter::write_file`] ([`BtfError::Io`], [`BtfError::WrittenTwice`]).
    #[cfg(feature = "bc-encode")]
    pub fn write_layer(
        &self,
        light: u32,
        slice: &LightSlice,
        effort: crate::bc::Effort,
    ) -> Result<(), BtfError> {
        let (Some(format), Some(atlas)) = (self.block_format, self.layer_atlas()) else {
            return Err(BtfError::ShapeMismatch {
                expected: "a block-compressed package".into(),
                found: "a package of images".into(),
            });
        };
        self.check_shape(light, slice)?;
        let layer = crate::bc::encode_layer(&atlas, slice, format, effort)?;
        let (lo, hi) = slice.value_range();
        let file = format!("light_{light:03}.{format}");
        self.write_file(
            light,
            file,
            &layer.concat(),
            ValueRange { min: lo, max: hi },
        )
    }

    /// The atlas grid slice files are written with.
    pub fn atlas_grid(&self) -> AtlasGrid {
        self.grid
    }

    /// Encodes and writes the slice of `light` (a package of images).
    ///
    /// # Errors
    ///
    /// [`BtfError::ShapeMismatch`] when the package is block-compressed or `slice`'s views,
    /// image size or encoding are not the package's; [`BtfError::BadInput`] when the atlas
    /// image cannot be encoded ([`encode_image`]); otherwise the errors of
    /// [`PackageWriter::write_file`] ([`BtfError::Io`], [`BtfError::WrittenTwice`]).
    pub fn write_slice(&self, light: u32, slice: &LightSlice) -> Result<(), BtfError> {
        if let Some(format) = self.block_format {
            return Err(BtfError::ShapeMismatch {
                expected: "a package of images".into(),
                found: format!("a {format} package (written by write_layer)"),
            });
        }
        self.check_shape(light, slice)?;
        let file = format!("light_{light:03}.{}", file_extension(self.info.encoding));
        let path = self.dir.path().join(&file);
        let bytes = encode_image(&path, &slice_to_atlas(slice, self.grid))?;
        let (lo, hi) = slice.value_range();
        self.write_file(light, file, &bytes, ValueRange { min: lo, max: hi })
    }

    /// Checks that `slice` has the package's views, size and encoding.
    fn check_shape(&self, light: u32, slice: &LightSlice) -> Result<(), BtfError> {
        let shape_ok = slice.views() == self.views
            && slice.width() == self.info.image_width
            && slice.height() == self.info.image_height
            && slice.data().encoding() == self.info.encoding;
        if !shape_ok {
            return Err(BtfError::ShapeMismatch {
                expected: format!(
                    "the package's {} views of {}x{} {}",
                    self.views, self.info.image_width, self.info.image_height, self.info.encoding
                ),
                found: format!(
                    "light {light}'s slice of {} views of {}x{} {}",
                    slice.views(),
                    slice.width(),
                    slice.height(),
                    slice.data().encoding()
                ),
            });
        }
        Ok(())
    }

    /// Writes an already encoded atlas file for `light` (its bytes must decode to the package's
    /// atlas size and encoding, or be its layer in a block-compressed package; `range` is its
    /// value range).
    ///
    /// # Errors
    ///
    /// [`BtfError::Io`] when the file cannot be written; [`BtfError::WrittenTwice`] when
    /// `light` already has an entry (the file is written before this is checked).
    pub fn write_file(
        &self,
        light: u32,
        file: String,
        bytes: &[u8],
        range: ValueRange,
    ) -> Result<(), BtfError> {
        let path = self.dir.path().join(&file);
        std::fs::write(&path, bytes).map_err(|e| BtfError::io(&path, e))?;
        let entry = SliceEntry {
            light,
            file,
            sha256: sha256_hex(bytes),
            bytes: bytes.len() as u64,
        };
        let mut state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if state.entries.iter().any(|e| e.light == light) {
            return Err(BtfError::WrittenTwice { light });
        }
        state.entries.push(entry);
        state.range = Some(match state.range {
            None => range,
            Some(r) => ValueRange {
                min: r.min.min(range.min),
                max: r.max.max(range.max),
            },
        });
        Ok(())
    }

    /// Writes `material.json` and moves the package into place. Returns its path.
    ///
    /// # Errors
    ///
    /// [`BtfError::Io`] when `material.json` cannot be written; otherwise the errors of
    /// [`AtomicDir::commit`] ([`Problem::OutputExists`] when, without `force`, another writer
    /// has finished `out` meanwhile; [`BtfError::Io`] when a rename or removal fails).
    ///
    /// # Panics
    ///
    /// Never in practice: the `expect` is on serialising the manifest to JSON, which cannot
    /// fail for its plain fields (serde_json writes a non-finite number as `null`). A poisoned
    /// lock is recovered, not a panic.
    pub fn finish(self) -> Result<PathBuf, BtfError> {
        let state = self.state.into_inner().unwrap_or_else(|e| e.into_inner());
        let mut slices = state.entries;
        slices.sort_by_key(|e| e.light);
        let manifest = Manifest {
            format_version: Manifest::version_for(self.block_format),
            block_format: self.block_format,
            info: self.info,
            atlas: AtlasSpec {
                columns: self.grid.columns,
                rows: self.grid.rows,
                cell_order: CellOrder::BottomLeftRowMajor,
            },
            slices,
            value_range: state.range,
        };
        let manifest_path = self.dir.path().join(MANIFEST_FILE);
        let json = serde_json::to_string_pretty(&manifest)
            .map_err(|e| BtfError::bad(&manifest_path, Problem::Manifest(e.to_string())))?;
        std::fs::write(&manifest_path, json).map_err(|e| BtfError::io(&manifest_path, e))?;
        self.dir.commit()
    }
}

/// Writes the given lights of any source (a UTIA-style directory, the generator, another
/// package) as a package at `out`, several slices at a time (with the `parallel` feature) but
/// never more than a few in memory. `on_slice` is called after each slice is written (progress
/// reporting).
///
/// # Errors
///
/// The errors of [`PackageWriter::create`] for `source`'s info, any error
/// `source.load_slice` returns for one of `lights`, the errors of
/// [`PackageWriter::write_slice`] (a light listed twice is [`BtfError::WrittenTwice`]), and
/// those of [`PackageWriter::finish`].
#[cfg(feature = "checksums")]
pub fn write_from_source(
    source: &(dyn SliceSource + Sync),
    lights: &[u32],
    out: impl AsRef<Path>,
    force: bool,
    on_slice: &(dyn Fn() + Sync),
) -> Result<PathBuf, BtfError> {
    let writer = PackageWriter::create(out, source.info().clone(), force)?;
    crate::parallel::try_map(lights, |&light| {
        writer.write_slice(light, &source.load_slice(light)?)?;
        on_slice();
        Ok::<_, BtfError>(())
    })?;
    writer.finish()
}

/// Writes every resident slice of `btf` as a package at `out`.
///
/// # Errors
///
/// The errors of [`PackageWriter::create`] (e.g. [`Problem::OutputExists`] when `out` exists
/// and `force` is not set), of [`PackageWriter::write_slice`] and of
/// [`PackageWriter::finish`].
#[cfg(feature = "checksums")]
pub fn write_package(btf: &Btf, out: impl AsRef<Path>, force: bool) -> Result<PathBuf, BtfError> {
    let writer = PackageWriter::create(out, btf.info().clone(), force)?;
    // Every light `resident_lights` lists has a slice.
    for (light, slice) in btf
        .resident_lights()
        .into_iter()
        .filter_map(|l| btf.slice(l).map(|s| (l, s)))
    {
        writer.write_slice(light, slice)?;
    }
    writer.finish()
}
