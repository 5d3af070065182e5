//! The GPU's packed data, emitted here as vello's CPU crate emits its GPU's (so that another
//! engine gets the same bytes without the renderer): the material uniforms as `#[repr(C)]` `Pod`
//! twins of the WGSL structs, the slot table, and the factorised material's textures as plain
//! bytes. The lookup maps' texels come from [`crate::angular_map::AngularMap::texels`] and the
//! slices' layers from [`SliceAtlas::rgba_level`]; the environment's levels and the quadrature
//! table of the environment sum come from here too. The render crate uploads them as they are; its
//! `render/tests/render/layouts.rs` checks every struct and constant here against naga's reflection of the
//! shaders.

use crate::atlas::SliceAtlas;
use crate::environment::{Level, MOMENTS, MONOMIALS, Quadrature};
use crate::factor::{FactorisedBtf, FittedMoments, MapFormat, QuantisedTerms, Terms};
use crate::layout::Layout;
use crate::sampler::stand_ins;
use bytemuck::{Pod, Zeroable};
use half::f16;

/// `BtfParams` (image BTF, `BTF_PARAMS`): how the shader addresses the slice atlases.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BtfParams {
    /// 1 / the atlas texture's size at level 0.
    pub inv_atlas_size: [f32; 2],
    /// Mesh uv times this is BTF uv (tiling).
    pub uv_scale: f32,
    /// The atlas's last mip level (trilinear lookups clamp to it).
    pub max_lod: f32,
    /// Lookup map texels per side.
    pub map_resolution: u32,
    /// Atlas cells per row.
    pub atlas_columns: u32,
    /// 1 / `atlas_columns`.
    pub inv_atlas_columns: f32,
    /// Image width, texels.
    pub image_width: u32,
    /// Image height, texels.
    pub image_height: u32,
    /// Cell width (image and gutters) at level 0.
    pub cell_width: u32,
    /// Cell height at level 0.
    pub cell_height: u32,
    /// Gutter at level 0.
    pub gutter: u32,
}

impl BtfParams {
    /// The parameters of slices laid out as `atlas`, read through maps of `map_resolution`.
    pub fn new(atlas: &SliceAtlas, map_resolution: u32, uv_scale: f32) -> BtfParams {
        BtfParams {
            inv_atlas_size: [1.0 / atlas.width() as f32, 1.0 / atlas.height() as f32],
            uv_scale,
            max_lod: (atlas.levels - 1) as f32,
            map_resolution,
            atlas_columns: atlas.grid.columns,
            inv_atlas_columns: 1.0 / atlas.grid.columns as f32,
            image_width: atlas.image_width,
            image_height: atlas.image_height,
            cell_width: atlas.cell_width(),
            cell_height: atlas.cell_height(),
            gutter: atlas.gutter,
        }
    }
}

/// Light slices the slot table can hold (16-bit entries in a 16 KiB uniform, WebGL2's limit).
pub const SLOT_TABLE_LIGHTS: usize = 8192;
/// Slot table entry: the slice is resident in the layer that the low bits give.
pub const SLOT_RESIDENT: u32 = 0x8000;
/// Slot table entry: mask of the layer.
pub const SLOT_INDEX: u32 = 0x7fff;
/// Slot table entry: nothing resident to stand in.
pub const SLOT_NONE: u32 = 0x7fff;

/// `SlotTable` (image BTF, `BTF_SLOT_TABLE`): 16 bits per light slice, two to a word.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct SlotTable {
    /// The entries (`SLOT_*`).
    pub entries: [[u32; 4]; SLOT_TABLE_LIGHTS / 8],
}

impl SlotTable {
    /// The table for `entries` (one per light slice; those beyond [`SLOT_TABLE_LIGHTS`] are not
    /// stored).
    pub fn new(entries: &[u16]) -> SlotTable {
        let mut t = SlotTable {
            entries: [[0; 4]; SLOT_TABLE_LIGHTS / 8],
        };
        for (light, &e) in entries.iter().enumerate().take(SLOT_TABLE_LIGHTS) {
            t.entries[light / 8][(light / 2) % 4] |= (e as u32) << ((light % 2) * 16);
        }
        t
    }

