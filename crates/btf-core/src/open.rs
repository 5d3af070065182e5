//! One way to open a material, whatever its kind: an image package, a factorised package, a
//! Bonn DFMF `.btf` file (kept as its own factors), a folder of UTIA-style images, or a Bonn
//! UBO2003 / ATRIUM zip archive (or a folder it was unpacked to). Every tool
//! opens materials through [`open_material`], so each accepts every kind.

use crate::dfmf;
use crate::error::{BtfError, Problem};
use crate::factor::FactorisedBtf;
use crate::material::{MaterialInfo, SliceSource};
use crate::package::{MANIFEST_FILE, Package};
use crate::utia_dir::{UtiaDir, UtiaReadOptions};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A material opened from disk.
#[derive(Debug)]
pub enum AnyMaterial {
    /// An image package: light slices read on demand.
    Package(Package),
    /// Images named by their angles, in a folder or a zip archive (UTIA's, Bonn's UBO2003 and
    /// ATRIUM): light slices read on demand.
    Images(UtiaDir),
    /// A factorised package, every light resident.
    Factorised(FactorisedBtf),
    /// A Bonn DFMF file, read as its own factors (every light resident).
    Dfmf(FactorisedBtf),
}

impl AnyMaterial {
    /// What kind of material it is, in words.
    pub fn kind(&self) -> &'static str {
        match self {
            AnyMaterial::Package(_) => "image package",
            AnyMaterial::Images(d) => d.kind(),
            AnyMaterial::Factorised(_) => "factorised package",
            AnyMaterial::Dfmf(_) => "Bonn DFMF file (its factors)",
        }
    }

    /// The factors, when the material is factorised.
    pub fn factorised(&self) -> Option<&FactorisedBtf> {
        match self {
            AnyMaterial::Factorised(f) | AnyMaterial::Dfmf(f) => Some(f),
            _ => None,
        }
    }

    /// The material as a source of decoded light slices.
    pub fn source(&self) -> &(dyn SliceSource + Send + Sync) {
        match self {
            AnyMaterial::Package(p) => p,
            AnyMaterial::Images(d) => d,
            AnyMaterial::Factorised(f) | AnyMaterial::Dfmf(f) => f,
        }
    }

    /// Name, layouts, image size, encoding.
    pub fn info(&self) -> &MaterialInfo {
        self.source().info()
    }

    /// The lights that have data (every light, except in a package written for a subset).
    pub fn available_lights(&self) -> Vec<u32> {
        let lights = match self {
            AnyMaterial::Package(p) => return p.available_lights(),
            AnyMaterial::Factorised(f) | AnyMaterial::Dfmf(f) => f.light_layout().len(),
            // The folder's layout was built (and checked) when it was opened.
            AnyMaterial::Images(d) => d.info().light_layout.direction_count().unwrap_or(0),
        };
        (0..lights as u32).collect()
    }
}

/// Opens a package whose files are bytes in memory, by their names in the package (a browser's
/// download; [`crate::package::listed_files`] names what to fetch): an image or a factorised
/// package, by its manifest's `kind`, checked as on disk. `dir` names it in errors.
///
/// # Errors
///
/// The errors of [`FactorisedBtf::from_files`] or [`Package::from_files`], each
/// [`BtfError::BadInput`] naming `dir` or a file in it: a missing or unreadable manifest, a
/// missing or corrupt file, or data that does not fit the manifest.
pub fn open_package_files(
    dir: &Path,
    files: HashMap<String, Vec<u8>>,
) -> Result<AnyMaterial, BtfError> {
    let factorised = files
        .get(MANIFEST_FILE)
        .and_then(|bytes| serde_json::from_slice::<serde_json::Value>(bytes).ok())
        .is_some_and(|manifest| {
            manifest.get("kind").and_then(serde_json::Value::as_str)
                == Some(crate::package::FACTORISED_KIND)
        });
    if factorised {
        FactorisedBtf::from_files(dir, files).map(AnyMaterial::Factorised)
    } else {
        Package::from_files(dir, files).map(AnyMaterial::Package)
    }
}

/// Opens `path` as whichever kind of material it is: a directory with `material.json` (an
/// image or a factorised package, by its `kind`), a `.btf` file (Bonn DFMF), a `.zip` archive
/// of images named by their angles (Bonn's UBO2003 / ATRIUM), or a directory of such images
/// (read with `utia` options). Errors name the path and what is wrong.
///
/// # Errors
///
/// [`BtfError::Io`] when `path` cannot be found or read; [`BtfError::BadInput`] with
/// [`Problem::NotAMaterial`] for a file that is neither a `.btf` nor a `.zip`; otherwise the errors of
/// [`dfmf::import`], [`Package::open`] (or [`FactorisedBtf::open`] for a factorised manifest),
/// or [`UtiaDir::open`] (archives and folders of images) for the kind `path` is.
pub fn open_material(
    path: impl AsRef<Path>,
    utia: &UtiaReadOptions,
) -> Result<AnyMaterial, BtfError> {
    let path = path.as_ref();
    let metadata = std::fs::metadata(path).map_err(|e| BtfError::io(path, e))?;
    if metadata.is_file() {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("btf"))
        {
            return dfmf::import(path).map(AnyMaterial::Dfmf);
        }
        if crate::utia_dir::is_zip(path) {
            return UtiaDir::open(path, utia).map(AnyMaterial::Images);
        }
        return Err(BtfError::bad(path, Problem::NotAMaterial));
    }
    let manifest: PathBuf = path.join(MANIFEST_FILE);
    if manifest.is_file() {
        return match Package::open(path) {
            Err(e) if matches!(e.problem(), Some(Problem::WrongPackageKind { .. })) => {
                FactorisedBtf::open(path).map(AnyMaterial::Factorised)
            }
            other => other.map(AnyMaterial::Package),
        };
    }
    UtiaDir::open(path, utia).map(AnyMaterial::Images)
}
