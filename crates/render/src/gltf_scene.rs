//! glTF 2.0 scenes as glTF viewers show them: the default scene's node hierarchy and transforms,
//! every triangle primitive with its material, `KHR_lights_punctual` lights, the first camera,
//! metallic-roughness materials with their textures, samplers and `KHR_texture_transform`, alpha
//! modes opaque and mask; `.gltf` with its files and `.glb`. Measured materials come in by this
//! project's extension [`MEASURED_EXTENSION`] (docs/gltf-extension.md): a package, factorised
//! package, Bonn `.btf` file or UTIA folder named relative to the glTF file, drawn in place of the
//! material's PBR parameters, which stay its fallback.
//!
//! Files from strangers are read defensively: every URI must stay inside the scene's folder, a
//! node may have one parent (no cycles), counts and image sizes are bounded, and what cannot be
//! used is skipped with a note ([`GltfScene::notes`]) or refused with an error naming the file.

use crate::error::{MeshProblem, RenderError};
use crate::gpu_data::{MAX_LIGHTS, Vertex};
use crate::mesh::{Mesh, check_accessor_references};
use crate::scene::{Camera, Light, Material, Object, TexturedMaterial};
use base64::Engine;
use btf_core::light::Emitter;
use btf_core::pbr_texture::{
    Filter, PbrFactors, SamplerSpec, TextureImage, TextureRef, TexturedPbr, UvTransform, Wrap,
};
use btf_core::utia_dir::UtiaReadOptions;
use glam::{Mat4, Vec2, Vec3};
use std::collections::{HashMap, HashSet};
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

/// The extension naming a measured material (`materials[i].extensions`), vendor prefix `BTFR`.
pub const MEASURED_EXTENSION: &str = "BTFR_measured_material";
/// The extension's version this reader implements (`version` in the extension object).
pub const MEASURED_EXTENSION_VERSION: u64 = 1;

/// Most nodes, drawn primitives, lights, images or materials a scene may hold.
pub const MAX_ELEMENTS: usize = 65_536;
/// Most vertices across the scene's primitives.
pub const MAX_VERTICES: usize = 1 << 24;
/// Largest image side a texture may have (btf-core's image limit).
pub const MAX_TEXTURE_SIZE: u32 = btf_core::limits::MAX_IMAGE_SIZE;

/// Where an object comes from: names for the UI, and what its primitive has.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ObjectSource {
    /// The node's name (or `node N`).
    pub node: String,
    /// The material's name (or `material N`, `default material`).
    pub material: String,
    /// Whether the primitive has texture coordinates (set 0).
    pub has_uvs: bool,
}

/// A glTF scene, ready to draw.
#[derive(Clone, Debug, Default)]
pub struct GltfScene {
    /// One per triangle primitive of every node, in the node's world transform.
    pub objects: Vec<Object>,
    /// By object: its node, material and what its primitive has.
    pub sources: Vec<ObjectSource>,
    /// `KHR_lights_punctual` lights of the scene's nodes.
    pub lights: Vec<Light>,
    /// The first camera of the scene's nodes (perspective), if any.
    pub camera: Option<Camera>,
    /// What was skipped or replaced, and why (materials drawn by their fallback, primitives
    /// that are not triangles, features not read).
    pub notes: Vec<String>,
}

fn problem(path: &Path, problem: MeshProblem) -> RenderError {
    RenderError::Mesh {
        path: path.to_path_buf(),
        problem,
    }
}