    /// No slice resident.
    pub fn empty(light_count: usize) -> SlotTable {
        SlotTable::new(&vec![SLOT_NONE as u16; light_count])
    }

    /// The table for a resident set: `layer_of(light)` is the layer holding a light's slice, or
    /// `None`. A light without one reads its stand-in's layer ([`stand_ins`], the streaming rule
    /// of the CPU twin's [`crate::sampler::with_stand_in`]).
    pub fn for_resident(layout: &Layout, layer_of: impl Fn(u32) -> Option<usize>) -> SlotTable {
        let entries: Vec<u16> = stand_ins(layout, |l| layer_of(l).is_some())
            .iter()
            .enumerate()
            .map(|(light, s)| match s.and_then(&layer_of) {
                None => SLOT_NONE as u16,
                Some(layer) if *s == Some(light as u32) => (SLOT_RESIDENT | layer as u32) as u16,
                Some(layer) => layer as u16,
            })
            .collect();
        SlotTable::new(&entries)
    }

    /// Entry of `light` (`SLOT_*`).
    pub fn entry(&self, light: usize) -> u16 {
        if light >= SLOT_TABLE_LIGHTS {
            return SLOT_NONE as u16;
        }
        (self.entries[light / 8][(light / 2) % 4] >> ((light % 2) * 16)) as u16
    }
}

/// Texels per row of the factorised program's coefficient texture (`COEFFICIENT_WIDTH`).
pub const COEFFICIENT_WIDTH: u32 = 2048;

/// Groups of four terms quantised terms take at most on the GPU (rank 64): their map ranges are
/// in [`FactorParams`] (`QUANTISED_MAX_GROUPS`).
pub const QUANTISED_MAX_GROUPS: u32 = crate::factor::quantised::MAX_QUANTISED_RANK / 4;
/// Clusters whose coefficients' place [`FactorParams`] holds (`factor::MAX_CLUSTERS`).
pub const QUANTISED_CLUSTER_WORDS: usize = crate::factor::MAX_CLUSTERS as usize;

/// `FactorParams` (factorised BTF, `FACTOR_PARAMS`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct FactorParams {
    /// Mesh uv times this is BTF uv (tiling).
    pub uv_scale: f32,
    /// Groups of four terms (rank / 4, rounded up; per channel for per-channel terms, summed).
    pub groups: u32,
    /// Lookup map texels per side.
    pub map_resolution: u32,
    /// View directions.
    pub views: u32,
    /// Spatial map width.
    pub image_width: u32,
    /// Spatial map height.
    pub image_height: u32,
    /// Clusters of texels with their own coefficients (1: one global basis); pair `p` of
    /// cluster `c` is coefficient pair `c * pairs + p`.
    pub clusters: u32,
    /// Light x view pairs of one cluster. One global basis of shared terms has the fitted
    /// mode's moments after them: monomial `m` at view `v` is pair `pairs + m * views + v`.
    pub pairs: u32,
    /// Per-channel terms: each channel's groups (the fourth is 0); shared terms: 0.
    pub channel_groups: [u32; 4],
    /// Quantised terms: the map layers of each axis (the rest 0); else 0.
    pub quantised: [u32; 4],
    /// Quantised terms: axis `a`'s maps of group `g` decode as `offset + scale · stored`, their
    /// four offsets at `2 (a · groups + g)` and scales after them.
    pub map_ranges: [[f32; 4]; 6 * QUANTISED_MAX_GROUPS as usize],
    /// Quantised terms: cluster `c`'s first coefficient word times 32 plus its groups, at
    /// `[c / 4][c % 4]`.
    pub cluster_words: [[u32; 4]; QUANTISED_CLUSTER_WORDS / 4],
}

impl Default for FactorParams {
    fn default() -> Self {
        Self::zeroed()
    }
}

