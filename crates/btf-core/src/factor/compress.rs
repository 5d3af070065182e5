//! Factorising a material ([`compress`]): the randomised SVD of [`super::svd`] over its light
//! slices, in a [`FactorSpace`], and the PSNR of the result against the source. Needs the
//! `compress` feature.

use super::svd::{self, SvdOptions};
use super::{ChannelTerms, ColorModel, FactorSpace, FactorisedBtf, MAX_RANK, Terms};
use crate::error::BtfError;
use crate::layout::Layout;
use crate::material::SliceSource;
use crate::tonemap::srgb_encode;
use half::f16;
use nalgebra::DMatrix;

/// What [`compress`] does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CompressOptions {
    /// Terms kept.
    pub rank: u32,
    /// The space to approximate; `None` picks [`FactorSpace::for_encoding`].
    pub space: Option<FactorSpace>,
    /// Randomised SVD parameters other than the rank.
    pub oversample: u32,
    /// Power iterations (each costs two more passes over the slices).
    pub power_iterations: u32,
}

impl Default for CompressOptions {
    fn default() -> Self {
        CompressOptions {
            rank: 16,
            space: None,
            oversample: 8,
            power_iterations: 1,
        }
    }
}

impl CompressOptions {
    /// Light slices read in total: one pass over every light per SVD product, and one more
    /// for [`psnr_against`].
    pub fn svd_passes(&self) -> usize {
        svd::passes(&self.svd(0))
    }

    fn svd(&self, seed: u64) -> SvdOptions {
        SvdOptions {
            rank: self.rank as usize,
            oversample: self.oversample as usize,
            power_iterations: self.power_iterations as usize,
            seed,
        }
    }
}

/// What the BTF matrix's entries are.
#[derive(Clone, Copy)]
enum Entries {
    /// Every colour channel in a factor space: one row per (pixel, channel).
    Space(FactorSpace),
    /// One channel of a colour model: one row per pixel.
    Channel(ColorModel, usize),
}

/// The light slices of a source as the column blocks of the BTF matrix (one column per view).
struct SliceColumns<'a> {
    source: &'a (dyn SliceSource + Sync),
    entries: Entries,
    rows: usize,
    blocks: Vec<usize>,
}

impl svd::ColumnBlocks for SliceColumns<'_> {
    type Error = BtfError;
    fn rows(&self) -> usize {
        self.rows
    }
    fn block_columns(&self) -> &[usize] {
        &self.blocks
    }
    fn load(&self, index: usize) -> Result<DMatrix<f32>, BtfError> {
        let slice = self.source.load_slice(index as u32)?;
        let data = slice.data();
        // The slice is `[view][row][column][rgb]`: column-major with one column per view.
        Ok(DMatrix::from_fn(
            self.rows,
            self.blocks[index],
            |i, v| match self.entries {
                Entries::Space(space) => space.encode(data.linear(v * self.rows + i)),
                Entries::Channel(model, channel) => {
                    let o = (v * self.rows + i) * 3;
                    let rgb = [data.linear(o), data.linear(o + 1), data.linear(o + 2)];
                    model.from_rgb(rgb)[channel]
                }
            },
        ))
    }
}

/// The light and view layouts of `info` (errors name the material).
fn layouts(info: &crate::material::MaterialInfo) -> Result<(Layout, Layout), BtfError> {
    let name = || std::path::PathBuf::from(&info.name);
    let layout = |spec: &crate::layout::LayoutSpec| {
        Layout::new(spec.clone()).map_err(|e| BtfError::bad(name(), e.into()))
    };
    Ok((layout(&info.light_layout)?, layout(&info.view_layout)?))
}

