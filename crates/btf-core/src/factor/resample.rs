//! A factorised material's spatial maps resampled to another size: a capture of one size stands
//! in for another (benchmarks at a real file's size).

use super::{ChannelTerms, FactorisedBtf, Terms};
use crate::atlas::{bilinear_texels, nearest_texel};
use crate::error::BtfError;
use glam::Vec2;
use half::f16;

impl FactorisedBtf {
    /// The same material with its spatial maps resampled (bilinear, wrapping: materials tile;
    /// nearest for clustered terms, whose neighbours' maps may belong to different clusters) to
    /// `width x height`; the angular coefficients are unchanged. Makes a capture of one size
    /// stand in for another (benchmarks at a real file's size).
    ///
    /// # Errors
    ///
    /// `BtfError::BadInput` for a `width x height` outside the supported image sizes.
    pub fn resampled(&self, width: u32, height: u32) -> Result<FactorisedBtf, BtfError> {
        let (w, h) = (self.info.image_width, self.info.image_height);
        let mut info = self.info.clone();
        (info.image_width, info.image_height) = (width, height);
        info.check_dimensions()
            .map_err(|p| BtfError::bad(&info.name, p))?;
        let nearest = self.clusters() > 1;
        // Every target texel's source texels and weights, rows from the top.
        let taps: Vec<[(usize, f32); 4]> = (0..height)
            .flat_map(|row| (0..width).map(move |column| (column, row)))
            .map(|(column, row)| {
                let uv = Vec2::new(
                    (column as f32 + 0.5) / width as f32,
                    1.0 - (row as f32 + 0.5) / height as f32,
                );
                if nearest {
                    let (c, r) = nearest_texel(uv, w, h);
                    [((r * w + c) as usize, 1.0), (0, 0.0), (0, 0.0), (0, 0.0)]
                } else {
                    bilinear_texels(uv, w, h).map(|(c, r, weight)| ((r * w + c) as usize, weight))
                }
            })
            .collect();
        // Resamples maps of `terms` values per texel, stored `at(texel, term)`.
        let resample = |maps: &[f16], terms: usize, at: &dyn Fn(usize, usize, usize) -> usize| {
            let (from, to) = ((w * h) as usize, taps.len());
            let mut out = vec![f16::ZERO; terms * to];
            for (t, tap) in taps.iter().enumerate() {
                for j in 0..terms {
                    let v: f32 = tap
                        .iter()
                        .map(|&(s, weight)| weight * maps[at(s, j, from)].to_f32())
                        .sum();
                    out[at(t, j, to)] = f16::from_f32(v);
                }
            }
            out
        };
        let terms = match &self.terms {
            Terms::Quantised(_) => {
                return Err(BtfError::ShapeMismatch {
                    expected: "shared or per-channel terms (what resampling takes)".into(),
                    found: "quantised terms".into(),
                });
            }
            Terms::Shared {
                rank,
                space,
                spatial,
                angular,
                clusters,
                cluster_of,
            } => Terms::Shared {
                rank: *rank,
                space: *space,
                // `[k][texel][rgb]` as `3k` values per texel.
                spatial: resample(spatial, *rank as usize * 3, &|t, j, texels| {
                    ((j / 3) * texels + t) * 3 + j % 3
                }),
                angular: angular.clone(),
                clusters: *clusters,
                cluster_of: if cluster_of.is_empty() {
                    Vec::new()
                } else {
                    taps.iter().map(|tap| cluster_of[tap[0].0]).collect()
                },
            },
            Terms::PerChannel {
                color_model,
                channels,
            } => Terms::PerChannel {
                color_model: *color_model,
                channels: channels.each_ref().map(|c| {
                    let k = c.rank as usize;
                    ChannelTerms {
                        rank: c.rank,
                        spatial: resample(&c.spatial, k, &|t, j, _| t * k + j),
                        angular: c.angular.clone(),
                    }
                }),
            },
        };
        FactorisedBtf::from_terms(info, terms)
    }
}
