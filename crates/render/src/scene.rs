//! What the renderer draws: objects (a mesh, a transform, a material), lights, an environment,
//! a perspective camera, and the render options (sampling modes, tone mapping, exposure, MSAA).

use crate::mesh::Mesh;
use btf_core::bc::BlockFormat;
use btf_core::environment::{Environment, EnvironmentLight};
use btf_core::factor::FactorisedBtf;
pub use btf_core::light::Emitter;
use btf_core::pbr_texture::TexturedPbr;
use btf_core::sampler::SampleOptions;
use btf_core::tonemap::ToneMap;
use btf_core::{AnyMaterial, MaterialInfo, SliceSource};
use glam::{Mat4, Vec3};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// A perspective camera (right-handed, y up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub position: Vec3,
    /// Point looked at.
    pub target: Vec3,
    /// Up direction.
    pub up: Vec3,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f32,
    /// Near plane distance.
    pub near: f32,
    /// Far plane distance.
    pub far: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            position: Vec3::new(0.0, 1.5, 2.0),
            target: Vec3::ZERO,
            up: Vec3::Y,
            fov_y_deg: 45.0,
            near: 0.05,
            far: 100.0,
        }
    }
}

impl Camera {
    /// Clip from world for an image of `aspect` = width / height (WebGPU clip space: depth 0..1,
    /// y up). Total: a degenerate camera (target at the eye, up along the view, non-finite
    /// values) gets substitutes instead of a NaN matrix.
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let eye = if self.position.is_finite() {
            self.position
        } else {
            Vec3::ZERO
        };
        let forward = (self.target - eye).try_normalize().unwrap_or(-Vec3::Z);
        let up = self.up.try_normalize().unwrap_or(Vec3::Y);
        let up = if forward.cross(up).length_squared() < 1e-8 {
            if forward.y.abs() < 0.9 {
                Vec3::Y
            } else {
                Vec3::Z
            }
        } else {
            up
        };
        let view = glam::camera::rh::view::look_to_mat4(eye, forward, up);
        let finite_or = |x: f32, d: f32| if x.is_finite() { x } else { d };
        let fov = finite_or(self.fov_y_deg, 45.0)
            .to_radians()
            .clamp(0.01, 3.1);
        let near = finite_or(self.near, 0.05).max(1e-6);
        let far = finite_or(self.far, 100.0).max(near * 2.0);
        let aspect = finite_or(aspect, 1.0).max(1e-6);
        glam::camera::rh::proj::directx::perspective(fov, aspect, near, far) * view
    }
}

/// A light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Type and placement (btf-core's, which its CPU twin evaluates).
    pub kind: Emitter,
    /// Linear RGB colour.
    pub color: Vec3,
    /// Intensity (irradiance for directional lights, intensity at 1 unit for point/spot).
    pub intensity: f32,
}

impl Light {
    /// A white directional light coming *from* the given polar/azimuth (degrees) in a y-up world
    /// (azimuth from +x towards -z, so a plane's tangent frame sees the same angles).
    pub fn directional_from(polar_deg: f32, azimuth_deg: f32, intensity: f32) -> Light {
        let (p, a) = (polar_deg.to_radians(), azimuth_deg.to_radians());
        let towards = Vec3::new(p.sin() * a.cos(), p.cos(), -p.sin() * a.sin());
        Light {
            kind: Emitter::Directional {
                direction: -towards,
            },
            color: Vec3::ONE,
            intensity,
        }
    }
}

static NEXT_MATERIAL_ID: AtomicU64 = AtomicU64::new(1);

/// A material's identity: the renderer keys the material's GPU data by it. Every material made
/// gets a new one; clones of a material share it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MaterialId(u64);

impl MaterialId {
    fn next() -> MaterialId {
        MaterialId(NEXT_MATERIAL_ID.fetch_add(1, Ordering::Relaxed))
    }
}

