//! Everything the user can set, and how it becomes a renderer scene. The window and the headless
//! `--screenshot` mode build their scenes through [`ViewerSettings::scene`], so what the UI changes
//! reaches the renderer the same way in both.

use crate::camera::OrbitCamera;
pub use crate::materials::EnvironmentChoice;
use crate::materials::{MaterialChoice, MaterialLibrary};
use btf_core::bc::BlockFormat;
use btf_core::environment::{EnvironmentLight, EnvironmentMode};
use glam::Vec3;
use render::demo::DemoScene;
use render::{Emitter, Light, Material, RenderOptions, Scene, SceneEnvironment};

/// How the environment is set up in the UI.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentSettings {
    /// Which one.
    pub choice: EnvironmentChoice,
    /// Rotation, intensity, and exact, progressive or fitted sums.
    pub light: EnvironmentLight,
    /// Drawn behind the scene.
    pub background: bool,
    /// The background's blur (mip level).
    pub background_lod: f32,
}

impl Default for EnvironmentSettings {
    fn default() -> Self {
        EnvironmentSettings {
            choice: EnvironmentChoice::DEFAULT,
            // Fitted: about a tenth of exact mode's cost, and against the ground truth about
            // as close (docs/environment.md).
            light: EnvironmentLight {
                mode: EnvironmentMode::Fitted,
                ..EnvironmentLight::default()
            },
            background: true,
            background_lod: 0.0,
        }
    }
}

/// How one light is set up in the UI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSettings {
    /// 0 directional, 1 point, 2 spot.
    pub kind: LightType,
    /// Direction the light comes from: polar angle from +y, degrees.
    pub polar_deg: f32,
    /// Direction the light comes from: azimuth from +x towards -z, degrees.
    pub azimuth_deg: f32,
    /// Distance of point and spot lights from the origin.
    pub distance: f32,
    /// Linear RGB.
    pub color: [f32; 3],
    /// Intensity.
    pub intensity: f32,
    /// Spot cone half-angle, degrees.
    pub cone_deg: f32,
}

/// Light types.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightType {
    /// Parallel light.
    Directional,
    /// Point light.
    Point,
    /// Spot light aimed at the origin.
    Spot,
}

impl Default for LightSettings {
    fn default() -> Self {
        LightSettings {
            kind: LightType::Directional,
            polar_deg: 35.0,
            azimuth_deg: 50.0,
            distance: 2.5,
            color: [1.0; 3],
            intensity: 1.0,
            cone_deg: 25.0,
        }
    }
}

impl LightSettings {
    /// The renderer's light.
    pub fn light(&self) -> Light {
        let d = Light::directional_from(self.polar_deg, self.azimuth_deg, 1.0);
        let Emitter::Directional { direction } = d.kind else {
            unreachable!()
        };
        let position = -direction * self.distance;
        // Point and spot intensities are per unit distance: scale so a light at `distance` gives
        // the same irradiance at the origin as a directional one of the same intensity.
        let at_distance = self.intensity * self.distance * self.distance;
        let (kind, intensity) = match self.kind {
            LightType::Directional => (Emitter::Directional { direction }, self.intensity),
            LightType::Point => (Emitter::Point { position }, at_distance),
            LightType::Spot => (
                Emitter::Spot {
                    position,
                    direction,
                    inner_deg: self.cone_deg * 0.7,
                    outer_deg: self.cone_deg,
                },
                at_distance,
            ),
        };
        Light {
            kind,
            color: Vec3::from(self.color),
            intensity,
        }
    }
}

/// The viewer's state that defines the picture.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewerSettings {
    /// Which demo.
    pub scene: DemoScene,
    /// Which material (ignored by the PBR demo).
    pub material: MaterialChoice,
    /// Lights (at most 8).
    pub lights: Vec<LightSettings>,
    /// Sampling, tone mapping, exposure, MSAA, budget.
    pub options: RenderOptions,
    /// The camera.
    pub camera: OrbitCamera,
    /// Image materials' slices block-compressed on the GPU in this format (`None`: as stored,
    /// RGBA or a block-compressed package's format).
    pub block_format: Option<BlockFormat>,
    /// The environment (every scene takes it).
    pub environment: EnvironmentSettings,
    /// Draw from the scene's own camera (a glTF scene's, the showroom's) instead of `camera`,
    /// until the user moves it ([`ViewerSettings::leave_scene_camera`]).
    pub scene_camera: bool,
}

