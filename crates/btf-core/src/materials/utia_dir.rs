//! Reader for images named by their angles: UTIA's folders, one image per (light, view) pair
//! named `tl{θ_light}_pl{φ_light}_tv{θ_view}_pv{φ_view}.png|.exr`, and Bonn's UBO2003 / ATRIUM
//! archives, `tl{θ} pl{φ} tv{θ} pv{φ}.jpg|.hdr` (spaces, any prefix, e.g.
//! `UBO2003/MANYFILES/tv030_pv030/00008 tl000 pl000 tv030 pv030.jpg`), read straight from the
//! `.zip` as downloaded (random access: only the entries of the slices asked for are inflated)
//! or from a folder it was unpacked to (θ polar, φ azimuth, whole degrees; up to
//! [`MAX_FOLDER_DEPTH`] folders deep). The layouts are inferred from the angles present.
//!
//! Inference, per axis: the named directions are matched against UTIA 81, then Bonn UBO2014 151,
//! then a uniform grid (rows of equal size, polar values evenly spaced from 0; the polar range is
//! rounded to a whole degree when within 0.5° of one, since names are rounded), each within
//! [`UtiaReadOptions::tolerance_deg`]. Anything else becomes a measured list sorted by polar then
//! azimuth. Captures that shift the light where it meets the view list shifted angles; pass a
//! larger tolerance to snap them onto the layout.
//!
//! Whether a data set counts azimuth counter-clockwise (this project's convention) or clockwise
//! seen from above cannot be known from the files, so it is an explicit option
//! ([`AzimuthOrientation`]), never a guess.

use crate::codec::{decode_image, read_header};
use crate::direction::Spherical;
use crate::error::{BtfError, Problem};
use crate::layout::{Layout, LayoutSpec, UniformGrid};
use crate::material::{Encoding, LightSlice, MaterialInfo, SliceSource};
use std::collections::BTreeMap;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

/// How many folders deep a folder's images may be (Bonn's archives unpack to three).
pub const MAX_FOLDER_DEPTH: usize = 4;
/// The most bytes one image file may take (compressed or not, in a folder or an archive).
pub const MAX_IMAGE_FILE_BYTES: u64 = 1 << 30;
/// The largest ratio of an entry's declared to its compressed size accepted (deflate cannot
/// exceed about 1 032:1; a larger declared size is a lie, a zip bomb).
#[cfg(feature = "archives")]
const MAX_DEFLATE_RATIO: u64 = 1100;

/// Which way the files' azimuths turn, seen from above the surface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AzimuthOrientation {
    /// Counter-clockwise from the tangent, as this project counts: used as named.
    #[default]
    CounterClockwise,
    /// Clockwise: a named azimuth φ is read as 360° − φ.
    Clockwise,
}

/// Options of [`UtiaDir::open`].
#[derive(Clone, Debug)]
pub struct UtiaReadOptions {
    /// Azimuth orientation of the file names.
    pub orientation: AzimuthOrientation,
    /// Largest difference, per angle, between a named direction and a layout direction.
    pub tolerance_deg: f32,
}

impl Default for UtiaReadOptions {
    fn default() -> Self {
        UtiaReadOptions {
            orientation: AzimuthOrientation::CounterClockwise,
            tolerance_deg: 1.0,
        }
    }
}

/// A direction as named in a file: whole degrees, azimuth already oriented and wrapped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct NamedDir {
    polar_deg: u32,
    azimuth_deg: u32,
}

impl NamedDir {
    fn spherical(self) -> Spherical {
        Spherical::from_deg(self.polar_deg as f32, self.azimuth_deg as f32)
    }
}

