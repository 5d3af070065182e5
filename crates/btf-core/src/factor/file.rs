//! Factorised packages on disk: a directory holding `material.json` and little-endian
//! half-float files (bytes and floats for quantised terms), written atomically like image
//! packages, and read from a directory or from its files' bytes in memory (a browser's
//! download). Format version 2 holds shared terms
//! (btf-core's factorisation), version 3 per-channel terms (a Bonn DFMF file's own factors):
//!
//! ```json
//! { "format_version": 2, "kind": "factorised", "name": "fabric",
//!   "light_layout": {"kind": "utia81"}, "view_layout": {"kind": "utia81"},
//!   "image_width": 128, "image_height": 128, "encoding": "srgb8",
//!   "rank": 16, "space": "srgb",
//!   "spatial": {"file": "spatial.f16", "sha256": "…", "bytes": 1572864},
//!   "angular": {"file": "angular.f16", "sha256": "…", "bytes": 209952} }
//!
//! { "format_version": 3, "kind": "factorised", "name": "carpet", …,
//!   "color_model": "log_yuv",
//!   "channels": [{"rank": 32, "spatial": {"file": "spatial_0.f16", …},
//!                 "angular": {"file": "angular_0.f16", …}}, …] }
//! ```
//! Version 2's `spatial.f16` holds `[k][row_from_top][column][rgb]`; version 3's `spatial_C.f16`
//! `[row_from_top][column][k]`; every `angular*.f16` `[light][view][k]`; `encoding` is that of
//! the material it was made from. Version 4 is version 2 with clustered terms (local PCA):
//! `"clusters": {"count": 32, "map": {"file": "clusters.u8", …}}` gives each texel's cluster, a
//! byte `[row_from_top][column]`, and `angular.f16` holds `[cluster][light][view][k]`.
//! Version 5 holds quantised terms ([`super::quantised`]):
//!
//! ```json
//! { "format_version": 5, "kind": "factorised", …,
//!   "quantised": { "rank": 8, "space": "srgb", "basis": "ycc", "map_format": "bc5",
//!     "cluster_ranks": [8, 8, 4, …],
//!     "maps": {"file": "maps.bc5", …}, "coefficients": {"file": "coefficients.i8", …},
//!     "scales": {"file": "scales.f32", …}, "clusters": {"file": "clusters.u8", …} } }
//! ```
//! `maps.u8` (or `maps.bc5`) is [`QuantisedParts::map_bytes`], `coefficients.i8` each cluster's
//! `[light][view][k]` bytes in turn, `scales.f32` little-endian floats: the maps' `(offset,
//! scale)` `[axis][term]`, then each cluster's coefficient scales; `clusters` is absent for one
//! cluster.

use super::quantised::{MAX_QUANTISED_RANK, MapFormat, QuantisedParts, QuantisedTerms};
use super::{
    ChannelTerms, ColorBasis, ColorModel, FACTORISED_KIND, FactorSpace, FactorisedBtf, Terms,
};
use crate::error::{BtfError, Problem};
use crate::material::MaterialInfo;
use crate::package::{MANIFEST_FILE, verify_checksum};
use half::f16;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// The format version of factorised packages with shared terms.
pub const FACTORISED_FORMAT_VERSION: u32 = 2;
/// The format version of factorised packages with per-channel terms.
pub const PER_CHANNEL_FORMAT_VERSION: u32 = 3;
/// The format version of factorised packages with clustered shared terms.
pub const CLUSTERED_FORMAT_VERSION: u32 = 4;
/// The format version of factorised packages with quantised terms.
pub const QUANTISED_FORMAT_VERSION: u32 = 5;
const COEFFICIENT_FILE: &str = "coefficients.i8";
const SCALE_FILE: &str = "scales.f32";

/// The name of the maps' file in `format`.
fn map_file(format: MapFormat) -> &'static str {
    match format {
        MapFormat::Unorm8 => "maps.u8",
        MapFormat::Bc5 => "maps.bc5",
    }
}
const SPATIAL_FILE: &str = "spatial.f16";
const CLUSTER_FILE: &str = "clusters.u8";
const ANGULAR_FILE: &str = "angular.f16";

fn channel_file(kind: &str, c: usize) -> String {
    format!("{kind}_{c}.f16")
}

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

/// One channel of a version 3 manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelManifest {
    /// Terms of the channel.
    pub rank: u32,
    /// Its spatial maps.
    pub spatial: DataFile,
    /// Its angular coefficients.
    pub angular: DataFile,
}

/// The clusters of a version 4 manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClusterManifest {
    /// Clusters.
    pub count: u32,
    /// Each texel's cluster, a byte.
    pub map: DataFile,
}