impl Default for ViewerSettings {
    /// The default scene: the synthetic fabric on the plane under a directional light.
    fn default() -> Self {
        ViewerSettings {
            scene: DemoScene::Plane,
            material: MaterialChoice::Builtin(btf_core::synth::MaterialKind::Fabric),
            lights: vec![LightSettings::default()],
            options: RenderOptions::default(),
            camera: OrbitCamera::default(),
            block_format: None,
            environment: EnvironmentSettings::default(),
            scene_camera: false,
        }
    }
}

impl ViewerSettings {
    /// Shows `scene`. A scene with its own lights and camera (a glTF file, the showroom) is
    /// drawn from its camera under its lights, the user's lights (none at first) on top.
    pub fn open_scene(&mut self, scene: DemoScene) {
        let own = matches!(scene, DemoScene::Gltf(_) | DemoScene::Showroom);
        if own {
            self.lights.clear();
        }
        self.scene_camera = own;
        self.scene = scene;
    }

    /// Leaves the scene's own camera for the orbit camera, starting where `shown` (the camera
    /// last drawn) is, so that the user's first move starts from what they see.
    pub fn leave_scene_camera(&mut self, shown: &render::Camera) {
        if self.scene_camera {
            self.camera = OrbitCamera::looking(shown.position, shown.target);
            self.scene_camera = false;
        }
    }

    /// The renderer's scene, and the problems met building it (a mesh or material that failed,
    /// replaced by a fallback; what a glTF scene left out).
    pub fn scene(&self, library: &mut MaterialLibrary) -> (Scene, Vec<String>) {
        let mut problems = Vec::new();
        let material = if self.scene.takes_material() {
            let mut material = library.get(&self.material, self.block_format);
            if self.environment.choice != EnvironmentChoice::None {
                material = library.under_environment(&self.material, material);
            }
            if let Material::Missing(why) = &material {
                problems.push(format!("material {}: {why}", self.material.label()));
            }
            material
        } else {
            Material::Missing("not drawn".into())
        };
        let block_format = self.block_format;
        let (mut scene, problem) = match &self.scene {
            // Read once (the renderer keys GPU data by its materials).
            DemoScene::Gltf(path) => match library.gltf_scene(path) {
                Ok(g) => (render::demo::from_gltf(&g, self.options), Vec::new()),
                Err(why) => (render::demo::unreadable(&why, self.options), vec![why]),
            },
            which => render::demo::scene_with(which, material, self.options, &mut |kind| {
                library.get(&MaterialChoice::Builtin(kind), block_format)
            }),
        };
        problems.extend(problem);
        let user = self.lights.iter().map(LightSettings::light);
        if self.scene.takes_material() || self.scene == DemoScene::Pbr {
            scene.lights = user.collect();
        } else {
            // The scene's own lights, the user's on top; a scene without any gets the default
            // light (glTF viewers add one too).
            scene.lights.extend(user);
            if scene.lights.is_empty() {
                scene.lights.push(LightSettings::default().light());
            }
        }
        scene.lights.truncate(render::gpu_data::MAX_LIGHTS);
        if !self.scene_camera {
            scene.camera = self.camera.camera();
        }
        let e = &self.environment;
        scene.environment = match library.environment(&e.choice) {
            Ok(map) => map,
            Err(why) => {
                problems.push(format!(
                    "environment {}: {why}; showing the sky",
                    e.choice.label()
                ));
                Some(library.sky())
            }
        }
        .map(|map| SceneEnvironment {
            map,
            light: e.light,
            background: e.background,
            background_lod: e.background_lod,
        });
        (scene, problems)
    }
}