/// Parses `tl015_pl060_tv000_pv000` or `tl015 pl060 tv000 pv000` (the last four `_`- or
/// space-separated parts of a file stem).
fn parse_name(stem: &str, orientation: AzimuthOrientation) -> Option<(NamedDir, NamedDir)> {
    let parts: Vec<&str> = stem.rsplitn(5, ['_', ' ']).collect();
    if parts.len() < 4 {
        return None;
    }
    let field = |part: &str, prefix: &str| -> Option<u32> {
        let digits = part.strip_prefix(prefix)?;
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        digits.parse().ok()
    };
    // rsplitn yields from the end: pv, tv, pl, tl.
    let (pv, tv, pl, tl) = (
        field(parts[0], "pv")?,
        field(parts[1], "tv")?,
        field(parts[2], "pl")?,
        field(parts[3], "tl")?,
    );
    if tl > 90 || tv > 90 {
        return None;
    }
    let orient = |az: u32| match orientation {
        AzimuthOrientation::CounterClockwise => az % 360,
        AzimuthOrientation::Clockwise => (360 - az % 360) % 360,
    };
    Some((
        NamedDir {
            polar_deg: tl,
            azimuth_deg: orient(pl),
        },
        NamedDir {
            polar_deg: tv,
            azimuth_deg: orient(pv),
        },
    ))
}

/// The UTIA-style name of a (light, view) pair, angles rounded to whole degrees.
pub fn utia_file_stem(light: Spherical, view: Spherical) -> String {
    let deg = |x: f32| (x.round() as i64).rem_euclid(360);
    let polar = |x: f32| x.round().clamp(0.0, 90.0) as i64;
    format!(
        "tl{:03}_pl{:03}_tv{:03}_pv{:03}",
        polar(light.polar_deg()),
        deg(light.azimuth_deg()),
        polar(view.polar_deg()),
        deg(view.azimuth_deg())
    )
}

/// Infers the layout of a set of named directions, and maps each to its storage index.
fn infer_layout(named: &[NamedDir], tolerance_deg: f32) -> (LayoutSpec, BTreeMap<NamedDir, u32>) {
    let matches = |spec: LayoutSpec| -> Option<(LayoutSpec, BTreeMap<NamedDir, u32>)> {
        let layout = Layout::new(spec.clone()).ok()?;
        if layout.len() != named.len() {
            return None;
        }
        let mut map = BTreeMap::new();
        let mut used = vec![false; layout.len()];
        for d in named {
            let i = layout.find(d.spherical(), tolerance_deg)?;
            if std::mem::replace(&mut used[i as usize], true) {
                return None;
            }
            map.insert(*d, i);
        }
        Some((spec, map))
    };
    let known = [LayoutSpec::Utia81, LayoutSpec::Ubo151];
    if let Some(found) = known.into_iter().find_map(matches) {
        return found;
    }
    if let Some(found) = uniform_candidate(named).and_then(matches) {
        return found;
    }
    let mut sorted = named.to_vec();
    sorted.sort();
    let map = sorted
        .iter()
        .enumerate()
        .map(|(i, d)| (*d, i as u32))
        .collect();
    let directions = sorted.iter().map(|d| d.spherical()).collect();
    (LayoutSpec::Measured { directions }, map)
}

/// A uniform grid that could have produced these names, if their shape allows one.
fn uniform_candidate(named: &[NamedDir]) -> Option<LayoutSpec> {
    let mut rows: BTreeMap<u32, usize> = BTreeMap::new();
    for d in named {
        *rows.entry(d.polar_deg).or_default() += 1;
    }
    let polar: Vec<u32> = rows.keys().copied().collect();
    let per_row = *rows.values().next()?;
    // One azimuth per row would put every direction on one great circle: not a grid.
    if polar.len() < 2 || per_row < 2 || polar[0] != 0 || rows.values().any(|&n| n != per_row) {
        return None;
    }
    let rows_n = polar.len() as u32;
    let step = *polar.last()? as f32 / (rows_n - 1) as f32;
    let mut max = step * rows_n as f32;
    if (max - max.round()).abs() <= 0.5 {
        max = max.round();
    }
    (max <= 90.0).then_some(LayoutSpec::Uniform(UniformGrid {
        azimuth_steps: per_row as u32,
        polar_steps: rows_n,
        max_polar_deg: max,
    }))
}

/// What a scan of a UTIA-style directory found.
#[derive(Clone, Debug)]
pub struct ScanReport {
    /// Images used.
    pub images: usize,
    /// Files (or archive entries) skipped because their names do not follow the pattern.
    pub ignored: Vec<PathBuf>,
}

