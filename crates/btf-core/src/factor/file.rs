//! Factorised packages on disk, format version 2: a directory holding `material.json` and two
//! little-endian half-float files, written atomically like image packages.
//!
//! ```json
//! { "format_version": 2, "kind": "factorised", "name": "fabric",
//!   "light_layout": {"kind": "utia81"}, "view_layout": {"kind": "utia81"},
//!   "image_width": 128, "image_height": 128, "encoding": "srgb8",
//!   "rank": 16, "space": "srgb",
//!   "spatial": {"file": "spatial.f16", "sha256": "…", "bytes": 1572864},
//!   "angular": {"file": "angular.f16", "sha256": "…", "bytes": 209952} }
//! ```
//! `spatial.f16` holds `[k][row_from_top][column][rgb]`, `angular.f16` `[light][view][k]`;
//! `encoding` is that of the material it was made from.

use super::{FACTORISED_KIND, FactorSpace, FactorisedBtf};
use crate::error::{BtfError, Problem};
use crate::material::MaterialInfo;
use crate::package::{MANIFEST_FILE, verify_checksum};
use half::f16;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The format version of factorised packages.
pub const FACTORISED_FORMAT_VERSION: u32 = 2;
const SPATIAL_FILE: &str = "spatial.f16";
const ANGULAR_FILE: &str = "angular.f16";

/// A data file in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DataFile {
    /// Name inside the package (always the fixed name; anything else is refused).
    pub file: String,
    /// SHA-256, lowercase hex.
    pub sha256: String,
    /// Size.
    pub bytes: u64,
}

/// The content of a factorised package's `material.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FactorisedManifest {
    /// [`FACTORISED_FORMAT_VERSION`].
    pub format_version: u32,
    /// [`FACTORISED_KIND`].
    pub kind: String,
    /// Name, layouts, image size, source encoding.
    #[serde(flatten)]
    pub info: MaterialInfo,
    /// Terms.
    pub rank: u32,
    /// Factor space.
    pub space: FactorSpace,
    /// The spatial maps.
    pub spatial: DataFile,
    /// The angular coefficients.
    pub angular: DataFile,
}

#[cfg(feature = "checksums")]
fn to_bytes(values: &[f16]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

impl FactorisedBtf {
    /// Writes the material as a factorised package at `out` (atomically; an existing `out` is
    /// replaced only with `force`). Needs the `checksums` feature.
    #[cfg(feature = "checksums")]
    pub fn write(
        &self,
        out: impl AsRef<Path>,
        force: bool,
    ) -> Result<std::path::PathBuf, BtfError> {
        use crate::package::sha256_hex;
        let dir = crate::atomic::AtomicDir::create(out, force)?;
        let write = |name: &str, values: &[f16]| {
            let bytes = to_bytes(values);
            let path = dir.path().join(name);
            std::fs::write(&path, &bytes).map_err(|e| BtfError::io(&path, e))?;
            Ok::<_, BtfError>(DataFile {
                file: name.into(),
                sha256: sha256_hex(&bytes),
                bytes: bytes.len() as u64,
            })
        };
        let manifest = FactorisedManifest {
            format_version: FACTORISED_FORMAT_VERSION,
            kind: FACTORISED_KIND.into(),
            info: self.info.clone(),
            rank: self.rank,
            space: self.space,
            spatial: write(SPATIAL_FILE, &self.spatial)?,
            angular: write(ANGULAR_FILE, &self.angular)?,
        };
        let json = serde_json::to_string_pretty(&manifest).expect("manifest serialises");
        let path = dir.path().join(MANIFEST_FILE);
        std::fs::write(&path, json).map_err(|e| BtfError::io(&path, e))?;
        dir.commit()
    }

    /// Reads a factorised package, checking the manifest, file sizes, checksums and values.
    pub fn open(dir: impl AsRef<Path>) -> Result<FactorisedBtf, BtfError> {
        let dir = dir.as_ref();
        let manifest_path = dir.join(MANIFEST_FILE);
        let text =
            std::fs::read_to_string(&manifest_path).map_err(|e| BtfError::io(&manifest_path, e))?;
        let bad = |p| BtfError::bad(&manifest_path, p);
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad(Problem::Manifest(e.to_string())))?;
        if value.get("kind").and_then(serde_json::Value::as_str) != Some(FACTORISED_KIND) {
            return Err(bad(Problem::WrongPackageKind {
                found: "image".into(),
                hint: "open it with btf_core::package::Package::open".into(),
            }));
        }
        let version = value
            .get("format_version")
            .and_then(serde_json::Value::as_u64);
        if version != Some(FACTORISED_FORMAT_VERSION as u64) {
            return Err(bad(Problem::Version {
                found: version.unwrap_or(0).min(u32::MAX as u64) as u32,
                supported: FACTORISED_FORMAT_VERSION,
            }));
        }
        let m: FactorisedManifest =
            serde_json::from_str(&text).map_err(|e| bad(Problem::Manifest(e.to_string())))?;
        m.info.check_dimensions().map_err(bad)?;
        if !(1..=super::MAX_RANK).contains(&m.rank) {
            return Err(bad(Problem::Manifest(format!(
                "rank {} is outside 1..={}",
                m.rank,
                super::MAX_RANK
            ))));
        }
        let lights = crate::layout::Layout::new(m.info.light_layout.clone())
            .map_err(|e| bad(e.into()))?
            .len();
        let views = crate::layout::Layout::new(m.info.view_layout.clone())
            .map_err(|e| bad(e.into()))?
            .len();
        let pixels = m.info.image_width as u64 * m.info.image_height as u64;
        let spatial = read_values(dir, &m.spatial, SPATIAL_FILE, m.rank as u64 * pixels * 3)?;
        let angular = read_values(
            dir,
            &m.angular,
            ANGULAR_FILE,
            (lights * views) as u64 * m.rank as u64,
        )?;
        FactorisedBtf::new(m.info, m.rank, m.space, spatial, angular)
    }
}