/// How a factorised material is laid out on the GPU: its terms in groups of four (per channel
/// for per-channel terms, channel after channel); the angular coefficients in an `rgba32uint`
/// texture [`COEFFICIENT_WIDTH`] texels wide, eight halves to a texel (pair `p`'s group `g` in
/// texel `p * texels_per_pair + g / 2`, zero-padded; clustered terms' pairs cluster after
/// cluster; one global basis of shared terms has its [`FittedMoments`] after its pairs:
/// [`MOMENTS`] x views pairs per view, then, once fitted mode with interpolated views needs
/// them ([`Self::with_moment_map`]), [`MOMENTS`] pairs per texel of the blended map); the
/// spatial maps as `rgba16float` layers; each texel's cluster as `r8uint`.
/// Shared terms: four RGB terms to three layers (term `4g + j`'s RGB in channels `3j..3j + 2` of
/// layers `3g..3g + 2`); per-channel terms: one layer per group (its four terms in RGBA). Sizes
/// first, so a device's limits can be checked before anything is packed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FactorLayout {
    /// Groups of four terms.
    pub groups: u32,
    /// Per-channel terms: each channel's groups; shared terms: `[0; 3]`.
    pub channel_groups: [u32; 3],
    /// Coefficient texels per (light, view) pair.
    pub texels_per_pair: u32,
    /// Pairs of the fitted mode's per-view moments after the light x view pairs ([`MOMENTS`] x
    /// views for one global basis of shared terms, else 0).
    pub moment_pairs: u32,
    /// Pairs of the blended moment map after them ([`MOMENTS`] x
    /// [`FittedMoments::MAP_RESOLUTION`]² with [`Self::with_moment_map`], else 0).
    pub moment_map_pairs: u32,
    /// Rows of the coefficient texture.
    pub coefficient_rows: u64,
    /// Layers of the spatial map texture.
    pub map_layers: u32,
}

impl FactorLayout {
    /// The layout of `f`.
    pub fn of(f: &FactorisedBtf) -> FactorLayout {
        let pairs =
            f.light_layout().len() as u64 * f.view_layout().len() as u64 * f.clusters() as u64;
        if let Terms::Quantised(q) = f.terms() {
            let groups = q.rank().div_ceil(4);
            let words = quantised_cluster_firsts(q).last().copied().unwrap_or(0) as u64;
            return FactorLayout {
                groups,
                channel_groups: [0; 3],
                texels_per_pair: 0,
                moment_pairs: 0,
                moment_map_pairs: 0,
                coefficient_rows: words.div_ceil(4).div_ceil(COEFFICIENT_WIDTH as u64),
                map_layers: 3 * q.rank().div_ceil(q.map_format().terms_per_layer()),
            };
        }
        let (groups, channel_groups, map_layers, moment_pairs) = match f.terms() {
            Terms::Shared { rank, clusters, .. } => {
                let g = rank.div_ceil(4);
                let moments = if *clusters == 1 {
                    (MOMENTS * f.view_layout().len()) as u32
                } else {
                    0
                };
                (g, [0; 3], 3 * g, moments)
            }
            Terms::PerChannel { channels, .. } => {
                let each = channels.each_ref().map(|c| c.rank.div_ceil(4));
                let g = each.iter().sum();
                (g, each, g, 0)
            }
            Terms::Quantised(_) => unreachable!("laid out above"),
        };
        FactorLayout {
            groups,
            channel_groups,
            texels_per_pair: groups.div_ceil(2),
            moment_pairs,
            moment_map_pairs: 0,
            coefficient_rows: 0,
            map_layers,
        }
        .with_rows(pairs)
    }

    /// The layout with the blended moment map too (one global basis of shared terms; others
    /// have none): what fitted mode with interpolated views reads.
    pub fn with_moment_map(self, f: &FactorisedBtf) -> FactorLayout {
        if self.moment_pairs == 0 {
            return self;
        }
        FactorLayout {
            moment_map_pairs: (MOMENTS as u32) * FittedMoments::MAP_RESOLUTION.pow(2),
            ..self
        }
        .with_rows(f.light_layout().len() as u64 * f.view_layout().len() as u64)
    }

