//! Synthetic measured materials with ground truth: a virtual capture rig that photographs a
//! procedural surface patch from any light and view direction.
//!
//! The rig: a tileable height field with per-point albedo and a Lambert + anisotropic GGX BRDF
//! ([`surface`]), an orthographic camera from the view direction and a directional light. Images
//! are rectified to the surface plane, as measured BTFs are: pixel (x, y) shows what the camera
//! ray through reference point (x, y) hits first, so parallax, masking and self-shadowing (a
//! shadow ray towards the light) appear as in real data. Each pixel averages a few rays over its
//! footprint (more for smaller images) so that images at any resolution are antialiased alike.
//!
//! [`Generator::value`] can be evaluated at **any** continuous light and view direction: the
//! ground truth that accuracy figures are measured against. [`capture`] and [`SynthSource`]
//! produce btf-core materials from it, in parallel over images (rayon), slice by slice.
//!
//! Light and view are clamped to the hemisphere; views are evaluated no lower than 88° from the
//! normal (a camera on the horizon sees nothing of a height field).

pub mod materials;
pub mod surface;

use crate::direction::Dir;
use crate::error::BtfError;
use crate::layout::{Layout, LayoutSpec, UniformGrid};
use crate::material::{Btf, Encoding, LightSlice, MaterialInfo, SliceSource};
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, Mutex, OnceLock};
use surface::{ShadowMap, Surface, reflected};

/// Resolution of the tabulated surfaces (independent of the image size, so 128 and 256 pixel
/// captures show the same sample).
const SURFACE_GRID: usize = 512;
/// Lowest view elevation evaluated: cos(88.3°).
const MIN_VIEW_Z: f32 = 0.03;

/// The procedural samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MaterialKind {
    /// Plain-weave fabric, two thread colours, anisotropic fibres.
    Fabric,
    /// Tall grass blades with deep self-shadowing (captured on the thesis's 16 x 8 grid, 55°).
    Grass,
    /// Flat cells labelled with their light and view index ("L12 / V34").
    Test,
    /// Leather grain: raised cells between creases.
    Leather,
}

impl MaterialKind {
    /// All kinds.
    pub const ALL: [MaterialKind; 4] = [
        MaterialKind::Fabric,
        MaterialKind::Grass,
        MaterialKind::Test,
        MaterialKind::Leather,
    ];

    /// The layout this material is captured on by default (light and view): the thesis's
    /// 16 x 8 grid to 55° for grass, UTIA 81 otherwise.
    pub fn default_layout(self) -> LayoutSpec {
        match self {
            MaterialKind::Grass => LayoutSpec::Uniform(UniformGrid::THESIS_GRASS),
            _ => LayoutSpec::Utia81,
        }
    }
}

impl fmt::Display for MaterialKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MaterialKind::Fabric => "fabric",
            MaterialKind::Grass => "grass",
            MaterialKind::Test => "test",
            MaterialKind::Leather => "leather",
        })
    }
}

impl FromStr for MaterialKind {
    type Err = crate::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MaterialKind::ALL
            .into_iter()
            .find(|k| k.to_string() == s)
            .ok_or_else(|| crate::UnknownName::new("material", s, "fabric, grass, test or leather"))
    }
}

/// How many shadow maps a generator keeps (a few per thread of a parallel capture).
const SHADOW_MAP_CACHE: usize = 8;

/// What every ray of one (light, view) image shares: the rig's vectors, the light's shadow map
/// and, for the test pattern, the indices it prints (a nearest-direction search per image, not per
/// ray).
struct ImageLighting {
    light: Vec3,
    view: Vec3,
    shadows: Arc<ShadowMap>,
    labels: (u32, u32),
}

/// Evaluates a synthetic material at any light and view direction.
pub struct Generator {
    kind: MaterialKind,
    surface: Surface,
    /// Layouts whose nearest indices the test pattern prints.
    labels: (Arc<Layout>, Arc<Layout>),
    /// Recently used shadow maps, most recent first, keyed by the light vector's bits.
    shadow_maps: Mutex<Vec<([u32; 3], Arc<ShadowMap>)>>,
    rays_override: Option<u32>,
}