/// How the images are named: UTIA's `tl…_pl…_tv…_pv….png|exr` or Bonn's
/// `tl… pl… tv… pv….jpg|hdr` (UBO2003, ATRIUM).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Naming {
    /// Underscores between the angles.
    Utia,
    /// Spaces between the angles (Bonn's UBO2003 and ATRIUM archives).
    Bonn,
}

/// Where the images are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// Files in a folder (and its sub-folders).
    Folder,
    /// Entries of a zip archive, read in place.
    Zip,
}

/// A seekable byte source an archive is read from (a file, or bytes in memory).
trait ArchiveBytes: Read + Seek + Send {}
impl<T: Read + Seek + Send> ArchiveBytes for T {}

#[cfg(feature = "archives")]
type Archive = zip::ZipArchive<Box<dyn ArchiveBytes>>;

/// The images' bytes: files under the root, or one zip archive's entries (one reader, behind a
/// lock: entries are read one at a time and decoded in parallel).
enum Store {
    Folder,
    #[cfg(feature = "archives")]
    Zip(std::sync::Mutex<Archive>),
}

impl std::fmt::Debug for Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Store::Folder => "Folder",
            #[cfg(feature = "archives")]
            Store::Zip(_) => "Zip",
        })
    }
}

/// One image: its name (a path under the root, or the entry's name) and, in an archive, its
/// entry's index.
#[derive(Clone, Debug)]
struct Entry {
    name: PathBuf,
    #[cfg_attr(not(feature = "archives"), allow(dead_code))]
    index: usize,
}

/// A UTIA-style directory, or a Bonn archive, opened for reading; images are read per light
/// slice on demand.
#[derive(Debug)]
pub struct UtiaDir {
    root: PathBuf,
    store: Store,
    naming: Naming,
    info: MaterialInfo,
    views: u32,
    /// `files[light * views + view]`.
    files: Vec<Entry>,
    report: ScanReport,
}

/// Lists files in `dir` and its sub-folders down to [`MAX_FOLDER_DEPTH`], as paths relative to
/// `dir`, sorted.
fn list_folder(dir: &Path) -> Result<Vec<Entry>, BtfError> {
    fn walk(root: &Path, rel: &Path, depth: usize, out: &mut Vec<Entry>) -> Result<(), BtfError> {
        let d = root.join(rel);
        for entry in std::fs::read_dir(&d).map_err(|e| BtfError::io(&d, e))? {
            let path = entry.map_err(|e| BtfError::io(&d, e))?.path();
            let Some(name) = path.file_name() else {
                continue;
            };
            let rel = rel.join(name);
            if path.is_dir() {
                if depth < MAX_FOLDER_DEPTH {
                    walk(root, &rel, depth + 1, out)?;
                }
            } else if path.is_file() {
                out.push(Entry {
                    name: rel,
                    index: out.len(),
                });
            }
        }
        Ok(())
    }
    let mut files = Vec::new();
    walk(dir, Path::new(""), 1, &mut files)?;
    files.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(files)
}

/// Opens a zip archive and lists its file entries (folders skipped), refusing names that leave
/// the archive.
#[cfg(feature = "archives")]
fn open_zip(root: &Path, bytes: Box<dyn ArchiveBytes>) -> Result<(Store, Vec<Entry>), BtfError> {
    let bad = |p| BtfError::bad(root, p);
    let archive =
        zip::ZipArchive::new(bytes).map_err(|e| bad(Problem::CorruptArchive(e.to_string())))?;
    let mut entries = Vec::new();
    for (index, name) in archive.file_names().enumerate() {
        if name.ends_with('/') {
            continue;
        }
        let path = PathBuf::from(name);
        let escapes = name.starts_with(['/', '\\'])
            || name.contains('\\')
            || path.components().any(|c| {
                !matches!(
                    c,
                    std::path::Component::Normal(_) | std::path::Component::CurDir
                )
            });
        if escapes {
            return Err(bad(Problem::EntryEscapes(name.to_string())));
        }
        entries.push(Entry { name: path, index });
    }
    // file_names() follows the central directory; the index is the entry's position in it.
    entries.sort_by(|a, b| a.name.cmp(&b.name));
    Ok((Store::Zip(std::sync::Mutex::new(archive)), entries))
}