    /// `self` with the coefficient rows its `pairs` light x view pairs (every cluster's) and
    /// moments take.
    fn with_rows(self, pairs: u64) -> FactorLayout {
        let all_pairs = pairs + self.moment_pairs as u64 + self.moment_map_pairs as u64;
        FactorLayout {
            coefficient_rows: (all_pairs * self.texels_per_pair as u64)
                .div_ceil(COEFFICIENT_WIDTH as u64),
            ..self
        }
    }

    /// The uniform of `f` read through maps of `map_resolution`.
    pub fn params(&self, f: &FactorisedBtf, map_resolution: u32, uv_scale: f32) -> FactorParams {
        let [a, b, c] = self.channel_groups;
        FactorParams {
            uv_scale,
            groups: self.groups,
            map_resolution,
            views: f.view_layout().len() as u32,
            image_width: f.info().image_width,
            image_height: f.info().image_height,
            clusters: f.clusters(),
            pairs: (f.light_layout().len() * f.view_layout().len()) as u32,
            channel_groups: [a, b, c, 0],
            quantised: match f.terms() {
                Terms::Quantised(q) => {
                    [q.rank().div_ceil(q.map_format().terms_per_layer()), 0, 0, 0]
                }
                _ => [0; 4],
            },
            map_ranges: match f.terms() {
                Terms::Quantised(q) => quantised_map_ranges(q),
                _ => [[0.0; 4]; 6 * QUANTISED_MAX_GROUPS as usize],
            },
            cluster_words: match f.terms() {
                Terms::Quantised(q) => quantised_cluster_words(q),
                _ => [[0; 4]; QUANTISED_CLUSTER_WORDS / 4],
            },
        }
    }

    /// Bytes on the GPU of the coefficient texture, the spatial map layers and the cluster map
    /// (`rgba32uint`, `rgba16float` and `r8uint`; the cluster map is one texel without
    /// clusters).
    pub fn gpu_bytes(&self, f: &FactorisedBtf) -> u64 {
        let (w, h) = (f.info().image_width, f.info().image_height);
        let (cw, ch) = Self::cluster_map_size(f);
        let layer = match f.terms() {
            Terms::Quantised(q) => q.map_format().layer_bytes(w, h) as u64,
            _ => w as u64 * h as u64 * 8,
        };
        layer * self.map_layers as u64
            + self.coefficient_rows * COEFFICIENT_WIDTH as u64 * 16
            + cw as u64 * ch as u64
    }

    /// The format of the spatial map texture.
    pub fn map_format(f: &FactorisedBtf) -> MapTextureFormat {
        match f.terms() {
            Terms::Quantised(q) => match q.map_format() {
                MapFormat::Unorm8 => MapTextureFormat::Rgba8Unorm,
                MapFormat::Bc5 => MapTextureFormat::Bc5RgUnorm,
            },
            _ => MapTextureFormat::Rgba16Float,
        }
    }

    /// Bytes the blended moment map adds to [`Self::gpu_bytes`] ([`Self::with_moment_map`];
    /// its texels). Its size is fixed, [`FittedMoments::MAP_RESOLUTION`]² x [`MOMENTS`] pairs,
    /// so it would be most of a tiny material's bytes.
    pub fn moment_map_bytes(f: &FactorisedBtf) -> u64 {
        let with = Self::of(f).with_moment_map(f);
        with.moment_map_pairs as u64 * with.texels_per_pair as u64 * 16
    }

    /// The size of the cluster map texture: the spatial maps', or one texel without clusters.
    pub fn cluster_map_size(f: &FactorisedBtf) -> (u32, u32) {
        if f.clusters() > 1 {
            (f.info().image_width, f.info().image_height)
        } else {
            (1, 1)
        }
    }

