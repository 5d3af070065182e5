//! The demo scenes, shared by the viewer, the headless renders and the golden-image tests: the
//! GGX reference, the BTF on a plane, on a real mesh (Keenan Crane's Spot) and a torus, on a
//! user's own mesh, the showroom (the four built-in measured materials beside two textured PBR
//! objects, textures made here) and a user's glTF scene. Built-in BTF materials are synthesised
//! on demand (only the slices a scene needs are rendered).

use crate::error::RenderError;
use crate::gltf_scene::GltfScene;
use crate::mesh::Mesh;
use crate::scene::{
    BtfMaterial, Camera, Emitter, Light, Material, Object, RenderOptions, Scene, TexturedMaterial,
};
use btf_core::pbr_texture::{
    Filter, PbrFactors, SamplerSpec, TextureImage, TextureRef, TexturedPbr, UvTransform,
};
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
    /// The four built-in measured materials and two textured PBR objects.
    Showroom,
    /// A glTF scene from a file, with its own materials, lights and camera.
    Gltf(std::path::PathBuf),
}

impl DemoScene {
    /// The command-line names: pbr, plane, object, custom, showroom (a glTF scene: gltf).
    pub fn name(&self) -> &'static str {
        match self {
            DemoScene::Pbr => "pbr",
            DemoScene::Plane => "plane",
            DemoScene::Object => "object",
            DemoScene::Custom(_) => "custom",
            DemoScene::Showroom => "showroom",
            DemoScene::Gltf(_) => "gltf",
        }
    }

    /// Whether the scene draws the one material it is given (the others bring their own).
    pub fn takes_material(&self) -> bool {
        matches!(
            self,
            DemoScene::Plane | DemoScene::Object | DemoScene::Custom(_)
        )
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

/// The built-in materials' image size in [`scene`]'s showroom.
pub const SHOWROOM_BUILTIN_SIZE: u32 = 64;

/// The demo scene `which` with `material` (drawn by the plane, object and custom scenes), the
/// default light and camera; the showroom's built-ins synthesised at
/// [`SHOWROOM_BUILTIN_SIZE`]. Returns the scene and any problem (a mesh that could not be
/// loaded, what a glTF scene left out).
pub fn scene(
    which: &DemoScene,
    material: Material,
    options: RenderOptions,
) -> (Scene, Option<String>) {
    let (scene, problems) = scene_with(
        which,
        material,
        options,
        &mut |kind| match builtin_material(kind, SHOWROOM_BUILTIN_SIZE) {
            Ok(m) => Material::Btf(m),
            Err(e) => Material::Missing(e.to_string()),
        },
    );
    (scene, (!problems.is_empty()).then(|| problems.join("; ")))
}

/// [`scene`] with the showroom's built-in materials from `builtins` (the viewer's cached ones);
/// every problem met, each on its own.
pub fn scene_with(
    which: &DemoScene,
    material: Material,
    options: RenderOptions,
    builtins: &mut dyn FnMut(MaterialKind) -> Material,
) -> (Scene, Vec<String>) {
    match which {
        DemoScene::Showroom => return (showroom(builtins, options), Vec::new()),
        DemoScene::Gltf(path) => return gltf(path, options),
        _ => {}
    }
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
        DemoScene::Showroom | DemoScene::Gltf(_) => unreachable!("returned above"),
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
        problem.into_iter().collect(),
    )
}

/// The scene of a glTF file read by [`GltfScene::load`]: its objects, its lights and its camera
/// (a framing camera without one).
pub fn from_gltf(g: &GltfScene, options: RenderOptions) -> Scene {
    Scene {
        objects: g.objects.clone(),
        lights: g.lights.clone(),
        environment: None,
        camera: g.camera_or_framing(),
        options,
    }
}

