//! Triangle meshes: the built-in shapes (plane, cube, UV sphere, torus), OBJ and glTF 2.0
//! loading, normal generation where a file has none, MikkTSpace tangents where a file has none,
//! and the checks that decide a mesh is usable.
//!
//! Texture coordinates follow the BTF convention (origin bottom-left, v up): OBJ's as they are,
//! glTF's flipped (`v' = 1 - v`, glTF's origin is top-left). Tangents are glTF-style
//! (`xyz` along +u, `w` = bitangent sign, bitangent along +v).

use crate::error::{MeshProblem, RenderError};
use crate::gpu_data::Vertex;
use glam::{Mat4, Vec2, Vec3};
use std::f32::consts::{PI, TAU};
use std::path::Path;

/// An indexed triangle mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// A name for logs.
    pub name: String,
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle list indices.
    pub indices: Vec<u32>,
}

fn vertex(p: Vec3, n: Vec3, uv: Vec2, t: Vec3, b_desired: Vec3) -> Vertex {
    let w = if n.cross(t).dot(b_desired) < 0.0 {
        -1.0
    } else {
        1.0
    };
    Vertex {
        position: p.to_array(),
        normal: n.to_array(),
        uv: uv.to_array(),
        tangent: [t.x, t.y, t.z, w],
    }
}

/// Indices of a `cols x rows` grid of quads over `(cols + 1) x (rows + 1)` vertices.
fn grid_indices(cols: u32, rows: u32) -> Vec<u32> {
    let mut idx = Vec::with_capacity((cols * rows * 6) as usize);
    for j in 0..rows {
        for i in 0..cols {
            let a = j * (cols + 1) + i;
            let (b, c, d) = (a + 1, a + cols + 1, a + cols + 2);
            idx.extend_from_slice(&[a, b, d, a, d, c]);
        }
    }
    idx
}

impl Mesh {
    /// A square of side `size` in the XZ plane, facing +Y, uv 0..1 (u along +X, v along -Z).
    pub fn plane(size: f32) -> Mesh {
        let h = size * 0.5;
        let corners = [
            (-h, h, 0.0, 0.0),
            (h, h, 1.0, 0.0),
            (-h, -h, 0.0, 1.0),
            (h, -h, 1.0, 1.0),
        ];
        let vertices = corners
            .iter()
            .map(|&(x, z, u, v)| {
                vertex(
                    Vec3::new(x, 0.0, z),
                    Vec3::Y,
                    Vec2::new(u, v),
                    Vec3::X,
                    -Vec3::Z,
                )
            })
            .collect();
        Mesh {
            name: "plane".into(),
            vertices,
            indices: vec![0, 1, 3, 0, 3, 2],
        }
    }