    /// Bytes of the cluster map texture (`r8uint`, rows from the top; `[0]` without clusters).
    pub fn cluster_map_bytes(f: &FactorisedBtf) -> Vec<u8> {
        match f.terms() {
            Terms::Shared { cluster_of, .. } if !cluster_of.is_empty() => cluster_of.clone(),
            Terms::Quantised(q) if !q.cluster_of().is_empty() => q.cluster_of().to_vec(),
            _ => vec![0],
        }
    }

    /// Bytes of the coefficient texture (little-endian halves, rows of [`COEFFICIENT_WIDTH`]),
    /// with `moments` (one global basis of shared terms: [`FactorisedBtf::fitted_moments`]).
    pub fn coefficient_bytes(&self, f: &FactorisedBtf, moments: Option<&FittedMoments>) -> Vec<u8> {
        let per_pair = self.texels_per_pair as usize * 8;
        let mut halves =
            vec![f16::ZERO; (self.coefficient_rows * COEFFICIENT_WIDTH as u64 * 8) as usize];
        // Each block of terms with the group it starts at.
        let mut place = |angular: &[f16], k: usize, first_group: usize| {
            for (pair, c) in angular.chunks_exact(k).enumerate() {
                let at = pair * per_pair + first_group * 4;
                halves[at..at + k].copy_from_slice(c);
            }
        };
        match f.terms() {
            Terms::Quantised(q) => return quantised_coefficient_bytes(q, self.coefficient_rows),
            Terms::Shared { rank, angular, .. } => {
                place(angular, *rank as usize, 0);
                if self.moment_pairs > 0
                    && let Some(moments) = moments
                {
                    let first = angular.len() / *rank as usize;
                    let k = *rank as usize;
                    let views = f.view_layout().len();
                    // Per view stored [view][m][k], placed as pair `first + m * views + v`; the
                    // map's texels after them, in their order.
                    let per_view = moments
                        .per_view()
                        .chunks_exact(k)
                        .enumerate()
                        .map(|(i, c)| {
                            let (v, m) = (i / MOMENTS, i % MOMENTS);
                            (first + m * views + v, c)
                        });
                    let map = moments.map().chunks_exact(k).enumerate();
                    let map = map
                        .take(self.moment_map_pairs as usize)
                        .map(|(i, c)| (first + MOMENTS * views + i, c));
                    for (pair, c) in per_view.chain(map) {
                        let at = pair * per_pair;
                        for (h, value) in halves[at..at + k].iter_mut().zip(c) {
                            *h = f16::from_f32(*value);
                        }
                    }
                }
            }
            Terms::PerChannel { channels, .. } => {
                let mut first = 0;
                for (c, g) in channels.iter().zip(self.channel_groups) {
                    place(&c.angular, c.rank as usize, first);
                    first += g as usize;
                }
            }
        }
        le_bytes(&halves)
    }

    /// Bytes of the spatial map texture, layer after layer (little-endian halves, RGBA).
    pub fn spatial_map_bytes(&self, f: &FactorisedBtf) -> Vec<u8> {
        let texels = (f.info().image_width * f.info().image_height) as usize;
        let mut packed = vec![f16::ZERO; texels * 4 * self.map_layers as usize];
        match f.terms() {
            Terms::Quantised(q) => return quantised_map_bytes(q, texels),
            Terms::Shared { spatial, .. } => {
                for (term, map) in spatial.chunks_exact(texels * 3).enumerate() {
                    let (group, j) = (term / 4, term % 4);
                    for (t, rgb) in map.chunks_exact(3).enumerate() {
                        for (c, value) in rgb.iter().enumerate() {
                            let channel = 3 * j + c;
                            let layer = 3 * group + channel / 4;
                            packed[(layer * texels + t) * 4 + channel % 4] = *value;
                        }
                    }
                }
            }
            Terms::PerChannel { channels, .. } => {
                let mut first = 0;
                for (c, g) in channels.iter().zip(self.channel_groups) {
                    let k = c.rank as usize;
                    for (t, terms) in c.spatial.chunks_exact(k).enumerate() {
                        for (j, value) in terms.iter().enumerate() {
                            let layer = first + j / 4;
                            packed[(layer * texels + t) * 4 + j % 4] = *value;
                        }
                    }
                    first += g as usize;
                }
            }
        }
        le_bytes(&packed)
    }
}

