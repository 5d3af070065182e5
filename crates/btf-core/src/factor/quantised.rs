//! Quantised clustered terms ([`Terms::Quantised`](super::Terms::Quantised), format version 5):
//! local PCA in a [`ColorBasis`] with a rank per cluster, stored as the GPU reads it. Each
//! (axis, term) spatial map is 8-bit with a range of its own (`offset + scale · unorm`), as
//! bytes or BC5 blocks of two maps; each coefficient is 8-bit with a scale per (cluster, term)
//! (`scale · max(q / 127, -1)`, what an `snorm` texel decodes to). The texture hardware decodes
//! both; [`QuantisedTerms::encoded`] is the CPU twin of the shader's sum, in its order.

use super::{ColorBasis, FactorSpace, MAX_CLUSTERS};

use crate::error::BtfError;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The largest rank of quantised terms (the GPU holds their maps' ranges in a uniform:
/// `gpu::QUANTISED_MAX_GROUPS` groups of four).
pub const MAX_QUANTISED_RANK: u32 = 64;

/// How quantised spatial maps are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapFormat {
    /// A byte per value (`rgba8unorm` layers, four terms of one axis to a layer).
    #[default]
    Unorm8,
    /// BC5 blocks, two terms of one axis to a layer: half a byte per value (images in whole 4 x 4
    /// blocks).
    Bc5,
}

impl MapFormat {
    /// Terms of one axis in one GPU layer.
    pub const fn terms_per_layer(self) -> u32 {
        match self {
            MapFormat::Unorm8 => 4,
            MapFormat::Bc5 => 2,
        }
    }

    /// Bytes of the stored maps of `rank` terms on three axes, `width x height` each: a byte
    /// per value, or the BC5 layers of term pairs.
    pub fn stored_bytes(self, rank: u32, width: u32, height: u32) -> usize {
        match self {
            MapFormat::Unorm8 => 3 * rank as usize * width as usize * height as usize,
            MapFormat::Bc5 => 3 * rank.div_ceil(2) as usize * self.layer_bytes(width, height),
        }
    }

    /// Bytes of one GPU layer of `width x height` texels.
    pub fn layer_bytes(self, width: u32, height: u32) -> usize {
        match self {
            MapFormat::Unorm8 => width as usize * height as usize * 4,
            MapFormat::Bc5 => width.div_ceil(4) as usize * height.div_ceil(4) as usize * 16,
        }
    }
}

impl fmt::Display for MapFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MapFormat::Unorm8 => "unorm8",
            MapFormat::Bc5 => "bc5",
        })
    }
}

impl std::str::FromStr for MapFormat {
    type Err = crate::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "unorm8" => Ok(MapFormat::Unorm8),
            "bc5" => Ok(MapFormat::Bc5),
            _ => Err(crate::UnknownName::new("map format", s, "unorm8 or bc5")),
        }
    }
}

/// Quantised clustered terms: what [`Terms::Quantised`](super::Terms::Quantised) holds.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantisedTerms {
    rank: u32,
    space: FactorSpace,
    basis: ColorBasis,
    map_format: MapFormat,
    width: u32,
    height: u32,
    pairs: usize,
    cluster_of: Vec<u8>,
    cluster_ranks: Vec<u32>,
    map_bytes: Vec<u8>,
    map_ranges: Vec<[f32; 2]>,
    coefficients: Vec<i8>,
    coefficient_scales: Vec<f32>,
    /// Derived: each map value as the GPU's texture unit decodes it (`[axis][term][texel]`, in
    /// `[0, 1]`).
    unorm: Vec<f32>,
    /// Derived: where each cluster's coefficients (and scales) start.
    first: Vec<(usize, usize)>,
}