impl Generator {
    /// Builds the sample of `kind` for `seed` (tabulates its surface; ~0.1-0.5 s).
    ///
    /// # Panics
    ///
    /// Never: the `expect` is on building `kind`'s default layout (UTIA or the thesis's 16 x 8
    /// grid), a fixed layout that is always valid.
    #[expect(
        clippy::expect_used,
        reason = "the built-in layouts are valid (tested)"
    )]
    pub fn new(kind: MaterialKind, seed: u64) -> Generator {
        let seed = (seed ^ (seed >> 32)) as u32;
        let surface = match kind {
            MaterialKind::Fabric => {
                Surface::tabulate(SURFACE_GRID, |x, y| materials::fabric(x, y, seed))
            }
            MaterialKind::Grass => {
                let meadow = materials::meadow(seed);
                Surface::tabulate(SURFACE_GRID, |x, y| materials::grass(x, y, &meadow, seed))
            }
            MaterialKind::Leather => {
                Surface::tabulate(SURFACE_GRID, |x, y| materials::leather(x, y, seed))
            }
            MaterialKind::Test => Surface::tabulate(1, |_, _| surface::SurfacePoint::default()),
        };
        let layout = Layout::shared(&kind.default_layout()).expect("built-in layouts are valid");
        Generator {
            kind,
            surface,
            labels: (layout.clone(), layout),
            shadow_maps: Mutex::new(Vec::new()),
            rays_override: None,
        }
    }

    /// Sets the light and view layouts whose indices the test pattern shows.
    pub fn with_label_layouts(mut self, light: Arc<Layout>, view: Arc<Layout>) -> Generator {
        self.labels = (light, view);
        self
    }

    /// Which sample this is.
    pub fn kind(&self) -> MaterialKind {
        self.kind
    }

    /// The light as the rig uses it: on or above the horizon.
    fn light_vector(light: Dir) -> Vec3 {
        light.clamped_to_hemisphere().vec()
    }

    /// The view as the rig uses it: above the horizon, at most ~88.3° from the normal.
    fn view_vector(view: Dir) -> Vec3 {
        let v = view.clamped_to_hemisphere().vec();
        if v.z >= MIN_VIEW_Z {
            return v;
        }
        let side = v.truncate().try_normalize().unwrap_or(Vec2::X);
        (side * (1.0 - MIN_VIEW_Z * MIN_VIEW_Z).sqrt()).extend(MIN_VIEW_Z)
    }

    /// The shadow map of `light` (cached).
    fn shadow_map(&self, light: Vec3) -> Arc<ShadowMap> {
        let key = light.to_array().map(f32::to_bits);
        let lock = || self.shadow_maps.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(found) = lock().iter().find(|(k, _)| *k == key) {
            return found.1.clone();
        }
        let map = Arc::new(self.surface.shadow_map(light));
        let mut cache = lock();
        cache.insert(0, (key, map.clone()));
        cache.truncate(SHADOW_MAP_CACHE);
        map
    }

    /// Where the camera ray through `uv` meets the sample.
    fn hit(&self, view: Vec3, uv: Vec2) -> Vec3 {
        self.surface.primary_hit(uv.x, uv.y, view)
    }

    /// What every ray of one (light, view) image shares, found once per image.
    fn lighting(&self, light: Dir, view: Dir) -> ImageLighting {
        let (light, view) = (Generator::light_vector(light), Generator::view_vector(view));
        let labels = if self.kind == MaterialKind::Test {
            (
                self.labels.0.nearest(Dir::new(light)),
                self.labels.1.nearest(Dir::new(view)),
            )
        } else {
            (0, 0)
        };
        ImageLighting {
            light,
            view,
            shadows: self.shadow_map(light),
            labels,
        }
    }

    /// Radiance leaving `hit` towards the image's view under its light.
    fn shade(&self, lit: &ImageLighting, hit: Vec3) -> [f32; 3] {
        let (light, view) = (lit.light, lit.view);
        if self.kind == MaterialKind::Test {
            return Generator::test_value(lit, hit.truncate());
        }
        let s = &self.surface;
        let point = s.point(hit.x, hit.y);
        let visibility = s.visibility(&lit.shadows, hit.x, hit.y);
        let direct = if visibility > 0.0 {
            reflected(&point, s.normal(hit.x, hit.y), light, view).map(|c| c * visibility)
        } else {
            [0.0; 3]
        };
        // A little light bounced from the surroundings, stronger on high points; it scales with
        // the light's elevation so that a light at the horizon gives black.
        let height = if s.max_height() > 0.0 {
            hit.z / s.max_height()
        } else {
            1.0
        };
        let ambient = 0.05 * light.z.max(0.0) * (0.3 + 0.7 * height);
        [0, 1, 2].map(|k| direct[k] + ambient * point.albedo[k])
    }

    /// Reflected radiance (linear RGB) for the single camera ray through `uv` (bottom-left
    /// origin, periodic): the exact value, no pixel footprint.
    pub fn value(&self, light: Dir, view: Dir, uv: Vec2) -> [f32; 3] {
        let lit = self.lighting(light, view);
        self.shade(&lit, self.hit(lit.view, uv))
    }

    fn test_value(lit: &ImageLighting, uv: Vec2) -> [f32; 3] {
        let (light, view) = (lit.light, lit.view);
        match materials::test_label(uv.x, uv.y, lit.labels.0, lit.labels.1) {
            1 => [0.9, 0.9, 0.9],
            -1 => [0.02, 0.02, 0.02],
            _ => {
                // The background varies continuously with both directions, so interpolation
                // between neighbouring images is visible as a blend.
                let cos_between = light.x * view.x + light.y * view.y;
                [
                    0.05 + 0.3 * (1.0 - light.z.clamp(0.0, 1.0)),
                    0.05 + 0.3 * (1.0 - view.z.clamp(0.0, 1.0)),
                    0.12 + 0.1 * (cos_between + 1.0),
                ]
            }
        }
    }

    /// Rays per pixel side at `resolution`: about 256 rays across the patch, 1 to 4 per pixel,
    /// unless set with [`Generator::with_rays_per_pixel_side`].
    pub fn rays_per_pixel_side(&self, resolution: u32) -> u32 {
        self.rays_override
            .unwrap_or((256 / resolution.max(1)).clamp(1, 4))
    }

    /// Uses `n x n` rays per pixel at every resolution (1: fastest, aliased fine detail). The
    /// ground truth of such a generator is its own: compare captures only with truths of the same
    /// setting.
    pub fn with_rays_per_pixel_side(mut self, n: u32) -> Generator {
        self.rays_override = Some(n.clamp(1, 8));
        self
    }

    /// The ray positions of the pixel footprint centred at `uv` in a `resolution`-sized image.
    fn footprint(&self, uv: Vec2, resolution: u32) -> impl Iterator<Item = Vec2> + use<> {
        let n = self.rays_per_pixel_side(resolution);
        let size = 1.0 / resolution.max(1) as f32;
        (0..n * n).map(move |k| {
            let (i, j) = (k % n, k / n);
            let offset = Vec2::new(
                (i as f32 + 0.5) / n as f32 - 0.5,
                (j as f32 + 0.5) / n as f32 - 0.5,
            );
            uv + offset * size
        })
    }

    /// Centre of pixel `(column, row_from_top)` of a `resolution`-sized image.
    fn pixel_centre(index: usize, resolution: u32) -> Vec2 {
        let res = resolution as usize;
        let (col, row) = (index % res, index / res);
        Vec2::new(
            (col as f32 + 0.5) / res as f32,
            1.0 - (row as f32 + 0.5) / res as f32,
        )
    }

    /// The value of the pixel of a `resolution`-sized image whose footprint is centred at `uv`:
    /// the mean of the rays over the footprint ([`Generator::rays_per_pixel_side`]). At a pixel
    /// centre this is exactly what a capture at that resolution stores (before encoding).
    pub fn pixel(&self, light: Dir, view: Dir, uv: Vec2, resolution: u32) -> [f32; 3] {
        let lit = self.lighting(light, view);
        let hits: Vec<Vec3> = self
            .footprint(uv, resolution)
            .map(|p| self.hit(lit.view, p))
            .collect();
        self.average(&lit, &hits)
    }

    fn average(&self, lit: &ImageLighting, hits: &[Vec3]) -> [f32; 3] {
        let mut acc = [0.0f32; 3];
        for &hit in hits {
            let c = self.shade(lit, hit);
            for k in 0..3 {
                acc[k] += c[k];
            }
        }
        acc.map(|c| c / hits.len() as f32)
    }

    /// Every camera-ray hit of a `resolution`-sized image seen from `view`, pixel by pixel (rows
    /// top-down), footprint rays consecutive. Depends on the view only, so a capture computes it
    /// once per view and reuses it for every light.
    pub fn view_hits(&self, view: Dir, resolution: u32) -> Vec<Vec3> {
        let v = Generator::view_vector(view);
        let pixels = (resolution * resolution) as usize;
        (0..pixels)
            .into_par_iter()
            .flat_map_iter(|i| {
                self.footprint(Generator::pixel_centre(i, resolution), resolution)
                    .map(move |p| self.hit(v, p))
            })
            .collect()
    }

    /// Shades the hits of [`Generator::view_hits`] under `light`: linear RGB per pixel.
    pub fn shade_image(
        &self,
        light: Dir,
        view: Dir,
        hits: &[Vec3],
        resolution: u32,
    ) -> Vec<[f32; 3]> {
        let lit = self.lighting(light, view);
        let rays = (self.rays_per_pixel_side(resolution).pow(2)) as usize;
        hits.chunks(rays).map(|h| self.average(&lit, h)).collect()
    }

    /// The ground truth image at any light and view direction (linear f32, rows top-down).
    pub fn render(&self, light: Dir, view: Dir, resolution: u32) -> crate::codec::RgbImage {
        let hits = self.view_hits(view, resolution);
        let pixels = self.shade_image(light, view, &hits, resolution);
        crate::codec::RgbImage {
            width: resolution,
            height: resolution,
            data: crate::material::SliceData::LinearF32(pixels.into_iter().flatten().collect()),
        }
    }
}

