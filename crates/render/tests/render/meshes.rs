//! Mesh loading on real files made by others (assets/meshes, see LICENSES.md), generated normals
//! and MikkTSpace tangents, built-in shapes, and the errors.

use glam::{Vec2, Vec3};
use render::Mesh;
use std::path::{Path, PathBuf};

fn asset(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/meshes")
        .join(p)
}

/// Tangents are unit, orthogonal to the normal, and point along +u on each triangle (the
/// bitangent sign makes cross(n, t) * w point along +v).
fn assert_tangent_frames(mesh: &Mesh, tolerance: f32) {
    let mut agree = 0;
    let mut total = 0;
    for tri in mesh.indices.chunks_exact(3) {
        let v = [tri[0], tri[1], tri[2]].map(|i| mesh.vertices[i as usize]);
        let p = v.map(|x| Vec3::from(x.position));
        let uv = v.map(|x| Vec2::from(x.uv));
        let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
        let (d1, d2) = (uv[1] - uv[0], uv[2] - uv[0]);
        let det = d1.x * d2.y - d2.x * d1.y;
        // Slivers (the pole rows of the sphere) have no meaningful uv gradient.
        if det.abs() < 1e-10 || e1.cross(e2).length() <= 1e-4 * e1.length() * e2.length() {
            continue;
        }
        let dp_du = (e1 * d2.y - e2 * d1.y) / det;
        let dp_dv = (e2 * d1.x - e1 * d2.x) / det;
        for x in v {
            let (n, t) = (Vec3::from(x.normal), Vec3::from_slice(&x.tangent[..3]));
            assert!((n.length() - 1.0).abs() < 1e-3, "normal {n}");
            assert!((t.length() - 1.0).abs() < 1e-3, "tangent {t}");
            assert!(n.dot(t).abs() < 1e-2, "tangent not orthogonal: {n} {t}");
            total += 1;
            let b = n.cross(t) * x.tangent[3];
            agree += (t.dot(dp_du) > 0.0 && b.dot(dp_dv) > 0.0) as usize;
        }
    }
    assert!(
        agree as f32 >= (1.0 - tolerance) * total as f32,
        "{agree} of {total} corners agree with the uv directions"
    );
}

#[test]
fn built_in_shapes_are_valid_with_consistent_frames() {
    for mesh in [
        Mesh::plane(2.0),
        Mesh::cube(1.0),
        Mesh::uv_sphere(1.0, 32, 16),
        Mesh::torus(1.0, 0.3, 32, 16),
    ] {
        mesh.validate().unwrap();
        assert_tangent_frames(&mesh, 0.0);
    }
}

#[test]
fn spot_obj_gets_normals_and_tangents() {
    // Spot ships inside this crate (the object demo scene compiles it in).
    let mesh =
        Mesh::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/spot/spot_triangulated.obj"))
            .unwrap();
    assert_eq!(mesh.indices.len() / 3, 5856);
    assert!(mesh.vertices.len() >= 2930);
    // The file has no normals: generated ones point outwards (away from the centre) mostly.
    let (lo, hi) = mesh.bounds();
    let centre = (lo + hi) * 0.5;
    let outward = mesh
        .vertices
        .iter()
        .filter(|v| Vec3::from(v.normal).dot(Vec3::from(v.position) - centre) > 0.0)
        .count();
    assert!(
        outward as f32 > 0.8 * mesh.vertices.len() as f32,
        "{outward}"
    );
    assert_tangent_frames(&mesh, 0.05);
}

#[test]
fn gltf_tangents_are_generated_or_used_as_supplied() {
    let generated = Mesh::load(asset("NormalTangentTest/NormalTangentTest.glb")).unwrap();
    assert_eq!(generated.indices.len() / 3, 7774);
    assert_tangent_frames(&generated, 0.05);
    let supplied =
        Mesh::load(asset("NormalTangentMirrorTest/NormalTangentMirrorTest.glb")).unwrap();
    assert_eq!(supplied.indices.len() / 3, 5240);
    // Mirrored uvs: both bitangent signs appear, as in the file.
    assert!(supplied.vertices.iter().any(|v| v.tangent[3] < 0.0));
    assert!(supplied.vertices.iter().any(|v| v.tangent[3] > 0.0));
    assert_tangent_frames(&supplied, 0.05);
}

#[test]
fn gltf_node_transforms_and_repeating_uvs() {
    let mesh = Mesh::load(asset("BoxTextured/BoxTextured.gltf")).unwrap();
    assert_eq!(mesh.indices.len() / 3, 12);
    let (lo, hi) = mesh.bounds();
    assert!((hi - lo).min_element() > 0.9, "{lo} {hi}");
    // The file's uvs run to 6 in u (the texture repeats); v is flipped to the BTF convention.
    assert!(mesh.vertices.iter().any(|v| v.uv[0] > 5.0));
}

#[test]
fn bad_meshes_are_refused_with_reasons() {
    let tmp = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let err = Mesh::load(write("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")).unwrap_err();
    assert!(
        err.to_string().contains("texture coordinates") && err.to_string().contains("a.obj"),
        "{err}"
    );
    let err = Mesh::load(write(
        "b.obj",
        "v 0 0 0\nv 0 0 0\nv 0 0 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
    ))
    .unwrap_err();
    assert!(err.to_string().contains("zero area"), "{err}");
    let err = Mesh::load(write(
        "c.obj",
        "v nan 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
    ))
    .unwrap_err();
    assert!(err.to_string().contains("non-finite"), "{err}");
    let err = Mesh::load(write("d.gltf", "{ not gltf")).unwrap_err();
    assert!(err.to_string().contains("d.gltf"), "{err}");
    let err = Mesh::load(tmp.path().join("missing.obj")).unwrap_err();
    assert!(err.to_string().contains("missing.obj"), "{err}");
    let err = Mesh::load(write("e.stl", "solid")).unwrap_err();
    assert!(err.to_string().contains("unknown mesh format"), "{err}");
}
