//! Image BTFs: their material bind group layout and each one's resident slices; the light
//! slices each material's objects need under the scene's lights (from their tangent frames,
//! btf-core's `residency`), streamed in at the mip levels the view samples under one budget
//! that the scene's materials share (btf-core's `residency::share_budget`);
//! the program, specialisation and bind group an object in one is drawn with.

use super::{Binding, Renderer};
use crate::btf_gpu::GpuBtf;
use crate::gpu_data::{self, Specialisation, bindings as b};
use crate::mesh::Mesh;
use crate::notes::{EnvironmentLight, MaterialKind, Note, Unlit};
use crate::pipelines;
use crate::scene::{BtfMaterial, Emitter, Material, MaterialId, Object, RenderOptions, Scene};
use crate::shaders::Program;
use btf_core::SpatialFilter;
use btf_core::environment::EnvironmentMode;
use btf_core::frame::TangentFrame;
use btf_core::residency::{Claim, SurfaceSample, required_lights, share_budget};
use glam::{Mat3, Vec3, Vec4};
use std::collections::HashMap;
use std::sync::Arc;

/// Vertices sampled per object for residency planning (a stride over larger meshes).
const RESIDENCY_SAMPLES: usize = 4096;

/// The image BTFs on the GPU: group 2 of [`Program::Btf`] and each material's resident slices.
pub(super) struct ImageBtfs {
    /// Group 2 of the image BTF program.
    pub(super) layout: wgpu::BindGroupLayout,
    /// Each material seen, by id.
    pub(super) gpu: HashMap<MaterialId, GpuBtf>,
    /// The materials the last frame drew.
    pub(super) drawn: Vec<MaterialId>,
}

impl ImageBtfs {
    pub(super) fn new(device: &wgpu::Device) -> ImageBtfs {
        let filterable = wgpu::TextureSampleType::Float { filterable: true };
        let fragment = wgpu::ShaderStages::FRAGMENT;
        let layout = pipelines::layout(
            device,
            "btf material",
            &[
                pipelines::uniform(b::BTF_PARAMS, fragment),
                pipelines::uniform(b::BTF_SLOT_TABLE, fragment),
                pipelines::texture_array(b::BTF_LOOKUP_MAPS, wgpu::TextureSampleType::Uint),
                pipelines::texture_array(b::BTF_SLICES, filterable),
                pipelines::sampler(b::BTF_SAMPLER),
            ],
        );
        ImageBtfs {
            layout,
            gpu: HashMap::new(),
            drawn: Vec::new(),
        }
    }
}

/// What an image BTF needs this frame: its surface samples, and the finest mip level any of its
/// objects needs.
struct Needs {
    material: Arc<BtfMaterial>,
    samples: Vec<SurfaceSample>,
    finest_level: u32,
}

impl Renderer {
    /// Works out which light slices each image BTF of `scene` needs and streams them in: without
    /// waiting (at most a few uploads per call) or, when `blocking`, until every needed slice is
    /// resident.
    pub(super) fn prepare_image_btfs(&mut self, scene: &Scene, blocking: bool) {
        let lights: Vec<Emitter> = scene
            .lights
            .iter()
            .take(gpu_data::MAX_LIGHTS)
            .map(|l| l.kind)
            .collect();
        let tau = scene.options.tap_threshold;
        let mut per_material: HashMap<MaterialId, Needs> = HashMap::new();
        // The materials in the scene's order of first use.
        let mut order = Vec::new();
        for object in &scene.objects {
            let Material::Btf(material) = &object.material else {
                continue;
            };
            if !per_material.contains_key(&material.id()) {
                order.push(material.id());
            }
            let entry = per_material.entry(material.id()).or_insert_with(|| Needs {
                material: material.clone(),
                samples: Vec::new(),
                finest_level: u32::MAX,
            });
            let mesh = if object.mesh.validate().is_ok() {
                &object.mesh
            } else {
                &self.default_mesh
            };
            entry.finest_level = entry.finest_level.min(finest_level_needed(
                scene,
                mesh,
                object,
                material,
                self.viewport,
            ));
            let normal_matrix = Mat3::from_mat4(object.transform).inverse().transpose();
            let stride = (mesh.vertices.len() / RESIDENCY_SAMPLES).max(1);
            for v in mesh.vertices.iter().step_by(stride) {
                let t = Vec4::from(v.tangent);
                entry.samples.push(SurfaceSample {
                    position: object.transform.transform_point3(Vec3::from(v.position)),
                    frame: TangentFrame::from_normal_tangent(
                        normal_matrix * Vec3::from(v.normal),
                        object.transform.transform_vector3(t.truncate()),
                        t.w,
                    ),
                });
            }
        }
        let light_mode = scene.options.sampling.light;
        // Each material on the GPU (made with one layer; its share follows) and what it needs.
        let mut planned = Vec::new();
        for id in order {
            let Some(needs) = per_material.remove(&id) else {
                continue;
            };
            let Needs {
                material,
                samples,
                finest_level,
            } = needs;
            if !self.image_btfs.gpu.contains_key(&id) {
                match GpuBtf::new(&self.ctx.device, &self.ctx.queue, material.clone(), 0) {
                    Ok(g) => {
                        if let Some(what) = g.fallback() {
                            self.log(Note::Substituted {
                                material: material.name.clone(),
                                what: what.to_string(),
                            });
                        }
                        self.image_btfs.gpu.insert(id, g);
                    }
                    Err(e) => {
                        self.log(Note::MaterialFailed {
                            material: material.name.clone(),
                            error: e.to_string(),
                        });
                        continue;
                    }
                }
            }
            let Some(gpu) = self.image_btfs.gpu.get_mut(&id) else {
                continue; // not made: the error is logged above
            };
            gpu.set_tap_threshold(&self.ctx.device, &self.ctx.queue, tau);
            let light_map = gpu.maps().light.get(light_mode);
            let needed = required_lights(&samples, &lights, light_map, gpu.light_layout.len());
            let layer = gpu.layer_bytes_for(finest_level);
            let claim = Claim {
                need: layer * needed.len() as u64,
                most: layer * gpu.light_layout.len() as u64,
            };
            planned.push((id, finest_level, needed, claim));
        }
        self.image_btfs.drawn = planned.iter().map(|p| p.0).collect();
        // One budget for the scene's image BTFs, shared by btf-core's rule.
        let budget = scene.options.slice_budget_bytes;
        let claims: Vec<Claim> = planned.iter().map(|p| p.3).collect();
        let shares = share_budget(budget, &claims);
        let held: u64 = planned
            .iter()
            .filter_map(|p| self.image_btfs.gpu.get(&p.0))
            .map(GpuBtf::held_bytes)
            .sum();
        for ((id, finest_level, needed, _), share) in planned.into_iter().zip(shares) {
            let Some(gpu) = self.image_btfs.gpu.get_mut(&id) else {
                continue;
            };
            let over = held > budget;
            gpu.set_budget(&self.ctx.device, &self.ctx.queue, share, needed.len(), over);
            gpu.set_base_level(&self.ctx.device, &self.ctx.queue, finest_level, blocking);
            let notes = gpu.update(&self.ctx.queue, &needed, self.frame_index, blocking);
            for note in notes {
                self.log(note);
            }
        }
    }

