//! The thesis's error design, done: a material that fails to load renders magenta, a shader that
//! fails to compile is replaced by the fallback colour, broken geometry by a default cube, each
//! with a log entry naming the cause, and nothing panics. Then the extremes: grazing cameras,
//! lights below the surface, zero-area triangles, huge uvs and degenerate cameras give no NaN or
//! Inf in an HDR readback. And a lost device is an error, not a crash.

use crate::common;

use btf_core::package::{Package, write_package};
use btf_core::synth::MaterialKind;
use btf_core::{Encoding, LayoutSpec};
use glam::{Mat4, Vec3};
use render::demo::load_mesh_or_default;
use render::gpu_data::Vertex;
use render::renderer::{BROKEN_SHADER_COLOR, MISSING_MATERIAL_COLOR};
use render::shaders::Program;
use render::{
    BtfMaterial, Camera, Light, Material, Mesh, Object, OutputMode, RenderOptions, Renderer, Scene,
};
use std::sync::Arc;

fn centre_color(renderer: &mut Renderer, scene: &Scene) -> [u8; 3] {
    let img = renderer.render_to_image(scene, 64, 48).unwrap();
    let p = img.get_pixel(32, 30);
    [p[0], p[1], p[2]]
}

fn to_u8(c: [f32; 4]) -> [u8; 3] {
    [c[0], c[1], c[2]].map(|v| (v * 255.0).round() as u8)
}

fn logged(renderer: &mut Renderer, needle: &str) -> bool {
    let log = renderer.take_log();
    let found = log.iter().any(|e| e.note.to_string().contains(needle));
    assert!(found, "no log entry mentions '{needle}': {log:?}");
    found
}

#[test]
fn a_corrupt_material_renders_magenta_and_is_logged() {
    let tmp = tempfile::tempdir().unwrap();
    let (material, source) =
        common::synth(MaterialKind::Test, LayoutSpec::Utia81, 8, Encoding::Srgb8);
    let btf = btf_core::synth::capture(&source, &(0..81).collect::<Vec<_>>()).unwrap();
    drop(material);
    let dir = write_package(&btf, tmp.path().join("pkg"), false).unwrap();
    for l in 0..81 {
        std::fs::write(dir.join(format!("light_{l:03}.png")), b"not a png").unwrap();
    }
    let package = Package::open(&dir).unwrap();
    let material = BtfMaterial::new("corrupt", Arc::new(package), 1.0);
    let mut renderer = common::renderer();
    let scene = common::plane_scene(Material::Btf(material), RenderOptions::default());
    assert_eq!(
        centre_color(&mut renderer, &scene),
        to_u8(MISSING_MATERIAL_COLOR)
    );
    logged(&mut renderer, "light_0");
    // A material that could not even be opened.
    let scene = common::plane_scene(
        Material::Missing("nope/material.json: No such file".into()),
        RenderOptions::default(),
    );
    assert_eq!(
        centre_color(&mut renderer, &scene),
        to_u8(MISSING_MATERIAL_COLOR)
    );
    logged(&mut renderer, "nope/material.json");
}

#[test]
fn a_broken_shader_is_replaced_by_the_fallback_color() {
    let mut renderer = common::renderer();
    renderer.override_shader(
        Program::Btf,
        "#include \"common.wgsl\"\nfn fs_main( -> broken".into(),
    );
    assert!(logged(&mut renderer, "btf.wgsl"));
    let (material, _) = common::synth(MaterialKind::Test, LayoutSpec::Utia81, 8, Encoding::Srgb8);
    let scene = common::plane_scene(Material::Btf(material), RenderOptions::default());
    assert_eq!(
        centre_color(&mut renderer, &scene),
        to_u8(BROKEN_SHADER_COLOR)
    );
}