/// A BTF material: where its slices come from, and its description. Slices are loaded by the
/// renderer when (and only when) a scene needs them.
pub struct BtfMaterial {
    id: MaterialId,
    /// A name for logs and the UI.
    pub name: String,
    /// Where slices come from (a package, a UTIA-style directory, the generator).
    pub source: Arc<dyn SliceSource + Send + Sync>,
    /// Mesh uv times this is BTF uv (tiling).
    pub uv_scale: f32,
    /// Slices uploaded block-compressed in this format (encoded on the loader thread), or RGBA
    /// (`None`, and the fallback where the device or the material cannot take the format).
    pub block_format: Option<BlockFormat>,
}

impl std::fmt::Debug for BtfMaterial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BtfMaterial")
            .field("id", &self.id)
            .field("name", &self.name)
            .field("block_format", &self.block_format)
            .finish()
    }
}

impl BtfMaterial {
    /// A material over `source`.
    pub fn new(
        name: impl Into<String>,
        source: Arc<dyn SliceSource + Send + Sync>,
        uv_scale: f32,
    ) -> Arc<BtfMaterial> {
        Self::encoded(name, source, uv_scale, None)
    }

    /// A material over `source` whose slices the GPU holds block-compressed in `block_format`
    /// (RGBA for `None`).
    pub fn encoded(
        name: impl Into<String>,
        source: Arc<dyn SliceSource + Send + Sync>,
        uv_scale: f32,
        block_format: Option<BlockFormat>,
    ) -> Arc<BtfMaterial> {
        Arc::new(BtfMaterial {
            id: MaterialId::next(),
            name: name.into(),
            source,
            uv_scale,
            block_format,
        })
    }

    /// A unique id (the renderer keys its GPU data by it).
    pub fn id(&self) -> MaterialId {
        self.id
    }

    /// The description of the material.
    pub fn info(&self) -> &MaterialInfo {
        self.source.info()
    }
}

/// A factorised BTF material: every light direction resident at once (btf-core's `factor`).
pub struct FactorisedMaterial {
    id: MaterialId,
    /// A name for logs and the UI.
    pub name: String,
    /// The factors.
    pub btf: Arc<FactorisedBtf>,
    /// Mesh uv times this is BTF uv (tiling).
    pub uv_scale: f32,
}

impl std::fmt::Debug for FactorisedMaterial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FactorisedMaterial")
            .field("id", &self.id)
            .field("name", &self.name)
            .field("rank", &self.btf.rank())
            .finish()
    }
}

impl FactorisedMaterial {
    /// A material over `btf`.
    pub fn new(
        name: impl Into<String>,
        btf: Arc<FactorisedBtf>,
        uv_scale: f32,
    ) -> Arc<FactorisedMaterial> {
        Arc::new(FactorisedMaterial {
            id: MaterialId::next(),
            name: name.into(),
            btf,
            uv_scale,
        })
    }

    /// A unique id (the renderer keys its GPU data by it).
    pub fn id(&self) -> MaterialId {
        self.id
    }
}

/// A textured metallic-roughness material (glTF's): btf-core's twin holds its factors and
/// textures, which the renderer uploads once per material.
#[derive(Debug)]
pub struct TexturedMaterial {
    id: MaterialId,
    /// A name for logs and the UI.
    pub name: String,
    /// Factors and textures.
    pub pbr: TexturedPbr,
}

impl TexturedMaterial {
    /// A material of `pbr`.
    pub fn new(name: impl Into<String>, pbr: TexturedPbr) -> Arc<TexturedMaterial> {
        Arc::new(TexturedMaterial {
            id: MaterialId::next(),
            name: name.into(),
            pbr,
        })
    }

    /// A unique id (the renderer keys its textures by it).
    pub fn id(&self) -> MaterialId {
        self.id
    }
}

/// What an object is made of.
#[derive(Clone, Debug)]
pub enum Material {
    /// A measured material (light slices streamed in as the scene needs them).
    Btf(Arc<BtfMaterial>),
    /// A factorised measured material (every light resident).
    Factorised(Arc<FactorisedMaterial>),
    /// GGX metallic-roughness (the conventional reference).
    Pbr {
        /// Linear base colour.
        base_color: Vec3,
        /// 0 dielectric .. 1 metal.
        metallic: f32,
        /// Perceptual roughness.
        roughness: f32,
    },
    /// GGX metallic-roughness with glTF's textures, emission, normal map and alpha mask.
    Textured(Arc<TexturedMaterial>),
    /// A material that failed to load: drawn in loud magenta; the reason is logged.
    Missing(String),
}

