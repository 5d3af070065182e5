//! glTF scenes: real files made by others (assets/meshes), a scene written here with a node
//! hierarchy, lights, a camera, textured and measured materials, and the bad input a stranger's
//! file can hold (each refused with its reason, or drawn by its fallback with a note).

use base64::Engine;
use glam::{Mat4, Vec3};
use render::gltf_scene::{GltfScene, MEASURED_EXTENSION};
use render::{Emitter, Material, MeshProblem, RenderError};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

fn asset(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/meshes")
        .join(p)
}

#[test]
fn real_files_load_with_their_materials() {
    let box_ = GltfScene::load(asset("BoxTextured/BoxTextured.gltf")).unwrap();
    assert_eq!(box_.objects.len(), 1);
    let Material::Textured(m) = &box_.objects[0].material else {
        panic!("BoxTextured's material is {:?}", box_.objects[0].material);
    };
    let base = m.pbr.base_color.as_ref().expect("its base colour texture");
    assert_eq!((base.image.width, base.image.height), (211, 211));
    assert!(base.image.srgb);
    assert!(box_.camera.is_none() && box_.lights.is_empty());
    // Framed: the camera sees the box's centre from outside it.
    let c = box_.camera_or_framing();
    let (lo, hi) = box_.bounds();
    assert!(c.position.distance((lo + hi) * 0.5) > (hi - lo).length() * 0.5);

    for file in [
        "NormalTangentTest/NormalTangentTest.glb",
        "NormalTangentMirrorTest/NormalTangentMirrorTest.glb",
    ] {
        let s = GltfScene::load(asset(file)).unwrap();
        let textured = s
            .objects
            .iter()
            .filter(|o| matches!(&o.material, Material::Textured(m) if m.pbr.normal.is_some()))
            .count();
        assert!(textured > 0, "{file}: no normal-mapped material");
        assert_eq!(s.sources.len(), s.objects.len());
        for o in &s.objects {
            assert!(o.mesh.validate().is_ok(), "{file}");
        }
    }
}

/// A quad of two triangles (x, z in -1..1, facing +y, uv 0..1) as a glTF buffer.
fn quad_buffer() -> (String, usize) {
    let positions: [[f32; 3]; 4] = [
        [-1.0, 0.0, -1.0],
        [1.0, 0.0, -1.0],
        [-1.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
    ];
    let uvs: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
    let indices: [u16; 6] = [0, 2, 1, 1, 2, 3];
    let mut bytes: Vec<u8> = bytemuck::cast_slice(&positions).to_vec();
    bytes.extend_from_slice(bytemuck::cast_slice(&uvs));
    bytes.extend_from_slice(bytemuck::cast_slice(&indices));
    let encoded = base64::engine::general_purpose::STANDARD.encode(&bytes);
    (
        format!("data:application/octet-stream;base64,{encoded}"),
        bytes.len(),
    )
}

/// A scene of `nodes` over one quad mesh (mesh 0, material 0), with `materials`.
fn scene_json(nodes: Value, roots: Value, materials: Value) -> Value {
    let (uri, length) = quad_buffer();
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": 0, "TEXCOORD_0": 1},
            "indices": 2,
            "material": 0
        }]}],
        "materials": materials,
        "buffers": [{"uri": uri, "byteLength": length}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [-1.0, 0.0, -1.0], "max": [1.0, 0.0, 1.0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}
        ]
    })
}

fn write(dir: &Path, name: &str, value: &Value) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec_pretty(value).unwrap()).unwrap();
    path
}

fn fabric_material(uri: &str) -> Value {
    json!([{
        "name": "fabric",
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.3, 0.2, 1.0], "metallicFactor": 0.0},
        "extensions": {MEASURED_EXTENSION: {"version": 1, "uri": uri, "uvScale": 4.0}}
    }])
}

/// A dir holding a Bonn DFMF file (the repository's fixture) as `materials/fabric.btf`.
fn scene_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("materials")).unwrap();
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/dfmf/rgb_f16.btf");
    std::fs::copy(fixture, dir.path().join("materials/fabric.btf")).unwrap();
    dir
}