/// The parts of [`QuantisedTerms`] as stored (what [`QuantisedTerms::new`] checks).
#[derive(Clone, Debug, PartialEq)]
pub struct QuantisedParts {
    /// Terms of the largest cluster basis: the maps of each axis.
    pub rank: u32,
    /// The space the factors approximate.
    pub space: FactorSpace,
    /// The colour axes of the maps.
    pub basis: ColorBasis,
    /// How the maps are stored.
    pub map_format: MapFormat,
    /// Each texel's cluster (`[row_from_top][column]`; empty for one cluster).
    pub cluster_of: Vec<u8>,
    /// Each cluster's terms, `1..=rank`.
    pub cluster_ranks: Vec<u32>,
    /// The maps: [`MapFormat::Unorm8`]: `[axis][term][row_from_top][column]`;
    /// [`MapFormat::Bc5`]: `[axis][term pair][block row from the top][block column]`, terms
    /// `2m` and `2m + 1` in the red and green blocks (a missing last term is zero).
    pub map_bytes: Vec<u8>,
    /// `[axis][term]`: the map's `(offset, scale)`; a value is `offset + scale · unorm`.
    pub map_ranges: Vec<[f32; 2]>,
    /// Cluster after cluster, `[light][view][k]` for its `cluster_ranks[c]` terms.
    pub coefficients: Vec<i8>,
    /// Cluster after cluster, each of its terms' scale (`≥ 0`).
    pub coefficient_scales: Vec<f32>,
}

/// A shape problem of quantised parts (the caller names the file or material).
fn mismatch(expected: String, found: String) -> BtfError {
    BtfError::ShapeMismatch { expected, found }
}

impl QuantisedTerms {
    /// Checks `parts` against a `width x height` material of `pairs` (light, view) pairs and
    /// decodes its maps as the GPU reads them.
    ///
    /// # Errors
    ///
    /// [`BtfError::RankOutOfRange`] when `parts.rank` is outside `1..=MAX_QUANTISED_RANK`;
    /// [`BtfError::ShapeMismatch`] when the cluster count, a cluster's rank, the texels'
    /// clusters, or the lengths of the maps, ranges, scales or coefficients do not fit the
    /// material, when BC5 maps' sides are not multiples of 4 (or this build lacks the `bc`
    /// feature to decode them), or when a range or scale is non-finite or a scale negative.
    pub fn new(
        parts: QuantisedParts,
        width: u32,
        height: u32,
        pairs: usize,
    ) -> Result<QuantisedTerms, BtfError> {
        let QuantisedParts {
            rank,
            space,
            basis,
            map_format,
            cluster_of,
            cluster_ranks,
            map_bytes,
            map_ranges,
            coefficients,
            coefficient_scales,
        } = parts;
        if !(1..=MAX_QUANTISED_RANK).contains(&rank) {
            return Err(BtfError::RankOutOfRange {
                rank,
                max: MAX_QUANTISED_RANK,
            });
        }
        let clusters = cluster_ranks.len();
        if !(1..=MAX_CLUSTERS as usize).contains(&clusters) {
            return Err(mismatch(
                format!("1 to {MAX_CLUSTERS} clusters"),
                format!("{clusters} clusters"),
            ));
        }
        if let Some(r) = cluster_ranks.iter().find(|r| !(1..=rank).contains(*r)) {
            return Err(mismatch(
                format!("cluster ranks of 1 to {rank}"),
                format!("a cluster of rank {r}"),
            ));
        }
        super::check_clusters(
            clusters as u32,
            &cluster_of,
            width as usize * height as usize,
        )?;
        if map_format == MapFormat::Bc5 && (!width.is_multiple_of(4) || !height.is_multiple_of(4)) {
            return Err(mismatch(
                "BC5 maps of whole 4 x 4 blocks".into(),
                format!("{width}x{height} maps"),
            ));
        }
        let want_maps = map_format.stored_bytes(rank, width, height);
        if map_bytes.len() != want_maps {
            return Err(mismatch(
                format!("{want_maps} bytes of {map_format} maps"),
                format!("{} bytes", map_bytes.len()),
            ));
        }
        let terms: usize = cluster_ranks.iter().map(|&r| r as usize).sum();
        if map_ranges.len() != 3 * rank as usize || coefficient_scales.len() != terms {
            return Err(mismatch(
                format!("{} map ranges and {terms} coefficient scales", 3 * rank),
                format!("{} and {}", map_ranges.len(), coefficient_scales.len()),
            ));
        }
        if coefficients.len() != terms * pairs {
            return Err(mismatch(
                format!("{} coefficients", terms * pairs),
                format!("{}", coefficients.len()),
            ));
        }
        let bad_range = map_ranges
            .iter()
            .flatten()
            .chain(&coefficient_scales)
            .any(|x| !x.is_finite());
        let negative =
            map_ranges.iter().any(|r| r[1] < 0.0) || coefficient_scales.iter().any(|s| *s < 0.0);
        if bad_range || negative {
            return Err(mismatch(
                "finite ranges with scales of at least 0".into(),
                "a non-finite or negative scale".into(),
            ));
        }
        let unorm = decode_maps(map_format, rank, width, height, &map_bytes)?;
        let mut first = Vec::with_capacity(clusters);
        let (mut at, mut scales) = (0, 0);
        for &r in &cluster_ranks {
            first.push((at, scales));
            at += r as usize * pairs;
            scales += r as usize;
        }
        Ok(QuantisedTerms {
            rank,
            space,
            basis,
            map_format,
            width,
            height,
            pairs,
            cluster_of,
            cluster_ranks,
            map_bytes,
            map_ranges,
            coefficients,
            coefficient_scales,
            unorm,
            first,
        })
    }