impl GltfScene {
    /// Reads the glTF file `path` (`.gltf` or `.glb`) and what it names, relative to its folder.
    ///
    /// # Errors
    ///
    /// [`RenderError::Mesh`] naming `path`: the file cannot be read or parsed, it names an
    /// accessor or buffer that is missing or of the wrong kind, a URI leaves its folder, a node
    /// has two parents (or a cycle), counts or image sizes pass the limits, or it holds no
    /// triangles. Materials that cannot be opened are not errors: they draw their fallback.
    pub fn load(path: impl AsRef<Path>) -> Result<GltfScene, RenderError> {
        let path = path.as_ref();
        let bytes =
            std::fs::read(path).map_err(|e| problem(path, MeshProblem::Io(e.to_string())))?;
        let folder = path.parent().unwrap_or(Path::new("."));
        GltfScene::from_slice(&bytes, Some(folder)).map_err(|p| problem(path, p))
    }

    /// Reads a glTF file's bytes; what it names is read from `folder` (`None`: only what the
    /// file holds, its buffers and images embedded).
    ///
    /// # Errors
    ///
    /// The [`MeshProblem`]s of [`GltfScene::load`].
    pub fn from_slice(bytes: &[u8], folder: Option<&Path>) -> Result<GltfScene, MeshProblem> {
        check_accessor_references(bytes)?;
        let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| MeshProblem::Parse(e.to_string()))?;
        let doc = &gltf.document;
        for (what, count) in [
            ("nodes", doc.nodes().len()),
            ("materials", doc.materials().len()),
            ("images", doc.images().len()),
            ("meshes", doc.meshes().len()),
            ("accessors", doc.accessors().len()),
        ] {
            if count > MAX_ELEMENTS {
                return Err(MeshProblem::TooMany {
                    what,
                    count,
                    limit: MAX_ELEMENTS,
                });
            }
        }
        let buffers = read_buffers(doc, gltf.blob.as_deref(), folder)?;
        let mut reader = Reader {
            doc,
            folder,
            buffers,
            images: HashMap::new(),
            materials: HashMap::new(),
            meshes: HashMap::new(),
            vertices: 0,
            scene: GltfScene::default(),
        };
        reader.extensions_note();
        let scene = doc
            .default_scene()
            .or_else(|| doc.scenes().next())
            .ok_or_else(|| MeshProblem::Parse("the file has no scene".into()))?;
        reader.nodes(scene)?;
        let mut out = reader.scene;
        if out.objects.is_empty() {
            return Err(MeshProblem::NoTriangleGeometry);
        }
        if out.lights.len() > MAX_LIGHTS {
            out.notes.push(format!(
                "the scene has {} lights; the renderer draws the first {MAX_LIGHTS}",
                out.lights.len()
            ));
        }
        Ok(out)
    }

    /// The world bounds of every object (min, max).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.objects.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), o| {
                let (mlo, mhi) = o.mesh.bounds();
                let corners = (0..8).map(|k| {
                    let pick = |bit: u32, a: f32, b: f32| if k & bit == 0 { a } else { b };
                    Vec3::new(
                        pick(1, mlo.x, mhi.x),
                        pick(2, mlo.y, mhi.y),
                        pick(4, mlo.z, mhi.z),
                    )
                });
                corners.fold((lo, hi), |(lo, hi), c| {
                    let p = o.transform.transform_point3(c);
                    (lo.min(p), hi.max(p))
                })
            },
        )
    }

    /// The file's camera, or one framing the whole scene from the front, above and to the right
    /// (as glTF viewers frame a file without one).
    pub fn camera_or_framing(&self) -> Camera {
        if let Some(c) = self.camera {
            return c;
        }
        let (lo, hi) = self.bounds();
        let centre = (lo + hi) * 0.5;
        let radius = ((hi - lo) * 0.5).length().max(1e-3);
        let fov_y_deg = 45.0f32;
        let distance = radius / (fov_y_deg.to_radians() * 0.5).sin();
        Camera {
            position: centre + Vec3::new(0.35, 0.45, 1.0).normalize() * distance,
            target: centre,
            up: Vec3::Y,
            fov_y_deg,
            near: (distance - radius).max(distance * 1e-3),
            far: distance + radius * 2.0,
        }
    }

    /// Every object's mesh in world space, as one mesh (what `Mesh::load` reads from a glTF
    /// file: its geometry without its materials).
    ///
    /// # Errors
    ///
    /// [`MeshProblem::NoTextureCoordinates`] when a primitive has none (a BTF needs them).
    pub fn merged(&self, name: &str) -> Result<Mesh, MeshProblem> {
        let mut mesh = Mesh {
            name: name.to_string(),
            vertices: Vec::new(),
            indices: Vec::new(),
        };
        for (object, source) in self.objects.iter().zip(&self.sources) {
            if !source.has_uvs {
                return Err(MeshProblem::NoTextureCoordinates);
            }
            let base = mesh.vertices.len() as u32;
            let world = object.transform;
            let normal_matrix = glam::Mat3::from_mat4(world).inverse().transpose();
            mesh.vertices.extend(object.mesh.vertices.iter().map(|v| {
                let t = world.transform_vector3(Vec3::from_slice(&v.tangent[..3]));
                Vertex {
                    position: world.transform_point3(Vec3::from(v.position)).to_array(),
                    normal: (normal_matrix * Vec3::from(v.normal))
                        .normalize_or_zero()
                        .to_array(),
                    uv: v.uv,
                    tangent: t.normalize_or_zero().extend(v.tangent[3]).to_array(),
                }
            }));
            mesh.indices
                .extend(object.mesh.indices.iter().map(|i| base + i));
        }
        Ok(mesh)
    }
}

