//! Textured metallic-roughness materials as glTF 2.0 defines them: base colour, metallic-roughness,
//! normal, occlusion and emissive textures, each with its sampler (wrap and filter modes) and a
//! `KHR_texture_transform`, over the factors of [`PbrFactors`]. The CPU twin of `pbr.wgsl`'s
//! texture lookups: [`TextureImage`] holds the texels and mips the GPU holds (8-bit, colour
//! textures sRGB-encoded), [`TextureImage::sample`] filters them as a WebGPU sampler does at an
//! explicit level of detail, and [`TexturedPbr::surface`] turns a fragment's texture coordinates
//! into the GGX parameters and shading frame that [`super::pbr`] lights.
//!
//! Texture coordinates here are glTF's (origin top-left, v down): the renderer's meshes carry
//! the BTF convention (`v' = 1 - v`), which [`TexturedPbr::surface`] flips back.

use super::pbr::PbrParams;
use crate::frame::TangentFrame;
use crate::tonemap::{linear_to_srgb8, srgb8_to_linear_table};
use glam::{Vec2, Vec3, Vec4};
use std::sync::Arc;

/// How coordinates outside `[0, 1]` wrap (glTF sampler `wrapS` / `wrapT`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Wrap {
    /// Tiles (glTF's default).
    #[default]
    Repeat,
    /// Tiles, every other tile mirrored.
    MirroredRepeat,
    /// The edge texel repeats.
    ClampToEdge,
}

/// A texel filter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Filter {
    /// The nearest texel (or level).
    Nearest,
    /// Linear between texels (or levels).
    #[default]
    Linear,
}

/// A sampler: glTF's `sampler` (undefined filters are linear, as glTF viewers choose).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct SamplerSpec {
    /// Along u.
    pub wrap_u: Wrap,
    /// Along v.
    pub wrap_v: Wrap,
    /// Magnification (level of detail at or below 0).
    pub mag: Filter,
    /// Minification, within a level.
    pub min: Filter,
    /// Between levels; `None`: level 0 only (glTF's `NEAREST` and `LINEAR` min filters).
    pub mip: Option<Filter>,
}

/// `KHR_texture_transform`: `uv' = T(offset) R(rotation) S(scale) uv`, glTF coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    /// Added last.
    pub offset: Vec2,
    /// Counter-clockwise in uv space, radians.
    pub rotation_rad: f32,
    /// Applied first.
    pub scale: Vec2,
}

impl Default for UvTransform {
    fn default() -> Self {
        UvTransform {
            offset: Vec2::ZERO,
            rotation_rad: 0.0,
            scale: Vec2::ONE,
        }
    }
}

impl UvTransform {
    /// The transform's rows `[a, b, c]` and `[d, e, f]`: `u' = a u + b v + c`,
    /// `v' = d u + e v + f` (as the shader receives them). Non-finite parts read as identity.
    pub fn rows(&self) -> [[f32; 3]; 2] {
        let finite2 = |v: Vec2, d: Vec2| if v.is_finite() { v } else { d };
        let offset = finite2(self.offset, Vec2::ZERO);
        let scale = finite2(self.scale, Vec2::ONE);
        let r = if self.rotation_rad.is_finite() {
            self.rotation_rad
        } else {
            0.0
        };
        let (s, c) = r.sin_cos();
        // The extension's matrix: rotation [[c, s], [-s, c]] times the scale, then the offset.
        [
            [c * scale.x, s * scale.y, offset.x],
            [-s * scale.x, c * scale.y, offset.y],
        ]
    }

    /// `uv` transformed.
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let [r0, r1] = self.rows();
        Vec2::new(
            r0[0] * uv.x + r0[1] * uv.y + r0[2],
            r1[0] * uv.x + r1[1] * uv.y + r1[2],
        )
    }

    /// How much the transform stretches uv at most (the larger singular value of its 2 x 2).
    pub fn stretch(&self) -> f32 {
        let [r0, r1] = self.rows();
        let (a, b, c, d) = (r0[0], r0[1], r1[0], r1[1]);
        let (p, q, r) = (a * a + c * c, a * b + c * d, b * b + d * d);
        let s = (0.5 * (p + r + ((p - r) * (p - r) + 4.0 * q * q).sqrt())).sqrt();
        if s.is_finite() { s } else { 1.0 }
    }
}

