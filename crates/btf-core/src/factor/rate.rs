//! Quantising a material to an encoding of its own choosing ([`quantise`]), or to the one that
//! meets a target ([`quantise_for`]): a compression ratio, or a mean ΔE2000 against the input.
//! The encoder chooses the map format, the clusters and the rank, and measures each candidate
//! against the input ([`delta_e_against`]). Needs the `compress` feature.
//!
//! The candidates of a ratio target fill its byte budget, one per map format: rank 8 and as
//! many clusters as fit, or rank 4 where fewer than [`MIN_CLUSTERS_AT_RANK_8`] would (the
//! frontier of docs/compression.md: at a given size more clusters pay more than more terms,
//! down to rank 4). The texel features are made once for all of them.

use super::compress::{
    ClusteredSvd, CompressOptions, TexelFeatures, clustered_svd_with, texel_features,
};
use super::quantised::MapFormat;
use super::{ColorBasis, FactorSpace, FactorisedBtf, MAX_CLUSTERS};
use crate::error::BtfError;
use crate::material::SliceSource;

/// A quantised encoding: what [`quantise`] makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QuantiseOptions {
    /// Clusters of texels (1: one global basis).
    pub clusters: u32,
    /// Terms of each cluster.
    pub rank: u32,
    /// How the spatial maps are stored.
    pub map_format: MapFormat,
    /// The colour axes factorised.
    pub basis: ColorBasis,
    /// The space to approximate; `None` picks [`FactorSpace::for_encoding`].
    pub space: Option<FactorSpace>,
    /// Power iterations of the randomised SVD.
    pub power_iterations: u32,
    /// Per-cluster ranks: this many terms in all, allocated by energy four at a time
    /// ([`ClusteredSvd::allocate_ranks`], at most `rank` each); `None`: `rank` each.
    pub terms: Option<u32>,
}

impl Default for QuantiseOptions {
    fn default() -> Self {
        QuantiseOptions {
            clusters: 64,
            rank: 8,
            map_format: MapFormat::Unorm8,
            basis: ColorBasis::Ycc,
            space: None,
            power_iterations: 1,
            terms: None,
        }
    }
}

impl QuantiseOptions {
    fn compress(&self) -> CompressOptions {
        CompressOptions {
            rank: self.rank,
            space: self.space,
            power_iterations: self.power_iterations,
            clusters: self.clusters,
            basis: self.basis,
            ..CompressOptions::default()
        }
    }

    /// Passes over every light slice [`quantise`] makes.
    pub fn svd_passes(&self) -> usize {
        self.compress().svd_passes()
    }

    /// The bytes the quantised terms of a `width x height` material of `pairs` (light, view)
    /// pairs store ([`FactorisedBtf::compressed_bytes`]) with these options.
    pub fn stored_bytes(&self, width: u32, height: u32, pairs: usize) -> usize {
        let (c, k) = (self.clusters as usize, self.rank as usize);
        let terms = self.terms.map_or(c * k, |t| t as usize);
        let texels = width as usize * height as usize;
        self.map_format.stored_bytes(self.rank, width, height)
            + terms * pairs
            + 4 * (6 * k + terms)
            + if c > 1 { texels } else { 0 }
    }
}

/// Terms a cluster's rank moves by when ranks are allocated: a GPU group (one word of four
/// coefficients).
pub const RANK_STEP: usize = 4;

/// Clusters below which a ratio target's candidates take rank 4 instead of 8.
pub const MIN_CLUSTERS_AT_RANK_8: u32 = 16;