/// The terms of a version 5 manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuantisedManifest {
    /// Terms of the largest cluster basis.
    pub rank: u32,
    /// Factor space.
    pub space: FactorSpace,
    /// The colour axes of the maps.
    pub basis: ColorBasis,
    /// How the maps are stored.
    pub map_format: MapFormat,
    /// Each cluster's terms.
    pub cluster_ranks: Vec<u32>,
    /// The spatial maps.
    pub maps: DataFile,
    /// The coefficients.
    pub coefficients: DataFile,
    /// The maps' ranges and the coefficients' scales.
    pub scales: DataFile,
    /// Each texel's cluster (absent for one cluster).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clusters: Option<DataFile>,
}

/// The terms part of a manifest (which fields are present tells the form).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TermsManifest {
    /// Version 2.
    Shared {
        /// Terms.
        rank: u32,
        /// Factor space.
        space: FactorSpace,
        /// The spatial maps.
        spatial: DataFile,
        /// The angular coefficients.
        angular: DataFile,
        /// Version 4: the clusters of texels.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        clusters: Option<ClusterManifest>,
    },
    /// Version 3.
    PerChannel {
        /// How the channels encode colour.
        color_model: ColorModel,
        /// The three channels.
        channels: Vec<ChannelManifest>,
    },
    /// Version 5.
    Quantised {
        /// The quantised terms.
        quantised: QuantisedManifest,
    },
}

/// The content of a factorised package's `material.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FactorisedManifest {
    /// [`FACTORISED_FORMAT_VERSION`], [`PER_CHANNEL_FORMAT_VERSION`],
    /// [`CLUSTERED_FORMAT_VERSION`] or [`QUANTISED_FORMAT_VERSION`].
    pub format_version: u32,
    /// [`FACTORISED_KIND`].
    pub kind: String,
    /// Name, layouts, image size, source encoding.
    #[serde(flatten)]
    pub info: MaterialInfo,
    /// The terms' form and files.
    #[serde(flatten)]
    pub terms: TermsManifest,
}

impl FactorisedBtf {
    /// Writes the material as a factorised package at `out` (atomically; an existing `out` is
    /// replaced only with `force`), streaming each file (memory: the factors and a buffer).
    /// Needs the `checksums` feature.
    ///
    /// # Errors
    ///
    /// When `out` exists and `force` is false, or when a file cannot be written or moved into
    /// place (`BtfError::Io`); nothing is left at `out` then.
    #[cfg(feature = "checksums")]
    pub fn write(
        &self,
        out: impl AsRef<Path>,
        force: bool,
    ) -> Result<std::path::PathBuf, BtfError> {
        use sha2::Digest;
        use std::io::Write;
        let dir = crate::atomic::AtomicDir::create(out, force)?;
        let write_bytes = |name: &str, blocks: &mut dyn Iterator<Item = Vec<u8>>| {
            let path = dir.path().join(name);
            let io = |e| BtfError::io(&path, e);
            let mut file = std::io::BufWriter::new(std::fs::File::create(&path).map_err(io)?);
            let mut hash = sha2::Sha256::new();
            let mut bytes = 0u64;
            for block in blocks {
                hash.update(&block);
                file.write_all(&block).map_err(io)?;
                bytes += block.len() as u64;
            }
            file.into_inner()
                .map_err(|e| io(e.into_error()))?
                .sync_all()
                .map_err(io)?;
            Ok::<_, BtfError>(DataFile {
                file: name.into(),
                sha256: hash.finalize().iter().map(|b| format!("{b:02x}")).collect(),
                bytes,
            })
        };
        let write = |name: &str, values: &[f16]| {
            write_bytes(
                name,
                &mut values
                    .chunks(1 << 15)
                    .map(|block| block.iter().flat_map(|v| v.to_le_bytes()).collect()),
            )
        };
        let (format_version, terms) = match &self.terms {
            Terms::Quantised(q) => {
                let scales: Vec<u8> = q
                    .map_ranges()
                    .iter()
                    .flatten()
                    .chain(q.coefficient_scales())
                    .flat_map(|x| x.to_le_bytes())
                    .collect();
                let bytes =
                    |b: &[u8]| -> Vec<Vec<u8>> { b.chunks(1 << 16).map(<[u8]>::to_vec).collect() };
                let coefficients: Vec<u8> = q.coefficients().iter().map(|&c| c as u8).collect();
                (
                    QUANTISED_FORMAT_VERSION,
                    TermsManifest::Quantised {
                        quantised: QuantisedManifest {
                            rank: q.rank(),
                            space: q.space(),
                            basis: q.basis(),
                            map_format: q.map_format(),
                            cluster_ranks: q.cluster_ranks().to_vec(),
                            maps: write_bytes(
                                map_file(q.map_format()),
                                &mut bytes(q.map_bytes()).into_iter(),
                            )?,
                            coefficients: write_bytes(
                                COEFFICIENT_FILE,
                                &mut bytes(&coefficients).into_iter(),
                            )?,
                            scales: write_bytes(SCALE_FILE, &mut std::iter::once(scales))?,
                            clusters: if q.clusters() > 1 {
                                Some(write_bytes(
                                    CLUSTER_FILE,
                                    &mut std::iter::once(q.cluster_of().to_vec()),
                                )?)
                            } else {
                                None
                            },
                        },
                    },
                )
            }
            Terms::Shared {
                rank,
                space,
                spatial,
                angular,
                clusters,
                cluster_of,
            } => (
                if *clusters > 1 {
                    CLUSTERED_FORMAT_VERSION
                } else {
                    FACTORISED_FORMAT_VERSION
                },
                TermsManifest::Shared {
                    rank: *rank,
                    space: *space,
                    spatial: write(SPATIAL_FILE, spatial)?,
                    angular: write(ANGULAR_FILE, angular)?,
                    clusters: if *clusters > 1 {
                        Some(ClusterManifest {
                            count: *clusters,
                            map: write_bytes(
                                CLUSTER_FILE,
                                &mut std::iter::once(cluster_of.clone()),
                            )?,
                        })
                    } else {
                        None
                    },
                },
            ),
            Terms::PerChannel {
                color_model,
                channels,
            } => (
                PER_CHANNEL_FORMAT_VERSION,
                TermsManifest::PerChannel {
                    color_model: *color_model,
                    channels: channels
                        .iter()
                        .enumerate()
                        .map(|(c, ch)| {
                            Ok(ChannelManifest {
                                rank: ch.rank,
                                spatial: write(&channel_file("spatial", c), &ch.spatial)?,
                                angular: write(&channel_file("angular", c), &ch.angular)?,
                            })
                        })
                        .collect::<Result<_, BtfError>>()?,
                },
            ),
        };
        let manifest = FactorisedManifest {
            format_version,
            kind: FACTORISED_KIND.into(),
            info: self.info.clone(),
            terms,
        };
        let path = dir.path().join(MANIFEST_FILE);
        let json = serde_json::to_string_pretty(&manifest)
            .map_err(|e| BtfError::bad(&path, Problem::Manifest(e.to_string())))?;
        std::fs::write(&path, json).map_err(|e| BtfError::io(&path, e))?;
        dir.commit()
    }