#[test]
fn nodes_lights_camera_and_measured_materials_are_read() {
    let dir = scene_dir();
    let half = std::f32::consts::FRAC_1_SQRT_2;
    let nodes = json!([
        {"name": "root", "translation": [0.0, 1.0, 0.0], "children": [1, 2, 3, 4, 5]},
        {"name": "floor", "mesh": 0, "scale": [2.0, 1.0, 2.0]},
        {"name": "sun", "rotation": [-half, 0.0, 0.0, half],
         "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"name": "lamp", "translation": [0.0, 2.0, 0.0],
         "extensions": {"KHR_lights_punctual": {"light": 1}}},
        {"name": "spot", "translation": [1.0, 2.0, 0.0],
         "extensions": {"KHR_lights_punctual": {"light": 2}}},
        {"name": "eye", "translation": [0.0, 0.0, 5.0], "camera": 0}
    ]);
    let mut json = scene_json(nodes, json!([0]), fabric_material("materials/fabric.btf"));
    json["extensionsUsed"] = json!(["KHR_lights_punctual", MEASURED_EXTENSION]);
    json["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "directional", "color": [1.0, 0.9, 0.8], "intensity": 3.0},
        {"type": "point", "intensity": 20.0},
        {"type": "spot", "intensity": 5.0, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.5}}
    ]}});
    json["cameras"] = json!([{"type": "perspective",
        "perspective": {"yfov": 0.8, "znear": 0.1, "zfar": 50.0, "aspectRatio": 1.5}}]);
    let path = write(dir.path(), "scene.gltf", &json);
    let s = GltfScene::load(&path).unwrap();
    assert!(s.notes.is_empty(), "{:?}", s.notes);

    // The floor: the root's translation times its own scale.
    assert_eq!(s.objects.len(), 1);
    let expected = Mat4::from_translation(Vec3::Y) * Mat4::from_scale(Vec3::new(2.0, 1.0, 2.0));
    assert!(s.objects[0].transform.abs_diff_eq(expected, 1e-6));
    assert_eq!(s.sources[0].node, "floor");
    assert_eq!(s.sources[0].material, "fabric");
    let Material::Factorised(m) = &s.objects[0].material else {
        panic!("the fabric is {:?}", s.objects[0].material);
    };
    assert_eq!((m.name.as_str(), m.uv_scale), ("fabric", 4.0));

    // The sun turned -90° about x shines straight down; the lamp and spot sit at their nodes.
    assert_eq!(s.lights.len(), 3);
    let Emitter::Directional { direction } = s.lights[0].kind else {
        panic!("{:?}", s.lights[0]);
    };
    assert!(direction.abs_diff_eq(-Vec3::Y, 1e-5), "{direction}");
    assert_eq!(
        (s.lights[0].color, s.lights[0].intensity),
        (Vec3::new(1.0, 0.9, 0.8), 3.0)
    );
    assert_eq!(
        s.lights[1].kind,
        Emitter::Point {
            position: Vec3::new(0.0, 3.0, 0.0)
        }
    );
    let Emitter::Spot {
        position,
        inner_deg,
        outer_deg,
        ..
    } = s.lights[2].kind
    else {
        panic!("{:?}", s.lights[2]);
    };
    assert_eq!(position, Vec3::new(1.0, 3.0, 0.0));
    assert!(
        (inner_deg - 0.2f32.to_degrees()).abs() < 1e-4
            && (outer_deg - 0.5f32.to_degrees()).abs() < 1e-4
    );

    let c = s.camera.expect("the file's camera");
    assert_eq!(c.position, Vec3::new(0.0, 1.0, 5.0));
    assert!(
        (c.target - c.position)
            .normalize()
            .abs_diff_eq(-Vec3::Z, 1e-6)
    );
    assert!((c.fov_y_deg - 0.8f32.to_degrees()).abs() < 1e-4 && c.near == 0.1 && c.far == 50.0);
}

#[test]
fn materials_that_cannot_be_opened_draw_their_fallback_with_a_note() {
    let dir = scene_dir();
    let nodes = json!([{"mesh": 0}]);
    for (uri, why) in [
        (
            "materials/missing.btf",
            "cannot open 'materials/missing.btf'",
        ),
        ("../outside.btf", "leaves the scene's folder"),
        ("/etc/passwd", "leaves the scene's folder"),
        ("file:///etc/passwd", "leaves the scene's folder"),
    ] {
        let path = write(
            dir.path(),
            "s.gltf",
            &scene_json(nodes.clone(), json!([0]), fabric_material(uri)),
        );
        let s = GltfScene::load(&path).unwrap();
        let Material::Pbr {
            base_color,
            metallic,
            ..
        } = s.objects[0].material
        else {
            panic!("{uri}: drawn as {:?}", s.objects[0].material);
        };
        assert_eq!(
            (base_color, metallic),
            (Vec3::new(0.5, 0.3, 0.2), 0.0),
            "{uri}"
        );
        assert!(
            s.notes
                .iter()
                .any(|n| n.contains("'fabric'") && n.contains(why) && n.contains("fallback")),
            "{uri}: {:?}",
            s.notes
        );
    }
    // A later version of the extension is not guessed at.
    let mut materials = fabric_material("materials/fabric.btf");
    materials[0]["extensions"][MEASURED_EXTENSION]["version"] = json!(2);
    let path = write(
        dir.path(),
        "v2.gltf",
        &scene_json(nodes, json!([0]), materials),
    );
    let s = GltfScene::load(&path).unwrap();
    assert!(matches!(s.objects[0].material, Material::Pbr { .. }));
    assert!(
        s.notes.iter().any(|n| n.contains("version 2")),
        "{:?}",
        s.notes
    );
}