/// A quantised material's map layers: [`MapFormat::Unorm8`] maps four terms of an axis to an
/// `rgba8unorm` layer (`axis · groups + term / 4`), BC5 maps are stored as their layers.
fn quantised_map_bytes(q: &QuantisedTerms, texels: usize) -> Vec<u8> {
    match q.map_format() {
        MapFormat::Bc5 => q.map_bytes().to_vec(),
        MapFormat::Unorm8 => {
            let k = q.rank() as usize;
            let groups = k.div_ceil(4);
            let mut out = vec![0u8; 3 * groups * texels * 4];
            for (m, map) in q.map_bytes().chunks_exact(texels).enumerate() {
                let (axis, term) = (m / k, m % k);
                let layer = axis * groups + term / 4;
                for (t, &b) in map.iter().enumerate() {
                    out[(layer * texels + t) * 4 + term % 4] = b;
                }
            }
            out
        }
    }
}

/// The texture format of a factorised material's spatial maps ([`FactorLayout::map_format`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapTextureFormat {
    /// Half-float factors.
    Rgba16Float,
    /// Quantised maps, a byte per value.
    Rgba8Unorm,
    /// Quantised maps in BC5 blocks.
    Bc5RgUnorm,
}

/// Texels of a quantised material's coefficient scales at the start of its coefficient texture:
/// per cluster and group, its four terms' scales.
fn quantised_scale_texels(q: &QuantisedTerms) -> usize {
    q.clusters() as usize * q.rank().div_ceil(4) as usize
}

/// Each cluster's first coefficient word in the coefficient texture (after the scales), and the
/// end of the last.
fn quantised_cluster_firsts(q: &QuantisedTerms) -> Vec<usize> {
    let mut next = 4 * quantised_scale_texels(q);
    let mut firsts = vec![next];
    for &rank in q.cluster_ranks() {
        next += q.size().2 * rank.div_ceil(4) as usize;
        firsts.push(next);
    }
    firsts
}

/// Each cluster's first coefficient word and groups, as the shader reads them from
/// [`FactorParams::cluster_words`]: `first · 32 + groups`, cluster after cluster.
fn quantised_cluster_words(q: &QuantisedTerms) -> [[u32; 4]; QUANTISED_CLUSTER_WORDS / 4] {
    let mut out = [[0u32; 4]; QUANTISED_CLUSTER_WORDS / 4];
    let firsts = quantised_cluster_firsts(q);
    for (c, &rank) in q.cluster_ranks().iter().enumerate() {
        out[c / 4][c % 4] = (firsts[c] as u32) << 5 | rank.div_ceil(4);
    }
    out
}

/// [`FactorParams::map_ranges`] of `q` (zero past its rank).
fn quantised_map_ranges(q: &QuantisedTerms) -> [[f32; 4]; 6 * QUANTISED_MAX_GROUPS as usize] {
    let mut out = [[0.0f32; 4]; 6 * QUANTISED_MAX_GROUPS as usize];
    let (k, groups) = (q.rank() as usize, q.rank().div_ceil(4) as usize);
    for axis in 0..3 {
        for term in 0..k {
            let [offset, scale] = q.map_ranges()[axis * k + term];
            let at = 2 * (axis * groups + term / 4);
            out[at][term % 4] = offset;
            out[at + 1][term % 4] = scale;
        }
    }
    out
}

