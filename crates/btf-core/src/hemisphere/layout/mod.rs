//! Hemisphere layouts: which directions a BTF measured, in storage order, and the angular
//! interpolation over them (nearest, barycentric, bilinear).
//!
//! Directions that coincide (the pole row of a [`UniformGrid`] holds `azimuth_steps` copies of
//! the zenith) are one measured direction: all weight goes to the lowest storage index among
//! them, so nothing depends on the meaningless azimuth at the pole. Rectified BTF images taken
//! from the same direction show the same image, so no information is lost.

mod triangulation;

// The Delaunay tables are this module's internals: the GPU reads the lookup maps baked from them
// (`angular_map`), never the tables.
use triangulation::Triangulation;

use crate::direction::{Dir, Spherical, wrap_rad};
use crate::grid::AtlasGrid;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::f32::consts::{FRAC_PI_2, TAU};
use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, Mutex, Weak};

/// The most directions a layout may hold (anything larger is treated as corrupt input).
pub const MAX_DIRECTIONS: usize = 16_384;

/// The thesis's uniform grid: `azimuth_steps` columns (azimuth `i · 360° / azimuth_steps`) by
/// `polar_steps` rows (polar `j · max_polar_deg / polar_steps`, row 0 at the pole).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UniformGrid {
    /// Number of azimuth columns.
    pub azimuth_steps: u32,
    /// Number of polar rows.
    pub polar_steps: u32,
    /// Polar range of the capture; the last row sits at `(polar_steps - 1) / polar_steps` of it.
    pub max_polar_deg: f32,
}

impl UniformGrid {
    /// The thesis's grass capture: 16 x 8, max polar 55°.
    pub const THESIS_GRASS: UniformGrid = UniformGrid {
        azimuth_steps: 16,
        polar_steps: 8,
        max_polar_deg: 55.0,
    };

    fn polar_step_rad(&self) -> f32 {
        self.max_polar_deg.to_radians() / self.polar_steps as f32
    }
}

/// Which layout a material uses; the serialisable description from which a [`Layout`] is built.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LayoutSpec {
    /// UTIA: rings at polar 0/15/30/45/60/75° with 1/6/12/18/20/24 points, each from azimuth 0.
    Utia81,
    /// The thesis's uniform grid.
    Uniform(UniformGrid),
    /// Bonn UBO2014: 151 directions on 10 rings.
    Ubo151,
    /// Any list of directions, in storage order (read from a material file).
    Measured {
        /// The directions.
        directions: Vec<Spherical>,
    },
}

const UTIA_RINGS: [(f32, u32, f32); 6] = [
    (0.0, 1, 0.0),
    (15.0, 6, 0.0),
    (30.0, 12, 0.0),
    (45.0, 18, 0.0),
    (60.0, 20, 0.0),
    (75.0, 24, 0.0),
];

const UBO_RINGS: [(f32, u32, f32); 10] = [
    (0.0, 1, 0.0),
    (11.0, 6, 15.0),
    (23.5, 12, 0.0),
    (30.0, 12, 15.0),
    (37.5, 12, 0.0),
    (45.0, 18, 0.0),
    (52.5, 18, 7.5),
    (60.0, 24, 0.0),
    (67.5, 24, 7.5),
    (75.0, 24, 0.0),
];

/// Directions of rings given as (polar°, count, azimuth offset°), ring by ring, azimuth ascending.
fn ring_directions(rings: &[(f32, u32, f32)]) -> Vec<Spherical> {
    rings
        .iter()
        .flat_map(|&(polar_deg, count, offset_deg)| {
            (0..count).map(move |k| {
                Spherical::from_deg(polar_deg, offset_deg + k as f32 * 360.0 / count as f32)
            })
        })
        .collect()
}

impl LayoutSpec {
    /// The number of directions, without building the layout (no triangulation): what a caller
    /// that needs only the count asks for.
    ///
    /// # Errors
    ///
    /// As [`LayoutSpec::directions`].
    pub fn direction_count(&self) -> Result<usize, LayoutError> {
        self.directions().map(|d| d.len())
    }