    /// Reads a factorised package, checking the manifest, file sizes, checksums and values.
    ///
    /// # Errors
    ///
    /// `BtfError::Io` when a file cannot be read; `BtfError::BadInput` naming the file for a
    /// manifest of another kind or version, a missing or resized file, a wrong checksum, or
    /// values out of range (non-finite, negative scales, texels in clusters that do not exist).
    pub fn open(dir: impl AsRef<Path>) -> Result<FactorisedBtf, BtfError> {
        let dir = dir.as_ref();
        let text = crate::package::read_manifest(&dir.join(MANIFEST_FILE))?;
        FactorisedBtf::parse(dir, None, &text)
    }

    /// A factorised package whose files are bytes in memory, by their names in the package
    /// (`material.json` and the files it lists; a browser's download), named `dir` in errors.
    /// Checked as [`FactorisedBtf::open`] checks a directory.
    ///
    /// # Errors
    ///
    /// As [`FactorisedBtf::open`], a missing file being one absent from `files`.
    pub fn from_files(
        dir: &Path,
        mut files: HashMap<String, Vec<u8>>,
    ) -> Result<FactorisedBtf, BtfError> {
        let text = crate::package::take_manifest(dir, &mut files)?;
        FactorisedBtf::parse(dir, Some(&files), &text)
    }