/// An RGBA8 texture and its mips, as the GPU holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct TextureImage {
    /// Level 0's width.
    pub width: u32,
    /// Level 0's height.
    pub height: u32,
    /// sRGB-encoded (base colour, emissive) or linear (metallic-roughness, normal, occlusion).
    pub srgb: bool,
    /// Level 0 and each half-size level down to 1 x 1, rows top first, RGBA.
    pub levels: Vec<Vec<[u8; 4]>>,
}

impl TextureImage {
    /// The texture of `rgba` (`width * height` texels, rows top first) with its mips, each the
    /// box-filtered mean (in linear values for an sRGB texture) of the level above, an odd last
    /// row or column folded into its neighbour. `None` when the size is zero or `rgba` is not
    /// `width * height` texels.
    pub fn new(width: u32, height: u32, srgb: bool, rgba: Vec<[u8; 4]>) -> Option<TextureImage> {
        if width == 0 || height == 0 || rgba.len() as u64 != width as u64 * height as u64 {
            return None;
        }
        let table = srgb8_to_linear_table();
        let to_linear = |c: [u8; 4]| -> Vec4 {
            let f = |k: usize| {
                if srgb && k < 3 {
                    table[c[k] as usize]
                } else {
                    c[k] as f32 / 255.0
                }
            };
            Vec4::new(f(0), f(1), f(2), f(3))
        };
        let to_bytes = |v: Vec4| -> [u8; 4] {
            let unorm = |x: f32| (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
            let c = |x: f32| if srgb { linear_to_srgb8(x) } else { unorm(x) };
            [c(v.x), c(v.y), c(v.z), unorm(v.w)]
        };
        let mut levels: Vec<Vec<[u8; 4]>> = Vec::new();
        let mut above = rgba;
        let (mut w, mut h) = (width, height);
        while w > 1 || h > 1 {
            let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
            let mut next = Vec::with_capacity((nw * nh) as usize);
            for y in 0..nh {
                // The source rows and columns folding into this texel (3 at an odd edge).
                let rows = (y * 2)..((y * 2 + 2).min(h) + u32::from(y == nh - 1 && h % 2 == 1));
                for x in 0..nw {
                    let cols = (x * 2)..((x * 2 + 2).min(w) + u32::from(x == nw - 1 && w % 2 == 1));
                    let mut sum = Vec4::ZERO;
                    let mut n = 0.0;
                    for sy in rows.clone().map(|r| r.min(h - 1)) {
                        for sx in cols.clone().map(|c| c.min(w - 1)) {
                            sum += to_linear(above[(sy * w + sx) as usize]);
                            n += 1.0;
                        }
                    }
                    next.push(to_bytes(sum / n));
                }
            }
            levels.push(std::mem::replace(&mut above, next));
            (w, h) = (nw, nh);
        }
        levels.push(above);
        Some(TextureImage {
            width,
            height,
            srgb,
            levels,
        })
    }

    /// One texel of every level, `rgba` (a factor's stand-in when a material has no texture).
    pub fn solid(rgba: [u8; 4], srgb: bool) -> TextureImage {
        TextureImage {
            width: 1,
            height: 1,
            srgb,
            levels: vec![vec![rgba]],
        }
    }

    /// Whether the levels are what [`TextureImage::new`] makes: every half-size level down to
    /// 1 x 1 (or level 0 alone), each of its size's texels (what a GPU upload needs).
    pub fn is_whole(&self) -> bool {
        let full = 32 - self.width.max(self.height).leading_zeros() as usize;
        let count_ok = self.levels.len() == full || self.levels.len() == 1;
        count_ok
            && self.width > 0
            && self.height > 0
            && self.levels.iter().enumerate().all(|(k, l)| {
                let (w, h) = self.level_size(k);
                l.len() as u64 == w as u64 * h as u64
            })
    }

    /// Level `level`'s size.
    pub fn level_size(&self, level: usize) -> (u32, u32) {
        ((self.width >> level).max(1), (self.height >> level).max(1))
    }

    /// A texel's value (linear: sRGB decoded as a `*UnormSrgb` format decodes it).
    fn texel(&self, level: usize, x: u32, y: u32) -> Vec4 {
        let (w, _) = self.level_size(level);
        // The fields are public: a level shorter than its size reads as transparent black.
        let c = self
            .levels
            .get(level)
            .and_then(|l| l.get((y * w + x) as usize))
            .copied()
            .unwrap_or([0; 4]);
        let table = srgb8_to_linear_table();
        let f = |k: usize| {
            if self.srgb && k < 3 {
                table[c[k] as usize]
            } else {
                c[k] as f32 / 255.0
            }
        };
        Vec4::new(f(0), f(1), f(2), f(3))
    }

    /// The texture at `uv` (texture coordinates, after any transform) and level of detail `lod`
    /// (log2 of texels per pixel at level 0), filtered by `sampler` as WebGPU's
    /// `textureSampleLevel` filters: the magnification filter at `lod <= 0`, else the
    /// minification filter in the level(s) `sampler.mip` picks. Total: a non-finite `uv` or
    /// `lod` reads as 0, one beyond a million tiles as there.
    pub fn sample(&self, sampler: &SamplerSpec, uv: Vec2, lod: f32) -> Vec4 {
        // Beyond a million tiles f32 has no fraction of a texel left: bounded, no inf - inf.
        let bounded = |x: f32| finite_or_zero(x).clamp(-1.0e6, 1.0e6);
        let uv = Vec2::new(bounded(uv.x), bounded(uv.y));
        let last = self.levels.len().saturating_sub(1) as f32;
        let lod = finite_or_zero(lod);
        let filter = if lod <= 0.0 { sampler.mag } else { sampler.min };
        let lod = match sampler.mip {
            None => 0.0,
            Some(_) => lod.clamp(0.0, last),
        };
        match sampler.mip {
            Some(Filter::Linear) if lod.fract() > 0.0 => {
                let lo = lod.floor();
                let t = lod - lo;
                let a = self.sample_level(sampler, filter, lo as usize, uv);
                let b =
                    self.sample_level(sampler, filter, (lo as usize + 1).min(last as usize), uv);
                a + (b - a) * t
            }
            // Nearest between levels rounds half down (Vulkan's `ceil(lod + 0.5) - 1`).
            Some(Filter::Nearest) => {
                let level = ((lod + 0.5).ceil() - 1.0).clamp(0.0, last);
                self.sample_level(sampler, filter, level as usize, uv)
            }
            _ => self.sample_level(sampler, filter, lod as usize, uv),
        }
    }

    fn sample_level(&self, sampler: &SamplerSpec, filter: Filter, level: usize, uv: Vec2) -> Vec4 {
        let (w, h) = self.level_size(level);
        let (x, y) = (uv.x * w as f32, uv.y * h as f32);
        match filter {
            Filter::Nearest => {
                let i = wrap(x.floor(), w, sampler.wrap_u);
                let j = wrap(y.floor(), h, sampler.wrap_v);
                self.texel(level, i, j)
            }
            Filter::Linear => {
                let (x, y) = (x - 0.5, y - 0.5);
                let (x0, y0) = (x.floor(), y.floor());
                let (tx, ty) = (x - x0, y - y0);
                let (i0, i1) = (
                    wrap(x0, w, sampler.wrap_u),
                    wrap(x0 + 1.0, w, sampler.wrap_u),
                );
                let (j0, j1) = (
                    wrap(y0, h, sampler.wrap_v),
                    wrap(y0 + 1.0, h, sampler.wrap_v),
                );
                let top = self
                    .texel(level, i0, j0)
                    .lerp(self.texel(level, i1, j0), tx);
                let bottom = self
                    .texel(level, i0, j1)
                    .lerp(self.texel(level, i1, j1), tx);
                top.lerp(bottom, ty)
            }
        }
    }
}

fn finite_or_zero(x: f32) -> f32 {
    if x.is_finite() { x } else { 0.0 }
}

/// Texel index `i` (any integer value) wrapped into `0..n` by `mode`.
fn wrap(i: f32, n: u32, mode: Wrap) -> u32 {
    // Far beyond any texture: the wrap is taken on a bounded value (f32 has no fraction there).
    let i = i.clamp(-1.0e7, 1.0e7) as i64;
    let n = n as i64;
    let w = match mode {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::ClampToEdge => i.clamp(0, n - 1),
        Wrap::MirroredRepeat => {
            let m = i.rem_euclid(2 * n);
            if m < n { m } else { 2 * n - 1 - m }
        }
    };
    w as u32
}

/// One of a material's textures: the image, how it is sampled and its uv transform (glTF's
/// `textureInfo`; only texture coordinate set 0 is read).
#[derive(Clone, Debug, PartialEq)]
pub struct TextureRef {
    /// The texels.
    pub image: Arc<TextureImage>,
    /// The sampler.
    pub sampler: SamplerSpec,
    /// `KHR_texture_transform`.
    pub transform: UvTransform,
}

impl TextureRef {
    /// The texture at glTF uv `uv`, `footprint` = mesh uv units a pixel spans (the level of
    /// detail follows from it, the transform's stretch and the texture's size; [`lod`]).
    pub fn sample(&self, uv: Vec2, footprint: f32) -> Vec4 {
        let at = self.transform.apply(uv);
        let lod = lod(footprint, self.transform.stretch(), &self.image);
        self.image.sample(&self.sampler, at, lod)
    }
}

/// The level of detail of a texture where a pixel spans `footprint` mesh uv units, stretched
/// by `stretch` ([`UvTransform::stretch`]): `log2(footprint * stretch * max(width, height))`.
/// Isotropic, and the same formula in `pbr.wgsl`. Total: 0 or below for a zero footprint,
/// never NaN.
pub fn lod(footprint: f32, stretch: f32, image: &TextureImage) -> f32 {
    let texels = footprint * stretch * image.width.max(image.height) as f32;
    if texels.is_finite() && texels > 0.0 {
        texels.log2().max(-64.0)
    } else if texels.is_finite() {
        -64.0
    } else {
        64.0
    }
}

/// glTF's material factors (each multiplies its texture; without the texture, it is the value).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PbrFactors {
    /// Linear RGBA.
    pub base_color: [f32; 4],
    /// 0 dielectric .. 1 metal.
    pub metallic: f32,
    /// Perceptual roughness.
    pub roughness: f32,
    /// Linear RGB.
    pub emissive: [f32; 3],
    /// The normal texture's x and y scale.
    pub normal_scale: f32,
    /// How much of the occlusion texture applies (0 none, 1 all).
    pub occlusion_strength: f32,
    /// Alpha mode `MASK`'s cutoff (fragments with less alpha are not drawn); `None`: opaque.
    pub alpha_cutoff: Option<f32>,
}