/// The glTF scene at `path` ([`from_gltf`]), and what it left out; a default cube and the
/// reason when it cannot be read.
fn gltf(path: &Path, options: RenderOptions) -> (Scene, Vec<String>) {
    match GltfScene::load(path) {
        Ok(g) => {
            let file = path.display();
            let notes = g.notes.iter().map(|n| format!("{file}: {n}")).collect();
            (from_gltf(&g, options), notes)
        }
        Err(e) => {
            let why = format!("{e}; showing a default cube");
            (unreadable(&why, options), vec![why])
        }
    }
}

/// What stands in for a scene file that cannot be read: a cube drawn as a missing material
/// (`why`), under the default light.
pub fn unreadable(why: &str, options: RenderOptions) -> Scene {
    Scene {
        objects: vec![Object {
            mesh: Arc::new(Mesh::cube(1.0)),
            transform: Mat4::from_translation(Vec3::new(0.0, 0.5, 0.0)),
            material: Material::Missing(why.to_string()),
        }],
        lights: vec![Light::directional_from(35.0, 50.0, 1.0)],
        environment: None,
        camera: showroom_camera(),
        options,
    }
}

/// A square texture of `size`, texels from `texel(x, y)` in 0..1.
fn procedural(size: u32, srgb: bool, texel: impl Fn(f32, f32) -> [f32; 4]) -> Arc<TextureImage> {
    let rgba = (0..size * size)
        .map(|i| {
            let (x, y) = (
                (i % size) as f32 / size as f32,
                (i / size) as f32 / size as f32,
            );
            texel(x, y).map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
        })
        .collect();
    // `size * size` texels: `new` cannot refuse them (the stand-in is never used).
    Arc::new(
        TextureImage::new(size, size, srgb, rgba)
            .unwrap_or_else(|| TextureImage::solid([255; 4], srgb)),
    )
}

fn trilinear(image: Arc<TextureImage>, scale: f32) -> Option<TextureRef> {
    Some(TextureRef {
        image,
        sampler: SamplerSpec {
            mip: Some(Filter::Linear),
            ..Default::default()
        },
        transform: UvTransform {
            scale: glam::Vec2::splat(scale),
            ..Default::default()
        },
    })
}

/// Wood: rings in the base colour (sRGB), their slope in the normal texture, smoother on the
/// late wood (the metallic-roughness texture).
fn wood() -> TexturedPbr {
    let ring = |x: f32, y: f32| {
        let r = ((x - 0.5).hypot((y - 0.5) * 0.25) * 18.0 + (y * 9.0).sin() * 0.3).fract();
        r * r
    };
    let base = procedural(128, true, |x, y| {
        let t = ring(x, y);
        [0.55 - 0.25 * t, 0.36 - 0.18 * t, 0.2 - 0.1 * t, 1.0]
    });
    let normal = procedural(128, false, |x, y| {
        let e = 1.0 / 128.0;
        let (dx, dy) = (ring(x + e, y) - ring(x, y), ring(x, y + e) - ring(x, y));
        let n = Vec3::new(-dx * 2.0, dy * 2.0, 1.0).normalize();
        [n.x * 0.5 + 0.5, n.y * 0.5 + 0.5, n.z * 0.5 + 0.5, 1.0]
    });
    let roughness = procedural(64, false, |x, y| [0.0, 0.75 - 0.3 * ring(x, y), 0.0, 1.0]);
    TexturedPbr {
        factors: PbrFactors {
            metallic: 0.0,
            ..Default::default()
        },
        base_color: trilinear(base, 1.0),
        metallic_roughness: trilinear(roughness, 1.0),
        normal: trilinear(normal, 1.0),
        ..Default::default()
    }
}

