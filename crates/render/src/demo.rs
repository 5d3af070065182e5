//! The demo scenes, shared by the viewer, the headless renders and the golden-image tests: the
//! GGX reference, the BTF on a plane, on a real mesh (Keenan Crane's Spot) and a torus, and on a
//! user's own mesh. Built-in BTF materials are synthesised on demand (only the slices a scene
//! needs are rendered).

use crate::error::RenderError;
use crate::mesh::Mesh;
use crate::scene::{BtfMaterial, Camera, Light, Material, Object, RenderOptions, Scene};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::{Encoding, LayoutSpec};
use glam::{Mat4, Vec3};
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// Spot (public domain, Keenan Crane), compiled in so the demos need no files.
const SPOT_OBJ: &[u8] = include_bytes!("../assets/spot/spot_triangulated.obj");

/// Which demo.
#[derive(Clone, Debug, PartialEq)]
pub enum DemoScene {
    /// The conventional look: GGX metallic-roughness, no BTF.
    Pbr,
    /// The BTF on a square.
    Plane,
    /// The BTF on Spot and on a torus.
    Object,
    /// The BTF on a mesh from a file.
    Custom(std::path::PathBuf),
}

impl DemoScene {
    /// The command-line names: pbr, plane, object, custom.
    pub fn name(&self) -> &'static str {
        match self {
            DemoScene::Pbr => "pbr",
            DemoScene::Plane => "plane",
            DemoScene::Object => "object",
            DemoScene::Custom(_) => "custom",
        }
    }
}

/// Spot, parsed once.
pub fn spot() -> Arc<Mesh> {
    static SPOT: OnceLock<Arc<Mesh>> = OnceLock::new();
    SPOT.get_or_init(|| {
        Arc::new(Mesh::from_obj_bytes("spot", SPOT_OBJ).unwrap_or_else(|_| Mesh::cube(1.0)))
    })
    .clone()
}

/// A built-in synthetic BTF: fabric on UTIA 81, grass on the thesis's 16 x 8 grid, test, leather.
///
/// # Errors
///
/// [`RenderError::Btf`] from [`SynthSource::new`] when `size` is 0 or over btf-core's
/// maximum image size.
pub fn builtin_material(kind: MaterialKind, size: u32) -> Result<Arc<BtfMaterial>, RenderError> {
    let layout: LayoutSpec = kind.default_layout();
    let source = SynthSource::new(kind, 1, layout.clone(), layout, size, Encoding::Srgb8)?;
    Ok(BtfMaterial::new(kind.to_string(), Arc::new(source), 2.0))
}

/// Loads a mesh, or a default cube and the reason when it cannot be used.
pub fn load_mesh_or_default(path: &Path) -> (Arc<Mesh>, Option<String>) {
    match Mesh::load(path) {
        Ok(m) => (Arc::new(m), None),
        Err(e) => (
            Arc::new(Mesh::cube(1.0)),
            Some(format!("{e}; showing a default cube")),
        ),
    }
}

/// Fits a mesh into a sphere of `radius` at the origin.
fn fit(mesh: &Mesh, radius: f32) -> Mat4 {
    let (lo, hi) = mesh.bounds();
    let centre = (lo + hi) * 0.5;
    let extent = ((hi - lo) * 0.5).length().max(1e-6);
    Mat4::from_scale(Vec3::splat(radius / extent)) * Mat4::from_translation(-centre)
}

/// The demo scene `which` with `material` (ignored by the PBR demo), the default light and
/// camera. Returns the scene and any problem (a mesh that could not be loaded).
pub fn scene(
    which: &DemoScene,
    material: Material,
    options: RenderOptions,
) -> (Scene, Option<String>) {
    let light = Light::directional_from(35.0, 50.0, 1.0);
    let camera = Camera {
        position: Vec3::new(0.0, 1.6, 2.2),
        target: Vec3::new(0.0, 0.1, 0.0),
        ..Default::default()
    };
    let mut problem = None;
    let objects = match which {
        DemoScene::Pbr => vec![
            Object {
                mesh: Arc::new(Mesh::plane(3.0)),
                transform: Mat4::IDENTITY,
                material: Material::Pbr {
                    base_color: Vec3::splat(0.5),
                    metallic: 0.0,
                    roughness: 0.8,
                },
            },
            Object {
                mesh: Arc::new(Mesh::uv_sphere(0.5, 64, 32)),
                transform: Mat4::from_translation(Vec3::new(0.0, 0.5, 0.0)),
                material: Material::Pbr {
                    base_color: Vec3::new(0.6, 0.08, 0.05),
                    metallic: 0.0,
                    roughness: 0.35,
                },
            },
        ],
        DemoScene::Plane => vec![Object {
            mesh: Arc::new(Mesh::plane(2.0)),
            transform: Mat4::IDENTITY,
            material,
        }],
        DemoScene::Object => {
            let spot = spot();
            vec![
                Object {
                    transform: Mat4::from_translation(Vec3::new(-0.45, 0.45, 0.0))
                        * Mat4::from_rotation_y(2.4)
                        * fit(&spot, 0.55),
                    mesh: spot,
                    material: material.clone(),
                },
                Object {
                    mesh: Arc::new(Mesh::torus(0.32, 0.13, 64, 32)),
                    transform: Mat4::from_translation(Vec3::new(0.55, 0.35, 0.0))
                        * Mat4::from_rotation_x(0.9),
                    material,
                },
            ]
        }
        DemoScene::Custom(path) => {
            let (mesh, why) = load_mesh_or_default(path);
            problem = why;
            vec![Object {
                transform: Mat4::from_translation(Vec3::new(0.0, 0.5, 0.0)) * fit(&mesh, 0.8),
                mesh,
                material,
            }]
        }
    };
    (
        Scene {
            objects,
            lights: vec![light],
            environment: None,
            camera,
            options,
        },
        problem,
    )
}
