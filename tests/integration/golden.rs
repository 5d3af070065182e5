//! Golden images of the demo scenes (PBR reference, BTF plane, BTF on Spot and a torus, BTF on a
//! custom glTF mesh, Spot and the torus in factorised fabric under the built-in sky, the
//! showroom's four measured materials and two textured PBR objects, and a glTF scene made by
//! others with its normal-mapped materials), compared with NVIDIA's FLIP.
//!
//! On failure `tests/golden/NAME-actual.png` and `NAME-diff.png` (the FLIP error map) are
//! written beside the reference. `UPDATE_GOLDEN=1 cargo test --test integration golden::` rewrites the
//! references on purpose (say why in the commit, with the before/after FLIP figure).

use crate::common;

use btf_core::synth::MaterialKind;
use render::demo::{DemoScene, builtin_material, scene};
use render::{Material, RenderOptions};
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (160, 120);

/// Mean FLIP above which a render fails. Where it comes from: wgpu's own image tests accept
/// 0.01-0.1 per test; llvmpipe output for identical inputs moves by 1-3 levels between CPUs, which
/// is below 0.005 here, while a wrong light slice or a shifted uv measures above 0.05
/// (`flip_catches_a_wrong_light`).
const MEAN_FLIP_THRESHOLD: f32 = 0.02;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn check(name: &str, actual: &image::RgbImage) {
    let reference_path = golden_dir().join(format!("{name}.png"));
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        actual.save(&reference_path).unwrap();
        return;
    }
    let reference = image::open(&reference_path)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e}; create it with UPDATE_GOLDEN=1",
                reference_path.display()
            )
        })
        .to_rgb8();
    assert_eq!(
        reference.dimensions(),
        actual.dimensions(),
        "{name}: size changed"
    );
    let (mean, diff) = common::mean_flip(&reference, actual);
    println!("{name}: mean FLIP {mean:.5}");
    if mean > MEAN_FLIP_THRESHOLD {
        actual
            .save(golden_dir().join(format!("{name}-actual.png")))
            .unwrap();
        diff.save(golden_dir().join(format!("{name}-diff.png")))
            .unwrap();
        panic!(
            "{name}: mean FLIP {mean:.4} > {MEAN_FLIP_THRESHOLD} (see tests/golden/{name}-actual.png and -diff.png)"
        );
    }
}

fn render(which: DemoScene, kind: MaterialKind) -> image::RgbImage {
    let mut renderer = common::renderer();
    let material = Material::Btf(builtin_material(kind, 32).unwrap());
    let (scene, problem) = scene(&which, material, RenderOptions::default());
    assert_eq!(problem, None);
    let img = renderer.render_to_image(&scene, SIZE.0, SIZE.1).unwrap();
    assert!(renderer.take_log().is_empty(), "the demo logged errors");
    image::DynamicImage::ImageRgba8(img).to_rgb8()
}

#[test]
fn pbr_reference_scene() {
    check("pbr", &render(DemoScene::Pbr, MaterialKind::Fabric));
}

#[test]
fn btf_plane_scene() {
    check(
        "plane-fabric",
        &render(DemoScene::Plane, MaterialKind::Fabric),
    );
}

#[test]
fn btf_object_scene() {
    check(
        "object-fabric",
        &render(DemoScene::Object, MaterialKind::Fabric),
    );
}

#[test]
fn btf_custom_mesh_scene() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/meshes/BoxTextured/BoxTextured.gltf");
    check(
        "custom-box-leather",
        &render(DemoScene::Custom(path), MaterialKind::Leather),
    );
}

/// The object scene under the built-in sky (exact mode, with the scene's light), in factorised
/// fabric (rank 8, on a 24-direction light layout so the capture stays quick), drawn in front of
/// the sky.
#[test]
fn factorised_object_scene_under_the_sky() {
    use btf_core::environment::Environment;
    use btf_core::factor::{CompressOptions, compress};
    use render::{FactorisedMaterial, SceneEnvironment};
    use std::sync::Arc;
    let btf = common::fabric_on_24_lights(btf_core::Encoding::Srgb8);
    let options = CompressOptions {
        rank: 8,
        ..CompressOptions::default()
    };
    let factors = Arc::new(compress(&btf, &options, &|| {}).unwrap());
    let material = Material::Factorised(FactorisedMaterial::new("fabric", factors, 2.0));
    let (mut scene, problem) = scene(&DemoScene::Object, material, RenderOptions::default());
    assert_eq!(problem, None);
    scene.environment = Some(SceneEnvironment::new(Arc::new(Environment::sky())));
    let mut renderer = common::renderer();
    let img = renderer.render_to_image(&scene, SIZE.0, SIZE.1).unwrap();
    assert!(renderer.take_log().is_empty(), "the demo logged errors");
    check(
        "object-fabric-sky",
        &image::DynamicImage::ImageRgba8(img).to_rgb8(),
    );
}

/// The showroom: grass, fabric, leather and the test pattern (32 x 32 built-ins) beside the wood
/// and brass tiles, under its sun and spot light.
#[test]
fn showroom_scene() {
    use render::demo::scene_with;
    let mut renderer = common::renderer();
    let (scene, problems) = scene_with(
        &DemoScene::Showroom,
        Material::Missing("not drawn".into()),
        RenderOptions::default(),
        &mut |kind| Material::Btf(builtin_material(kind, 32).unwrap()),
    );
    assert!(problems.is_empty(), "{problems:?}");
    let img = renderer.render_to_image(&scene, SIZE.0, SIZE.1).unwrap();
    assert!(renderer.take_log().is_empty(), "the showroom logged errors");
    check("showroom", &image::DynamicImage::ImageRgba8(img).to_rgb8());
}

/// Khronos' NormalTangentTest (assets/meshes) as a glTF scene: its materials and normal maps,
/// the framing camera, under a light from above the front.
#[test]
fn gltf_normal_tangent_test_scene() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/meshes/NormalTangentTest/NormalTangentTest.glb");
    let (mut scene, problem) = scene(
        &DemoScene::Gltf(path),
        Material::Missing("not drawn".into()),
        RenderOptions::default(),
    );
    assert_eq!(problem, None);
    scene.lights = vec![render::Light::directional_from(45.0, 270.0, 1.0)];
    let mut renderer = common::renderer();
    let img = renderer.render_to_image(&scene, SIZE.0, SIZE.1).unwrap();
    assert!(renderer.take_log().is_empty(), "the scene logged errors");
    check(
        "gltf-normal-tangent-test",
        &image::DynamicImage::ImageRgba8(img).to_rgb8(),
    );
}

/// The metric can fail: the plane under a light 20° away differs by more than the threshold.
#[test]
fn flip_catches_a_wrong_light() {
    let mut renderer = common::renderer();
    let material = Material::Btf(builtin_material(MaterialKind::Fabric, 32).unwrap());
    let (mut scene, _) = scene(&DemoScene::Plane, material, RenderOptions::default());
    let a =
        image::DynamicImage::ImageRgba8(renderer.render_to_image(&scene, SIZE.0, SIZE.1).unwrap())
            .to_rgb8();
    scene.lights[0] = render::Light::directional_from(55.0, 50.0, 1.0);
    let b =
        image::DynamicImage::ImageRgba8(renderer.render_to_image(&scene, SIZE.0, SIZE.1).unwrap())
            .to_rgb8();
    let (mean, _) = common::mean_flip(&a, &b);
    println!("wrong light: mean FLIP {mean:.4}");
    assert!(mean > 2.5 * MEAN_FLIP_THRESHOLD, "{mean}");
}