    /// The measured directions in storage order.
    ///
    /// # Errors
    ///
    /// [`LayoutError::BadGrid`] for a uniform grid with zero steps or a maximum polar angle
    /// outside (0°, 90°]; [`LayoutError::TooMany`] for more than [`MAX_DIRECTIONS`];
    /// [`LayoutError::NonFinite`] or [`LayoutError::OutsideHemisphere`] for a measured direction
    /// with a NaN or infinite angle or a polar angle outside [0°, 90°];
    /// [`LayoutError::Empty`] when there are no directions.
    pub fn directions(&self) -> Result<Vec<Spherical>, LayoutError> {
        let dirs = match self {
            LayoutSpec::Utia81 => ring_directions(&UTIA_RINGS),
            LayoutSpec::Ubo151 => ring_directions(&UBO_RINGS),
            LayoutSpec::Uniform(g) => {
                let valid_polar =
                    g.max_polar_deg.is_finite() && g.max_polar_deg > 0.0 && g.max_polar_deg <= 90.0;
                let count = g.azimuth_steps as usize * g.polar_steps as usize;
                if g.azimuth_steps == 0 || g.polar_steps == 0 || !valid_polar {
                    return Err(LayoutError::BadGrid(*g));
                }
                if count > MAX_DIRECTIONS {
                    return Err(LayoutError::TooMany(count));
                }
                let step = g.polar_step_rad();
                (0..g.polar_steps)
                    .flat_map(|j| {
                        (0..g.azimuth_steps).map(move |i| Spherical {
                            polar_rad: j as f32 * step,
                            azimuth_rad: i as f32 * TAU / g.azimuth_steps as f32,
                        })
                    })
                    .collect()
            }
            LayoutSpec::Measured { directions } => {
                if directions.len() > MAX_DIRECTIONS {
                    return Err(LayoutError::TooMany(directions.len()));
                }
                for (index, d) in directions.iter().enumerate() {
                    if !d.polar_rad.is_finite() || !d.azimuth_rad.is_finite() {
                        return Err(LayoutError::NonFinite { index });
                    }
                    if !(0.0..=FRAC_PI_2 + 1e-6).contains(&d.polar_rad) {
                        return Err(LayoutError::OutsideHemisphere {
                            index,
                            polar_deg: d.polar_deg(),
                        });
                    }
                }
                directions.clone()
            }
        };
        if dirs.is_empty() {
            return Err(LayoutError::Empty);
        }
        Ok(dirs)
    }

    /// The atlas grid the thesis uses for this layout: 9 x 9 for UTIA, azimuth x polar for a
    /// uniform grid, and the squarest grid that fits otherwise.
    pub fn atlas_grid(&self, count: usize) -> AtlasGrid {
        match self {
            LayoutSpec::Uniform(g) => AtlasGrid::new(g.azimuth_steps, g.polar_steps),
            _ => AtlasGrid::squarest(count as u32),
        }
    }
}

impl fmt::Display for LayoutSpec {
    /// The command-line form: `utia`, `ubo151`, `uniform:16x8:55`, or `measured(N)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LayoutSpec::Utia81 => write!(f, "utia"),
            LayoutSpec::Ubo151 => write!(f, "ubo151"),
            LayoutSpec::Uniform(g) => write!(
                f,
                "uniform:{}x{}:{}",
                g.azimuth_steps, g.polar_steps, g.max_polar_deg
            ),
            LayoutSpec::Measured { directions } => write!(f, "measured({})", directions.len()),
        }
    }
}

impl FromStr for LayoutSpec {
    type Err = LayoutError;

    /// Parses `utia`, `ubo151` or `uniform:AxP:MAX` (e.g. `uniform:16x8:55`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || LayoutError::Parse(s.to_string());
        match s {
            "utia" | "utia81" => return Ok(LayoutSpec::Utia81),
            "ubo151" | "ubo" => return Ok(LayoutSpec::Ubo151),
            _ => {}
        }
        let rest = s.strip_prefix("uniform:").ok_or_else(bad)?;
        let (steps, max) = rest.split_once(':').ok_or_else(bad)?;
        let (a, p) = steps.split_once('x').ok_or_else(bad)?;
        let grid = UniformGrid {
            azimuth_steps: a.parse().map_err(|_| bad())?,
            polar_steps: p.parse().map_err(|_| bad())?,
            max_polar_deg: max.parse().map_err(|_| bad())?,
        };
        let spec = LayoutSpec::Uniform(grid);
        spec.directions()?;
        Ok(spec)
    }
}