#[test]
fn broken_geometry_is_replaced_by_a_default_shape() {
    let tmp = tempfile::tempdir().unwrap();
    // An OBJ without texture coordinates.
    let obj = tmp.path().join("no_uv.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let (mesh, why) = load_mesh_or_default(&obj);
    assert!(why.unwrap().contains("texture coordinates"));
    assert_eq!(mesh.name, "cube");
    // A missing file.
    let (_, why) = load_mesh_or_default(&tmp.path().join("missing.gltf"));
    assert!(why.unwrap().contains("missing.gltf"));
    // NaN positions inside a scene: the renderer draws a cube and says why.
    let mut nan = Mesh::plane(1.0);
    nan.vertices[0].position[1] = f32::NAN;
    let mut renderer = common::renderer();
    let mut scene = common::plane_scene(
        Material::Pbr {
            base_color: Vec3::ONE,
            metallic: 0.0,
            roughness: 0.5,
        },
        RenderOptions::default(),
    );
    scene.objects[0].mesh = Arc::new(nan);
    let img = renderer.render_to_image(&scene, 64, 48).unwrap();
    assert!(img.pixels().any(|p| p[0] > 0), "the default cube is drawn");
    logged(&mut renderer, "default cube");
}

/// Linear HDR readback of `scene`: every value finite.
fn assert_finite(renderer: &mut Renderer, scene: &Scene, what: &str) {
    for mode in [
        OutputMode::Linear,
        OutputMode::LightInTangent,
        OutputMode::ViewInTangent,
        OutputMode::UvLod,
    ] {
        let pixels = renderer.render_pixels(scene, 64, 48, mode).unwrap();
        let render::PixelData::RgbaF32(values) = &pixels.data else {
            unreachable!()
        };
        let bad = values.iter().filter(|v| !v.is_finite()).count();
        assert_eq!(bad, 0, "{what} {mode:?}: {bad} non-finite values");
    }
}

#[test]
fn extremes_give_no_nan_or_inf() {
    let mut renderer = common::renderer();
    let (material, _) = common::synth(
        MaterialKind::Fabric,
        LayoutSpec::Utia81,
        8,
        Encoding::LinearF16,
    );
    let btf = Material::Btf(material);
    let options = RenderOptions {
        sampling: btf_core::SampleOptions {
            spatial: btf_core::SpatialFilter::Trilinear,
            ..Default::default()
        },
        ..Default::default()
    };
    // A camera grazing the plane.
    let mut scene = common::plane_scene(btf.clone(), options);
    scene.camera = Camera {
        position: Vec3::new(0.0, 0.001, 3.0),
        target: Vec3::new(0.0, 0.0, -1.0),
        ..Default::default()
    };
    assert_finite(&mut renderer, &scene, "grazing camera");
    // Light from below: normals pointing away from it.
    let mut scene = common::plane_scene(btf.clone(), options);
    scene.lights = vec![
        Light::directional_from(150.0, 10.0, 1.0),
        Light {
            kind: render::Emitter::Point {
                position: Vec3::new(0.0, -1.0, 0.0),
            },
            color: Vec3::ONE,
            intensity: 1e6,
        },
    ];
    assert_finite(&mut renderer, &scene, "light below");
    // Zero-area triangles, zero normals and tangents, and uvs of 1e6.
    let v = |p: [f32; 3], uv: [f32; 2]| Vertex {
        position: p,
        normal: [0.0; 3],
        uv,
        tangent: [0.0; 4],
    };
    let degenerate = Mesh {
        name: "degenerate".into(),
        vertices: vec![
            v([0.0, 0.0, 0.0], [1e6, -1e6]),
            v([0.0, 0.0, 0.0], [1e6, 1e6]),
            v([1.0, 0.0, 0.0], [-1e6, 3.0]),
            v([-1.0, 0.0, 1.0], [1e6, 1e6 + 0.5]),
            v([1.0, 0.0, 1.0], [0.5, 1e6]),
            v([0.0, 0.0, -1.0], [1e6, 0.25]),
        ],
        indices: vec![0, 1, 2, 3, 4, 5],
    };
    let mut scene = common::plane_scene(btf.clone(), options);
    scene.objects.push(Object {
        mesh: Arc::new(degenerate),
        transform: Mat4::from_translation(Vec3::Y * 0.01),
        material: btf.clone(),
    });
    assert_finite(&mut renderer, &scene, "degenerate mesh");
    // A degenerate camera (target at the eye) and HDR light intensities.
    let mut scene = common::sphere_scene(btf, options);
    scene.camera.target = scene.camera.position;
    scene.lights[0].intensity = 1e6;
    assert_finite(&mut renderer, &scene, "degenerate camera");
}

#[test]
fn a_lost_device_is_reported_not_a_crash() {
    let mut renderer = common::renderer();
    let scene = common::plane_scene(
        Material::Pbr {
            base_color: Vec3::ONE,
            metallic: 0.0,
            roughness: 0.5,
        },
        RenderOptions::default(),
    );
    renderer.render_to_image(&scene, 32, 32).unwrap();
    renderer.context().device.destroy();
    let _ = renderer.context().wait();
    let err = renderer.render_to_image(&scene, 32, 32).unwrap_err();
    assert!(matches!(err, render::RenderError::DeviceLost(_)), "{err}");
}