#[cfg(not(feature = "archives"))]
fn open_zip(root: &Path, _bytes: Box<dyn ArchiveBytes>) -> Result<(Store, Vec<Entry>), BtfError> {
    Err(BtfError::bad(
        root,
        Problem::NotBuiltIn {
            what: "zip archives",
            feature: "archives",
        },
    ))
}

impl Store {
    /// The first `limit` bytes of `entry` (all of it without a limit), with the entry named
    /// under `root` in errors.
    fn read(&self, root: &Path, entry: &Entry, limit: Option<u64>) -> Result<Vec<u8>, BtfError> {
        let path = root.join(&entry.name);
        let cap = limit.unwrap_or(MAX_IMAGE_FILE_BYTES);
        let mut bytes = Vec::new();
        match self {
            Store::Folder => {
                let file = std::fs::File::open(&path).map_err(|e| BtfError::io(&path, e))?;
                let len = file.metadata().map_err(|e| BtfError::io(&path, e))?.len();
                if limit.is_none() && len > MAX_IMAGE_FILE_BYTES {
                    return Err(BtfError::bad(
                        &path,
                        Problem::EntryTooLarge {
                            declared: len,
                            compressed: len,
                            max: MAX_IMAGE_FILE_BYTES,
                        },
                    ));
                }
                file.take(cap)
                    .read_to_end(&mut bytes)
                    .map_err(|e| BtfError::io(&path, e))?;
            }
            #[cfg(feature = "archives")]
            Store::Zip(archive) => {
                let corrupt = |e: &dyn std::fmt::Display| {
                    BtfError::bad(&path, Problem::CorruptArchive(e.to_string()))
                };
                // A panic elsewhere while holding the lock leaves the reader usable: every
                // read seeks to its entry first.
                let mut archive = archive.lock().unwrap_or_else(|p| p.into_inner());
                let file = archive.by_index(entry.index).map_err(|e| corrupt(&e))?;
                let (declared, compressed) = (file.size(), file.compressed_size());
                if declared > MAX_IMAGE_FILE_BYTES
                    || declared > compressed.saturating_mul(MAX_DEFLATE_RATIO) + 1024
                {
                    return Err(BtfError::bad(
                        &path,
                        Problem::EntryTooLarge {
                            declared,
                            compressed,
                            max: MAX_IMAGE_FILE_BYTES,
                        },
                    ));
                }
                let want = declared.min(cap);
                bytes.reserve(want as usize);
                // One byte more than declared: an entry that inflates past its size is caught
                // without reading it all.
                file.take(want + u64::from(limit.is_none()))
                    .read_to_end(&mut bytes)
                    .map_err(|e| corrupt(&e))?;
                if bytes.len() as u64 != want {
                    return Err(corrupt(&format!(
                        "entry inflates to {} bytes or more, its header says {declared}",
                        bytes.len()
                    )));
                }
            }
        }
        Ok(bytes)
    }

    /// Size and encoding of `entry`'s image from its first 4 KiB (a PNG's header is 33 bytes,
    /// a JPEG's or an OpenEXR header usually well under 4 KiB; a longer one is read whole).
    fn header(&self, root: &Path, entry: &Entry) -> Result<(u32, u32, Encoding), BtfError> {
        let path = root.join(&entry.name);
        let head = self.read(root, entry, Some(4096))?;
        read_header(&path, &head).or_else(|e| {
            if head.len() < 4096 {
                return Err(e);
            }
            read_header(&path, &self.read(root, entry, None)?)
        })
    }
}