/// A URI of the file resolved inside `folder`: percent-decoded, relative, no `..` above the
/// folder, no scheme but `data:` (which the caller decodes).
fn resolve(folder: Option<&Path>, uri: &str) -> Result<PathBuf, MeshProblem> {
    let outside = || MeshProblem::UriOutsideFolder {
        uri: uri.chars().take(200).collect(),
    };
    let folder = folder.ok_or_else(outside)?;
    let decoded = percent_decode(uri).ok_or_else(outside)?;
    let relative = Path::new(&decoded);
    if decoded.contains(':') || decoded.starts_with('\\') {
        return Err(outside());
    }
    let mut depth = 0i32;
    for c in relative.components() {
        match c {
            Component::Normal(_) => depth += 1,
            Component::CurDir => {}
            Component::ParentDir => {
                depth -= 1;
                if depth < 0 {
                    return Err(outside());
                }
            }
            Component::RootDir | Component::Prefix(_) => return Err(outside()),
        }
    }
    Ok(folder.join(relative))
}

/// `%XX` escapes decoded; `None` for a malformed escape or a result that is not UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// A `data:` URI's bytes (base64 only, as glTF writes them).
fn data_uri(uri: &str) -> Option<Result<Vec<u8>, MeshProblem>> {
    let rest = uri.strip_prefix("data:")?;
    Some(match rest.split_once(";base64,") {
        Some((_, data)) => base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| MeshProblem::Parse(format!("a data URI: {e}"))),
        None => Err(MeshProblem::Parse("a data URI that is not base64".into())),
    })
}

/// A file named by the scene, read whole if it is a regular file of at most `limit` bytes.
fn read_file(folder: Option<&Path>, uri: &str, limit: u64) -> Result<Vec<u8>, MeshProblem> {
    let path = resolve(folder, uri)?;
    let fits = std::fs::metadata(&path).is_ok_and(|m| m.is_file() && m.len() <= limit);
    if !fits {
        return Err(MeshProblem::Buffer {
            uri: uri.to_string(),
            limit: limit as usize,
        });
    }
    std::fs::read(&path).map_err(|e| MeshProblem::Io(format!("{}: {e}", path.display())))
}