    /// How an object in image BTF `m` is drawn; `None` where the material is not on the GPU or a
    /// slice failed to load.
    pub(super) fn image_btf_binding(
        &mut self,
        m: &Arc<BtfMaterial>,
        options: &RenderOptions,
        environment: Option<EnvironmentMode>,
        common: Specialisation,
    ) -> Option<Binding> {
        let sampler = self.sampler(options.sampling.spatial);
        if let Some(gpu) = self
            .image_btfs
            .gpu
            .get_mut(&m.id())
            .filter(|g| !g.has_failures())
        {
            let group = gpu.bind_group(
                &self.ctx.device,
                &self.image_btfs.layout,
                &sampler,
                options.sampling.spatial,
            );
            if environment.is_some() {
                let why = Unlit::ImageBtf {
                    lights: gpu.light_layout.len(),
                };
                let light = EnvironmentLight::Unlit(why.clone());
                self.environment_light.insert(m.id(), light);
                self.log(Note::UnlitByEnvironment {
                    material: m.name.clone(),
                    why,
                });
            }
            let spec = Specialisation {
                sampling: super::sampling_codes(options, options.sampling.spatial),
                ..common
            };
            return Some(Binding {
                program: Program::Btf,
                specialisation: spec,
                bind_group: group,
            });
        }
        self.log(Note::MaterialUnavailable {
            material: m.name.clone(),
            kind: MaterialKind::ImageBtf,
        });
        None
    }
}

/// The finest mip level that `object` (drawn with `material`) can need in `scene`'s view over
/// `viewport`: only trilinear filtering reads levels by the footprint (nearest and bilinear read
/// level 0); the bound is btf-core's `mip::finest_level_needed`, from the object's bounding
/// sphere (its nearest point to the camera, its farthest angle from the view axis) and the
/// mesh's sparsest texels.
fn finest_level_needed(
    scene: &Scene,
    mesh: &Mesh,
    object: &Object,
    material: &BtfMaterial,
    viewport: (u32, u32),
) -> u32 {
    if scene.options.sampling.spatial != SpatialFilter::Trilinear {
        return 0;
    }
    let camera = &scene.camera;
    let (centre, radius) = mesh.bounding_sphere(&object.transform);
    let to_centre = centre - camera.position;
    let distance = (to_centre.length() - radius).max(camera.near);
    // The farthest from the view axis the object can be seen (past 90°: anywhere in the frame).
    let forward = (camera.target - camera.position).normalize_or_zero();
    let angular_radius = (radius / to_centre.length()).min(1.0).asin();
    let off_axis = forward.angle_between(to_centre) + angular_radius;
    let off_axis_deg = if off_axis.is_finite() {
        off_axis.to_degrees()
    } else {
        90.0
    };
    let info = material.info();
    let texels_per_uv = info.image_width.min(info.image_height) as f32 * material.uv_scale;
    let density = texels_per_uv / mesh.max_world_per_uv(&object.transform);
    btf_core::mip::finest_level_needed(
        distance,
        camera.fov_y_deg,
        viewport,
        off_axis_deg,
        density,
        16,
    )
}