impl UtiaDir {
    /// Opens `root`: a zip archive (a file named `.zip`) or a folder (even one named `.zip`,
    /// as an archive unpacked beside itself may be). Parses the names, infers the layouts, and
    /// checks that every (light, view) pair is present exactly once and that all images share
    /// one size and encoding (headers only).
    ///
    /// # Errors
    ///
    /// [`BtfError::Io`] when `root` or a folder in it cannot be listed or an image cannot be
    /// read; [`BtfError::BadInput`] naming an archive that is not one
    /// ([`Problem::CorruptArchive`]) or has an entry named outside it
    /// ([`Problem::EntryEscapes`]), an image whose header [`read_header`] rejects, or an entry
    /// that cannot be read ([`Problem::CorruptArchive`], [`Problem::EntryTooLarge`]); and
    /// [`BtfError::BadInput`] naming `root`: [`Problem::NoImages`], [`Problem::DuplicateAngles`],
    /// [`Problem::MissingAngles`], [`Problem::MixedImageSizes`], [`Problem::MixedEncodings`], or
    /// [`Problem::AbsurdDimensions`] for an image size out of range.
    pub fn open(root: impl AsRef<Path>, options: &UtiaReadOptions) -> Result<UtiaDir, BtfError> {
        let root = root.as_ref().to_path_buf();
        if is_zip(&root) && root.is_file() {
            let file = std::fs::File::open(&root).map_err(|e| BtfError::io(&root, e))?;
            let (store, entries) = open_zip(&root, Box::new(std::io::BufReader::new(file)))?;
            return UtiaDir::scan(root, store, entries, options);
        }
        let entries = list_folder(&root)?;
        UtiaDir::scan(root, Store::Folder, entries, options)
    }

    /// Opens a zip archive held in memory (a browser's download); `name` names it in errors.
    ///
    /// # Errors
    ///
    /// As [`UtiaDir::open`] for an archive.
    pub fn open_zip_bytes(
        name: impl AsRef<Path>,
        bytes: Vec<u8>,
        options: &UtiaReadOptions,
    ) -> Result<UtiaDir, BtfError> {
        let root = name.as_ref().to_path_buf();
        let (store, entries) = open_zip(&root, Box::new(std::io::Cursor::new(bytes)))?;
        UtiaDir::scan(root, store, entries, options)
    }