/// Factorises `source` as `options` say and quantises it ([`ClusteredSvd::quantised`]): every
/// cluster keeps `options.rank` terms (fewer when it has fewer texel rows). `on_slice` is
/// called after each slice is processed.
///
/// # Errors
///
/// The errors of [`clustered_svd_with`] (`options.rank` or `options.clusters` out of
/// range, a layout that cannot be built, a slice `source` fails to load) and of
/// [`ClusteredSvd::quantised`] (BC5 maps of linear factors or of sides that are not multiples
/// of 4, a rank over the quantised maximum).
pub fn quantise(
    source: &(dyn SliceSource + Sync),
    options: &QuantiseOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<FactorisedBtf, BtfError> {
    quantise_with(source, options, None, on_slice)
}

fn quantise_with(
    source: &(dyn SliceSource + Sync),
    options: &QuantiseOptions,
    features: Option<&TexelFeatures>,
    on_slice: &(dyn Fn() + Sync),
) -> Result<FactorisedBtf, BtfError> {
    let svd: ClusteredSvd = clustered_svd_with(source, &options.compress(), features, on_slice)?;
    let ranks = match options.terms {
        Some(terms) => svd.allocate_ranks(terms as usize, RANK_STEP),
        None => vec![options.rank; svd.clusters()],
    };
    svd.quantised(&ranks, options.map_format)
}

/// What to meet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// At least this compression ratio against raw 8-bit RGB, at the least error.
    Ratio(f64),
    /// At most this mean ΔE2000 against the input, in the fewest bytes.
    DeltaE(f64),
}

/// One encoding tried.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// The encoding.
    pub options: QuantiseOptions,
    /// Its compression ratio against raw 8-bit RGB.
    pub compression_ratio: f64,
    /// Its mean ΔE2000 against the input ([`delta_e_against`]).
    pub delta_e: f64,
}

/// The encoding [`quantise_for`] chose, and every candidate it tried (in order).
#[derive(Clone, Debug)]
pub struct Choice {
    /// The chosen encoding's material.
    pub factors: FactorisedBtf,
    /// The chosen candidate.
    pub chosen: Candidate,
    /// Every candidate tried.
    pub tried: Vec<Candidate>,
}

/// The ratios a ΔE target tries, in order (fewest bytes first).
pub const DELTA_E_RATIOS: [f64; 8] = [1000.0, 700.0, 500.0, 350.0, 250.0, 180.0, 130.0, 100.0];

/// Quantises `source` to meet `target`, choosing the map format, clusters and rank (`basis`
/// and `power_iterations` as [`QuantiseOptions`] say; `base.clusters`, `rank` and `map_format`
/// are chosen). A ratio target tries the candidates that fill its budget and keeps the one
/// closest to the input; a ΔE target tries the ratios of [`DELTA_E_RATIOS`] in turn and keeps
/// the first within it. `on_candidate` is called as each is measured, `on_slice` as for
/// [`quantise`]. Fails, saying what was reached, when nothing meets the target.
///
/// # Errors
///
/// [`BtfError::TargetUnmet`] when no candidate meets `target` (or none fits a ratio's
/// budget); otherwise the errors of [`quantise`] and [`delta_e_against`] for a candidate, e.g.
/// `base.rank` or `base.clusters` out of range, a layout of the material that cannot be built
/// ([`BtfError::Layout`]), or a slice `source` fails to load.
pub fn quantise_for(
    source: &(dyn SliceSource + Sync),
    target: Target,
    base: &QuantiseOptions,
    on_candidate: &dyn Fn(&Candidate),
    on_slice: &(dyn Fn() + Sync),
) -> Result<Choice, BtfError> {
    let features = texel_features(source, &base.compress(), on_slice)?;
    let mut tried = Vec::new();
    let mut best: Option<(FactorisedBtf, Candidate)> = None;
    let ratios: Vec<f64> = match target {
        Target::Ratio(r) => vec![r],
        Target::DeltaE(_) => DELTA_E_RATIOS.to_vec(),
    };
    for ratio in ratios {
        let mut at_ratio: Option<(FactorisedBtf, Candidate)> = None;
        for options in candidates(source, ratio, base)? {
            let factors = quantise_with(source, &options, Some(&features), on_slice)?;
            let candidate = Candidate {
                options,
                compression_ratio: factors.compression_ratio(),
                delta_e: delta_e_against(source, &factors)?,
            };
            on_candidate(&candidate);
            tried.push(candidate.clone());
            if at_ratio
                .as_ref()
                .is_none_or(|(_, b)| candidate.delta_e < b.delta_e)
            {
                at_ratio = Some((factors, candidate));
            }
        }
        let Some(at_ratio) = at_ratio else { continue };
        match target {
            Target::Ratio(_) => best = Some(at_ratio),
            Target::DeltaE(d) if at_ratio.1.delta_e <= d => {
                best = Some(at_ratio);
                break;
            }
            Target::DeltaE(_) => {}
        }
    }
    match best {
        Some((factors, chosen)) => Ok(Choice {
            factors,
            chosen,
            tried,
        }),
        None => {
            let reached = tried
                .iter()
                .min_by(|a, b| a.delta_e.total_cmp(&b.delta_e))
                .map(|c| {
                    format!(
                        "the closest tried, {} clusters of rank {} ({} maps) at {:.0}:1, is {:.2}",
                        c.options.clusters,
                        c.options.rank,
                        c.options.map_format,
                        c.compression_ratio,
                        c.delta_e
                    )
                });
            Err(BtfError::TargetUnmet {
                target: match target {
                    Target::Ratio(r) => format!("{r}:1"),
                    Target::DeltaE(d) => {
                        format!("a ΔE2000 of {d} against the input at 100:1 or more")
                    }
                },
                reached: reached
                    .unwrap_or_else(|| "not even one cluster of rank 1 fits its bytes".into()),
            })
        }
    }
}