/// A quantised material's coefficient texture (little-endian words, rows of
/// [`COEFFICIENT_WIDTH`] `rgba32uint` texels): the scales ([`quantised_scale_texels`]: texel
/// `c · groups + g`), then each cluster's coefficients, word `first + pair · groups + g`
/// holding its terms `4g..4g + 3` as snorm bytes (zero past the cluster's rank; `first` as in
/// [`FactorParams::cluster_words`]).
fn quantised_coefficient_bytes(q: &QuantisedTerms, rows: u64) -> Vec<u8> {
    let groups = q.rank().div_ceil(4) as usize;
    let pairs = q.size().2;
    let mut words = vec![0u32; (rows * COEFFICIENT_WIDTH as u64 * 4) as usize];
    let firsts = quantised_cluster_firsts(q);
    for (c, &rank) in q.cluster_ranks().iter().enumerate() {
        let g_c = rank.div_ceil(4) as usize;
        for k in 0..rank as usize {
            words[4 * (c * groups + k / 4) + k % 4] = q.scale(c, k).to_bits();
        }
        for pair in 0..pairs {
            for g in 0..g_c {
                let bytes: [u8; 4] =
                    std::array::from_fn(|j| q.snorm_byte(c, pair, 4 * g + j) as u8);
                words[firsts[c] + pair * g_c + g] = u32::from_le_bytes(bytes);
            }
        }
    }
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// The environment table's row of [`Quadrature::moments`].
pub const TABLE_MOMENTS_ROW: u32 = 2;

/// The blended moment map's side, texels (the shaders' `MOMENT_MAP_RESOLUTION`).
pub const MOMENT_MAP_RESOLUTION: u32 = FittedMoments::MAP_RESOLUTION;

/// A factorised material's environment table (`quadrature`, `rgba32float`, `max(n, 3) x 3`
/// texels, rows from the top), its width and texels. Rows 0 and 1, the exact and progressive
/// sums': column `k` is entry `k` of [`Quadrature::progressive_order`], row 0 its direction in
/// the tangent frame and its weight, row 1 its light index and its cell's solid angle (sr). Row
/// [`TABLE_MOMENTS_ROW`], the fitted mode's: [`Quadrature::moments`] in texels 0 to 2.
pub fn environment_table_texels(q: &Quadrature) -> (u32, Vec<[f32; 4]>) {
    let width = q.len().max(MONOMIALS.div_ceil(4));
    let mut texels = vec![[0.0f32; 4]; width * 3];
    for (k, &i) in q.progressive_order().iter().enumerate() {
        let (i, d) = (i as usize, q.directions[i as usize]);
        texels[k] = [d.x, d.y, d.z, q.weights[i]];
        texels[width + k] = [i as f32, q.solid_angles_sr[i], 0.0, 0.0];
    }
    for (m, value) in q.moments().into_iter().enumerate() {
        texels[TABLE_MOMENTS_ROW as usize * width + m / 4][m % 4] = value;
    }
    (width as u32, texels)
}

/// Bytes of an environment level (`rgba16float`, little-endian halves, rows from the top).
pub fn environment_level_bytes(level: &Level) -> Vec<u8> {
    level
        .texels
        .iter()
        .flatten()
        .flat_map(|h| h.to_le_bytes())
        .collect()
}

fn le_bytes(halves: &[f16]) -> Vec<u8> {
    halves.iter().flat_map(|h| h.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::LayoutSpec;

    #[test]
    fn slot_entries_pack_two_to_a_word_and_stand_ins_point_at_layers() {
        let t = SlotTable::new(&[1, 2, 3, SLOT_NONE as u16]);
        assert_eq!(t.entries[0], [1 | 2 << 16, 3 | 0x7fff << 16, 0, 0]);
        assert_eq!((t.entry(2), t.entry(9000)), (3, SLOT_NONE as u16));
        // UTIA: light 10 resident in layer 4, nothing else: it reads layer 4 as resident, every
        // other light reads it as its stand-in.
        let layout = Layout::new(LayoutSpec::Utia81).unwrap();
        let t = SlotTable::for_resident(&layout, |l| (l == 10).then_some(4));
        assert_eq!(t.entry(10), (SLOT_RESIDENT | 4) as u16);
        assert_eq!(t.entry(0), 4);
        assert_eq!(SlotTable::empty(81).entry(5), SLOT_NONE as u16);
    }
}