/// Problems with a layout description.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LayoutError {
    /// No directions.
    #[error("the layout has no directions")]
    Empty,
    /// More directions than [`MAX_DIRECTIONS`].
    #[error("the layout has {0} directions, more than the {MAX_DIRECTIONS} allowed")]
    TooMany(usize),
    /// A direction with a NaN or infinite angle.
    #[error("direction {index} has a non-finite angle")]
    NonFinite {
        /// Storage index.
        index: usize,
    },
    /// A direction below the horizon or with a negative polar angle.
    #[error("direction {index} has polar angle {polar_deg}°, outside [0°, 90°]")]
    OutsideHemisphere {
        /// Storage index.
        index: usize,
        /// Its polar angle.
        polar_deg: f32,
    },
    /// A uniform grid with zero steps or a polar range outside (0°, 90°].
    #[error("uniform grid {0:?} needs at least one step per axis and 0° < max polar <= 90°")]
    BadGrid(UniformGrid),
    /// A layout string that is none of the known forms.
    #[error(
        "cannot read layout '{0}': expected utia, ubo151 or uniform:AxP:MAX (e.g. uniform:16x8:55)"
    )]
    Parse(String),
    /// Bilinear weights asked of a layout that is not a uniform grid.
    #[error("bilinear interpolation needs a uniform grid layout, not {0}")]
    BilinearNeedsGrid(String),
}

/// How directions between the measured ones are looked up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AngularMethod {
    /// The measured direction with the smallest great-circle distance (ties: lowest index).
    Nearest,
    /// Barycentric over the spherical Delaunay triangulation (3 directions).
    Barycentric,
    /// Bilinear over a uniform grid (4 directions, wrapping in azimuth).
    Bilinear,
}

impl FromStr for AngularMethod {
    type Err = crate::names::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "nearest" => Ok(AngularMethod::Nearest),
            "barycentric" => Ok(AngularMethod::Barycentric),
            "bilinear" => Ok(AngularMethod::Bilinear),
            _ => Err(crate::names::UnknownName::new(
                "method",
                s,
                "nearest, barycentric or bilinear",
            )),
        }
    }
}

/// Up to four (storage index, weight) pairs; weights are non-negative and sum to 1.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AngularWeights {
    len: u8,
    indices: [u32; 4],
    weights: [f32; 4],
}

impl AngularWeights {
    /// All weight on one direction.
    pub fn single(index: u32) -> AngularWeights {
        let mut w = AngularWeights::default();
        w.push(index, 1.0);
        w
    }

    /// Adds weight to `index` (merging with an existing entry). Zero weights are dropped.
    pub(crate) fn push(&mut self, index: u32, weight: f32) {
        if weight <= 0.0 {
            return;
        }
        for k in 0..self.len as usize {
            if self.indices[k] == index {
                self.weights[k] += weight;
                return;
            }
        }
        let k = self.len as usize;
        self.indices[k] = index;
        self.weights[k] = weight;
        self.len += 1;
    }

    /// The (index, weight) pairs.
    pub fn iter(&self) -> impl Iterator<Item = (u32, f32)> + '_ {
        (0..self.len as usize).map(|k| (self.indices[k], self.weights[k]))
    }

    /// Number of directions with non-zero weight.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True when no direction has weight (never for weights from a [`Layout`]).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The weight of `index` (0 when absent).
    pub fn weight_of(&self, index: u32) -> f32 {
        self.iter()
            .filter(|&(i, _)| i == index)
            .map(|(_, w)| w)
            .sum()
    }
}

/// A layout with everything needed to interpolate over it.
#[derive(Clone, Debug)]
pub struct Layout {
    spec: LayoutSpec,
    directions: Vec<Spherical>,
    vectors: Vec<Vec3>,
    canonical: Vec<u32>,
    max_polar_rad: f32,
    triangulation: Triangulation,
    atlas: AtlasGrid,
}

impl PartialEq for Layout {
    fn eq(&self, other: &Self) -> bool {
        self.spec == other.spec
    }
}

impl Layout {
    /// Builds the tables of a layout (directions, duplicates, triangulation).
    ///
    /// # Errors
    ///
    /// The [`LayoutError`] of [`LayoutSpec::directions`] when `spec`'s directions are not a
    /// valid layout (empty, too many, non-finite, outside the hemisphere, or a bad grid).
    pub fn new(spec: LayoutSpec) -> Result<Layout, LayoutError> {
        let directions = spec.directions()?;
        let vectors: Vec<Vec3> = directions.iter().map(|d| d.to_dir().vec()).collect();
        // Coincident directions (within 1e-4 rad, ~0.006°) map to the first of them.
        let mut canonical = Vec::with_capacity(vectors.len());
        let mut unique: Vec<(u32, Vec3)> = Vec::new();
        for (i, v) in vectors.iter().enumerate() {
            match unique.iter().find(|(_, u)| (*u - *v).length() < 1e-4) {
                Some(&(first, _)) => canonical.push(first),
                None => {
                    canonical.push(i as u32);
                    unique.push((i as u32, *v));
                }
            }
        }
        let max_polar_rad = directions
            .iter()
            .map(|d| d.polar_rad)
            .fold(0.0f32, f32::max);
        let triangulation = Triangulation::build(&unique, directions.len());
        let atlas = spec.atlas_grid(directions.len());
        Ok(Layout {
            spec,
            directions,
            vectors,
            canonical,
            max_polar_rad,
            triangulation,
            atlas,
        })
    }