    /// The package of manifest `text`, its data files in `files` or else in `dir`.
    fn parse(
        dir: &Path,
        files: Option<&HashMap<String, Vec<u8>>>,
        text: &str,
    ) -> Result<FactorisedBtf, BtfError> {
        let manifest_path = dir.join(MANIFEST_FILE);
        let bad = |p| BtfError::bad(&manifest_path, p);
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| bad(Problem::Manifest(e.to_string())))?;
        if value.get("kind").and_then(serde_json::Value::as_str) != Some(FACTORISED_KIND) {
            return Err(bad(Problem::WrongPackageKind {
                found: "image".into(),
                hint: "it holds images, not factors".into(),
            }));
        }
        let version = value
            .get("format_version")
            .and_then(serde_json::Value::as_u64);
        let supported = [
            FACTORISED_FORMAT_VERSION,
            PER_CHANNEL_FORMAT_VERSION,
            CLUSTERED_FORMAT_VERSION,
            QUANTISED_FORMAT_VERSION,
        ];
        if !version.is_some_and(|v| supported.contains(&(v as u32))) {
            return Err(bad(Problem::Version {
                found: version.unwrap_or(0).min(u32::MAX as u64) as u32,
                supported: QUANTISED_FORMAT_VERSION,
            }));
        }
        let m: FactorisedManifest =
            serde_json::from_str(text).map_err(|e| bad(Problem::Manifest(e.to_string())))?;
        m.info.check_dimensions().map_err(bad)?;
        let listed = match &m.terms {
            TermsManifest::PerChannel { .. } => (PER_CHANNEL_FORMAT_VERSION, "per-channel"),
            TermsManifest::Shared { clusters: None, .. } => (FACTORISED_FORMAT_VERSION, "shared"),
            TermsManifest::Shared { .. } => (CLUSTERED_FORMAT_VERSION, "clustered"),
            TermsManifest::Quantised { .. } => (QUANTISED_FORMAT_VERSION, "quantised"),
        };
        if Some(listed.0 as u64) != version {
            let expected = match version.map(|v| v as u32) {
                Some(PER_CHANNEL_FORMAT_VERSION) => "per-channel",
                Some(CLUSTERED_FORMAT_VERSION) => "clustered",
                Some(QUANTISED_FORMAT_VERSION) => "quantised",
                _ => "shared",
            };
            return Err(bad(Problem::Manifest(format!(
                "format version {} holds {expected} terms, this one lists {} terms",
                version.unwrap_or(0),
                listed.1
            ))));
        }
        let check_rank = |rank: u32| {
            if (1..=super::MAX_RANK).contains(&rank) {
                Ok(())
            } else {
                Err(bad(Problem::Manifest(format!(
                    "rank {rank} is outside 1..={}",
                    super::MAX_RANK
                ))))
            }
        };
        let layout_len = |spec: &crate::layout::LayoutSpec| {
            spec.direction_count()
                .map(|n| n as u64)
                .map_err(|e| bad(e.into()))
        };
        let pairs = layout_len(&m.info.light_layout)? * layout_len(&m.info.view_layout)?;
        let pixels = m.info.image_width as u64 * m.info.image_height as u64;
        let terms = match &m.terms {
            TermsManifest::Quantised { quantised } => {
                parse_quantised(dir, files, quantised, &m.info, pairs, pixels)?
            }
            TermsManifest::Shared {
                rank,
                space,
                spatial,
                angular,
                clusters,
            } => {
                check_rank(*rank)?;
                let k = *rank as u64;
                let (count, cluster_of) = match clusters {
                    None => (1, Vec::new()),
                    Some(c) => {
                        if !(2..=super::MAX_CLUSTERS).contains(&c.count) {
                            return Err(bad(Problem::Manifest(format!(
                                "{} clusters is outside 2..={}",
                                c.count,
                                super::MAX_CLUSTERS
                            ))));
                        }
                        let map = read_cluster_map(dir, files, &c.map, pixels, c.count as u64)?;
                        (c.count, map)
                    }
                };
                Terms::Shared {
                    rank: *rank,
                    space: *space,
                    spatial: read_values(dir, files, spatial, SPATIAL_FILE, k * pixels * 3)?,
                    angular: read_values(
                        dir,
                        files,
                        angular,
                        ANGULAR_FILE,
                        count as u64 * pairs * k,
                    )?,
                    clusters: count,
                    cluster_of,
                }
            }
            TermsManifest::PerChannel {
                color_model,
                channels,
            } => {
                if channels.len() != 3 {
                    return Err(bad(Problem::Manifest(format!(
                        "{} channels listed, 3 expected",
                        channels.len()
                    ))));
                }
                let read = |c: usize| {
                    let ch = &channels[c];
                    check_rank(ch.rank)?;
                    let k = ch.rank as u64;
                    Ok::<_, BtfError>(ChannelTerms {
                        rank: ch.rank,
                        spatial: read_values(
                            dir,
                            files,
                            &ch.spatial,
                            &channel_file("spatial", c),
                            pixels * k,
                        )?,
                        angular: read_values(
                            dir,
                            files,
                            &ch.angular,
                            &channel_file("angular", c),
                            pairs * k,
                        )?,
                    })
                };
                Terms::PerChannel {
                    color_model: *color_model,
                    channels: [read(0)?, read(1)?, read(2)?],
                }
            }
        };
        FactorisedBtf::from_terms(m.info, terms)
    }
}