/// The candidates that fill the budget of `ratio`: per map format (BC5 for sRGB factors of
/// images in whole blocks), rank 8 and as many clusters as fit, or rank 4 when fewer than
/// [`MIN_CLUSTERS_AT_RANK_8`] would; none for a format where one cluster of rank 1 does not.
fn candidates(
    source: &(dyn SliceSource + Sync),
    ratio: f64,
    base: &QuantiseOptions,
) -> Result<Vec<QuantiseOptions>, BtfError> {
    let info = source.info();
    let (w, h) = (info.image_width, info.image_height);
    let pairs = info.light_layout.direction_count()? * info.view_layout.direction_count()?;
    let raw = pairs as f64 * w as f64 * h as f64 * 3.0;
    let budget = (raw / ratio.max(1.0)) as usize;
    let space = base
        .space
        .unwrap_or(FactorSpace::for_encoding(info.encoding));
    let mut formats = vec![MapFormat::Unorm8];
    if space == FactorSpace::Srgb && w % 4 == 0 && h % 4 == 0 {
        formats.push(MapFormat::Bc5);
    }
    let fits = |options: &QuantiseOptions| options.stored_bytes(w, h, pairs) <= budget;
    let most_clusters = |rank: u32, map_format: MapFormat| {
        let at = |clusters| QuantiseOptions {
            clusters,
            rank,
            map_format,
            terms: None,
            ..*base
        };
        (1..=MAX_CLUSTERS).rev().map(at).find(fits)
    };
    Ok(formats
        .into_iter()
        .filter_map(|format| match most_clusters(8, format) {
            Some(o) if o.clusters >= MIN_CLUSTERS_AT_RANK_8 => Some(o),
            _ => [4, 2, 1].into_iter().find_map(|k| most_clusters(k, format)),
        })
        .collect())
}

/// The mean ΔE2000 of `decoded` against `source` (display-encoded, as the eye compares them)
/// over every ninth light, every view and every second texel in each direction: the error the
/// encoder chooses by.
///
/// # Errors
///
/// [`BtfError::Layout`] when `source`'s light layout cannot be built; and any error
/// `source.load_slice` or `decoded.load_slice` returns for a sampled light.
pub fn delta_e_against(
    source: &(dyn SliceSource + Sync),
    decoded: &(dyn SliceSource + Sync),
) -> Result<f64, BtfError> {
    use crate::tonemap::srgb_encode;
    use rayon::prelude::*;
    let info = source.info();
    let lights = info.light_layout.direction_count()? as u32;
    let (w, h) = (info.image_width, info.image_height);
    let sampled: Vec<u32> = (0..lights).step_by(9).collect();
    let (sum, count) = sampled
        .par_iter()
        .map(|&light| {
            let (a, b) = (source.load_slice(light)?, decoded.load_slice(light)?);
            let mut sum = 0.0f64;
            let mut count = 0usize;
            for view in 0..a.views() {
                for row in (0..h).step_by(2) {
                    for column in (0..w).step_by(2) {
                        let display =
                            |s: &crate::LightSlice| s.texel(view, column, row).map(srgb_encode);
                        sum += crate::metrics::delta_e2000(display(&a), display(&b)) as f64;
                        count += 1;
                    }
                }
            }
            Ok::<_, BtfError>((sum, count))
        })
        .try_reduce(|| (0.0, 0), |x, y| Ok((x.0 + y.0, x.1 + y.1)))?;
    Ok(sum / count.max(1) as f64)
}