    /// A cube of side `size` centred at the origin; each face maps the whole uv square.
    pub fn cube(size: f32) -> Mesh {
        let h = size * 0.5;
        let mut vertices = Vec::new();
        let mut indices = Vec::new();
        // (normal, u axis, v axis)
        let faces = [
            (Vec3::X, -Vec3::Z, Vec3::Y),
            (-Vec3::X, Vec3::Z, Vec3::Y),
            (Vec3::Y, Vec3::X, -Vec3::Z),
            (-Vec3::Y, Vec3::X, Vec3::Z),
            (Vec3::Z, Vec3::X, Vec3::Y),
            (-Vec3::Z, -Vec3::X, Vec3::Y),
        ];
        for (n, u, v) in faces {
            let base = vertices.len() as u32;
            for (du, dv) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
                let p = (n + u * (2.0 * du - 1.0) + v * (2.0 * dv - 1.0)) * h;
                vertices.push(vertex(p, n, Vec2::new(du, dv), u, v));
            }
            indices.extend_from_slice(&[base, base + 1, base + 3, base, base + 3, base + 2]);
        }
        Mesh {
            name: "cube".into(),
            vertices,
            indices,
        }
    }

    /// A UV sphere: u = azimuth / 2π around +Y, v = 1 at the north pole.
    pub fn uv_sphere(radius: f32, segments: u32, rings: u32) -> Mesh {
        let (segments, rings) = (segments.max(3), rings.max(2));
        let mut vertices = Vec::new();
        for j in 0..=rings {
            let theta = PI * j as f32 / rings as f32;
            for i in 0..=segments {
                let phi = TAU * i as f32 / segments as f32;
                let n = Vec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    -theta.sin() * phi.sin(),
                );
                let t = Vec3::new(-phi.sin(), 0.0, -phi.cos());
                let north = -Vec3::new(
                    theta.cos() * phi.cos(),
                    -theta.sin(),
                    -theta.cos() * phi.sin(),
                );
                let uv = Vec2::new(i as f32 / segments as f32, 1.0 - j as f32 / rings as f32);
                vertices.push(vertex(n * radius, n, uv, t, north));
            }
        }
        Mesh {
            name: "sphere".into(),
            vertices,
            indices: grid_indices(segments, rings),
        }
    }

    /// A torus around +Y: major radius `major`, tube radius `minor`.
    pub fn torus(major: f32, minor: f32, segments: u32, sides: u32) -> Mesh {
        let (segments, sides) = (segments.max(3), sides.max(3));
        let mut vertices = Vec::new();
        for j in 0..=sides {
            let psi = TAU * j as f32 / sides as f32;
            for i in 0..=segments {
                let phi = TAU * i as f32 / segments as f32;
                let ring = major + minor * psi.cos();
                let p = Vec3::new(ring * phi.cos(), minor * psi.sin(), -ring * phi.sin());
                let n = Vec3::new(psi.cos() * phi.cos(), psi.sin(), -psi.cos() * phi.sin());
                let t = Vec3::new(-phi.sin(), 0.0, -phi.cos());
                let b = Vec3::new(-psi.sin() * phi.cos(), psi.cos(), psi.sin() * phi.sin());
                let uv = Vec2::new(i as f32 / segments as f32, j as f32 / sides as f32);
                vertices.push(vertex(p, n, uv, t, b));
            }
        }
        Mesh {
            name: "torus".into(),
            vertices,
            indices: grid_indices(segments, sides),
        }
    }

    /// Loads an OBJ (`.obj`) or glTF 2.0 (`.gltf`, `.glb`) file, generating what it lacks
    /// (normals, tangents) and checking the result ([`Mesh::validate`]).
    ///
    /// # Errors
    ///
    /// [`RenderError::Mesh`] naming `path` when its extension is not a known mesh format, the
    /// file cannot be read or parsed, it has no texture coordinates, or the mesh fails
    /// [`Mesh::validate`].
    pub fn load(path: impl AsRef<Path>) -> Result<Mesh, RenderError> {
        let path = path.as_ref();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let mesh = match ext.as_deref() {
            Some("obj") => load_obj(path)?,
            Some("gltf" | "glb") => load_gltf(path)?,
            _ => {
                return Err(mesh_error(path, MeshProblem::UnknownFormat));
            }
        };
        mesh.validate().map_err(|m| mesh_error(path, m))?;
        Ok(mesh)
    }

    /// Checks that the mesh can be drawn: triangles, indices in range, finite positions, normals
    /// and texture coordinates. Returns what is wrong.
    ///
    /// # Errors
    ///
    /// The [`MeshProblem`]: the index count is zero or not a multiple of 3, an index
    /// is past the vertices, or a vertex has a non-finite component.
    pub fn validate(&self) -> Result<(), MeshProblem> {
        if self.indices.is_empty() || !self.indices.len().is_multiple_of(3) {
            return Err(MeshProblem::NotTriangles {
                indices: self.indices.len(),
            });
        }
        if let Some(i) = self
            .indices
            .iter()
            .find(|&&i| i as usize >= self.vertices.len())
        {
            return Err(MeshProblem::IndexPastVertices {
                index: *i,
                vertices: self.vertices.len(),
            });
        }
        for (k, v) in self.vertices.iter().enumerate() {
            let finite = v
                .position
                .iter()
                .chain(&v.normal)
                .chain(&v.uv)
                .chain(&v.tangent)
                .all(|c| c.is_finite());
            if !finite {
                return Err(MeshProblem::NonFiniteVertex { vertex: k });
            }
        }
        Ok(())
    }

    /// Replaces every normal by the area-weighted mean of its faces' normals (by position, so
    /// uv seams stay smooth). Fails when every face has zero area (no way to make normals).
    ///
    /// # Errors
    ///
    /// [`MeshProblem::ZeroAreaFaces`] when no face has a non-zero, finite area; the normals are then left
    /// unchanged.
    pub fn generate_normals(&mut self) -> Result<(), MeshProblem> {
        let mut by_position: std::collections::HashMap<[u32; 3], Vec3> = Default::default();
        let key = |p: [f32; 3]| p.map(f32::to_bits);
        let mut any_area = false;
        for tri in self.indices.chunks_exact(3) {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(self.vertices[tri[k] as usize].position));
            let n = (b - a).cross(c - a);
            if !n.is_finite() {
                continue;
            }
            any_area |= n.length_squared() > 0.0;
            for &i in tri {
                *by_position
                    .entry(key(self.vertices[i as usize].position))
                    .or_insert(Vec3::ZERO) += n;
            }
        }
        if !any_area {
            return Err(MeshProblem::ZeroAreaFaces);
        }
        for v in &mut self.vertices {
            let n = by_position
                .get(&key(v.position))
                .copied()
                .unwrap_or(Vec3::ZERO);
            // A vertex only on zero-area faces keeps +Y (the shader's frame handles any normal).
            v.normal = n.try_normalize().unwrap_or(Vec3::Y).to_array();
        }
        Ok(())
    }

    /// Generates MikkTSpace tangents. Vertices MikkTSpace cannot handle keep a zero tangent,
    /// which the shader's tangent frame replaces by its deterministic fallback.
    pub fn generate_tangents(&mut self) {
        struct Geometry<'a>(&'a mut Mesh, Vec<[f32; 4]>);
        impl bevy_mikktspace::Geometry for Geometry<'_> {
            fn num_faces(&self) -> usize {
                self.0.indices.len() / 3
            }
            fn num_vertices_of_face(&self, _: usize) -> usize {
                3
            }
            fn position(&self, f: usize, v: usize) -> [f32; 3] {
                self.0.vertices[self.0.indices[f * 3 + v] as usize].position
            }
            fn normal(&self, f: usize, v: usize) -> [f32; 3] {
                self.0.vertices[self.0.indices[f * 3 + v] as usize].normal
            }
            fn tex_coord(&self, f: usize, v: usize) -> [f32; 2] {
                self.0.vertices[self.0.indices[f * 3 + v] as usize].uv
            }
            fn set_tangent(
                &mut self,
                t: Option<bevy_mikktspace::TangentSpace>,
                f: usize,
                v: usize,
            ) {
                if let Some(t) = t {
                    self.1[self.0.indices[f * 3 + v] as usize] = t.tangent_encoded();
                }
            }
        }
        let mut g = Geometry(self, vec![[0.0; 4]; 0]);
        g.1 = vec![[0.0; 4]; g.0.vertices.len()];
        // Failure leaves zero tangents (the documented fallback).
        let _ = bevy_mikktspace::generate_tangents(&mut g);
        let tangents = g.1;
        for (v, t) in self.vertices.iter_mut().zip(tangents) {
            v.tangent = if t.iter().all(|c| c.is_finite()) {
                t
            } else {
                [0.0; 4]
            };
        }
    }

    /// A sphere holding the mesh under `transform`: its centre and radius.
    pub fn bounding_sphere(&self, transform: &Mat4) -> (Vec3, f32) {
        let (lo, hi) = self.bounds();
        let centre = (lo + hi) * 0.5;
        let radius = self
            .vertices
            .iter()
            .map(|v| transform.transform_point3(Vec3::from(v.position)))
            .map(|p| p.distance(transform.transform_point3(centre)))
            .fold(0.0, f32::max);
        (transform.transform_point3(centre), radius)
    }

    /// The most world units that one unit of uv spans anywhere on the mesh under `transform`,
    /// in any direction (the largest singular value of each triangle's uv-to-world map), so
    /// that texels are nowhere sparser than the texture's texels per uv over this. Triangles
    /// with no uv area or an index out of range are skipped; 0 when none is left.
    pub fn max_world_per_uv(&self, transform: &Mat4) -> f32 {
        let at = |i: u32| {
            let v = self.vertices.get(i as usize)?;
            Some((
                transform.transform_point3(Vec3::from(v.position)),
                Vec2::from(v.uv),
            ))
        };
        let mut most = 0.0f32;
        for t in self.indices.chunks_exact(3) {
            // An index out of range (a mesh that failed `validate`) has no triangle.
            let (Some((p0, t0)), Some((p1, t1)), Some((p2, t2))) = (at(t[0]), at(t[1]), at(t[2]))
            else {
                continue;
            };
            let (e1, e2, d1, d2) = (p1 - p0, p2 - p0, t1 - t0, t2 - t0);
            let det = d1.x * d2.y - d2.x * d1.y;
            if det.abs() < 1e-12 {
                continue;
            }
            // World per uv: the columns d(position)/du and d(position)/dv.
            let du = (e1 * d2.y - e2 * d1.y) / det;
            let dv = (e2 * d1.x - e1 * d2.x) / det;
            // The larger singular value of [du dv], from the 2 x 2 Gram matrix.
            let (a, b, c) = (du.dot(du), du.dot(dv), dv.dot(dv));
            let sigma = (0.5 * (a + c + ((a - c) * (a - c) + 4.0 * b * b).sqrt())).sqrt();
            if sigma.is_finite() {
                most = most.max(sigma);
            }
        }
        most
    }

    /// The axis-aligned bounds (min, max).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.vertices.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), v| {
                let p = Vec3::from(v.position);
                (lo.min(p), hi.max(p))
            },
        )
    }
}