    /// What [`UtiaDir::open`] does once the entries are listed.
    fn scan(
        root: PathBuf,
        store: Store,
        entries: Vec<Entry>,
        options: &UtiaReadOptions,
    ) -> Result<UtiaDir, BtfError> {
        let bad = |p| BtfError::bad(&root, p);
        let mut by_angles: BTreeMap<(NamedDir, NamedDir), Entry> = BTreeMap::new();
        let mut ignored = Vec::new();
        let mut spaced = false;
        for entry in entries {
            let path = &entry.name;
            let ext = path
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            let stem = path.file_stem().and_then(|s| s.to_str());
            let parsed = match (ext.as_deref(), stem) {
                (Some("png" | "exr" | "jpg" | "jpeg" | "hdr"), Some(stem)) => {
                    // Bonn's names separate the angles by spaces (a prefix may hold either).
                    let spaced = stem
                        .rsplit_once(['_', ' '])
                        .is_some_and(|(head, _)| stem.as_bytes()[head.len()] == b' ');
                    parse_name(stem, options.orientation).map(|key| (key, spaced))
                }
                _ => None,
            };
            let Some((key, has_space)) = parsed else {
                ignored.push(entry.name);
                continue;
            };
            spaced |= has_space;
            if let Some(first) = by_angles.get(&key) {
                return Err(bad(Problem::DuplicateAngles {
                    first: first.name.display().to_string(),
                    second: path.display().to_string(),
                }));
            }
            by_angles.insert(key, entry);
        }
        if by_angles.is_empty() {
            return Err(bad(Problem::NoImages));
        }
        let distinct = |pick: fn(&(NamedDir, NamedDir)) -> NamedDir| {
            let mut v: Vec<NamedDir> = by_angles.keys().map(pick).collect();
            v.sort();
            v.dedup();
            v
        };
        let (light_spec, light_map) = infer_layout(&distinct(|k| k.0), options.tolerance_deg);
        let (view_spec, view_map) = infer_layout(&distinct(|k| k.1), options.tolerance_deg);
        let (lights, views) = (light_map.len(), view_map.len());
        let mut files: Vec<Option<Entry>> = vec![None; lights * views];
        for ((l, v), entry) in by_angles {
            files[light_map[&l] as usize * views + view_map[&v] as usize] = Some(entry);
        }
        let missing: Vec<String> = light_map
            .keys()
            .flat_map(|l| view_map.keys().map(move |v| (l, v)))
            .filter(|(l, v)| {
                files[light_map[*l] as usize * views + view_map[*v] as usize].is_none()
            })
            .map(|(l, v)| utia_file_stem(l.spherical(), v.spherical()))
            .collect();
        if !missing.is_empty() {
            return Err(bad(Problem::MissingAngles {
                count: missing.len(),
                examples: missing
                    .iter()
                    .take(3)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
            }));
        }
        let files: Vec<Entry> = files.into_iter().flatten().collect();
        // Headers only (4 KiB an image), in parallel (an archive's are read in turn); then one
        // pass for consistency.
        let headers: Vec<(u32, u32, Encoding)> =
            crate::parallel::try_map(&files, |e| store.header(&root, e))?;
        let (p0, h0) = (&files[0].name, headers[0]);
        for (entry, header) in files.iter().zip(&headers) {
            if (h0.0, h0.1) != (header.0, header.1) {
                return Err(bad(Problem::MixedImageSizes {
                    first: p0.display().to_string(),
                    first_size: format!("{}x{}", h0.0, h0.1),
                    other: entry.name.display().to_string(),
                    other_size: format!("{}x{}", header.0, header.1),
                }));
            }
            if h0.2 != header.2 {
                return Err(bad(Problem::MixedEncodings {
                    first: p0.display().to_string(),
                    first_encoding: h0.2.to_string(),
                    other: entry.name.display().to_string(),
                    other_encoding: header.2.to_string(),
                }));
            }
        }
        let (width, height, encoding) = h0;
        // An archive is named without its `.zip`.
        let name = match store {
            Store::Folder => root.file_name(),
            #[cfg(feature = "archives")]
            Store::Zip(_) => root.file_stem(),
        };
        let name = name.map_or_else(|| "material".into(), |n| n.to_string_lossy().into_owned());
        let info = MaterialInfo {
            name,
            light_layout: light_spec,
            view_layout: view_spec,
            image_width: width,
            image_height: height,
            encoding,
        };
        info.check_dimensions().map_err(bad)?;
        Ok(UtiaDir {
            report: ScanReport {
                images: files.len(),
                ignored,
            },
            root,
            store,
            naming: if spaced { Naming::Bonn } else { Naming::Utia },
            info,
            views: views as u32,
            files,
        })
    }

    /// The folder or archive.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// What the scan found.
    pub fn report(&self) -> &ScanReport {
        &self.report
    }

    /// How the images are named.
    pub fn naming(&self) -> Naming {
        self.naming
    }

    /// Where the images are.
    pub fn container(&self) -> Container {
        match self.store {
            Store::Folder => Container::Folder,
            #[cfg(feature = "archives")]
            Store::Zip(_) => Container::Zip,
        }
    }

    /// What it is, in words (UTIA folder, Bonn archive, ...).
    pub fn kind(&self) -> &'static str {
        match (self.naming, self.container()) {
            (Naming::Utia, Container::Folder) => "folder of UTIA-style images",
            (Naming::Utia, Container::Zip) => "zip archive of UTIA-style images",
            (Naming::Bonn, Container::Folder) => "folder of Bonn UBO2003/ATRIUM images",
            (Naming::Bonn, Container::Zip) => "Bonn UBO2003/ATRIUM zip archive",
        }
    }

    /// The image files' format, by the first one's extension: PNG, OpenEXR, JPEG or Radiance HDR
    /// (one encoding throughout was checked when it opened).
    pub fn image_format(&self) -> &'static str {
        let ext = self.files[0].name.extension().and_then(|e| e.to_str());
        match ext.map(str::to_ascii_lowercase).as_deref() {
            Some("png") => "PNG",
            Some("exr") => "OpenEXR",
            Some("jpg" | "jpeg") => "JPEG",
            _ => "Radiance HDR",
        }
    }

    /// Where (light, view)'s image is: its path under [`UtiaDir::root`], or its entry's name
    /// in the archive.
    ///
    /// # Panics
    /// When `light` or `view` is outside the directory's layouts.
    pub fn image_path(&self, light: u32, view: u32) -> &Path {
        &self.files[(light * self.views + view) as usize].name
    }
}