    /// The maps' width and height and the (light, view) pairs the terms were checked against.
    pub fn size(&self) -> (u32, u32, usize) {
        (self.width, self.height, self.pairs)
    }

    /// Terms of the largest cluster basis (each axis's maps).
    pub fn rank(&self) -> u32 {
        self.rank
    }
    /// The space the factors approximate.
    pub fn space(&self) -> FactorSpace {
        self.space
    }
    /// The colour axes of the maps.
    pub fn basis(&self) -> ColorBasis {
        self.basis
    }
    /// How the maps are stored.
    pub fn map_format(&self) -> MapFormat {
        self.map_format
    }
    /// Clusters.
    pub fn clusters(&self) -> u32 {
        self.cluster_ranks.len() as u32
    }
    /// Each texel's cluster (empty for one cluster).
    pub fn cluster_of(&self) -> &[u8] {
        &self.cluster_of
    }
    /// Each cluster's terms.
    pub fn cluster_ranks(&self) -> &[u32] {
        &self.cluster_ranks
    }
    /// The maps as stored ([`QuantisedParts::map_bytes`]).
    pub fn map_bytes(&self) -> &[u8] {
        &self.map_bytes
    }
    /// `[axis][term]` `(offset, scale)` of the maps.
    pub fn map_ranges(&self) -> &[[f32; 2]] {
        &self.map_ranges
    }
    /// The coefficients, cluster after cluster, `[light][view][k]`.
    pub fn coefficients(&self) -> &[i8] {
        &self.coefficients
    }
    /// Each (cluster, term)'s coefficient scale, cluster after cluster.
    pub fn coefficient_scales(&self) -> &[f32] {
        &self.coefficient_scales
    }

    /// Bytes as stored: maps, coefficients, their scales and ranges, and the cluster map.
    pub fn stored_bytes(&self) -> usize {
        self.map_bytes.len()
            + self.coefficients.len()
            + 4 * (2 * self.map_ranges.len() + self.coefficient_scales.len())
            + self.cluster_of.len()
    }

    /// The cluster of `texel`.
    #[inline]
    pub fn cluster_at(&self, texel: usize) -> usize {
        super::cluster_at(&self.cluster_of, texel)
    }

    /// Map `(axis, term)` at `texel`, decoded.
    #[inline]
    pub fn map(&self, axis: usize, term: usize, texel: usize) -> f32 {
        let m = axis * self.rank as usize + term;
        let [offset, scale] = self.map_ranges[m];
        let texels = self.width as usize * self.height as usize;
        offset + scale * self.unorm[m * texels + texel]
    }

