//! Reader for UTIA-style image directories: one image per (light, view) pair named
//! `tl{θ_light}_pl{φ_light}_tv{θ_view}_pv{φ_view}.png|.exr` (θ polar, φ azimuth, whole degrees),
//! flat or one sub-folder per view. The layouts are inferred from the angles present.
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
use std::io::Read;
use std::path::{Path, PathBuf};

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

/// Parses `tl015_pl060_tv000_pv000` (the last four `_` parts of a file stem).
fn parse_name(stem: &str, orientation: AzimuthOrientation) -> Option<(NamedDir, NamedDir)> {
    let parts: Vec<&str> = stem.rsplitn(5, '_').collect();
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
    /// Files skipped because their names do not follow the pattern.
    pub ignored: Vec<PathBuf>,
}

/// A UTIA-style directory opened for reading; images are read per light slice on demand.
#[derive(Debug)]
pub struct UtiaDir {
    root: PathBuf,
    info: MaterialInfo,
    views: u32,
    /// `files[light * views + view]`.
    files: Vec<PathBuf>,
    report: ScanReport,
}

/// Lists files directly in `dir` and one level of sub-folders, sorted.
fn list_candidates(dir: &Path) -> Result<Vec<PathBuf>, BtfError> {
    let read = |d: &Path| -> Result<Vec<PathBuf>, BtfError> {
        let mut out = Vec::new();
        for entry in std::fs::read_dir(d).map_err(|e| BtfError::io(d, e))? {
            out.push(entry.map_err(|e| BtfError::io(d, e))?.path());
        }
        Ok(out)
    };
    let mut files = Vec::new();
    for p in read(dir)? {
        if p.is_dir() {
            files.extend(read(&p)?.into_iter().filter(|f| f.is_file()));
        } else if p.is_file() {
            files.push(p);
        }
    }
    files.sort();
    Ok(files)
}

/// Size and encoding of an image file from its first 4 KiB (a PNG's header is 33 bytes, an
/// OpenEXR header usually well under 4 KiB; a longer one is read whole).
fn header_of(path: &Path) -> Result<(u32, u32, Encoding), BtfError> {
    let mut head = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(4096).read_to_end(&mut head))
        .map_err(|e| BtfError::io(path, e))?;
    read_header(path, &head).or_else(|e| {
        if head.len() < 4096 {
            return Err(e);
        }
        let whole = std::fs::read(path).map_err(|e| BtfError::io(path, e))?;
        read_header(path, &whole)
    })
}

fn rel(root: &Path, p: &Path) -> String {
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

impl UtiaDir {
    /// Scans `root`: parses names, infers the layouts, checks that every (light, view) pair is
    /// present exactly once and that all images share one size and encoding (headers only).
    ///
    /// # Errors
    ///
    /// [`BtfError::Io`] when `root` or a folder in it cannot be listed or an image cannot be
    /// read; [`BtfError::BadInput`] naming an image whose header [`read_header`] rejects; and
    /// [`BtfError::BadInput`] naming `root`: [`Problem::NoImages`], [`Problem::DuplicateAngles`],
    /// [`Problem::MissingAngles`], [`Problem::MixedImageSizes`], [`Problem::MixedEncodings`], or
    /// [`Problem::AbsurdDimensions`] for an image size out of range.
    pub fn open(root: impl AsRef<Path>, options: &UtiaReadOptions) -> Result<UtiaDir, BtfError> {
        let root = root.as_ref().to_path_buf();
        let bad = |p| BtfError::bad(&root, p);
        let mut by_angles: BTreeMap<(NamedDir, NamedDir), PathBuf> = BTreeMap::new();
        let mut ignored = Vec::new();
        for path in list_candidates(&root)? {
            let ext = path
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            let parsed = match (ext.as_deref(), path.file_stem().and_then(|s| s.to_str())) {
                (Some("png" | "exr"), Some(stem)) => parse_name(stem, options.orientation),
                _ => None,
            };
            let Some(key) = parsed else {
                ignored.push(path);
                continue;
            };
            if let Some(first) = by_angles.get(&key) {
                return Err(bad(Problem::DuplicateAngles {
                    first: rel(&root, first),
                    second: rel(&root, &path),
                }));
            }
            by_angles.insert(key, path);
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
        let mut files: Vec<Option<PathBuf>> = vec![None; lights * views];
        for ((l, v), path) in &by_angles {
            files[light_map[l] as usize * views + view_map[v] as usize] = Some(path.clone());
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
        let files: Vec<PathBuf> = files.into_iter().flatten().collect();
        // Headers only (4 KiB a file), in parallel; then one pass for consistency.
        let headers: Vec<(u32, u32, Encoding)> =
            crate::parallel::try_map(&files, |p| header_of(p))?;
        let (p0, h0) = (&files[0], headers[0]);
        for (path, header) in files.iter().zip(&headers) {
            if (h0.0, h0.1) != (header.0, header.1) {
                return Err(bad(Problem::MixedImageSizes {
                    first: rel(&root, p0),
                    first_size: format!("{}x{}", h0.0, h0.1),
                    other: rel(&root, path),
                    other_size: format!("{}x{}", header.0, header.1),
                }));
            }
            if h0.2 != header.2 {
                return Err(bad(Problem::MixedEncodings {
                    first: rel(&root, p0),
                    first_encoding: h0.2.to_string(),
                    other: rel(&root, path),
                    other_encoding: header.2.to_string(),
                }));
            }
        }
        let (width, height, encoding) = h0;
        let name = root
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "material".into());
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
            info,
            views: views as u32,
            files,
        })
    }

    /// The directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// What the scan found.
    pub fn report(&self) -> &ScanReport {
        &self.report
    }

    /// The file holding (light, view).
    ///
    /// # Panics
    /// When `light` or `view` is outside the directory's layouts.
    pub fn image_path(&self, light: u32, view: u32) -> &Path {
        &self.files[(light * self.views + view) as usize]
    }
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
        let mut slice = LightSlice::zeroed(encoding, self.views, w, h);
        for view in 0..self.views {
            let path = self.image_path(light, view);
            let bytes = std::fs::read(path).map_err(|e| BtfError::io(path, e))?;
            let image = decode_image(path, &bytes, Some((w, h, encoding)))?;
            slice.set_view_image(view, &image)?;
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