fn refusal(dir: &Path, json: &Value) -> MeshProblem {
    let path = write(dir, "bad.gltf", json);
    match GltfScene::load(&path) {
        Err(RenderError::Mesh { path: p, problem }) => {
            assert_eq!(p, path);
            problem
        }
        other => panic!("{json}: {other:?}"),
    }
}

#[test]
fn bad_scenes_are_refused_with_reasons() {
    let dir = scene_dir();
    let materials = json!([{}]);
    // A cycle, and a node with two parents.
    let cycle = scene_json(
        json!([{"children": [1]}, {"children": [0], "mesh": 0}]),
        json!([0]),
        materials.clone(),
    );
    assert!(matches!(
        refusal(dir.path(), &cycle),
        MeshProblem::NodeGraph { .. }
    ));
    let shared = scene_json(
        json!([{"children": [2]}, {"children": [2]}, {"mesh": 0}]),
        json!([0, 1]),
        materials.clone(),
    );
    assert_eq!(
        refusal(dir.path(), &shared),
        MeshProblem::NodeGraph { node: 2 }
    );
    // Buffers outside the folder, missing, or a device.
    let nodes = json!([{"mesh": 0}]);
    for (uri, outside) in [
        ("../b.bin", true),
        ("missing.bin", false),
        ("/dev/zero", true),
        ("%2e%2e/b.bin", true),
    ] {
        let mut json = scene_json(nodes.clone(), json!([0]), materials.clone());
        json["buffers"][0]["uri"] = json!(uri);
        let p = refusal(dir.path(), &json);
        if outside {
            assert!(
                matches!(p, MeshProblem::UriOutsideFolder { .. }),
                "{uri}: {p}"
            );
        } else {
            assert!(matches!(p, MeshProblem::Buffer { .. }), "{uri}: {p}");
        }
    }
    // Out-of-range indices the gltf crate's validation catches.
    let mut json = scene_json(nodes.clone(), json!([0]), materials.clone());
    json["nodes"][0]["mesh"] = json!(7);
    assert!(matches!(refusal(dir.path(), &json), MeshProblem::Parse(_)));
    // A primitive naming a missing accessor.
    let mut json = scene_json(nodes, json!([0]), materials);
    json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(9);
    assert!(matches!(
        refusal(dir.path(), &json),
        MeshProblem::MissingAccessor { .. }
    ));
}

#[test]
fn missing_images_leave_their_texture_out_with_a_note() {
    let dir = scene_dir();
    let mut json = scene_json(
        json!([{"mesh": 0}]),
        json!([0]),
        json!([{"name": "painted", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]),
    );
    json["textures"] = json!([{"source": 0}]);
    json["images"] = json!([{"uri": "nowhere.png"}]);
    let s = GltfScene::load(write(dir.path(), "s.gltf", &json)).unwrap();
    assert!(
        matches!(s.objects[0].material, Material::Pbr { .. }),
        "{:?}",
        s.objects[0].material
    );
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("image 0") && n.contains("left out")),
        "{:?}",
        s.notes
    );
}

/// docs/gltf-extension.schema.json describes what the reader reads: its version and properties.
#[test]
fn the_extension_schema_matches_the_reader() {
    use render::gltf_scene::MEASURED_EXTENSION_VERSION;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/gltf-extension.schema.json");
    let schema: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    assert!(
        schema["title"]
            .as_str()
            .unwrap()
            .starts_with(MEASURED_EXTENSION)
    );
    assert_eq!(
        schema["properties"]["version"]["const"],
        json!(MEASURED_EXTENSION_VERSION)
    );
    let mut properties: Vec<&str> = schema["properties"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    properties.sort_unstable();
    assert_eq!(
        properties,
        ["extensions", "extras", "uri", "uvScale", "version"]
    );
    assert_eq!(schema["required"], json!(["uri"]));
}