    /// Coefficient `k` of `pair` of `cluster` as the texture unit decodes it, unscaled:
    /// `max(q / 127, -1)` (0 past the cluster's rank).
    #[inline]
    pub fn snorm(&self, cluster: usize, pair: usize, k: usize) -> f32 {
        let r = self.cluster_ranks[cluster] as usize;
        if k >= r {
            return 0.0;
        }
        let q = self.coefficients[self.first[cluster].0 + pair * r + k];
        (q as f32 / 127.0).max(-1.0)
    }

    /// The stored byte of coefficient `k` of `pair` of `cluster` (0 past its rank).
    #[inline]
    pub fn snorm_byte(&self, cluster: usize, pair: usize, k: usize) -> i8 {
        let r = self.cluster_ranks[cluster] as usize;
        if k >= r {
            return 0;
        }
        self.coefficients[self.first[cluster].0 + pair * r + k]
    }

    /// The scale of term `k` of `cluster` (0 past its rank).
    #[inline]
    pub fn scale(&self, cluster: usize, k: usize) -> f32 {
        if k >= self.cluster_ranks[cluster] as usize {
            return 0.0;
        }
        self.coefficient_scales[self.first[cluster].1 + k]
    }

    /// The factor-space RGB at the spatial `texels` (index and weight, in the order the GPU
    /// visits them) for the weighted (light, view) `pairs`: the CPU twin of the shader's sum.
    /// Groups of four terms in turn; in each, a texel's cluster's coefficients are blended over
    /// the pairs (then scaled) again only when its cluster differs from the previous texel's;
    /// every map is decoded, dotted with them and weighted. The sum is turned from the basis
    /// back to RGB last.
    pub fn encoded(&self, texels: &[(usize, f32)], pairs: &[(usize, f32)]) -> [f32; 3] {
        let groups = self.rank.div_ceil(4) as usize;
        let mut acc = [0.0f32; 3];
        for g in 0..groups {
            let mut blended_for = None;
            let mut c = [0.0f32; 4];
            for &(texel, weight) in texels {
                let cluster = self.cluster_at(texel);
                if 4 * g >= self.cluster_ranks[cluster] as usize {
                    continue;
                }
                if blended_for != Some(cluster) {
                    c = [0.0; 4];
                    for &(pair, w) in pairs {
                        for (j, c) in c.iter_mut().enumerate() {
                            *c += w * self.snorm(cluster, pair, 4 * g + j);
                        }
                    }
                    for (j, c) in c.iter_mut().enumerate() {
                        *c *= self.scale(cluster, 4 * g + j);
                    }
                    blended_for = Some(cluster);
                }
                for (axis, acc) in acc.iter_mut().enumerate() {
                    let mut dot = 0.0;
                    for (j, c) in c.iter().enumerate() {
                        let term = 4 * g + j;
                        if term < self.rank as usize {
                            dot += c * self.map(axis, term, texel);
                        }
                    }
                    *acc += weight * dot;
                }
            }
        }
        self.basis.inverse(acc)
    }
}

/// Each map value of stored maps as the texture unit decodes it, `[axis][term][texel]`.
fn decode_maps(
    format: MapFormat,
    rank: u32,
    width: u32,
    height: u32,
    bytes: &[u8],
) -> Result<Vec<f32>, BtfError> {
    let texels = width as usize * height as usize;
    match format {
        MapFormat::Unorm8 => Ok(bytes.iter().map(|&b| b as f32 / 255.0).collect()),
        MapFormat::Bc5 => decode_bc5_maps(rank, width, height, bytes, texels),
    }
}

#[cfg(feature = "bc")]
fn decode_bc5_maps(
    rank: u32,
    width: u32,
    height: u32,
    bytes: &[u8],
    texels: usize,
) -> Result<Vec<f32>, BtfError> {
    let k = rank as usize;
    let layer = MapFormat::Bc5.layer_bytes(width, height);
    let mut out = vec![0.0f32; 3 * k * texels];
    for axis in 0..3 {
        for m in 0..k.div_ceil(2) {
            let blocks = &bytes[(axis * k.div_ceil(2) + m) * layer..][..layer];
            let rg = crate::bc::decode_bc5(width, height, blocks)?;
            for j in 0..2 {
                let term = 2 * m + j;
                if term < k {
                    let map = &mut out[(axis * k + term) * texels..][..texels];
                    for (v, p) in map.iter_mut().zip(&rg) {
                        *v = p[j];
                    }
                }
            }
        }
    }
    Ok(out)
}