/// Whether `path` names a zip archive (by its extension).
pub fn is_zip(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("zip"))
}

impl SliceSource for UtiaDir {
    fn info(&self) -> &MaterialInfo {
        &self.info
    }

    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError> {
        let lights = self.files.len() as u32 / self.views;
        if light >= lights {
            return Err(BtfError::LightOutOfRange {
                light,
                count: lights as usize,
            });
        }
        let (w, h, encoding) = (
            self.info.image_width,
            self.info.image_height,
            self.info.encoding,
        );
        let start = (light * self.views) as usize;
        let entries = &self.files[start..start + self.views as usize];
        // Read in turn (an archive has one reader), decode in parallel.
        let bytes: Vec<Vec<u8>> = entries
            .iter()
            .map(|e| self.store.read(&self.root, e, None))
            .collect::<Result<_, _>>()?;
        let pairs: Vec<(&Entry, Vec<u8>)> = entries.iter().zip(bytes).collect();
        let images = crate::parallel::try_map(&pairs, |(entry, bytes)| {
            decode_image(&self.root.join(&entry.name), bytes, Some((w, h, encoding)))
        })?;
        let mut slice = LightSlice::zeroed(encoding, self.views, w, h);
        for (view, image) in images.iter().enumerate() {
            slice.set_view_image(view as u32, image)?;
        }
        Ok(slice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_orient() {
        let (l, v) = parse_name(
            "tl015_pl060_tv030_pv090",
            AzimuthOrientation::CounterClockwise,
        )
        .unwrap();
        assert_eq!(
            (l.polar_deg, l.azimuth_deg, v.polar_deg, v.azimuth_deg),
            (15, 60, 30, 90)
        );
        let (l, _) = parse_name(
            "fabric_tl015_pl060_tv030_pv090",
            AzimuthOrientation::Clockwise,
        )
        .unwrap();
        assert_eq!(l.azimuth_deg, 300);
        assert!(parse_name("tl015_pl060_tv030", AzimuthOrientation::default()).is_none());
        assert!(parse_name("tl095_pl060_tv030_pv000", AzimuthOrientation::default()).is_none());
        assert!(parse_name("tlabc_pl060_tv030_pv000", AzimuthOrientation::default()).is_none());
        assert_eq!(
            utia_file_stem(
                Spherical::from_deg(15.0, 60.0),
                Spherical::from_deg(0.0, 0.0)
            ),
            "tl015_pl060_tv000_pv000"
        );
    }

    fn named(spec: &LayoutSpec) -> Vec<NamedDir> {
        let layout = Layout::new(spec.clone()).unwrap();
        let mut v: Vec<NamedDir> = layout
            .directions()
            .iter()
            .map(|d| {
                let stem = utia_file_stem(*d, *d);
                parse_name(&stem, AzimuthOrientation::default()).unwrap().0
            })
            .collect();
        v.sort();
        v.dedup();
        v
    }

    #[test]
    fn layouts_are_inferred_from_rounded_names() {
        for spec in [
            LayoutSpec::Utia81,
            LayoutSpec::Ubo151,
            LayoutSpec::Uniform(UniformGrid::THESIS_GRASS),
            LayoutSpec::Uniform(UniformGrid {
                azimuth_steps: 12,
                polar_steps: 6,
                max_polar_deg: 90.0,
            }),
        ] {
            let (found, map) = infer_layout(&named(&spec), 1.0);
            assert_eq!(found, spec);
            assert_eq!(map.len(), Layout::new(spec).unwrap().len());
        }
        let odd = vec![
            NamedDir {
                polar_deg: 10,
                azimuth_deg: 0,
            },
            NamedDir {
                polar_deg: 0,
                azimuth_deg: 0,
            },
        ];
        let (found, map) = infer_layout(&odd, 1.0);
        assert!(matches!(found, LayoutSpec::Measured { ref directions } if directions.len() == 2));
        assert_eq!(map[&odd[1]], 0);
    }
}