impl Default for PbrFactors {
    /// glTF's defaults: white, fully metallic and rough, no emission, opaque.
    fn default() -> Self {
        PbrFactors {
            base_color: [1.0; 4],
            metallic: 1.0,
            roughness: 1.0,
            emissive: [0.0; 3],
            normal_scale: 1.0,
            occlusion_strength: 1.0,
            alpha_cutoff: None,
        }
    }
}

/// A textured metallic-roughness material.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TexturedPbr {
    /// The factors.
    pub factors: PbrFactors,
    /// RGB base colour (sRGB), A alpha.
    pub base_color: Option<TextureRef>,
    /// G roughness, B metalness (linear).
    pub metallic_roughness: Option<TextureRef>,
    /// Tangent-space normal, `2 rgb - 1` (linear).
    pub normal: Option<TextureRef>,
    /// R occlusion (linear).
    pub occlusion: Option<TextureRef>,
    /// RGB emission (sRGB).
    pub emissive: Option<TextureRef>,
}

/// What a textured material is at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// The GGX parameters.
    pub params: PbrParams,
    /// Coverage (alpha).
    pub alpha: f32,
    /// Emitted radiance (linear RGB).
    pub emissive: [f32; 3],
    /// Occlusion of the environment's light (1: none).
    pub occlusion: f32,
    /// The shading frame in the fragment's tangent frame: the normal texture's normal and a
    /// tangent made perpendicular to it ([`shading_frame`]).
    pub frame: TangentFrame,
}