#[cfg(not(feature = "bc"))]
fn decode_bc5_maps(
    _rank: u32,
    _width: u32,
    _height: u32,
    _bytes: &[u8],
    _texels: usize,
) -> Result<Vec<f32>, BtfError> {
    Err(mismatch(
        "maps this build can decode".into(),
        "BC5 maps (btf-core's `bc` feature decodes them)".into(),
    ))
}

#[cfg(test)]
#[cfg(feature = "compress")]
mod tests {
    use super::*;
    use crate::factor::{
        ClusteredSvd, CompressOptions, FactorisedBtf, QuantiseOptions, Target, Terms,
        clustered_svd, quantise, quantise_for,
    };
    use crate::layout::{LayoutSpec, UniformGrid};
    use crate::material::{Btf, Encoding, LightSlice, MaterialInfo, SliceSource};
    use crate::{SampleOptions, Spherical};
    use glam::Vec2;
    use proptest::prelude::*;

    /// An 8 x 8 material on 24 lights of two kinds of texel (a matte left half, a glossy right
    /// one, in other colours), each of rank 2.
    fn two_kinds() -> Btf {
        let info = MaterialInfo {
            name: "two kinds".into(),
            light_layout: LayoutSpec::Uniform(UniformGrid {
                azimuth_steps: 8,
                polar_steps: 3,
                max_polar_deg: 60.0,
            }),
            view_layout: LayoutSpec::Utia81,
            image_width: 8,
            image_height: 8,
            encoding: Encoding::Srgb8,
        };
        let mut btf = Btf::new(info).unwrap();
        let views = btf.view_layout().len() as u32;
        for l in 0..btf.light_layout().len() as u32 {
            let mut s = LightSlice::zeroed(Encoding::Srgb8, views, 8, 8);
            for v in 0..views {
                let diffuse = 0.2 + 0.05 * (l % 5) as f32;
                let spec = 0.3 * ((l * 7 + v * 3) % 11) as f32 / 11.0;
                for r in 0..8 {
                    for c in 0..8 {
                        let t = (r * 8 + c) as f32 / 64.0;
                        let rgb = if c < 4 {
                            [0.5 + 0.3 * t, 0.3, 0.1].map(|a| a * diffuse)
                        } else {
                            [0.1, 0.2 + 0.2 * t, 0.4].map(|a| a * diffuse + spec * (0.5 + t))
                        };
                        s.set_texel(v, c, r, rgb);
                    }
                }
            }
            btf.insert_slice(l, s).unwrap();
        }
        btf
    }

    fn svd(btf: &Btf, clusters: u32, rank: u32, basis: ColorBasis) -> ClusteredSvd {
        let options = CompressOptions {
            rank,
            clusters,
            basis,
            ..CompressOptions::default()
        };
        clustered_svd(btf, &options, &|| {}).unwrap()
    }

    /// The worst channel difference of two materials' decoded slices, display-encoded.
    fn worst(a: &dyn SliceSource, b: &dyn SliceSource) -> f32 {
        let lights = crate::Layout::new(a.info().light_layout.clone())
            .unwrap()
            .len() as u32;
        let mut worst = 0.0f32;
        for l in 0..lights {
            let (x, y) = (a.load_slice(l).unwrap(), b.load_slice(l).unwrap());
            for i in 0..x.data().len() {
                let e = |s: &LightSlice| crate::tonemap::srgb_encode(s.data().linear(i));
                worst = worst.max((e(&x) - e(&y)).abs());
            }
        }
        worst
    }