/// A synthetic material as a [`SliceSource`]: slices are rendered when loaded, so a scene that
/// needs three light directions renders three slices. Camera-ray hits are kept per view (they
/// do not depend on the light): about 12 bytes x 65 536 rays per view image.
pub struct SynthSource {
    generator: Generator,
    info: MaterialInfo,
    light_layout: Arc<Layout>,
    view_layout: Arc<Layout>,
    view_hits: Vec<OnceLock<Vec<Vec3>>>,
}

impl SynthSource {
    /// A source for `kind` captured on the given layouts at `resolution`, stored as `encoding`.
    ///
    /// # Errors
    ///
    /// [`BtfError::BadInput`] naming the material (as [`Btf::new`]): [`crate::Problem::Layout`]
    /// when `light_layout` or `view_layout` cannot be built, [`crate::Problem::AbsurdDimensions`]
    /// when `resolution` is 0 or over [`crate::material::MAX_IMAGE_SIZE`].
    pub fn new(
        kind: MaterialKind,
        seed: u64,
        light_layout: LayoutSpec,
        view_layout: LayoutSpec,
        resolution: u32,
        encoding: Encoding,
    ) -> Result<SynthSource, BtfError> {
        let info = MaterialInfo {
            name: format!("synthetic {kind}"),
            light_layout,
            view_layout,
            image_width: resolution,
            image_height: resolution,
            encoding,
        };
        // Validates the layouts and size.
        let btf = Btf::new(info.clone())?;
        let (light_layout, view_layout) = (btf.light_layout().clone(), btf.view_layout().clone());
        let generator = Generator::new(kind, seed)
            .with_label_layouts(light_layout.clone(), view_layout.clone());
        let view_hits = (0..view_layout.len()).map(|_| OnceLock::new()).collect();
        Ok(SynthSource {
            generator,
            info,
            light_layout,
            view_layout,
            view_hits,
        })
    }