impl Surface {
    /// Whether alpha mode `MASK` drops the fragment.
    pub fn masked(&self, cutoff: Option<f32>) -> bool {
        cutoff.is_some_and(|c| self.alpha < c)
    }
}

/// The shading frame in tangent coordinates around normal `n` (tangent coordinates, need not be
/// unit): [`TangentFrame::from_normal_tangent`] with the tangent +x. Light and view in the
/// fragment's tangent frame become the shading frame's by its `to_tangent`.
pub fn shading_frame(n: Vec3) -> TangentFrame {
    TangentFrame::from_normal_tangent(n, Vec3::X, 1.0)
}

impl TexturedPbr {
    /// The material at mesh uv `uv_mesh` (the renderer's convention, v up) where a pixel spans
    /// `footprint` mesh uv units. Total: never NaN for finite inputs.
    pub fn surface(&self, uv_mesh: Vec2, footprint: f32) -> Surface {
        let uv = Vec2::new(uv_mesh.x, 1.0 - uv_mesh.y);
        let f = &self.factors;
        let sample = |t: &Option<TextureRef>| t.as_ref().map(|t| t.sample(uv, footprint));
        let base = Vec4::from(f.base_color) * sample(&self.base_color).unwrap_or(Vec4::ONE);
        let mr = sample(&self.metallic_roughness).unwrap_or(Vec4::ONE);
        let emissive =
            Vec3::from(f.emissive) * sample(&self.emissive).map_or(Vec3::ONE, |e| e.truncate());
        let occlusion =
            sample(&self.occlusion).map_or(1.0, |o| 1.0 + f.occlusion_strength * (o.x - 1.0));
        let normal = match sample(&self.normal) {
            Some(t) => {
                let n = t.truncate() * 2.0 - Vec3::ONE;
                Vec3::new(n.x * f.normal_scale, n.y * f.normal_scale, n.z)
            }
            None => Vec3::Z,
        };
        let clean = |x: f32| if x.is_finite() { x } else { 0.0 };
        Surface {
            params: PbrParams {
                base_color: [clean(base.x), clean(base.y), clean(base.z)],
                metallic: clean(f.metallic * mr.z).clamp(0.0, 1.0),
                roughness: clean(f.roughness * mr.y).clamp(0.0, 1.0),
            },
            alpha: clean(base.w),
            emissive: emissive.to_array().map(clean),
            occlusion: clean(occlusion),
            frame: shading_frame(normal),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> TextureImage {
        let rgba = (0..16)
            .map(|i| {
                if (i % 4 + i / 4) % 2 == 0 {
                    [255; 4]
                } else {
                    [0, 0, 0, 255]
                }
            })
            .collect();
        TextureImage::new(4, 4, false, rgba).unwrap()
    }

    #[test]
    fn mips_go_down_to_one_texel_and_average() {
        let t = checker();
        assert_eq!(t.levels.len(), 3);
        assert_eq!(t.levels[2], vec![[128, 128, 128, 255]]);
        // An odd size folds its last row and column in.
        let odd = TextureImage::new(3, 1, false, vec![[0; 4], [30; 4], [90; 4]]).unwrap();
        assert_eq!(odd.levels[1], vec![[40; 4]]);
        assert!(TextureImage::new(2, 2, false, vec![[0; 4]; 3]).is_none());
    }

    #[test]
    fn wrap_modes_fold_indices_into_the_texture() {
        assert_eq!(wrap(-1.0, 4, Wrap::Repeat), 3);
        assert_eq!(wrap(-1.0, 4, Wrap::MirroredRepeat), 0);
        assert_eq!(wrap(5.0, 4, Wrap::MirroredRepeat), 2);
        assert_eq!(wrap(9.0, 4, Wrap::ClampToEdge), 3);
        assert_eq!(
            wrap(f32::MAX, 4, Wrap::Repeat),
            wrap(1.0e7, 4, Wrap::Repeat)
        );
    }

    #[test]
    fn bilinear_sampling_blends_neighbours_and_nearest_does_not() {
        let t = checker();
        let linear = SamplerSpec::default();
        // Between texel centres 0 and 1 of row 0: half white, half black.
        let v = t.sample(&linear, Vec2::new(0.25, 0.125), -1.0);
        assert!((v.x - 0.5).abs() < 1e-6, "{v}");
        let nearest = SamplerSpec {
            mag: Filter::Nearest,
            ..linear
        };
        assert_eq!(t.sample(&nearest, Vec2::new(0.1, 0.1), -1.0).x, 1.0);
        // Far minified, trilinear reads the 1 x 1 level.
        let v = t.sample(
            &SamplerSpec {
                mip: Some(Filter::Linear),
                ..linear
            },
            Vec2::ZERO,
            9.0,
        );
        assert!((v.x - 128.0 / 255.0).abs() < 1e-6);
        // Without mips, level 0 whatever the lod.
        assert!(t.sample(&linear, Vec2::new(0.25, 0.125), 9.0).x > 0.49);
    }

    #[test]
    fn the_transform_follows_khr_texture_transform() {
        let t = UvTransform {
            offset: Vec2::new(0.5, 0.0),
            rotation_rad: std::f32::consts::FRAC_PI_2,
            scale: Vec2::new(2.0, 2.0),
        };
        // The extension's example: rotate (1, 0) by 90° in its convention, giving (0, -1).
        let p = t.apply(Vec2::new(1.0, 0.0));
        assert!((p - Vec2::new(0.5, -2.0)).length() < 1e-6, "{p}");
        assert!((t.stretch() - 2.0).abs() < 1e-6);
        let broken = UvTransform {
            offset: Vec2::NAN,
            rotation_rad: f32::INFINITY,
            scale: Vec2::splat(f32::NAN),
        };
        assert_eq!(broken.apply(Vec2::new(0.3, 0.7)), Vec2::new(0.3, 0.7));
    }

    #[test]
    fn untextured_materials_are_their_factors() {
        let m = TexturedPbr {
            factors: PbrFactors {
                base_color: [0.2, 0.4, 0.6, 0.5],
                metallic: 0.3,
                roughness: 0.7,
                emissive: [1.0, 0.0, 0.5],
                ..Default::default()
            },
            ..Default::default()
        };
        let s = m.surface(Vec2::new(0.3, 0.3), 0.01);
        assert_eq!(s.params.base_color, [0.2, 0.4, 0.6]);
        assert_eq!(
            (s.params.metallic, s.params.roughness, s.alpha),
            (0.3, 0.7, 0.5)
        );
        assert_eq!(s.emissive, [1.0, 0.0, 0.5]);
        assert_eq!(s.frame, TangentFrame::IDENTITY);
        assert!(s.masked(Some(0.6)) && !s.masked(Some(0.5)) && !s.masked(None));
    }

    #[test]
    fn a_normal_texture_tilts_the_shading_frame() {
        // +x tilted: (0.75, 0.5, 0.75) encodes (0.5, 0, 0.5).
        let image = Arc::new(TextureImage::solid([191, 128, 191, 255], false));
        let m = TexturedPbr {
            normal: Some(TextureRef {
                image,
                sampler: SamplerSpec::default(),
                transform: UvTransform::default(),
            }),
            ..Default::default()
        };
        let s = m.surface(Vec2::ZERO, 0.0);
        let n = s.frame.normal;
        assert!(n.x > 0.7 && n.z > 0.7 && n.y.abs() < 0.01, "{n}");
        // Light along the tilted normal is overhead in the shading frame.
        assert!((s.frame.to_tangent(n).z - 1.0).abs() < 1e-6);
    }

    #[test]
    fn levels_of_detail_stay_finite() {
        let t = checker();
        for f in [0.0, -1.0, f32::MIN_POSITIVE, 1e30, f32::MAX] {
            let l = lod(f, 1.0, &t);
            assert!(l.is_finite(), "{f}: {l}");
            assert!(
                t.sample(&SamplerSpec::default(), Vec2::splat(f), l)
                    .is_finite()
            );
        }
        assert_eq!(lod(0.25, 1.0, &t), 0.0);
        // Levels built by hand with too few texels, or none: black, not a panic.
        let broken = TextureImage {
            levels: vec![vec![[9; 4]]],
            ..t.clone()
        };
        assert!(
            broken
                .sample(&SamplerSpec::default(), Vec2::splat(0.7), 0.0)
                .is_finite()
        );
        let empty = TextureImage {
            levels: Vec::new(),
            ..t
        };
        assert_eq!(
            empty.sample(&SamplerSpec::default(), Vec2::ZERO, 3.0),
            Vec4::ZERO
        );
    }
}