    #[test]
    fn quantised_terms_decode_what_the_half_floats_do_within_their_steps() {
        let btf = two_kinds();
        for basis in [ColorBasis::Rgb, ColorBasis::Ycc] {
            let s = svd(&btf, 2, 2, basis);
            let halves = s.shared(&[2, 2], 2).unwrap();
            let q8 = s.quantised(&[2, 2], MapFormat::Unorm8).unwrap();
            let bc5 = s.quantised(&[2, 2], MapFormat::Bc5).unwrap();
            // Two clusters of rank 2 hold two kinds of rank 2: the half floats are close to the
            // input, and 8-bit steps (a 255th of a map's range, a 127th of a coefficient's) are
            // close to them; BC5 takes a few more.
            assert!(worst(&btf, &halves) < 0.02, "{basis}");
            let (w8, w5) = (worst(&halves, &q8), worst(&halves, &bc5));
            assert!(w8 < 0.02 && w5 < 0.05 && w8 > 0.0, "{basis}: {w8} {w5}");
            let Terms::Quantised(q) = q8.terms() else {
                panic!("quantised")
            };
            assert_eq!((q.clusters(), q.rank(), q.basis()), (2, 2, basis));
            // The bytes as stored: a byte per map value and per coefficient, the ranges and
            // scales, the cluster map.
            let pairs = 24 * 81;
            assert_eq!(
                q8.compressed_bytes(),
                3 * 2 * 64 + 2 * 2 * pairs + 4 * (6 * 2 + 4) + 64
            );
            assert!(bc5.compressed_bytes() < q8.compressed_bytes());
        }
    }

    #[test]
    fn a_rank_per_cluster_leaves_the_rest_of_its_coefficients_zero() {
        let btf = two_kinds();
        let s = svd(&btf, 2, 4, ColorBasis::Ycc);
        let f = s.quantised(&[4, 1], MapFormat::Unorm8).unwrap();
        let Terms::Quantised(q) = f.terms() else {
            panic!("quantised")
        };
        assert_eq!(q.cluster_ranks(), &[4, 1]);
        assert_eq!(q.coefficients().len(), 5 * 24 * 81);
        let c1 = (0..64).map(|t| q.cluster_at(t)).find(|&c| c == 1).unwrap();
        assert_eq!((q.snorm(c1, 5, 1), q.scale(c1, 3)), (0.0, 0.0));
        assert!(q.scale(1 - c1, 3) >= 0.0);
        // Allocation by energy: 6 terms in all, two at a time, go where they take the most.
        let ranks = s.allocate_ranks(6, 2);
        assert_eq!(ranks.iter().sum::<u32>(), 6);
        assert!(ranks.iter().all(|&r| r % 2 == 0 && r <= 4), "{ranks:?}");
        assert_eq!(s.allocate_ranks(100, 4), vec![4, 4]);
    }

    #[test]
    fn bad_parts_are_refused_by_what_is_wrong() {
        let btf = two_kinds();
        let f = svd(&btf, 2, 2, ColorBasis::Ycc)
            .quantised(&[2, 2], MapFormat::Unorm8)
            .unwrap();
        let Terms::Quantised(q) = f.terms() else {
            panic!("quantised")
        };
        let parts = || QuantisedParts {
            rank: q.rank(),
            space: q.space(),
            basis: q.basis(),
            map_format: q.map_format(),
            cluster_of: q.cluster_of().to_vec(),
            cluster_ranks: q.cluster_ranks().to_vec(),
            map_bytes: q.map_bytes().to_vec(),
            map_ranges: q.map_ranges().to_vec(),
            coefficients: q.coefficients().to_vec(),
            coefficient_scales: q.coefficient_scales().to_vec(),
        };
        let pairs = 24 * 81;
        let check = |p: QuantisedParts, what: &str| {
            let err = QuantisedTerms::new(p, 8, 8, pairs).unwrap_err().to_string();
            assert!(err.contains(what), "{what}: {err}");
        };
        assert_eq!(QuantisedTerms::new(parts(), 8, 8, pairs).unwrap(), *q);
        check(
            QuantisedParts {
                rank: MAX_QUANTISED_RANK + 1,
                ..parts()
            },
            "rank 65",
        );
        check(
            QuantisedParts {
                cluster_ranks: vec![2, 3],
                ..parts()
            },
            "a cluster of rank 3",
        );
        let mut short = parts();
        short.coefficients.pop();
        check(short, "coefficients");
        let mut short = parts();
        short.map_bytes.pop();
        check(short, "bytes of unorm8 maps");
        for bad in [f32::NAN, f32::INFINITY, -1.0] {
            let mut p = parts();
            p.coefficient_scales[1] = bad;
            check(p, "non-finite or negative");
        }
        let mut p = parts();
        p.cluster_of[5] = 2;
        check(p, "a texel in cluster 2");
        check(
            QuantisedParts {
                map_format: MapFormat::Bc5,
                ..parts()
            },
            "bytes of bc5 maps",
        );
        assert!(QuantisedTerms::new(parts(), 6, 8, pairs).is_err());
        // BC5 maps take sRGB factors and whole blocks.
        let err = QuantisedTerms::new(
            QuantisedParts {
                map_format: MapFormat::Bc5,
                map_bytes: vec![0; MapFormat::Bc5.stored_bytes(2, 6, 8)],
                cluster_of: vec![0; 48],
                ..parts()
            },
            6,
            8,
            pairs,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("whole 4 x 4 blocks"), "{err}");
    }