/// Reads `expected` half floats from `entry`, whose name must be `name`.
fn read_values(
    dir: &Path,
    entry: &DataFile,
    name: &str,
    expected: u64,
) -> Result<Vec<f16>, BtfError> {
    if entry.file != name {
        return Err(BtfError::bad(
            dir.join(MANIFEST_FILE),
            Problem::Manifest(format!("data file '{}' should be '{name}'", entry.file)),
        ));
    }
    let path = dir.join(name);
    let len = std::fs::metadata(&path)
        .map_err(|e| BtfError::io(&path, e))?
        .len();
    if len != expected * 2 {
        return Err(BtfError::bad(
            &path,
            Problem::WrongLength {
                expected: expected * 2,
                found: len,
            },
        ));
    }
    let bytes = std::fs::read(&path).map_err(|e| BtfError::io(&path, e))?;
    verify_checksum(&path, &bytes, &entry.sha256)?;
    let values: Vec<f16> = bytes
        .chunks_exact(2)
        .map(|b| f16::from_le_bytes([b[0], b[1]]))
        .collect();
    if let Some(index) = values.iter().position(|v| !v.is_finite()) {
        return Err(BtfError::bad(&path, Problem::NonFiniteValue { index }));
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::LayoutSpec;
    use crate::material::Encoding;
    use crate::package::sha256_hex;

    fn tiny() -> FactorisedBtf {
        let info = MaterialInfo {
            name: "tiny".into(),
            light_layout: LayoutSpec::Utia81,
            view_layout: LayoutSpec::Utia81,
            image_width: 2,
            image_height: 3,
            encoding: Encoding::Srgb8,
        };
        let spatial = (0..2 * 2 * 3 * 3)
            .map(|i| f16::from_f32(i as f32 / 36.0))
            .collect();
        let angular = (0..81 * 81 * 2)
            .map(|i| f16::from_f32((i % 7) as f32 / 7.0))
            .collect();
        FactorisedBtf::new(info, 2, FactorSpace::Srgb, spatial, angular).unwrap()
    }

    #[test]
    fn round_trips_and_image_readers_refuse_it() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("f");
        let f = tiny();
        f.write(&out, false).unwrap();
        assert_eq!(FactorisedBtf::open(&out).unwrap(), f);
        let err = crate::package::Package::open(&out).unwrap_err();
        assert!(
            matches!(err.problem(), Some(Problem::WrongPackageKind { .. })),
            "{err}"
        );
        // Not written twice without force.
        assert!(f.write(&out, false).is_err());
    }

    #[test]
    fn damaged_files_are_named_errors() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("f");
        tiny().write(&out, false).unwrap();
        let angular = out.join(ANGULAR_FILE);
        let mut bytes = std::fs::read(&angular).unwrap();
        bytes.pop();
        std::fs::write(&angular, &bytes).unwrap();
        let err = FactorisedBtf::open(&out).unwrap_err();
        assert!(matches!(err.problem(), Some(Problem::WrongLength { .. })));
        assert!(err.to_string().contains("angular.f16"), "{err}");

        // A NaN with a matching checksum is still refused.
        bytes.push(0);
        bytes[0..2].copy_from_slice(&f16::NAN.to_le_bytes());
        std::fs::write(&angular, &bytes).unwrap();
        let manifest_path = out.join(MANIFEST_FILE);
        let mut m: FactorisedManifest =
            serde_json::from_str(&std::fs::read_to_string(&manifest_path).unwrap()).unwrap();
        m.angular.sha256 = sha256_hex(&bytes);
        std::fs::write(&manifest_path, serde_json::to_string(&m).unwrap()).unwrap();
        let err = FactorisedBtf::open(&out).unwrap_err();
        assert!(matches!(
            err.problem(),
            Some(Problem::NonFiniteValue { index: 0 })
        ));

        // A path in the manifest that is not the fixed name.
        m.angular.file = "../escape".into();
        std::fs::write(&manifest_path, serde_json::to_string(&m).unwrap()).unwrap();
        assert!(FactorisedBtf::open(&out).is_err());
        // And an image package is not a factorised one.
        std::fs::write(&manifest_path, r#"{"format_version": 1}"#).unwrap();
        let err = FactorisedBtf::open(&out).unwrap_err();
        assert!(matches!(
            err.problem(),
            Some(Problem::WrongPackageKind { .. })
        ));
    }
}