fn read_buffers(
    doc: &gltf::Document,
    blob: Option<&[u8]>,
    folder: Option<&Path>,
) -> Result<Vec<Vec<u8>>, MeshProblem> {
    doc.buffers()
        .map(|b| {
            let data = match b.source() {
                gltf::buffer::Source::Bin => blob
                    .map(<[u8]>::to_vec)
                    .ok_or_else(|| MeshProblem::Parse("buffer names a missing BIN chunk".into()))?,
                gltf::buffer::Source::Uri(uri) => match data_uri(uri) {
                    Some(d) => d?,
                    // glTF allows 3 bytes of padding past the declared length.
                    None => read_file(folder, uri, b.length() as u64 + 3)?,
                },
            };
            if data.len() < b.length() {
                return Err(MeshProblem::Parse(format!(
                    "buffer {} holds {} bytes, it declares {}",
                    b.index(),
                    data.len(),
                    b.length()
                )));
            }
            Ok(data)
        })
        .collect()
}

/// A primitive's geometry in model space, and whether it has texture coordinates.
#[derive(Clone)]
struct Primitive {
    mesh: Arc<Mesh>,
    has_uvs: bool,
}

struct Reader<'a> {
    doc: &'a gltf::Document,
    folder: Option<&'a Path>,
    buffers: Vec<Vec<u8>>,
    /// Decoded images by (index, sRGB): an image may serve both as colour and as data.
    images: HashMap<(usize, bool), Option<Arc<TextureImage>>>,
    /// Materials made, by index (`None`: the default material).
    materials: HashMap<Option<usize>, Material>,
    /// Primitives read, by (mesh, primitive); `None` where one is not drawn.
    meshes: HashMap<(usize, usize), Option<Primitive>>,
    vertices: usize,
    scene: GltfScene,
}