    #[test]
    fn the_encoder_meets_a_ratio_and_says_what_it_cannot() {
        let btf = two_kinds();
        let options = QuantiseOptions {
            clusters: 2,
            rank: 4,
            ..QuantiseOptions::default()
        };
        let f = quantise(&btf, &options, &|| {}).unwrap();
        assert!(matches!(f.terms(), Terms::Quantised(_)));
        let pairs = 24 * 81;
        assert_eq!(f.compressed_bytes(), options.stored_bytes(8, 8, pairs));
        let tried = std::cell::RefCell::new(0);
        let choice = quantise_for(
            &btf,
            Target::Ratio(30.0),
            &QuantiseOptions::default(),
            &|_| *tried.borrow_mut() += 1,
            &|| {},
        )
        .unwrap();
        // One candidate per map format, each filling the budget, the better one kept.
        assert_eq!(choice.tried.len(), 2);
        assert_eq!(*tried.borrow(), 2);
        assert!(choice.factors.compression_ratio() >= 30.0);
        assert!(
            choice
                .tried
                .iter()
                .all(|c| c.delta_e >= choice.chosen.delta_e)
        );
        let err = quantise_for(
            &btf,
            Target::DeltaE(1e-6),
            &QuantiseOptions::default(),
            &|_| {},
            &|| {},
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("no quantised encoding meets")
                && err.to_string().contains("closest tried"),
            "{err}"
        );
        assert!(
            quantise_for(
                &btf,
                Target::Ratio(1e9),
                &QuantiseOptions::default(),
                &|_| {},
                &|| {}
            )
            .is_err()
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// Quantised terms sample to finite, non-negative values at any direction and uv (the
        /// pole, the horizon, below it, huge uvs), in both map formats.
        #[test]
        fn quantised_samples_are_finite(
            lp in 0.0f32..100.0, la in -720.0f32..720.0,
            vp in 0.0f32..100.0, va in -720.0f32..720.0,
            u in -1e7f32..1e7, v in -1e7f32..1e7, bc5 in any::<bool>(),
        ) {
            static FACTORS: std::sync::OnceLock<[FactorisedBtf; 2]> = std::sync::OnceLock::new();
            let f = FACTORS.get_or_init(|| {
                let s = svd(&two_kinds(), 2, 3, ColorBasis::Ycc);
                [MapFormat::Unorm8, MapFormat::Bc5].map(|m| s.quantised(&[3, 2], m).unwrap())
            });
            let light = Spherical::from_deg(lp, la).to_dir();
            let view = Spherical::from_deg(vp, va).to_dir();
            for options in [SampleOptions::default(), SampleOptions {
                spatial: crate::SpatialFilter::Nearest,
                ..SampleOptions::default()
            }] {
                let rgb = f[bc5 as usize].sample(Vec2::new(u, v), light, view, &options);
                prop_assert!(rgb.iter().all(|c| c.is_finite() && *c >= 0.0), "{:?}", rgb);
            }
        }
    }
}