/// Tiles: brass squares (metal) in dark grout (dielectric), a faint glow in the grout.
fn tiles() -> TexturedPbr {
    let grout = |x: f32, y: f32| {
        let d = |t: f32| ((t * 4.0).fract() - 0.5).abs();
        d(x).max(d(y)) > 0.44
    };
    let base = procedural(64, true, |x, y| {
        if grout(x, y) {
            [0.05, 0.05, 0.06, 1.0]
        } else {
            [0.95, 0.75, 0.4, 1.0]
        }
    });
    let metal_rough = procedural(64, false, |x, y| {
        if grout(x, y) {
            [0.0, 0.9, 0.0, 1.0]
        } else {
            [0.0, 0.3, 1.0, 1.0]
        }
    });
    let glow = procedural(64, true, |x, y| {
        if grout(x, y) {
            [0.2, 0.5, 1.0, 1.0]
        } else {
            [0.0, 0.0, 0.0, 1.0]
        }
    });
    TexturedPbr {
        factors: PbrFactors {
            emissive: [0.15, 0.15, 0.15],
            ..Default::default()
        },
        base_color: trilinear(base, 2.0),
        metallic_roughness: trilinear(metal_rough, 2.0),
        emissive: trilinear(glow, 2.0),
        ..Default::default()
    }
}

/// The showroom's camera.
pub fn showroom_camera() -> Camera {
    Camera {
        position: Vec3::new(0.4, 2.1, 3.4),
        target: Vec3::new(0.0, 0.35, 0.0),
        ..Default::default()
    }
}

/// The showroom's objects: grass on the floor, fabric on Spot on a wooden plinth, leather on a
/// sphere, the test pattern on a torus, and a brass-tiled cube; in that order.
pub fn showroom(
    builtins: &mut dyn FnMut(MaterialKind) -> Material,
    options: RenderOptions,
) -> Scene {
    // Made once: the renderer keys their textures by the materials' ids.
    static TEXTURED: OnceLock<[Arc<TexturedMaterial>; 2]> = OnceLock::new();
    let [plinth, tiled] = TEXTURED
        .get_or_init(|| {
            [
                TexturedMaterial::new("wood", wood()),
                TexturedMaterial::new("tiles", tiles()),
            ]
        })
        .clone();
    let spot = spot();
    let objects = vec![
        Object {
            mesh: Arc::new(Mesh::plane(4.0)),
            transform: Mat4::IDENTITY,
            material: builtins(MaterialKind::Grass),
        },
        Object {
            transform: Mat4::from_translation(Vec3::new(-0.7, 0.85, -0.3))
                * Mat4::from_rotation_y(2.4)
                * fit(&spot, 0.5),
            mesh: spot,
            material: builtins(MaterialKind::Fabric),
        },
        Object {
            mesh: Arc::new(Mesh::cube(1.0)),
            transform: Mat4::from_translation(Vec3::new(-0.7, 0.2, -0.3))
                * Mat4::from_scale(Vec3::new(0.9, 0.4, 0.7)),
            material: Material::Textured(plinth),
        },
        Object {
            mesh: Arc::new(Mesh::uv_sphere(0.4, 64, 32)),
            transform: Mat4::from_translation(Vec3::new(0.75, 0.4, -0.4)),
            material: builtins(MaterialKind::Leather),
        },
        Object {
            mesh: Arc::new(Mesh::torus(0.28, 0.1, 64, 32)),
            transform: Mat4::from_translation(Vec3::new(0.85, 0.2, 0.75))
                * Mat4::from_rotation_x(0.3),
            material: builtins(MaterialKind::Test),
        },
        Object {
            mesh: Arc::new(Mesh::cube(0.5)),
            transform: Mat4::from_translation(Vec3::new(-0.2, 0.25, 0.8))
                * Mat4::from_rotation_y(0.6),
            material: Material::Textured(tiled),
        },
    ];
    Scene {
        objects,
        lights: vec![
            Light::directional_from(40.0, 60.0, 1.0),
            Light {
                kind: Emitter::Spot {
                    position: Vec3::new(1.5, 2.5, 1.5),
                    direction: Vec3::new(-1.5, -2.3, -1.5),
                    inner_deg: 20.0,
                    outer_deg: 35.0,
                },
                color: Vec3::new(1.0, 0.85, 0.7),
                intensity: 4.0,
            },
        ],
        environment: None,
        camera: showroom_camera(),
        options,
    }
}