impl Material {
    /// How an opened material file is drawn, named `name`, its mesh uv times `uv_scale` being
    /// BTF uv: factorised packages and Bonn `.btf` files from their factors (every light
    /// resident), image packages (a block-compressed one in its stored format), UTIA-style
    /// folders and Bonn's zip archives from their streamed light slices.
    pub fn opened(name: String, material: AnyMaterial, uv_scale: f32) -> Material {
        match material {
            AnyMaterial::Factorised(f) | AnyMaterial::Dfmf(f) => {
                Material::Factorised(FactorisedMaterial::new(name, Arc::new(f), uv_scale))
            }
            AnyMaterial::Package(p) => {
                let block_format = p.block_format();
                Material::Btf(BtfMaterial::encoded(
                    name,
                    Arc::new(p),
                    uv_scale,
                    block_format,
                ))
            }
            AnyMaterial::Images(d) => Material::Btf(BtfMaterial::new(name, Arc::new(d), uv_scale)),
        }
    }
}

/// One drawable.
#[derive(Clone, Debug)]
pub struct Object {
    /// Geometry.
    pub mesh: Arc<Mesh>,
    /// World from model.
    pub transform: Mat4,
    /// Material.
    pub material: Material,
}

/// Render options: btf-core's sampling choices (the CPU twin takes the same value), and what
/// only the GPU path has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Angular modes, spatial filter and horizon policies, as in btf-core's reference sampler.
    pub sampling: SampleOptions,
    /// The lookup maps' tap threshold τ (`btf_core::angular_map::MapSpec::tap_threshold`): 0 is
    /// the exact interpolation; above it, taps lighter than τ drop out (fewer fetches, a measured
    /// error).
    pub tap_threshold: f32,
    /// The thesis's "simple view vector": the view direction from the scene origin to the camera
    /// for every fragment, instead of from the fragment.
    pub simple_view_vector: bool,
    /// Tone curve.
    pub tone_map: ToneMap,
    /// Exposure multiplier.
    pub exposure: f32,
    /// MSAA samples (1 or 4).
    pub msaa_samples: u32,
    /// GPU memory for resident light slices, bytes: the scene's, shared by its image BTFs
    /// (`btf_core::residency::share_budget`).
    pub slice_budget_bytes: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            sampling: SampleOptions::default(),
            tap_threshold: 0.0,
            simple_view_vector: false,
            tone_map: ToneMap::None,
            exposure: 1.0,
            msaa_samples: 1,
            slice_budget_bytes: 512 << 20,
        }
    }
}

/// Image-based light: an environment around the scene, lighting it and (optionally) drawn
/// behind it.
#[derive(Clone)]
pub struct SceneEnvironment {
    /// The environment (uploaded once per `Arc`).
    pub map: Arc<Environment>,
    /// Rotation, intensity and the BTF sum's mode (btf-core's, which the CPU twin takes too).
    pub light: EnvironmentLight,
    /// Drawn as the background (black otherwise).
    pub background: bool,
    /// The background's mip level (0 sharp; higher blurs it).
    pub background_lod: f32,
}

impl SceneEnvironment {
    /// `map` lighting the scene in exact mode, drawn sharp as the background.
    pub fn new(map: Arc<Environment>) -> SceneEnvironment {
        SceneEnvironment {
            map,
            light: EnvironmentLight::default(),
            background: true,
            background_lod: 0.0,
        }
    }
}

impl std::fmt::Debug for SceneEnvironment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneEnvironment")
            .field("map", &self.map.name)
            .field("light", &self.light)
            .field("background", &self.background)
            .field("background_lod", &self.background_lod)
            .finish()
    }
}

/// A scene.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Drawables.
    pub objects: Vec<Object>,
    /// Lights (the first eight are used).
    pub lights: Vec<Light>,
    /// The environment, if any (lighting every material that takes it, with the lights).
    pub environment: Option<SceneEnvironment>,
    /// Camera.
    pub camera: Camera,
    /// Options.
    pub options: RenderOptions,
}