    /// The layout of `spec`, built once and shared: every material (and each stage of one: its
    /// source, cache, resident copy and GPU upload) with an equal spec holds the same tables
    /// while any holds them, instead of triangulating again (10-20 ms for a measured layout).
    ///
    /// # Errors
    ///
    /// As [`Layout::new`].
    pub fn shared(spec: &LayoutSpec) -> Result<Arc<Layout>, LayoutError> {
        // Weak: a layout no material holds any more is freed; the list stays as short as the
        // layouts in use.
        static BUILT: Mutex<Vec<Weak<Layout>>> = Mutex::new(Vec::new());
        let mut built = BUILT
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        built.retain(|w| w.strong_count() > 0);
        if let Some(layout) = built
            .iter()
            .filter_map(Weak::upgrade)
            .find(|l| l.spec == *spec)
        {
            return Ok(layout);
        }
        let layout = Arc::new(Layout::new(spec.clone())?);
        built.push(Arc::downgrade(&layout));
        Ok(layout)
    }

    /// The description this layout was built from.
    pub fn spec(&self) -> &LayoutSpec {
        &self.spec
    }

    /// Number of directions (images per axis).
    pub fn len(&self) -> usize {
        self.directions.len()
    }

    /// Always false: a layout has at least one direction.
    pub fn is_empty(&self) -> bool {
        self.directions.is_empty()
    }

    /// The directions in storage order.
    pub fn directions(&self) -> &[Spherical] {
        &self.directions
    }

    /// The unit vector of direction `index`.
    ///
    /// # Panics
    /// When `index >= self.len()`.
    pub fn vector(&self, index: u32) -> Vec3 {
        self.vectors[index as usize]
    }

    /// The lowest storage index of the directions that coincide with `index`.
    ///
    /// # Panics
    /// When `index >= self.len()`.
    pub fn canonical_index(&self, index: u32) -> u32 {
        self.canonical[index as usize]
    }

    /// The largest measured polar angle (the last ring), radians.
    pub fn max_polar_rad(&self) -> f32 {
        self.max_polar_rad
    }

    /// The triangulation used for barycentric weights.
    #[cfg(test)]
    pub(crate) fn triangulation(&self) -> &Triangulation {
        &self.triangulation
    }

    /// Where each direction's image sits in a light slice's atlas.
    pub fn atlas_grid(&self) -> AtlasGrid {
        self.atlas
    }

    /// The storage index of the direction at `target` within `tolerance_deg` in both angles, if
    /// any (at the pole any azimuth matches unless the layout stores several pole images, as a
    /// uniform grid does, in which case the azimuth picks the column). Used by file readers.
    pub fn find(&self, target: Spherical, tolerance_deg: f32) -> Option<u32> {
        let tol = tolerance_deg.to_radians();
        let pole_copies = self
            .directions
            .iter()
            .filter(|d| d.polar_rad.abs() <= tol)
            .count();
        let az_distance = |a: f32, b: f32| {
            let d = wrap_rad(a - b);
            d.min(TAU - d)
        };
        let mut best: Option<(u32, f32)> = None;
        for (i, d) in self.directions.iter().enumerate() {
            if (d.polar_rad - target.polar_rad).abs() > tol {
                continue;
            }
            let at_pole = d.polar_rad.abs() <= tol && target.polar_rad.abs() <= tol;
            let daz = if at_pole && pole_copies <= 1 {
                0.0
            } else {
                az_distance(d.azimuth_rad, target.azimuth_rad)
            };
            let dist = daz + (d.polar_rad - target.polar_rad).abs();
            if daz <= tol && best.is_none_or(|(_, b)| dist < b) {
                best = Some((i as u32, dist));
            }
        }
        best.map(|(i, _)| i)
    }

    /// The nearest measured direction by great-circle distance; ties go to the lowest index.
    /// Queries below the horizon are first clamped onto it ([`Dir::clamped_to_hemisphere`]).
    /// Found by a walk on the triangulation (equal to [`Layout::nearest_by_scan`]).
    pub fn nearest(&self, dir: Dir) -> u32 {
        let p = dir.clamped_to_hemisphere().vec();
        self.triangulation
            .nearest(p, |i| self.vectors[i as usize])
            .unwrap_or_else(|| self.nearest_by_scan(dir))
    }