fn mesh_error(path: &Path, problem: MeshProblem) -> RenderError {
    RenderError::Mesh {
        path: path.to_path_buf(),
        problem,
    }
}

/// Checks that every face, line and point index of an OBJ file names an element that exists
/// when it is read (negative indices count back from the last one). tobj 4.0 resolves an index
/// before the first element to a huge number and multiplies it unchecked (an overflow panic in
/// debug builds, a wrong element in release; found by `fuzz/`, input kept in
/// `fuzz/regressions/obj/`).
fn check_obj_indices(bytes: &[u8]) -> Result<(), MeshProblem> {
    let text = String::from_utf8_lossy(bytes);
    // Positions, texture coordinates and normals read so far.
    let mut counts = [0i64; 3];
    const KINDS: [&str; 3] = ["position", "texture coordinate", "normal"];
    for (line_number, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => counts[0] += 1,
            Some("vt") => counts[1] += 1,
            Some("vn") => counts[2] += 1,
            Some("f" | "l" | "p") => {
                for word in words {
                    for (kind, part) in word.split('/').enumerate().take(3) {
                        let Ok(index) = part.parse::<i64>() else {
                            continue; // Empty, or not a number: tobj says what is wrong.
                        };
                        let count = counts[kind];
                        let valid = (1..=count).contains(&index) || (-count..=-1).contains(&index);
                        if !valid {
                            return Err(MeshProblem::ObjIndex {
                                line: line_number + 1,
                                kind: KINDS[kind],
                                index,
                                count,
                            });
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

fn load_obj(path: &Path) -> Result<Mesh, RenderError> {
    let bytes =
        std::fs::read(path).map_err(|e| mesh_error(path, MeshProblem::Io(e.to_string())))?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Mesh::from_obj_bytes(&name, &bytes).map_err(|m| mesh_error(path, m))
}

impl Mesh {
    /// Parses OBJ text (materials are ignored), generating normals when it has none and
    /// MikkTSpace tangents. Returns what is wrong on failure.
    ///
    /// # Errors
    ///
    /// The [`MeshProblem`]: a face index names a missing element, tobj cannot parse
    /// the text, it has no texture coordinates or no geometry, or the errors of
    /// [`Mesh::validate`] and [`Mesh::generate_normals`].
    pub fn from_obj_bytes(name: &str, bytes: &[u8]) -> Result<Mesh, MeshProblem> {
        check_obj_indices(bytes)?;
        let options = tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ..Default::default()
        };
        let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &options, |_| {
            Ok((Vec::new(), Default::default()))
        })
        .map_err(|e| MeshProblem::Parse(e.to_string()))?;
        let mut mesh = Mesh {
            name: name.to_string(),
            vertices: Vec::new(),
            indices: Vec::new(),
        };
        let mut has_normals = true;
        for model in &models {
            let m = &model.mesh;
            if m.texcoords.is_empty() {
                return Err(MeshProblem::NoTextureCoordinates);
            }
            has_normals &= !m.normals.is_empty();
            let base = mesh.vertices.len() as u32;
            for k in 0..m.positions.len() / 3 {
                let at = |v: &[f32], i: usize| v.get(i).copied().unwrap_or(0.0);
                mesh.vertices.push(Vertex {
                    position: [
                        m.positions[3 * k],
                        m.positions[3 * k + 1],
                        m.positions[3 * k + 2],
                    ],
                    normal: [
                        at(&m.normals, 3 * k),
                        at(&m.normals, 3 * k + 1),
                        at(&m.normals, 3 * k + 2),
                    ],
                    uv: [at(&m.texcoords, 2 * k), at(&m.texcoords, 2 * k + 1)],
                    tangent: [0.0; 4],
                });
            }
            mesh.indices.extend(m.indices.iter().map(|i| base + i));
        }
        if mesh.vertices.is_empty() {
            return Err(MeshProblem::NoGeometry);
        }
        mesh.validate()?;
        if !has_normals {
            mesh.generate_normals()?;
        }
        mesh.generate_tangents();
        Ok(mesh)
    }
}

/// Checks what the gltf crate would trust: a binary file's declared length, and that every
/// accessor a mesh primitive names exists (gltf-json 1.4's validation indexes a primitive's
/// `POSITION` accessor before checking it, and panics on a file that names a missing one). Both
/// found by `fuzz/`; the inputs are kept in `fuzz/regressions/gltf/`.
pub(crate) fn check_accessor_references(bytes: &[u8]) -> Result<(), MeshProblem> {
    // gltf 1.4 subtracts the header's size from the declared length unchecked (an overflow
    // panic in debug builds; found by `fuzz/`): a binary file must declare at least its header.
    if bytes.starts_with(b"glTF") {
        let declared = bytes
            .get(8..12)
            .and_then(|b| b.try_into().ok())
            .map(u32::from_le_bytes);
        if !declared.is_some_and(|n| (12..=bytes.len() as u32).contains(&n)) {
            return Err(MeshProblem::GlbLength {
                declared: declared.unwrap_or(0),
                actual: bytes.len(),
            });
        }
    }
    let json = match gltf::Glb::from_slice(bytes) {
        Ok(glb) if bytes.starts_with(b"glTF") => glb.json.into_owned(),
        _ => bytes.to_vec(),
    };
    // Lossy: the gltf crate skips invalid UTF-8 in names it ignores, so this check must see
    // past it too.
    let Ok(root) = serde_json::from_str::<serde_json::Value>(&String::from_utf8_lossy(&json))
    else {
        return Ok(()); // Not JSON: the gltf crate says what is wrong.
    };
    let accessor_list = root["accessors"].as_array().map_or(&[][..], Vec::as_slice);
    let accessors = accessor_list.len() as u64;
    // The types the reader asserts (gltf 1.4 panics on a POSITION accessor of VEC2, for one).
    let expected_type = |semantic: &str| -> Option<(&[&str], &[u64])> {
        const FLOAT: &[u64] = &[5126];
        const TEXCOORD: &[u64] = &[5126, 5121, 5123];
        const INDEX: &[u64] = &[5121, 5123, 5125];
        match semantic {
            "POSITION" | "NORMAL" => Some((&["VEC3"], FLOAT)),
            "TANGENT" => Some((&["VEC4"], FLOAT)),
            "indices" => Some((&["SCALAR"], INDEX)),
            s if s.starts_with("TEXCOORD_") => Some((&["VEC2"], TEXCOORD)),
            _ => None,
        }
    };
    let primitives = root["meshes"]
        .as_array()
        .into_iter()
        .flatten()
        .flat_map(|m| m["primitives"].as_array().into_iter().flatten());
    for p in primitives {
        let attributes = p["attributes"].as_object().into_iter().flatten();
        let targets = p["targets"]
            .as_array()
            .into_iter()
            .flatten()
            .flat_map(|t| t.as_object().into_iter().flatten());
        let indices = p.get("indices").map(|i| ("indices", i));
        let named = attributes
            .chain(targets)
            .map(|(name, index)| (name.as_str(), index))
            .chain(indices);
        for (name, index) in named {
            let Some(i) = index.as_u64() else { continue };
            if i >= accessors {
                return Err(MeshProblem::MissingAccessor {
                    attribute: name.to_string(),
                    accessor: i,
                    accessors,
                });
            }
            let accessor = &accessor_list[i as usize];
            // gltf 1.4's reader computes `count - 1` unchecked (an overflow panic in debug
            // builds; found by `fuzz/`): glTF requires at least one element.
            if accessor["count"].as_u64() == Some(0) {
                return Err(MeshProblem::Parse(format!(
                    "attribute {name}'s accessor {i} has count 0 (glTF requires at least 1)"
                )));
            }
            if let Some((types, components)) = expected_type(name) {
                let ty = accessor["type"].as_str().unwrap_or("");
                let component = accessor["componentType"].as_u64().unwrap_or(0);
                if !types.contains(&ty) || !components.contains(&component) {
                    return Err(MeshProblem::AccessorType {
                        attribute: name.to_string(),
                        accessor: i,
                        found: ty.to_string(),
                        component,
                        expected: format!("{} of {components:?}", types.join(" or ")),
                    });
                }
            }
        }
    }
    Ok(())
}

/// A glTF file's geometry in world space, its materials, lights and cameras left out.
fn load_gltf(path: &Path) -> Result<Mesh, RenderError> {
    let scene = crate::gltf_scene::GltfScene::load(path)?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    scene.merged(&name).map_err(|m| mesh_error(path, m))
}