    /// The generator (the ground truth).
    pub fn generator(&self) -> &Generator {
        &self.generator
    }

    /// Uses `n x n` rays per pixel ([`Generator::with_rays_per_pixel_side`]): the viewer's
    /// built-ins use 1 to appear quickly on a cold cache.
    pub fn with_rays_per_pixel_side(mut self, n: u32) -> SynthSource {
        self.generator = self.generator.with_rays_per_pixel_side(n);
        self.view_hits = (0..self.view_layout.len())
            .map(|_| OnceLock::new())
            .collect();
        self
    }
}

impl SliceSource for SynthSource {
    fn info(&self) -> &MaterialInfo {
        &self.info
    }

    fn load_slice(&self, light: u32) -> Result<LightSlice, BtfError> {
        if light as usize >= self.light_layout.len() {
            return Err(BtfError::LightOutOfRange {
                light,
                count: self.light_layout.len(),
            });
        }
        let light_dir = self.light_layout.directions()[light as usize].to_dir();
        let res = self.info.image_width;
        let images: Vec<Vec<[f32; 3]>> = (0..self.view_layout.len())
            .into_par_iter()
            .map(|v| {
                let view_dir = self.view_layout.directions()[v].to_dir();
                let hits =
                    self.view_hits[v].get_or_init(|| self.generator.view_hits(view_dir, res));
                self.generator.shade_image(light_dir, view_dir, hits, res)
            })
            .collect();
        let mut slice = LightSlice::zeroed(self.info.encoding, images.len() as u32, res, res);
        for (view, pixels) in images.iter().enumerate() {
            for (i, rgb) in pixels.iter().enumerate() {
                let (col, row) = (i as u32 % res, i as u32 / res);
                slice.set_texel(view as u32, col, row, *rgb);
            }
        }
        Ok(slice)
    }
}

/// Captures the given light slices of a synthetic material into memory.
///
/// # Errors
///
/// [`BtfError::LightOutOfRange`] when one of `lights` is beyond the source's light layout.
pub fn capture(source: &SynthSource, lights: &[u32]) -> Result<Btf, BtfError> {
    Btf::from_source(source, lights)
}

#[cfg(test)]
mod tests;