    /// The nearest measured direction by scanning every direction: the definition.
    pub fn nearest_by_scan(&self, dir: Dir) -> u32 {
        let p = dir.clamped_to_hemisphere().vec();
        let mut best = (0u32, f32::MIN);
        for (i, v) in self.vectors.iter().enumerate() {
            let c = v.dot(p);
            if c > best.1 {
                best = (i as u32, c);
            }
        }
        self.canonical[best.0 as usize]
    }

    /// Interpolation weights for `dir` with `method`. Queries below the horizon are clamped onto
    /// it; beyond the last ring the weights clamp to it (see [`Layout::horizon_fade`] for the
    /// optional fade). Bilinear is only defined for uniform grids.
    ///
    /// # Errors
    ///
    /// [`LayoutError::BilinearNeedsGrid`] when `method` is [`AngularMethod::Bilinear`] and the
    /// layout is not a uniform grid.
    pub fn weights(&self, dir: Dir, method: AngularMethod) -> Result<AngularWeights, LayoutError> {
        match method {
            AngularMethod::Nearest => Ok(AngularWeights::single(self.nearest(dir))),
            AngularMethod::Barycentric => Ok(self.barycentric(dir)),
            AngularMethod::Bilinear => match &self.spec {
                LayoutSpec::Uniform(g) => Ok(self.bilinear(g, dir)),
                other => Err(LayoutError::BilinearNeedsGrid(other.to_string())),
            },
        }
    }

    /// The layout's natural interpolation: bilinear for a uniform grid, barycentric otherwise.
    pub fn interpolation_method(&self) -> AngularMethod {
        match self.spec {
            LayoutSpec::Uniform(_) => AngularMethod::Bilinear,
            _ => AngularMethod::Barycentric,
        }
    }

    /// Weights with [`Layout::interpolation_method`].
    pub fn interpolated(&self, dir: Dir) -> AngularWeights {
        match &self.spec {
            LayoutSpec::Uniform(g) => self.bilinear(g, dir),
            _ => self.barycentric(dir),
        }
    }

    fn barycentric(&self, dir: Dir) -> AngularWeights {
        let p = dir.clamped_to_hemisphere().vec();
        // Fewer than three distinct directions, or all on one great circle: nothing to triangulate.
        self.triangulation
            .weights(p)
            .unwrap_or_else(|| AngularWeights::single(self.nearest(dir)))
    }

    fn bilinear(&self, grid: &UniformGrid, dir: Dir) -> AngularWeights {
        let s = dir.clamped_to_hemisphere().spherical();
        let rows = grid.polar_steps;
        let cols = grid.azimuth_steps;
        let row = (s.polar_rad / grid.polar_step_rad()).clamp(0.0, (rows - 1) as f32);
        let row0 = (row.floor() as u32).min(rows.saturating_sub(2));
        let row_frac = (row - row0 as f32).clamp(0.0, 1.0);
        let row1 = (row0 + 1).min(rows - 1);
        let col = s.azimuth_rad / (TAU / cols as f32);
        let col_floor = col.floor();
        let col0 = (col_floor as u32) % cols;
        let col1 = (col0 + 1) % cols;
        let col_frac = (col - col_floor).clamp(0.0, 1.0);
        let mut w = AngularWeights::default();
        let mut add = |r: u32, c: u32, weight: f32| {
            w.push(self.canonical[(r * cols + c) as usize], weight);
        };
        add(row0, col0, (1.0 - row_frac) * (1.0 - col_frac));
        add(row0, col1, (1.0 - row_frac) * col_frac);
        add(row1, col0, row_frac * (1.0 - col_frac));
        add(row1, col1, row_frac * col_frac);
        w
    }

    /// The optional fade to black past the last ring: 1 up to the last ring, falling smoothly
    /// (smoothstep) to 0 at the horizon and staying 0 below it. A layout that reaches the horizon
    /// does not fade.
    pub fn horizon_fade(&self, dir: Dir) -> f32 {
        let polar = dir.spherical().polar_rad;
        if polar <= self.max_polar_rad {
            return 1.0;
        }
        let span = FRAC_PI_2 - self.max_polar_rad;
        if span <= 1e-6 {
            return if polar < FRAC_PI_2 { 1.0 } else { 0.0 };
        }
        let t = ((polar - self.max_polar_rad) / span).clamp(0.0, 1.0);
        1.0 - t * t * (3.0 - 2.0 * t)
    }
}

#[cfg(test)]
mod tests;