/// Factorises every light slice of `source` to `options.rank` terms. `on_slice` is called after
/// each slice is processed (`options.svd_passes()` x lights calls in all).
pub fn compress(
    source: &(dyn SliceSource + Sync),
    options: &CompressOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<FactorisedBtf, BtfError> {
    let info = source.info().clone();
    if !(1..=MAX_RANK).contains(&options.rank) {
        return Err(BtfError::RankOutOfRange {
            rank: options.rank,
            max: MAX_RANK,
        });
    }
    let (light_layout, view_layout) = layouts(&info)?;
    let space = options
        .space
        .unwrap_or(FactorSpace::for_encoding(info.encoding));
    let pixels = info.image_width as usize * info.image_height as usize;
    let columns = SliceColumns {
        source,
        entries: Entries::Space(space),
        rows: pixels * 3,
        blocks: vec![view_layout.len(); light_layout.len()],
    };
    let svd = svd::randomized_svd(&columns, &options.svd(0x5eed), on_slice)?;
    // Fewer columns than the rank (a tiny material) leave fewer terms: padded with zeros.
    let rank = options.rank as usize;
    let (spatial, angular) = scaled_halves(
        &svd,
        rank,
        pixels * 3,
        light_layout.len() * view_layout.len(),
        |r, j| j * pixels * 3 + r,
    );
    FactorisedBtf::new(info, options.rank, space, spatial, angular)
}

/// Factorises every light slice of `source` per colour channel in `model`, `ranks[c]` terms for
/// channel `c`: the form of Bonn's DFMF files ([`Terms::PerChannel`]), so a material made here can
/// be written as one (`Dfmf::from_factorised`). `options.rank` and `options.space` are unused.
/// `on_slice` is called after each slice is processed (3 x `options.svd_passes()` x lights).
pub fn compress_per_channel(
    source: &(dyn SliceSource + Sync),
    model: ColorModel,
    ranks: [u32; 3],
    options: &CompressOptions,
    on_slice: &(dyn Fn() + Sync),
) -> Result<FactorisedBtf, BtfError> {
    let info = source.info().clone();
    if let Some(&rank) = ranks.iter().find(|r| !(1..=MAX_RANK).contains(*r)) {
        return Err(BtfError::RankOutOfRange {
            rank,
            max: MAX_RANK,
        });
    }
    let (light_layout, view_layout) = layouts(&info)?;
    let pixels = info.image_width as usize * info.image_height as usize;
    let pairs = light_layout.len() * view_layout.len();
    let mut channels = Vec::with_capacity(3);
    for (channel, &rank) in ranks.iter().enumerate() {
        let columns = SliceColumns {
            source,
            entries: Entries::Channel(model, channel),
            rows: pixels,
            blocks: vec![view_layout.len(); light_layout.len()],
        };
        let svd_options = CompressOptions { rank, ..*options }.svd(0x5eed + channel as u64);
        let svd = svd::randomized_svd(&columns, &svd_options, on_slice)?;
        let k = rank as usize;
        let (spatial, angular) = scaled_halves(&svd, k, pixels, pairs, |t, j| t * k + j);
        channels.push(ChannelTerms {
            rank,
            spatial,
            angular,
        });
    }
    FactorisedBtf::from_terms(
        info,
        Terms::PerChannel {
            color_model: model,
            channels: channels.try_into().expect("three channels"),
        },
    )
}

/// The factors of `svd` as half floats, `k` terms (missing ones zero): each spatial column
/// scaled to a peak of 1 and its coefficients inversely, so both fit half floats well. Spatial
/// row `r` of term `j` goes to `spatial[at(r, j)]`; coefficients are `[pair][k]`.
fn scaled_halves(
    svd: &svd::TruncatedSvd,
    k: usize,
    rows: usize,
    pairs: usize,
    at: impl Fn(usize, usize) -> usize,
) -> (Vec<f16>, Vec<f16>) {
    let mut spatial = vec![f16::ZERO; k * rows];
    let mut angular = vec![f16::ZERO; pairs * k];
    for j in 0..svd.left.ncols().min(k) {
        let column = svd.left.column(j);
        let peak = column.amax();
        let scale = if peak > 0.0 && peak.is_finite() {
            peak
        } else {
            1.0
        };
        for (r, &x) in column.iter().enumerate() {
            spatial[at(r, j)] = f16::from_f32(x / scale);
        }
        for (pair, &x) in svd.right.row(j).iter().enumerate() {
            let value = (x * scale).clamp(-65504.0, 65504.0);
            angular[pair * k + j] = f16::from_f32(if value.is_finite() { value } else { 0.0 });
        }
    }
    (spatial, angular)
}

/// PSNR (dB) of `decoded` (a factorised material, a block-compressed package, any encoding read
/// back) against every image of `source`, display-encoded (sRGB in `[0, 1]`, as
/// [`crate::metrics::psnr_db`]), over all lights of `decoded`'s layout, views, pixels and
/// channels.
pub fn psnr_against(
    source: &(dyn SliceSource + Sync),
    decoded: &(dyn SliceSource + Sync),
    on_slice: &(dyn Fn() + Sync),
) -> Result<f64, BtfError> {
    use rayon::prelude::*;
    let lights = crate::Layout::new(decoded.info().light_layout.clone())?.len() as u32;
    let (sum, count) = (0..lights)
        .into_par_iter()
        .map(|light| {
            let original = source.load_slice(light)?;
            let decoded = decoded.load_slice(light)?;
            let (a, b) = (original.data(), decoded.data());
            let sum: f64 = (0..a.len())
                .map(|i| {
                    let d = srgb_encode(a.linear(i)) as f64 - srgb_encode(b.linear(i)) as f64;
                    d * d
                })
                .sum();
            on_slice();
            Ok::<_, BtfError>((sum, a.len()))
        })
        .try_reduce(|| (0.0, 0), |x, y| Ok((x.0 + y.0, x.1 + y.1)))?;
    let mse = sum / count.max(1) as f64;
    Ok(if mse <= 1e-12 {
        120.0
    } else {
        (10.0 * (1.0 / mse).log10()).min(120.0)
    })
}