/// Reads `expected` half floats from `entry`, whose name must be `name` (from `files` when the
/// package is in memory).
/// The terms of a quantised package (format version 5), checked against its manifest entry.
fn parse_quantised(
    dir: &Path,
    files: Option<&HashMap<String, Vec<u8>>>,
    q: &QuantisedManifest,
    info: &MaterialInfo,
    pairs: u64,
    pixels: u64,
) -> Result<Terms, BtfError> {
    let bad = |p| BtfError::bad(dir.join(MANIFEST_FILE), p);
    if !(1..=MAX_QUANTISED_RANK).contains(&q.rank) {
        return Err(bad(Problem::Manifest(format!(
            "rank {} is outside 1..={MAX_QUANTISED_RANK} (quantised terms)",
            q.rank
        ))));
    }
    let clusters = q.cluster_ranks.len() as u64;
    if !(1..=super::MAX_CLUSTERS as u64).contains(&clusters) {
        return Err(bad(Problem::Manifest(format!(
            "{clusters} cluster ranks listed, 1 to {} expected",
            super::MAX_CLUSTERS
        ))));
    }
    if let Some(r) = q.cluster_ranks.iter().find(|r| !(1..=q.rank).contains(*r)) {
        return Err(bad(Problem::Manifest(format!(
            "a cluster of rank {r}, outside 1..={}",
            q.rank
        ))));
    }
    if (clusters > 1) != q.clusters.is_some() {
        return Err(bad(Problem::Manifest(format!(
            "{clusters} clusters {} a cluster map",
            if clusters > 1 {
                "need"
            } else {
                "have no use for"
            }
        ))));
    }
    if q.map_format == MapFormat::Bc5
        && (!info.image_width.is_multiple_of(4) || !info.image_height.is_multiple_of(4))
    {
        return Err(bad(Problem::Manifest(format!(
            "BC5 maps need sides in whole 4 x 4 blocks, not {}x{}",
            info.image_width, info.image_height
        ))));
    }
    let terms: u64 = q.cluster_ranks.iter().map(|&r| r as u64).sum();
    let name = map_file(q.map_format);
    let map_bytes = q
        .map_format
        .stored_bytes(q.rank, info.image_width, info.image_height);
    let maps = read_file(dir, files, &q.maps, name, map_bytes as u64)?;
    let coefficients = read_file(dir, files, &q.coefficients, COEFFICIENT_FILE, terms * pairs)?;
    let ranges = 6 * q.rank as u64;
    let scales = read_file(dir, files, &q.scales, SCALE_FILE, 4 * (ranges + terms))?;
    let scales: Vec<f32> = scales
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let scale_path = dir.join(SCALE_FILE);
    if let Some(index) = scales.iter().position(|v| !v.is_finite()) {
        return Err(BtfError::bad(
            &scale_path,
            Problem::NonFiniteValue { index },
        ));
    }
    if let Some(index) = scales
        .iter()
        .enumerate()
        .position(|(i, v)| *v < 0.0 && (i as u64 >= ranges || i % 2 == 1))
    {
        return Err(BtfError::bad(
            &scale_path,
            Problem::Manifest(format!("scale {index} is negative")),
        ));
    }
    let cluster_of = match &q.clusters {
        None => Vec::new(),
        Some(entry) => read_cluster_map(dir, files, entry, pixels, clusters)?,
    };
    let parts = QuantisedParts {
        rank: q.rank,
        space: q.space,
        basis: q.basis,
        map_format: q.map_format,
        cluster_of,
        cluster_ranks: q.cluster_ranks.clone(),
        map_bytes: maps,
        map_ranges: scales[..ranges as usize]
            .chunks_exact(2)
            .map(|p| [p[0], p[1]])
            .collect(),
        coefficients: coefficients.into_iter().map(|b| b as i8).collect(),
        coefficient_scales: scales[ranges as usize..].to_vec(),
    };
    let (w, h) = (info.image_width, info.image_height);
    Ok(Terms::Quantised(
        QuantisedTerms::new(parts, w, h, pairs as usize)
            .map_err(|e| BtfError::bad(dir, Problem::Manifest(e.to_string())))?,
    ))
}

/// A cluster map (a byte per texel), each texel's cluster below `clusters`.
fn read_cluster_map(
    dir: &Path,
    files: Option<&HashMap<String, Vec<u8>>>,
    entry: &DataFile,
    pixels: u64,
    clusters: u64,
) -> Result<Vec<u8>, BtfError> {
    let bytes = read_file(dir, files, entry, CLUSTER_FILE, pixels)?;
    if let Some(index) = bytes.iter().position(|&b| b as u64 >= clusters) {
        return Err(BtfError::bad(
            dir.join(CLUSTER_FILE),
            Problem::Manifest(format!(
                "texel {index} is in cluster {}, of {clusters} clusters",
                bytes[index]
            )),
        ));
    }
    Ok(bytes)
}

fn read_values(
    dir: &Path,
    files: Option<&HashMap<String, Vec<u8>>>,
    entry: &DataFile,
    name: &str,
    expected: u64,
) -> Result<Vec<f16>, BtfError> {
    let path = dir.join(name);
    let bytes = read_file(dir, files, entry, name, expected * 2)?;
    let values: Vec<f16> = bytes
        .chunks_exact(2)
        .map(|b| f16::from_le_bytes([b[0], b[1]]))
        .collect();
    if let Some(index) = values.iter().position(|v| !v.is_finite()) {
        return Err(BtfError::bad(&path, Problem::NonFiniteValue { index }));
    }
    Ok(values)
}