impl Reader<'_> {
    fn note(&mut self, note: String) {
        if !self.scene.notes.contains(&note) {
            self.scene.notes.push(note);
        }
    }

    /// Extensions the file uses that this reader does not read.
    fn extensions_note(&mut self) {
        const READ: [&str; 3] = [
            "KHR_lights_punctual",
            "KHR_texture_transform",
            MEASURED_EXTENSION,
        ];
        let unread: Vec<&str> = self
            .doc
            .extensions_used()
            .filter(|e| !READ.contains(e))
            .collect();
        if !unread.is_empty() {
            self.note(format!(
                "extensions not read (drawn without them): {}",
                unread.join(", ")
            ));
        }
    }

    /// Walks the scene's nodes from its roots, each once.
    fn nodes(&mut self, scene: gltf::Scene) -> Result<(), MeshProblem> {
        let mut seen = HashSet::new();
        let mut cameras = Vec::new();
        // Depth first in the file's order (a stack, so each list goes on reversed).
        let mut stack: Vec<(gltf::Node, Mat4)> =
            scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
        stack.reverse();
        while let Some((node, parent)) = stack.pop() {
            if !seen.insert(node.index()) {
                return Err(MeshProblem::NodeGraph { node: node.index() });
            }
            let local = Mat4::from_cols_array_2d(&node.transform().matrix());
            let world = parent * local;
            if !world.is_finite() {
                self.note(format!(
                    "{} has a non-finite transform; skipped",
                    node_name(&node)
                ));
                continue;
            }
            let first = stack.len();
            stack.extend(node.children().map(|c| (c, world)));
            stack[first..].reverse();
            if let Some(mesh) = node.mesh() {
                self.mesh(&node, mesh, world)?;
            }
            if let Some(light) = node.light() {
                self.light(light, world);
            }
            if let Some(camera) = node.camera() {
                cameras.push((node.index(), camera, world));
            }
        }
        // The first camera in the file's order among the scene's nodes.
        cameras.sort_by_key(|(i, _, _)| *i);
        if let Some((_, camera, world)) = cameras.into_iter().next() {
            self.camera(camera, world);
        }
        Ok(())
    }

    fn mesh(
        &mut self,
        node: &gltf::Node,
        mesh: gltf::Mesh,
        world: Mat4,
    ) -> Result<(), MeshProblem> {
        for prim in mesh.primitives() {
            let key = (mesh.index(), prim.index());
            if !self.meshes.contains_key(&key) {
                let read = self.primitive(&mesh, &prim)?;
                self.meshes.insert(key, read);
            }
            let Some(Primitive {
                mesh: geometry,
                has_uvs,
            }) = self.meshes[&key].clone()
            else {
                continue;
            };
            if self.scene.objects.len() >= MAX_ELEMENTS {
                return Err(MeshProblem::TooMany {
                    what: "drawn primitives",
                    count: self.scene.objects.len() + 1,
                    limit: MAX_ELEMENTS,
                });
            }
            let material = self.material(prim.material(), has_uvs);
            let material_name = match prim.material().index() {
                Some(i) => prim
                    .material()
                    .name()
                    .map_or_else(|| format!("material {i}"), str::to_string),
                None => "default material".into(),
            };
            self.scene.objects.push(Object {
                mesh: geometry,
                transform: world,
                material,
            });
            self.scene.sources.push(ObjectSource {
                node: node_name(node),
                material: material_name,
                has_uvs,
            });
        }
        Ok(())
    }

    /// A primitive's geometry in model space (normals and tangents made where it has none), and
    /// whether it has texture coordinates; `None` when it is not drawn (noted).
    fn primitive(
        &mut self,
        mesh: &gltf::Mesh,
        prim: &gltf::Primitive,
    ) -> Result<Option<Primitive>, MeshProblem> {
        let label = format!(
            "{} primitive {}",
            mesh.name()
                .map_or_else(|| format!("mesh {}", mesh.index()), str::to_string),
            prim.index()
        );
        if prim.mode() != gltf::mesh::Mode::Triangles {
            self.note(format!(
                "{label}: {:?} are not drawn (triangles only)",
                prim.mode()
            ));
            return Ok(None);
        }
        let buffers = &self.buffers;
        let reader = prim.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let Some(positions) = reader.read_positions() else {
            self.note(format!("{label}: no positions; not drawn"));
            return Ok(None);
        };
        let positions: Vec<[f32; 3]> = positions.collect();
        self.vertices += positions.len();
        if self.vertices > MAX_VERTICES {
            return Err(MeshProblem::TooMany {
                what: "vertices",
                count: self.vertices,
                limit: MAX_VERTICES,
            });
        }
        let uvs: Option<Vec<[f32; 2]>> = reader.read_tex_coords(0).map(|t| t.into_f32().collect());
        let normals: Option<Vec<[f32; 3]>> = reader.read_normals().map(|n| n.collect());
        let tangents: Option<Vec<[f32; 4]>> = reader.read_tangents().map(|t| t.collect());
        let vertices = (0..positions.len())
            .map(|k| {
                let uv: [f32; 2] = at(&uvs, k).unwrap_or_default();
                Vertex {
                    position: positions[k],
                    normal: at(&normals, k).unwrap_or_default(),
                    uv: [uv[0], 1.0 - uv[1]],
                    tangent: at(&tangents, k).unwrap_or_default(),
                }
            })
            .collect();
        let indices = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..positions.len() as u32).collect(),
        };
        let mut m = Mesh {
            name: label.clone(),
            vertices,
            indices,
        };
        let checked = m.validate().and_then(|()| match normals {
            Some(_) => Ok(()),
            None => m.generate_normals(),
        });
        if let Err(why) = checked {
            self.note(format!("{label}: {why}; not drawn"));
            return Ok(None);
        }
        if tangents.is_none() && uvs.is_some() {
            m.generate_tangents();
        }
        Ok(Some(Primitive {
            mesh: Arc::new(m),
            has_uvs: uvs.is_some(),
        }))
    }

    fn light(&mut self, light: gltf::khr_lights_punctual::Light, world: Mat4) {
        use gltf::khr_lights_punctual::Kind;
        let position = world.transform_point3(Vec3::ZERO);
        // A light shines along its node's -z.
        let direction = world.transform_vector3(-Vec3::Z).normalize_or(-Vec3::Z);
        let kind = match light.kind() {
            Kind::Directional => Emitter::Directional { direction },
            Kind::Point => Emitter::Point { position },
            Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => Emitter::Spot {
                position,
                direction,
                inner_deg: inner_cone_angle.to_degrees(),
                outer_deg: outer_cone_angle.to_degrees(),
            },
        };
        let finite = |x: f32| if x.is_finite() { x.max(0.0) } else { 0.0 };
        self.scene.lights.push(Light {
            kind,
            color: Vec3::from(light.color()).map(finite),
            intensity: finite(light.intensity()),
        });
    }

    fn camera(&mut self, camera: gltf::Camera, world: Mat4) {
        match camera.projection() {
            gltf::camera::Projection::Perspective(p) => {
                let position = world.transform_point3(Vec3::ZERO);
                let forward = world.transform_vector3(-Vec3::Z).normalize_or(-Vec3::Z);
                let near = p.znear();
                self.scene.camera = Some(Camera {
                    position,
                    target: position + forward,
                    up: world.transform_vector3(Vec3::Y).normalize_or(Vec3::Y),
                    fov_y_deg: p.yfov().to_degrees(),
                    near,
                    // An infinite projection gets a far plane well beyond anything near.
                    far: p.zfar().unwrap_or(near * 1.0e5),
                });
            }
            gltf::camera::Projection::Orthographic(_) => {
                self.note("an orthographic camera is not read; framing the scene instead".into());
            }
        }
    }

    /// How a primitive with `material` is drawn (made once per material).
    fn material(&mut self, material: gltf::Material, has_uvs: bool) -> Material {
        let key = material.index();
        if let Some(m) = self.materials.get(&key) {
            return m.clone();
        }
        let name = material
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| key.map_or("default material".into(), |i| format!("material {i}")));
        let measured = material
            .extensions()
            .and_then(|e| e.get(MEASURED_EXTENSION))
            .map(|value| self.measured(&name, value, has_uvs));
        let drawn = match measured {
            Some(Ok(m)) => m,
            Some(Err(why)) => {
                self.note(format!(
                    "material '{name}': {why}; drawing its glTF fallback"
                ));
                self.textured(&name, &material)
            }
            None => self.textured(&name, &material),
        };
        self.materials.insert(key, drawn.clone());
        drawn
    }

    /// The measured material the extension object `value` names.
    fn measured(
        &mut self,
        name: &str,
        value: &serde_json::Value,
        has_uvs: bool,
    ) -> Result<Material, String> {
        let version = value["version"]
            .as_u64()
            .unwrap_or(MEASURED_EXTENSION_VERSION);
        if version != MEASURED_EXTENSION_VERSION {
            return Err(format!(
                "{MEASURED_EXTENSION} version {version} (this reader reads version \
                 {MEASURED_EXTENSION_VERSION})"
            ));
        }
        let uri = value["uri"]
            .as_str()
            .ok_or_else(|| format!("{MEASURED_EXTENSION} has no uri"))?;
        if !has_uvs {
            return Err("its primitive has no texture coordinates (a BTF needs them)".into());
        }
        let uv_scale = match value.get("uvScale") {
            None => 1.0,
            Some(s) => s
                .as_f64()
                .map(|s| s as f32)
                .filter(|s| s.is_finite() && *s > 0.0)
                .ok_or_else(|| format!("uvScale {s} is not a positive number"))?,
        };
        let path = resolve(self.folder, uri).map_err(|e| e.to_string())?;
        let opened = btf_core::open_material(&path, &UtiaReadOptions::default())
            .map_err(|e| format!("cannot open '{uri}': {e}"))?;
        Ok(Material::opened(name.to_string(), opened, uv_scale))
    }

    /// The material's metallic-roughness parameters and textures.
    fn textured(&mut self, name: &str, material: &gltf::Material) -> Material {
        let pbr = material.pbr_metallic_roughness();
        let alpha_cutoff = match material.alpha_mode() {
            gltf::material::AlphaMode::Opaque => None,
            gltf::material::AlphaMode::Mask => Some(material.alpha_cutoff().unwrap_or(0.5)),
            gltf::material::AlphaMode::Blend => {
                self.note(format!(
                    "material '{name}': alpha mode BLEND is drawn opaque"
                ));
                None
            }
        };
        let factors = PbrFactors {
            base_color: pbr.base_color_factor(),
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
            emissive: material.emissive_factor(),
            normal_scale: material.normal_texture().map_or(1.0, |t| t.scale()),
            occlusion_strength: material.occlusion_texture().map_or(1.0, |t| t.strength()),
            alpha_cutoff,
        };
        let base_color = pbr
            .base_color_texture()
            .map(|t| (t.texture(), t.tex_coord(), t.texture_transform()));
        let metallic_roughness = pbr
            .metallic_roughness_texture()
            .map(|t| (t.texture(), t.tex_coord(), t.texture_transform()));
        let emissive = material
            .emissive_texture()
            .map(|t| (t.texture(), t.tex_coord(), t.texture_transform()));
        // Normal and occlusion textures take no KHR_texture_transform in the gltf crate's API.
        let normal = material
            .normal_texture()
            .map(|t| (t.texture(), t.tex_coord(), None));
        let occlusion = material
            .occlusion_texture()
            .map(|t| (t.texture(), t.tex_coord(), None));
        let textured = TexturedPbr {
            factors,
            base_color: self.texture(name, base_color, true),
            metallic_roughness: self.texture(name, metallic_roughness, false),
            normal: self.texture(name, normal, false),
            occlusion: self.texture(name, occlusion, false),
            emissive: self.texture(name, emissive, true),
        };
        let untextured = [
            &textured.base_color,
            &textured.metallic_roughness,
            &textured.normal,
            &textured.occlusion,
            &textured.emissive,
        ]
        .iter()
        .all(|t| t.is_none());
        if untextured && factors.alpha_cutoff.is_none() && factors.emissive == [0.0; 3] {
            // The constant GGX reference draws exactly this.
            let [r, g, b, _] = factors.base_color;
            return Material::Pbr {
                base_color: Vec3::new(r, g, b),
                metallic: factors.metallic,
                roughness: factors.roughness,
            };
        }
        Material::Textured(TexturedMaterial::new(name, textured))
    }

    /// One texture reference; `None` (noted) when its image cannot be used.
    fn texture(
        &mut self,
        material: &str,
        info: Option<(gltf::Texture, u32, Option<gltf::texture::TextureTransform>)>,
        srgb: bool,
    ) -> Option<TextureRef> {
        let (texture, tex_coord, transform) = info?;
        let tex_coord = transform
            .as_ref()
            .and_then(|t| t.tex_coord())
            .unwrap_or(tex_coord);
        if tex_coord != 0 {
            self.note(format!(
                "material '{material}': texture coordinate set {tex_coord} is not read; its \
                 texture is left out"
            ));
            return None;
        }
        let source = texture.source();
        let image = self.image(source, srgb)?;
        let s = texture.sampler();
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
            gltf::texture::WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        };
        use gltf::texture::MinFilter as M;
        let (min, mip) = match s.min_filter() {
            Some(M::Nearest) => (Filter::Nearest, None),
            Some(M::Linear) => (Filter::Linear, None),
            Some(M::NearestMipmapNearest) => (Filter::Nearest, Some(Filter::Nearest)),
            Some(M::LinearMipmapNearest) => (Filter::Linear, Some(Filter::Nearest)),
            Some(M::NearestMipmapLinear) => (Filter::Nearest, Some(Filter::Linear)),
            Some(M::LinearMipmapLinear) | None => (Filter::Linear, Some(Filter::Linear)),
        };
        let mag = match s.mag_filter() {
            Some(gltf::texture::MagFilter::Nearest) => Filter::Nearest,
            _ => Filter::Linear,
        };
        let transform = transform.map_or_else(UvTransform::default, |t| UvTransform {
            offset: Vec2::from(t.offset()),
            rotation_rad: t.rotation(),
            scale: Vec2::from(t.scale()),
        });
        Some(TextureRef {
            image,
            sampler: SamplerSpec {
                wrap_u: wrap(s.wrap_s()),
                wrap_v: wrap(s.wrap_t()),
                mag,
                min,
                mip,
            },
            transform,
        })
    }

    /// An image decoded to RGBA8 with its mips; `None` (noted) when it cannot be read.
    fn image(&mut self, image: gltf::Image, srgb: bool) -> Option<Arc<TextureImage>> {
        let key = (image.index(), srgb);
        if let Some(done) = self.images.get(&key) {
            return done.clone();
        }
        let decoded = self.decode(&image);
        let label = image.name().map_or_else(
            || format!("image {}", image.index()),
            |n| format!("image '{n}'"),
        );
        let made = match decoded {
            Ok((w, h, rgba)) => TextureImage::new(w, h, srgb, rgba).map(Arc::new),
            Err(why) => {
                self.note(format!("{label}: {why}; its textures are left out"));
                None
            }
        };
        self.images.insert(key, made.clone());
        made
    }

    fn decode(&self, image: &gltf::Image) -> Result<(u32, u32, Vec<[u8; 4]>), String> {
        // gltf 1.4's `Image::source` unwraps these unchecked (found by `fuzz/`, input kept in
        // `fuzz/regressions/gltf/`).
        let json = self.doc.as_json().images.get(image.index());
        match json.map(|j| {
            (
                j.buffer_view.is_some(),
                j.uri.is_some(),
                j.mime_type.is_some(),
            )
        }) {
            Some((false, false, _)) => return Err("it has neither a uri nor a buffer view".into()),
            Some((true, _, false)) => return Err("its buffer view has no mimeType".into()),
            _ => {}
        }
        let bytes = match image.source() {
            gltf::image::Source::View { view, .. } => {
                let buffer = self
                    .buffers
                    .get(view.buffer().index())
                    .ok_or("its buffer is missing")?;
                buffer
                    .get(view.offset()..view.offset().saturating_add(view.length()))
                    .ok_or("its buffer view is past its buffer")?
                    .to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => match data_uri(uri) {
                Some(d) => d.map_err(|e| e.to_string())?,
                None => read_file(self.folder, uri, 1 << 30).map_err(|e| e.to_string())?,
            },
        };
        let reader = image::ImageReader::new(std::io::Cursor::new(&bytes))
            .with_guessed_format()
            .map_err(|e| e.to_string())?;
        let (w, h) = reader.into_dimensions().map_err(|e| e.to_string())?;
        if w.max(h) > MAX_TEXTURE_SIZE || w == 0 || h == 0 {
            return Err(format!(
                "{w} x {h} is not a texture size (1 to {MAX_TEXTURE_SIZE} a side)"
            ));
        }
        let decoded = image::load_from_memory(&bytes).map_err(|e| e.to_string())?;
        let rgba = decoded.to_rgba8();
        let texels = rgba.pixels().map(|p| p.0).collect();
        Ok((w, h, texels))
    }
}

/// Element `k` of an optional attribute.
fn at<T: Copy>(attribute: &Option<Vec<T>>, k: usize) -> Option<T> {
    attribute.as_ref().and_then(|v| v.get(k).copied())
}

fn node_name(node: &gltf::Node) -> String {
    node.name()
        .map_or_else(|| format!("node {}", node.index()), str::to_string)
}