/// Reads the `expected` bytes of `entry`, whose name must be `name` (from `files` when the
/// package is in memory), checking its checksum.
fn read_file(
    dir: &Path,
    files: Option<&HashMap<String, Vec<u8>>>,
    entry: &DataFile,
    name: &str,
    expected: u64,
) -> Result<Vec<u8>, BtfError> {
    if entry.file != name {
        return Err(BtfError::bad(
            dir.join(MANIFEST_FILE),
            Problem::Manifest(format!("data file '{}' should be '{name}'", entry.file)),
        ));
    }
    let path = dir.join(name);
    let not_found = || BtfError::io(&path, std::io::ErrorKind::NotFound.into());
    let len = match files {
        Some(files) => files.get(name).ok_or_else(not_found)?.len() as u64,
        None => std::fs::metadata(&path)
            .map_err(|e| BtfError::io(&path, e))?
            .len(),
    };
    if len != expected {
        return Err(BtfError::bad(
            &path,
            Problem::WrongLength {
                expected,
                found: len,
            },
        ));
    }
    // Checked for its length before it is read: a wrong size is refused without the copy.
    let bytes = match files {
        Some(files) => files.get(name).ok_or_else(not_found)?.clone(),
        None => std::fs::read(&path).map_err(|e| BtfError::io(&path, e))?,
    };
    verify_checksum(&path, &bytes, &entry.sha256)?;
    Ok(bytes)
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
    fn a_package_in_memory_reads_and_checks_as_on_disk() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("f");
        let f = tiny();
        f.write(&out, false).unwrap();
        let manifest = std::fs::read_to_string(out.join(MANIFEST_FILE)).unwrap();
        let listed = crate::package::listed_files(&manifest);
        assert_eq!(listed, [ANGULAR_FILE, SPATIAL_FILE], "{manifest}");
        let files = || -> HashMap<String, Vec<u8>> {
            [MANIFEST_FILE, SPATIAL_FILE, ANGULAR_FILE]
                .iter()
                .map(|name| (name.to_string(), std::fs::read(out.join(name)).unwrap()))
                .collect()
        };
        let name = Path::new("https://example.invalid/f");
        assert_eq!(FactorisedBtf::from_files(name, files()).unwrap(), f);
        let opened = crate::open::open_package_files(name, files()).unwrap();
        assert!(
            matches!(&opened, crate::AnyMaterial::Factorised(g) if *g == f),
            "{}",
            opened.kind()
        );
        // A damaged download fails its checksum, a short or missing one names its file, a
        // missing manifest names the manifest.
        let mut damaged = files();
        damaged.get_mut(ANGULAR_FILE).unwrap()[7] ^= 1;
        let e = FactorisedBtf::from_files(name, damaged)
            .unwrap_err()
            .to_string();
        assert!(e.contains(ANGULAR_FILE) && e.contains("checksum"), "{e}");
        let mut short = files();
        short.get_mut(SPATIAL_FILE).unwrap().pop();
        let e = FactorisedBtf::from_files(name, short)
            .unwrap_err()
            .to_string();
        assert!(e.contains(SPATIAL_FILE), "{e}");
        for missing in [SPATIAL_FILE, MANIFEST_FILE] {
            let mut partial = files();
            partial.remove(missing);
            let e = FactorisedBtf::from_files(name, partial)
                .unwrap_err()
                .to_string();
            assert!(e.contains(missing) && e.contains("f/"), "{e}");
        }
    }

    #[test]
    fn per_channel_terms_round_trip_as_version_3() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("p");
        let f = tiny();
        let pairs = 81 * 81;
        let channel = |rank: u32, seed: usize| ChannelTerms {
            rank,
            spatial: (0..6 * rank as usize)
                .map(|i| f16::from_f32(((i + seed) % 5) as f32 / 5.0))
                .collect(),
            angular: (0..pairs * rank as usize)
                .map(|i| f16::from_f32(((i * 3 + seed) % 7) as f32 / 7.0 - 0.5))
                .collect(),
        };
        let p = FactorisedBtf::from_terms(
            f.info().clone(),
            Terms::PerChannel {
                color_model: ColorModel::LogYuv,
                channels: [channel(3, 0), channel(1, 1), channel(2, 2)],
            },
        )
        .unwrap();
        assert_eq!(p.rank(), 6);
        p.write(&out, false).unwrap();
        let text = std::fs::read_to_string(out.join(MANIFEST_FILE)).unwrap();
        assert!(
            text.contains("\"format_version\": 3") && text.contains("log_yuv"),
            "{text}"
        );
        assert_eq!(FactorisedBtf::open(&out).unwrap(), p);
        // A version 3 manifest declaring shared terms is refused.
        let shared = tmp.path().join("s");
        f.write(&shared, false).unwrap();
        let path = shared.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(
            &path,
            text.replace("\"format_version\": 2", "\"format_version\": 3"),
        )
        .unwrap();
        let err = FactorisedBtf::open(&shared).unwrap_err().to_string();
        assert!(err.contains("lists shared terms"), "{err}");
    }

    #[test]
    fn clustered_terms_round_trip_as_version_4() {
        let tmp = tempfile::tempdir().unwrap();
        let f = tiny();
        let Terms::Shared {
            spatial, angular, ..
        } = f.terms().clone()
        else {
            panic!("shared terms")
        };
        let angular = [angular.clone(), angular.iter().map(|a| -*a).collect()].concat();
        let c = FactorisedBtf::from_terms(
            f.info().clone(),
            Terms::Shared {
                rank: 2,
                space: FactorSpace::Srgb,
                spatial,
                angular,
                clusters: 2,
                cluster_of: vec![0, 1, 1, 0, 1, 0],
            },
        )
        .unwrap();
        let out = tmp.path().join("c");
        c.write(&out, false).unwrap();
        let path = out.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("\"format_version\": 4") && text.contains("clusters.u8"),
            "{text}"
        );
        assert_eq!(FactorisedBtf::open(&out).unwrap(), c);
        // Declared as version 2, it is refused by name.
        std::fs::write(
            &path,
            text.replace("\"format_version\": 4", "\"format_version\": 2"),
        )
        .unwrap();
        let err = FactorisedBtf::open(&out).unwrap_err().to_string();
        assert!(err.contains("lists clustered terms"), "{err}");
        // A texel in a cluster that is not there (with a matching checksum) is named.
        std::fs::write(&path, &text).unwrap();
        let map = out.join(CLUSTER_FILE);
        let bad = vec![0u8, 1, 2, 0, 1, 0];
        std::fs::write(&map, &bad).unwrap();
        let mut m: FactorisedManifest = serde_json::from_str(&text).unwrap();
        let TermsManifest::Shared {
            clusters: Some(clusters),
            ..
        } = &mut m.terms
        else {
            panic!("a clustered manifest")
        };
        clusters.map.sha256 = sha256_hex(&bad);
        std::fs::write(&path, serde_json::to_string(&m).unwrap()).unwrap();
        let err = FactorisedBtf::open(&out).unwrap_err().to_string();
        assert!(
            err.contains("clusters.u8") && err.contains("texel 2 is in cluster 2"),
            "{err}"
        );
    }

    /// A small quantised material: two clusters of ranks 2 and 1 (8 x 8, so BC5 blocks fit).
    #[cfg(feature = "compress")]
    fn quantised(map_format: MapFormat) -> FactorisedBtf {
        use crate::factor::{CompressOptions, clustered_svd};
        use crate::material::{Btf, LightSlice};
        let info = MaterialInfo {
            name: "q".into(),
            light_layout: LayoutSpec::Utia81,
            view_layout: LayoutSpec::Utia81,
            image_width: 8,
            image_height: 8,
            encoding: Encoding::Srgb8,
        };
        let mut btf = Btf::new(info).unwrap();
        for l in 0..81 {
            let mut s = LightSlice::zeroed(Encoding::Srgb8, 81, 8, 8);
            for v in 0..81 {
                for t in 0..64u32 {
                    let a = ((l * 3 + v * 5 + t) % 17) as f32 / 17.0;
                    let rgb = if t % 8 < 4 {
                        [a, 0.5, 0.2]
                    } else {
                        [0.1, a * a, 0.6]
                    };
                    s.set_texel(v, t % 8, t / 8, rgb);
                }
            }
            btf.insert_slice(l, s).unwrap();
        }
        let options = CompressOptions {
            rank: 2,
            clusters: 2,
            basis: ColorBasis::Ycc,
            ..CompressOptions::default()
        };
        clustered_svd(&btf, &options, &|| {})
            .unwrap()
            .quantised(&[2, 1], map_format)
            .unwrap()
    }

    #[test]
    #[cfg(feature = "compress")]
    fn quantised_terms_round_trip_as_version_5() {
        let tmp = tempfile::tempdir().unwrap();
        for format in [MapFormat::Unorm8, MapFormat::Bc5] {
            let q = quantised(format);
            let out = tmp.path().join(format.to_string());
            q.write(&out, false).unwrap();
            let path = out.join(MANIFEST_FILE);
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(
                text.contains("\"format_version\": 5") && text.contains(map_file(format)),
                "{text}"
            );
            assert_eq!(FactorisedBtf::open(&out).unwrap(), q);
            // From its files' bytes in memory too (what the web page fetches).
            let files = crate::package::listed_files(&text)
                .into_iter()
                .chain([MANIFEST_FILE.to_string()])
                .map(|name| {
                    let bytes = std::fs::read(out.join(&name)).unwrap();
                    (name, bytes)
                })
                .collect();
            assert_eq!(FactorisedBtf::from_files(&out, files).unwrap(), q);
            // Declared as version 4, it is refused by name.
            std::fs::write(
                &path,
                text.replace("\"format_version\": 5", "\"format_version\": 4"),
            )
            .unwrap();
            let err = FactorisedBtf::open(&out).unwrap_err().to_string();
            assert!(err.contains("lists quantised terms"), "{err}");
            std::fs::write(&path, &text).unwrap();
        }
    }

    #[test]
    #[cfg(feature = "compress")]
    fn damaged_quantised_files_are_named_errors() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("q");
        quantised(MapFormat::Unorm8).write(&out, false).unwrap();
        let path = out.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).unwrap();
        let m: FactorisedManifest = serde_json::from_str(&text).unwrap();
        // Rewrites `name` (its checksum and size in the manifest too), then opens the package.
        let rewrite = |name: &str, bytes: &[u8]| {
            std::fs::write(out.join(name), bytes).unwrap();
            let mut m = m.clone();
            let TermsManifest::Quantised { quantised: q } = &mut m.terms else {
                panic!("a quantised manifest")
            };
            for entry in [&mut q.maps, &mut q.coefficients, &mut q.scales]
                .into_iter()
                .chain(q.clusters.as_mut())
            {
                if entry.file == name {
                    entry.sha256 = sha256_hex(bytes);
                    entry.bytes = bytes.len() as u64;
                }
            }
            std::fs::write(&path, serde_json::to_string(&m).unwrap()).unwrap();
            FactorisedBtf::open(&out).map_err(|e| e.to_string())
        };
        // A truncated file is named, with its length, before its checksum is looked at.
        let coefficients = std::fs::read(out.join(COEFFICIENT_FILE)).unwrap();
        std::fs::write(out.join(COEFFICIENT_FILE), &coefficients[1..]).unwrap();
        let err = FactorisedBtf::open(&out).unwrap_err();
        assert!(
            matches!(err.problem(), Some(Problem::WrongLength { .. })),
            "{err}"
        );
        assert!(err.to_string().contains("coefficients.i8"), "{err}");
        std::fs::write(out.join(COEFFICIENT_FILE), &coefficients).unwrap();
        // A NaN or negative scale, checksums right.
        let scales = std::fs::read(out.join(SCALE_FILE)).unwrap();
        let mut bad = scales.clone();
        bad[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
        let err = rewrite(SCALE_FILE, &bad).unwrap_err();
        assert!(
            err.contains("scales.f32") && err.contains("not finite"),
            "{err}"
        );
        let mut bad = scales.clone();
        let last = bad.len() - 4;
        bad[last..].copy_from_slice(&(-1.0f32).to_le_bytes());
        let err = rewrite(SCALE_FILE, &bad).unwrap_err();
        assert!(
            err.contains("scales.f32") && err.contains("negative"),
            "{err}"
        );
        rewrite(SCALE_FILE, &scales).unwrap();
        // A texel in a cluster that is not there.
        let err = rewrite(CLUSTER_FILE, &[2u8; 64]).unwrap_err();
        assert!(
            err.contains("clusters.u8") && err.contains("texel 0 is in cluster 2"),
            "{err}"
        );
        // Ranks the manifest cannot hold.
        for (from, to, what) in [
            ("\"rank\": 2", "\"rank\": 65", "rank 65"),
            ("\"rank\": 2", "\"rank\": 0", "rank 0"),
        ] {
            std::fs::write(&path, text.replace(from, to)).unwrap();
            let err = FactorisedBtf::open(&out).unwrap_err().to_string();
            assert!(err.contains(what), "{what}: {err}");
        }
        // Two clusters and no cluster map.
        let mut m2 = m.clone();
        let TermsManifest::Quantised { quantised: q } = &mut m2.terms else {
            panic!("a quantised manifest")
        };
        q.clusters = None;
        std::fs::write(&path, serde_json::to_string(&m2).unwrap()).unwrap();
        let err = FactorisedBtf::open(&out).unwrap_err().to_string();
        assert!(err.contains("2 clusters need a cluster map"), "{err}");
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
        let TermsManifest::Shared { angular: entry, .. } = &mut m.terms else {
            panic!("a shared manifest")
        };
        entry.sha256 = sha256_hex(&bytes);
        std::fs::write(&manifest_path, serde_json::to_string(&m).unwrap()).unwrap();
        let err = FactorisedBtf::open(&out).unwrap_err();
        assert!(matches!(
            err.problem(),
            Some(Problem::NonFiniteValue { index: 0 })
        ));

        // A path in the manifest that is not the fixed name.
        let TermsManifest::Shared { angular: entry, .. } = &mut m.terms else {
            panic!("a shared manifest")
        };
        entry.file = "../escape".into();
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
