//! The renderer: draws scenes (BTF images, factorised BTFs, the PBR reference, the fallback) to
//! any target on one device, streams BTF light slices in as the scene needs them, and reads
//! headless renders and single pixels back. Nothing here panics on bad input: broken meshes are
//! replaced by a default cube, materials that fail to load are drawn in magenta, a shader that
//! fails to compile is replaced by the fallback program painting one loud colour; each logs the
//! cause once.
//!
//! Its parts: [`crate::uniforms`] (frame, lights, objects), [`crate::pipelines`] (modules,
//! pipelines, bind group layouts), [`crate::targets`] (depth and MSAA buffers),
//! [`crate::readback`], [`crate::btf_gpu`] and [`crate::factored`] (the materials).

use crate::btf_gpu::{GpuBtf, ResidencyReport};
use crate::context::GpuContext;
use crate::environment::{Accumulation, GpuEnvironment, SAMPLE_FORMAT, progressive_key};
use crate::error::RenderError;
use crate::factored::GpuFactored;
use crate::gpu_data::{
    self, Fallback, Lights, Object, PbrMaterial, Specialisation, bindings, environment_code,
    horizon_code, mode_code, output_code, spatial_code, tone_code,
};
use crate::gpu_timer::{GpuTimer, GpuTiming};
use crate::mesh::Mesh;
use crate::pipelines::{INSPECT_TARGETS, Pass, PipelineKey, Pipelines, inspect_format};
use crate::scene::{LightKind, Material, RenderOptions, Scene};
use crate::shaders::Program;
use crate::targets::Targets;
use crate::uniforms::{self, PixelCrop};
use btf_core::angular_map::LookupMaps;
use btf_core::environment::EnvironmentMode;
use btf_core::frame::TangentFrame;
use btf_core::residency::{LightSample, SurfaceSample, required_lights};
use btf_core::{AngularMode, SpatialFilter};
use glam::{Mat3, Vec3, Vec4};
use std::collections::HashMap;
use std::sync::Arc;
// std's Instant panics in a browser; web-time is std's own on native targets.
use web_time::Instant;

/// Colour of an object whose material failed to load.
pub const MISSING_MATERIAL_COLOUR: [f32; 4] = [1.0, 0.0, 1.0, 1.0];
/// Colour painted in place of a program that failed to compile.
pub const BROKEN_SHADER_COLOUR: [f32; 4] = [0.6, 1.0, 0.0, 1.0];
/// Colour format of headless display renders.
pub const DISPLAY_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Colour format of headless linear / debug renders.
pub const HDR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
/// Vertices sampled per object for residency planning (a stride over larger meshes).
const RESIDENCY_SAMPLES: usize = 4096;

/// What the fragment stage writes (`OUTPUT_*` in the codes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OutputMode {
    /// Tone-mapped, display-encoded.
    Display,
    /// Linear radiance.
    Linear,
    /// (u, v, mip lod) of the BTF lookup.
    UvLod,
    /// First light's direction in the tangent frame.
    LightInTangent,
    /// View direction in the tangent frame.
    ViewInTangent,
}

/// What the warning for a material the renderer cannot light by the environment says after its
/// name (an image BTF, whose sum would need every light slice resident, or factors the GPU's sum
/// does not take): it is drawn without the environment's light.
pub const UNLIT_BY_ENVIRONMENT: &str = "takes no light from the environment";

/// A log line for the viewer's log panel.
#[derive(Clone, Debug, PartialEq)]
pub struct LogEntry {
    /// Error or warning.
    pub level: log::Level,
    /// What happened.
    pub message: String,
}

/// Timings of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// CPU time to record and submit, milliseconds.
    pub cpu_ms: f64,
    /// GPU time of the render pass from timestamp queries, when measured and supported.
    pub gpu_ms: Option<f64>,
    /// Draw calls.
    pub draws: u32,
}

/// Where to draw.
pub struct RenderTarget<'a> {
    /// The colour view.
    pub view: &'a wgpu::TextureView,
    /// Its format.
    pub format: wgpu::TextureFormat,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
}

/// Everything the GPU computed for one pixel (the inspector's readback).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelInspection {
    /// Linear radiance.
    pub radiance: Vec3,
    /// Mesh uv (before the material's uv scale) and the mip level of detail.
    pub uv_lod: Vec3,
    /// First light's direction in the tangent frame (not normalised on the GPU).
    pub light_in_tangent: Vec3,
    /// View direction in the tangent frame.
    pub view_in_tangent: Vec3,
}

/// A pixel inspection on its way ([`Renderer::start_inspect_pixel`]).
pub struct PendingInspection {
    read: crate::readback::PendingRead,
    format: wgpu::TextureFormat,
}

impl PendingInspection {
    /// The inspection once the GPU's answer is back (`Ok(None)`: no object covers the pixel),
    /// `None` before: call again on a later frame (natively, once the device was polled).
    pub fn try_finish(&self) -> Option<Result<Option<PixelInspection>, RenderError>> {
        let data = match self.read.try_finish()? {
            Ok(d) => d,
            Err(e) => return Some(Err(e)),
        };
        let values: Vec<[f32; 4]> = data
            .iter()
            .map(|bytes| match self.format {
                wgpu::TextureFormat::Rgba32Float => bytemuck::pod_read_unaligned(&bytes[..16]),
                _ => [0, 2, 4, 6]
                    .map(|i| half::f16::from_le_bytes([bytes[i], bytes[i + 1]]).to_f32()),
            })
            .collect();
        if values[1][3] < 0.5 {
            return Some(Ok(None));
        }
        let v3 = |v: [f32; 4]| Vec3::new(v[0], v[1], v[2]);
        Some(Ok(Some(PixelInspection {
            radiance: v3(values[0]),
            uv_lod: v3(values[1]),
            light_in_tangent: v3(values[2]),
            view_in_tangent: v3(values[3]),
        })))
    }
}

struct GpuMesh {
    /// The mesh these buffers were made from: the cache is keyed by address, and an address can
    /// be reused once a mesh is dropped, so a hit must still point at the same mesh.
    mesh: std::sync::Weak<Mesh>,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    count: u32,
    used: u64,
}

/// Per-object GPU state: its transform uniform and the uniform of a PBR or fallback material.
struct ObjectSlot {
    buffer: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    material: wgpu::Buffer,
    material_group: wgpu::BindGroup,
}

/// A material's program, specialisation and bind group.
type Binding = (Program, Specialisation, wgpu::BindGroup);

/// One draw call, everything resolved before the pass borrows it.
struct Draw {
    mesh: usize,
    object: usize,
    key: PipelineKey,
    material: wgpu::BindGroup,
}

/// Where a pass writes colour.
enum Colour<'a> {
    Target(&'a RenderTarget<'a>),
    Inspect(&'a [wgpu::TextureView]),
}

/// The renderer. Create one per device.
pub struct Renderer {
    ctx: GpuContext,
    pipelines: Pipelines,
    samplers: HashMap<SpatialFilter, wgpu::Sampler>,
    frame_buffer: wgpu::Buffer,
    lights_buffer: wgpu::Buffer,
    frame_bind_group: wgpu::BindGroup,
    environment: GpuEnvironment,
    /// Per material, under the last frame's environment: how it takes the environment's light.
    environment_light: HashMap<u64, String>,
    accumulation: Option<Accumulation>,
    meshes: HashMap<usize, GpuMesh>,
    default_mesh: Arc<Mesh>,
    objects: Vec<ObjectSlot>,
    btfs: HashMap<u64, GpuBtf>,
    factored: HashMap<u64, Result<GpuFactored, RenderError>>,
    targets: Targets,
    frame_index: u64,
    log: Vec<LogEntry>,
    logged: std::collections::HashSet<String>,
    /// The size of the last frame drawn: what [`Renderer::prepare`] decides the resident
    /// resolution for.
    viewport: (u32, u32),
    timer: Option<GpuTimer>,
    /// The progressive resolve pass's GPU time (added to the scene pass's).
    resolve_timer: Option<GpuTimer>,
    /// Whether and how frames measure their GPU time (timestamp queries, where the adapter has
    /// them).
    pub gpu_timing: GpuTiming,
}

impl Renderer {
    /// A renderer on a headless device (see [`GpuContext::headless`]).
    pub fn headless() -> Result<Renderer, RenderError> {
        Ok(Renderer::new(GpuContext::headless()?))
    }

    /// A renderer on `ctx` (its own headless device, or the viewer's).
    pub fn new(ctx: GpuContext) -> Renderer {
        let device = &ctx.device;
        let (pipelines, problems) = Pipelines::new(device);
        let uniform = |label, size: usize| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let frame_buffer = uniform("frame", std::mem::size_of::<gpu_data::Frame>());
        let lights_buffer = uniform("lights", std::mem::size_of::<Lights>());
        let environment = GpuEnvironment::new(device, &ctx.queue, None);
        let frame_bind_group = frame_bind_group(
            device,
            &pipelines.layouts.frame,
            &frame_buffer,
            &lights_buffer,
            &environment,
        );
        let timer = GpuTimer::new(&ctx);
        let resolve_timer = GpuTimer::new(&ctx);
        let mut renderer = Renderer {
            ctx,
            pipelines,
            samplers: HashMap::new(),
            frame_buffer,
            lights_buffer,
            frame_bind_group,
            environment,
            environment_light: HashMap::new(),
            accumulation: None,
            meshes: HashMap::new(),
            default_mesh: Arc::new(Mesh::cube(1.0)),
            objects: Vec::new(),
            btfs: HashMap::new(),
            factored: HashMap::new(),
            targets: Targets::default(),
            frame_index: 0,
            viewport: (1280, 720),
            log: Vec::new(),
            logged: Default::default(),
            timer,
            resolve_timer,
            gpu_timing: GpuTiming::Off,
        };
        for p in problems {
            renderer.error(p);
        }
        renderer
    }

    /// The device.
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Replaces a program's WGSL (its `#include`s resolve as usual) and recompiles it. A source
    /// that fails is logged and the program is drawn with the fallback until replaced again.
    pub fn override_shader(&mut self, program: Program, source: String) {
        if let Some(problem) = self
            .pipelines
            .override_shader(&self.ctx.device, program, source)
        {
            self.error(problem);
        }
    }

    fn error(&mut self, message: String) {
        self.note(log::Level::Error, message);
    }

    /// Logs `message` at `level`, each distinct message once, not every frame.
    fn note(&mut self, level: log::Level, message: String) {
        if self.logged.insert(message.clone()) {
            log::log!(level, "{message}");
            self.log.push(LogEntry { level, message });
        }
    }

    /// Takes the log entries written since the last call (including GPU errors).
    pub fn take_log(&mut self) -> Vec<LogEntry> {
        for e in self.ctx.take_errors() {
            self.error(format!("GPU error: {e}"));
        }
        std::mem::take(&mut self.log)
    }

    /// The residency of a material, if the renderer has seen it (a factorised material has
    /// every light resident, its bytes being those of its factors).
    pub fn residency(&self, material_id: u64) -> Option<ResidencyReport> {
        let mut report = match self.factored.get(&material_id) {
            Some(Ok(f)) => f.report(),
            _ => self.btfs.get(&material_id).map(GpuBtf::report)?,
        };
        report.environment = self.environment_light.get(&material_id).cloned();
        Some(report)
    }

    /// GPU bytes of a factorised material the renderer has uploaded, if it has.
    pub fn factored_bytes(&self, material_id: u64) -> Option<u64> {
        match self.factored.get(&material_id) {
            Some(Ok(g)) => Some(g.gpu_bytes),
            _ => None,
        }
    }

    /// The lookup maps the GPU reads for a material it has uploaded (what the CPU twin needs
    /// to reproduce its lookups).
    pub fn lookup_maps(&self, material_id: u64) -> Option<Arc<LookupMaps>> {
        if let Some(Ok(f)) = self.factored.get(&material_id) {
            return Some(f.maps().clone());
        }
        self.btfs.get(&material_id).map(|g| g.maps().clone())
    }

    /// The BTF state of an image material the renderer has uploaded.
    pub fn gpu_btf(&self, material_id: u64) -> Option<&GpuBtf> {
        self.btfs.get(&material_id)
    }

    fn sampler(&mut self, spatial: SpatialFilter) -> wgpu::Sampler {
        let device = &self.ctx.device;
        self.samplers
            .entry(spatial)
            .or_insert_with(|| {
                let (filter, mip) = match spatial {
                    SpatialFilter::Nearest => {
                        (wgpu::FilterMode::Nearest, wgpu::MipmapFilterMode::Nearest)
                    }
                    SpatialFilter::Bilinear => {
                        (wgpu::FilterMode::Linear, wgpu::MipmapFilterMode::Nearest)
                    }
                    SpatialFilter::Trilinear => {
                        (wgpu::FilterMode::Linear, wgpu::MipmapFilterMode::Linear)
                    }
                };
                // Repeat: factorised maps wrap at their edges; atlas cells carry their own
                // wrapped gutters and never reach a texture edge.
                device.create_sampler(&wgpu::SamplerDescriptor {
                    label: Some("btf"),
                    address_mode_u: wgpu::AddressMode::Repeat,
                    address_mode_v: wgpu::AddressMode::Repeat,
                    address_mode_w: wgpu::AddressMode::ClampToEdge,
                    mag_filter: filter,
                    min_filter: filter,
                    mipmap_filter: mip,
                    ..Default::default()
                })
            })
            .clone()
    }

    /// Works out which light slices each BTF material in the scene needs and streams them in:
    /// without waiting (at most a few uploads per call) or, when `blocking`, until every needed
    /// slice is resident.
    pub fn prepare(&mut self, scene: &Scene, blocking: bool) {
        if self.ctx.check_lost().is_err() {
            return;
        }
        self.frame_index += 1;
        let map = scene.environment.as_ref().map(|e| &e.map);
        if !self.environment.is(map) {
            let device = &self.ctx.device;
            self.environment = GpuEnvironment::new(device, &self.ctx.queue, map.cloned());
            self.frame_bind_group = frame_bind_group(
                device,
                &self.pipelines.layouts.frame,
                &self.frame_buffer,
                &self.lights_buffer,
                &self.environment,
            );
        }
        let lights: Vec<LightSample> = scene
            .lights
            .iter()
            .take(gpu_data::MAX_LIGHTS)
            .map(|l| match l.kind {
                LightKind::Directional { direction } => LightSample::Directional {
                    towards: -direction.normalize_or_zero(),
                },
                LightKind::Point { position } | LightKind::Spot { position, .. } => {
                    LightSample::Point { position }
                }
            })
            .collect();
        // Per material: the surface samples, and the finest mip level any of its objects needs.
        type Needs = (Arc<crate::scene::BtfMaterial>, Vec<SurfaceSample>, u32);
        let mut per_material: HashMap<u64, Needs> = HashMap::new();
        let tau = scene.options.tap_threshold;
        // Fitted mode with interpolated views reads the blended moment map.
        let fitted_interpolated = scene
            .environment
            .as_ref()
            .is_some_and(|e| e.light.mode == EnvironmentMode::Fitted)
            && scene.options.sampling.view == AngularMode::Interpolated;
        for object in &scene.objects {
            if let Material::Factored(m) = &object.material {
                if !self.factored.contains_key(&m.id()) {
                    let budget = scene.options.slice_budget_bytes;
                    let result =
                        GpuFactored::new(&self.ctx.device, &self.ctx.queue, m.clone(), budget);
                    match &result {
                        Err(e) => self.error(format!("{}: {e}", m.name)),
                        Ok(gpu) => {
                            if let Some(why) = gpu.fallback.clone() {
                                self.note(log::Level::Warn, why);
                            }
                        }
                    }
                    self.factored.insert(m.id(), result);
                }
                if let Some(Ok(f)) = self.factored.get_mut(&m.id()) {
                    f.set_tap_threshold(&self.ctx.device, &self.ctx.queue, tau);
                    if fitted_interpolated {
                        f.ensure_moment_map(&self.ctx.device, &self.ctx.queue);
                    }
                }
            }
            let Material::Btf(material) = &object.material else {
                continue;
            };
            let entry = per_material
                .entry(material.id())
                .or_insert_with(|| (material.clone(), Vec::new(), u32::MAX));
            let mesh = if object.mesh.validate().is_ok() {
                &object.mesh
            } else {
                &self.default_mesh
            };
            entry.2 = entry.2.min(finest_level_needed(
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
                entry.1.push(SurfaceSample {
                    position: object.transform.transform_point3(Vec3::from(v.position)),
                    frame: TangentFrame::from_normal_tangent(
                        normal_matrix * Vec3::from(v.normal),
                        object.transform.transform_vector3(t.truncate()),
                        t.w,
                    ),
                });
            }
        }
        let budget = scene.options.slice_budget_bytes;
        let light_mode = scene.options.sampling.light;
        for (id, (material, samples, base_level)) in per_material {
            if !self.btfs.contains_key(&id) {
                match GpuBtf::new(&self.ctx.device, &self.ctx.queue, material.clone(), budget) {
                    Ok(g) => {
                        if let Some(why) = g.fallback() {
                            self.note(log::Level::Warn, why.to_string());
                        }
                        self.btfs.insert(id, g);
                    }
                    Err(e) => {
                        self.error(format!("{}: {e}", material.name));
                        continue;
                    }
                }
            }
            let gpu = self.btfs.get_mut(&id).expect("inserted above");
            gpu.set_tap_threshold(&self.ctx.device, &self.ctx.queue, tau);
            gpu.set_base_level(&self.ctx.device, &self.ctx.queue, base_level, blocking);
            let light_map = gpu.maps().light.get(light_mode);
            let needed = required_lights(&samples, &lights, light_map, gpu.light_layout.len());
            let messages = gpu.update(&self.ctx.queue, &needed, self.frame_index, blocking);
            for m in messages {
                self.error(m);
            }
        }
    }

    fn gpu_mesh(&mut self, mesh: &Arc<Mesh>) -> usize {
        let key = Arc::as_ptr(mesh) as usize;
        let frame = self.frame_index;
        let device = &self.ctx.device;
        let stale = self.meshes.get(&key).is_some_and(|m| {
            !m.mesh
                .upgrade()
                .is_some_and(|live| Arc::ptr_eq(&live, mesh))
        });
        if stale {
            self.meshes.remove(&key);
        }
        let entry = self.meshes.entry(key).or_insert_with(|| {
            use wgpu::util::DeviceExt;
            GpuMesh {
                mesh: Arc::downgrade(mesh),
                vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(&mesh.name),
                    contents: bytemuck::cast_slice(&mesh.vertices),
                    usage: wgpu::BufferUsages::VERTEX,
                }),
                indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(&mesh.name),
                    contents: bytemuck::cast_slice(&mesh.indices),
                    usage: wgpu::BufferUsages::INDEX,
                }),
                count: mesh.indices.len() as u32,
                used: frame,
            }
        });
        entry.used = frame;
        key
    }

    fn object_slot(&mut self, index: usize) -> &ObjectSlot {
        while self.objects.len() <= index {
            let device = &self.ctx.device;
            let buffer = |label, size: usize| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: size as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            };
            let group = |layout, binding, buffer: &wgpu::Buffer| {
                crate::pipelines::bind_group(
                    device,
                    "object",
                    layout,
                    &[(binding, buffer.as_entire_binding())],
                )
            };
            let object = buffer("object", std::mem::size_of::<Object>());
            let size = std::mem::size_of::<PbrMaterial>().max(std::mem::size_of::<Fallback>());
            let material = buffer("object material", size);
            let layouts = &self.pipelines.layouts;
            self.objects.push(ObjectSlot {
                bind_group: group(&layouts.object, bindings::OBJECT, &object),
                material_group: group(
                    &layouts.uniform_material,
                    bindings::UNIFORM_MATERIAL,
                    &material,
                ),
                buffer: object,
                material,
            });
        }
        &self.objects[index]
    }

    /// How one object is drawn: its program, specialisation and material bind group, resolved
    /// once per object and frame. A material that is not available is drawn with the fallback
    /// (magenta), and why is logged.
    fn material_binding(
        &mut self,
        material: &Material,
        index: usize,
        options: &RenderOptions,
        environment: Option<EnvironmentMode>,
        common: Specialisation,
    ) -> Binding {
        let sampling = |spatial| {
            Some([
                mode_code(options.sampling.light),
                mode_code(options.sampling.view),
                spatial_code(spatial),
                horizon_code(options.sampling.light_horizon),
                horizon_code(options.sampling.view_horizon),
            ])
        };
        match material {
            Material::Btf(m) => {
                let sampler = self.sampler(options.sampling.spatial);
                if let Some(gpu) = self.btfs.get_mut(&m.id()).filter(|g| !g.has_failures()) {
                    let group = gpu.bind_group(
                        &self.ctx.device,
                        &self.pipelines.layouts.btf,
                        &sampler,
                        options.sampling.spatial,
                    );
                    if environment.is_some() {
                        let lights = gpu.light_layout.len();
                        self.environment_light.insert(
                            m.id(),
                            format!(
                                "not lit by the environment: its sum needs all {lights} light \
                                 slices resident; factorise the material"
                            ),
                        );
                        self.note(
                            log::Level::Warn,
                            format!(
                                "'{}' {UNLIT_BY_ENVIRONMENT}: an image BTF would need every \
                                 light slice resident (the sum runs over every light \
                                 direction); factorise it (atlas-cli compress --method svd) to \
                                 light it by the environment",
                                m.name
                            ),
                        );
                    }
                    let spec = Specialisation {
                        sampling: sampling(options.sampling.spatial),
                        ..common
                    };
                    return (Program::Btf, spec, group);
                }
                self.error(format!(
                    "BTF material '{}' is not available; drawing it magenta",
                    m.name
                ));
            }
            Material::Factored(m) => {
                // The factor maps have no mips: trilinear is bilinear there.
                let spatial = match options.sampling.spatial {
                    SpatialFilter::Trilinear => SpatialFilter::Bilinear,
                    s => s,
                };
                let sampler = self.sampler(spatial);
                if let Some(Ok(gpu)) = self.factored.get_mut(&m.id()) {
                    let group = gpu.bind_group(
                        &self.ctx.device,
                        &self.pipelines.layouts.factored,
                        &sampler,
                        spatial,
                    );
                    let unsupported = environment.and(gpu.environment_unsupported());
                    let spec = Specialisation {
                        sampling: sampling(spatial),
                        factors: Some(crate::factored::factor_codes(&m.btf)),
                        environment: match unsupported {
                            None => environment_code(environment),
                            Some(_) => environment_code(None),
                        },
                        ..common
                    };
                    if environment.is_some() {
                        let lights = m.btf.light_layout().len();
                        self.environment_light.insert(
                            m.id(),
                            match &unsupported {
                                None if environment == Some(EnvironmentMode::Fitted) => {
                                    format!(
                                        "lit by the environment, fitted: its sun as a light \
                                         and a quadratic against {lights} light directions' \
                                         moments (factorised)"
                                    )
                                }
                                None => format!(
                                    "lit by the environment: all {lights} light directions \
                                     resident (factorised)"
                                ),
                                Some(why) => format!("not lit by the environment ({why})"),
                            },
                        );
                    }
                    if let Some(why) = unsupported {
                        self.note(
                            log::Level::Warn,
                            format!(
                                "'{}' {UNLIT_BY_ENVIRONMENT}: the GPU's environment sum is \
                                 not built for {why}",
                                m.name
                            ),
                        );
                    }
                    return (Program::Factored, spec, group);
                }
                self.error(format!(
                    "factorised material '{}' is not available; drawing it magenta",
                    m.name
                ));
            }
            Material::Pbr {
                base_color,
                metallic,
                roughness,
            } => {
                let uniform = PbrMaterial {
                    base_color: base_color.extend(1.0).to_array(),
                    metallic: *metallic,
                    roughness: *roughness,
                    _pad0: 0.0,
                    _pad1: 0.0,
                };
                let spec = Specialisation {
                    environment: environment_code(environment),
                    ..common
                };
                return self.uniform_binding(
                    index,
                    Program::Pbr,
                    bytemuck::bytes_of(&uniform),
                    spec,
                );
            }
            Material::Missing(why) => {
                self.error(format!(
                    "material failed to load ({why}); drawing it magenta"
                ));
            }
        }
        self.fallback_binding(index, MISSING_MATERIAL_COLOUR, common)
    }

    /// A program whose material is one uniform (PBR, fallback), in object `index`'s buffer.
    fn uniform_binding(
        &mut self,
        index: usize,
        program: Program,
        bytes: &[u8],
        common: Specialisation,
    ) -> Binding {
        self.object_slot(index);
        let slot = &self.objects[index];
        self.ctx.queue.write_buffer(&slot.material, 0, bytes);
        (program, common, slot.material_group.clone())
    }

    /// The fallback program painting `colour`.
    fn fallback_binding(
        &mut self,
        index: usize,
        colour: [f32; 4],
        common: Specialisation,
    ) -> Binding {
        let uniform = Fallback { colour };
        self.uniform_binding(
            index,
            Program::Fallback,
            bytemuck::bytes_of(&uniform),
            common,
        )
    }

    /// Draws `scene` into `target` (streaming slices without waiting). `output` selects what the
    /// fragments write.
    pub fn render(
        &mut self,
        scene: &Scene,
        target: &RenderTarget,
        output: OutputMode,
    ) -> Result<FrameStats, RenderError> {
        self.viewport = (target.width, target.height);
        self.prepare(scene, false);
        self.draw(scene, Colour::Target(target), output, None)
    }

    /// Resolves every object's mesh, pipeline and bind groups before the pass borrows them.
    fn draws(
        &mut self,
        scene: &Scene,
        pass: Pass,
        output: OutputMode,
    ) -> Result<Vec<Draw>, RenderError> {
        let options = scene.options;
        let common = Specialisation {
            output: output_code(output),
            tone_map: tone_code(options.tone_map),
            ..Default::default()
        };
        let mut draws = Vec::new();
        if scene.environment.is_none() {
            self.environment_light.clear();
        }
        for (index, object) in scene.objects.iter().enumerate() {
            let mesh = match object.mesh.validate() {
                Ok(()) => object.mesh.clone(),
                Err(why) => {
                    self.error(format!(
                        "mesh '{}' cannot be drawn ({why}); drawing a default cube",
                        object.mesh.name
                    ));
                    self.default_mesh.clone()
                }
            };
            let mesh = self.gpu_mesh(&mesh);
            let uniforms = uniforms::object(object.transform);
            let slot = self.object_slot(index).buffer.clone();
            self.ctx
                .queue
                .write_buffer(&slot, 0, bytemuck::bytes_of(&uniforms));
            let environment = scene.environment.as_ref().map(|e| e.light.mode);
            let mut binding =
                self.material_binding(&object.material, index, &options, environment, common);
            // A program that failed to compile, or a pipeline that could not be made, is
            // replaced by the fallback; the fallback failing is an error.
            if !self.pipelines.usable(binding.0) {
                binding = self.fallback_binding(index, BROKEN_SHADER_COLOUR, common);
            }
            loop {
                let (program, specialisation, material) = binding;
                let key = PipelineKey {
                    program,
                    pass,
                    specialisation,
                };
                match self.pipelines.get(&self.ctx.device, key) {
                    Ok(_) => {
                        draws.push(Draw {
                            mesh,
                            object: index,
                            key,
                            material,
                        });
                        break;
                    }
                    Err(message) if program == Program::Fallback => {
                        return Err(RenderError::Shader {
                            name: program.file().into(),
                            message,
                        });
                    }
                    Err(problem) => {
                        self.error(problem);
                        binding = self.fallback_binding(index, BROKEN_SHADER_COLOUR, common);
                    }
                }
            }
        }
        Ok(draws)
    }

    /// One frame: in progressive mode (a target showing radiance), a linear frame folded into
    /// the running mean, which is what the target shows; otherwise the scene pass itself.
    fn draw(
        &mut self,
        scene: &Scene,
        colour: Colour,
        output: OutputMode,
        crop: Option<PixelCrop>,
    ) -> Result<FrameStats, RenderError> {
        let progressive = scene
            .environment
            .as_ref()
            .is_some_and(|e| matches!(e.light.mode, EnvironmentMode::Progressive { .. }));
        match colour {
            Colour::Target(target)
                if progressive && matches!(output, OutputMode::Display | OutputMode::Linear) =>
            {
                self.draw_progressive(scene, target, output)
            }
            colour => self.draw_scene(scene, colour, output, crop, 0),
        }
    }

    /// A progressive frame: the scene's linear radiance into the sample target, then the
    /// resolve pass (the new mean, and `output` of it into `target`).
    fn draw_progressive(
        &mut self,
        scene: &Scene,
        target: &RenderTarget,
        output: OutputMode,
    ) -> Result<FrameStats, RenderError> {
        self.ctx.check_lost()?;
        let (width, height) = (target.width, target.height);
        let device = self.ctx.device.clone();
        if self
            .accumulation
            .as_ref()
            .is_none_or(|a| a.size() != (width, height))
        {
            self.accumulation = Some(Accumulation::new(&device, width, height));
        }
        let accumulation = self.accumulation.as_mut().expect("made above");
        let frames = accumulation.begin(progressive_key(scene, width, height));
        let sample = accumulation.sample.clone();
        let (before, after) = accumulation.swap();
        let (before, after) = (before.clone(), after.clone());
        let sample_target = RenderTarget {
            view: &sample,
            format: SAMPLE_FORMAT,
            width,
            height,
        };
        let mut stats = self.draw_scene(
            scene,
            Colour::Target(&sample_target),
            OutputMode::Linear,
            None,
            frames,
        )?;
        let key = PipelineKey {
            program: Program::Resolve,
            pass: Pass::Resolve {
                format: target.format,
            },
            specialisation: Specialisation {
                output: output_code(output),
                tone_map: tone_code(scene.options.tone_map),
                ..Default::default()
            },
        };
        let group = crate::pipelines::bind_group(
            &device,
            "progressive resolve",
            &self.pipelines.layouts.resolve,
            &[
                (
                    bindings::RESOLVE_SAMPLE,
                    wgpu::BindingResource::TextureView(&sample),
                ),
                (
                    bindings::RESOLVE_ACCUMULATED,
                    wgpu::BindingResource::TextureView(&before),
                ),
            ],
        );
        let pipeline = self
            .pipelines
            .get(&device, key)
            .map_err(|message| RenderError::Shader {
                name: Program::Resolve.file().into(),
                message,
            })?;
        let clear = |view| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let mut encoder = device.create_command_encoder(&Default::default());
        let timer = self
            .resolve_timer
            .as_mut()
            .filter(|_| self.gpu_timing != GpuTiming::Off);
        let timestamp_writes = timer.as_ref().and_then(|t| t.pass_writes());
        let timed = timestamp_writes.is_some();
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("progressive resolve"),
                color_attachments: &[clear(&after), clear(target.view)],
                depth_stencil_attachment: None,
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(bindings::FRAME_GROUP, &self.frame_bind_group, &[]);
            pass.set_bind_group(bindings::RESOLVE_GROUP, &group, &[]);
            pass.draw(0..3, 0..1);
        }
        if let Some(t) = timer.as_ref().filter(|_| timed) {
            t.resolve(&mut encoder);
        }
        self.ctx.queue.submit([encoder.finish()]);
        let wait = self.gpu_timing == GpuTiming::Blocking;
        let resolve_ms = timer.and_then(|t| t.collect(&self.ctx, timed, wait));
        // A progressive frame costs both passes.
        stats.gpu_ms = stats.gpu_ms.zip(resolve_ms).map(|(a, b)| a + b);
        Ok(stats)
    }

    /// Frames in the progressive mode's mean, counting the last one drawn (0 before any).
    pub fn progressive_frames(&self) -> u32 {
        self.accumulation.as_ref().map_or(0, |a| a.frames + 1)
    }

    /// The scene pass: every object, then the background behind them (where the scene has one
    /// and `colour` shows radiance), `progressive_frame` frames into a progressive mean.
    fn draw_scene(
        &mut self,
        scene: &Scene,
        colour: Colour,
        output: OutputMode,
        crop: Option<PixelCrop>,
        progressive_frame: u32,
    ) -> Result<FrameStats, RenderError> {
        self.ctx.check_lost()?;
        let start = Instant::now();
        let (width, height, pass) = match &colour {
            Colour::Target(t) => {
                let samples = if scene.options.msaa_samples >= 4 {
                    4
                } else {
                    1
                };
                let pass = Pass::Main {
                    format: t.format,
                    samples,
                };
                (t.width, t.height, pass)
            }
            Colour::Inspect(_) => (1, 1, Pass::Inspect),
        };
        let aspect = match crop {
            Some(c) => c.width as f32 / c.height.max(1) as f32,
            None => width as f32 / height.max(1) as f32,
        };
        let queue = &self.ctx.queue;
        let frame = uniforms::frame(scene, aspect, crop, progressive_frame);
        queue.write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(&frame));
        let lights = uniforms::lights(scene);
        queue.write_buffer(&self.lights_buffer, 0, bytemuck::bytes_of(&lights));
        let draws = self.draws(scene, pass, output)?;
        let background = match (&colour, &scene.environment) {
            (Colour::Target(_), Some(e))
                if e.background && matches!(output, OutputMode::Display | OutputMode::Linear) =>
            {
                let key = PipelineKey {
                    program: Program::Background,
                    pass,
                    specialisation: Specialisation {
                        output: output_code(output),
                        tone_map: tone_code(scene.options.tone_map),
                        ..Default::default()
                    },
                };
                match self.pipelines.get(&self.ctx.device, key) {
                    Ok(_) => Some(key),
                    Err(problem) => {
                        self.error(problem);
                        None
                    }
                }
            }
            _ => None,
        };
        let samples = match pass {
            Pass::Main { samples, .. } => samples,
            Pass::Inspect | Pass::Resolve { .. } => 1,
        };
        let device = &self.ctx.device;
        let depth = self.targets.depth(device, width, height, samples).clone();
        let msaa = match (&colour, samples > 1) {
            (Colour::Target(t), true) => Some(
                self.targets
                    .msaa(device, width, height, samples, t.format)
                    .clone(),
            ),
            _ => None,
        };
        // Debug and inspection outputs clear to alpha 0 so covered pixels (alpha 1) stand out.
        let clear = match (&colour, output) {
            (Colour::Target(_), OutputMode::Display) => wgpu::Color::BLACK,
            _ => wgpu::Color::TRANSPARENT,
        };
        let attachment = |view, resolve_target| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(clear),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let attachments: Vec<_> = match &colour {
            Colour::Target(t) => match &msaa {
                Some(m) => vec![attachment(m, Some(t.view))],
                None => vec![attachment(t.view, None)],
            },
            Colour::Inspect(views) => views.iter().map(|v| attachment(v, None)).collect(),
        };
        let mut encoder = device.create_command_encoder(&Default::default());
        // Only whole frames are timed (not the inspector's pixel).
        let timer = self
            .timer
            .as_mut()
            .filter(|_| self.gpu_timing != GpuTiming::Off && matches!(colour, Colour::Target(_)));
        let timestamp_writes = timer.as_ref().and_then(|t| t.pass_writes());
        let timed = timestamp_writes.is_some();
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("scene"),
                color_attachments: &attachments,
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(bindings::FRAME_GROUP, &self.frame_bind_group, &[]);
            for d in &draws {
                let pipeline = self.pipelines.get(device, d.key).expect("made in draws()");
                let mesh = &self.meshes[&d.mesh];
                pass.set_pipeline(pipeline);
                pass.set_bind_group(
                    bindings::OBJECT_GROUP,
                    &self.objects[d.object].bind_group,
                    &[],
                );
                pass.set_bind_group(bindings::MATERIAL_GROUP, &d.material, &[]);
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.count, 0, 0..1);
            }
            if let Some(key) = background {
                let pipeline = self.pipelines.get(device, key).expect("made above");
                pass.set_pipeline(pipeline);
                pass.draw(0..3, 0..1);
            }
        }
        if let Some(t) = timer.as_ref().filter(|_| timed) {
            t.resolve(&mut encoder);
        }
        self.ctx.queue.submit([encoder.finish()]);
        let wait = self.gpu_timing == GpuTiming::Blocking;
        let gpu_ms = timer.and_then(|t| t.collect(&self.ctx, timed, wait));
        // Forget meshes no object used for a while.
        let frame_index = self.frame_index;
        self.meshes
            .retain(|_, m| frame_index.saturating_sub(m.used) < 60);
        Ok(FrameStats {
            cpu_ms: start.elapsed().as_secs_f64() * 1e3,
            gpu_ms,
            draws: draws.len() as u32,
        })
    }

    /// What the GPU computes for pixel `(x, y)` of a `width x height` render of `scene`: one
    /// 1 x 1 pass of every output at once, read back. `None` where no object covers the pixel.
    /// Slices stream as in [`Renderer::render`], so this inspects what is shown.
    pub fn inspect_pixel(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        x: u32,
        y: u32,
    ) -> Result<Option<PixelInspection>, RenderError> {
        let pending = self.start_inspect_pixel(scene, width, height, x, y)?;
        self.ctx.wait()?;
        pending.try_finish().unwrap_or_else(|| {
            Err(RenderError::Readback(
                "the pixel's mapping did not finish".into(),
            ))
        })
    }

    /// [`Renderer::inspect_pixel`] without waiting: the pass is submitted, and the result is
    /// collected from the returned handle on a later frame (a browser cannot be waited for).
    pub fn start_inspect_pixel(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        x: u32,
        y: u32,
    ) -> Result<PendingInspection, RenderError> {
        self.viewport = (width, height);
        self.prepare(scene, false);
        let format = inspect_format(&self.ctx.device);
        let textures: Vec<wgpu::Texture> = (0..INSPECT_TARGETS)
            .map(|_| {
                crate::readback::readable_target(&self.ctx.device, "inspected pixel", 1, 1, format)
            })
            .collect();
        let views: Vec<wgpu::TextureView> = textures
            .iter()
            .map(|t| t.create_view(&Default::default()))
            .collect();
        let crop = PixelCrop {
            x,
            y,
            width,
            height,
        };
        self.draw(
            scene,
            Colour::Inspect(&views),
            OutputMode::Linear,
            Some(crop),
        )?;
        let refs: Vec<&wgpu::Texture> = textures.iter().collect();
        let texel = format.block_copy_size(None).unwrap_or(16);
        Ok(PendingInspection {
            read: crate::readback::PendingRead::start(&self.ctx, &refs, 1, 1, texel),
            format,
        })
    }

    /// Renders headless and reads the pixels back as RGBA: 8-bit display values for
    /// [`OutputMode::Display`], f32 for the others. Every slice the scene needs is made resident
    /// first, so the image is deterministic.
    pub fn render_pixels(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        output: OutputMode,
    ) -> Result<Pixels, RenderError> {
        self.render_image(scene, width, height, output, true)
    }

    /// Like [`Renderer::render_pixels`]; with `blocking` false, slices stream in as in
    /// [`Renderer::render`] (the image shows what is resident now).
    pub fn render_image(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        output: OutputMode,
        blocking: bool,
    ) -> Result<Pixels, RenderError> {
        self.viewport = (width, height);
        self.prepare(scene, blocking);
        let format = if output == OutputMode::Display {
            DISPLAY_FORMAT
        } else {
            HDR_FORMAT
        };
        let texel = format.block_copy_size(None).unwrap_or(4);
        let texture = crate::readback::readable_target(
            &self.ctx.device,
            "headless target",
            width,
            height,
            format,
        );
        let view = texture.create_view(&Default::default());
        let target = RenderTarget {
            view: &view,
            format,
            width,
            height,
        };
        let stats = self.draw(scene, Colour::Target(&target), output, None)?;
        let bytes = crate::readback::read_textures(&self.ctx, &[&texture], width, height, texel)?
            .pop()
            .unwrap_or_default();
        let data = if output == OutputMode::Display {
            PixelData::Rgba8(bytes)
        } else {
            PixelData::RgbaF32(bytemuck::pod_collect_to_vec(&bytes))
        };
        Ok(Pixels {
            width,
            height,
            data,
            stats,
        })
    }

    /// Renders headless to an 8-bit RGBA image (display output).
    pub fn render_to_image(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
    ) -> Result<image::RgbaImage, RenderError> {
        let pixels = self.render_pixels(scene, width, height, OutputMode::Display)?;
        match pixels.data {
            PixelData::Rgba8(bytes) => image::RgbaImage::from_raw(width, height, bytes)
                .ok_or_else(|| RenderError::Readback("pixel count mismatch".into())),
            PixelData::RgbaF32(_) => Err(RenderError::Readback(
                "display output came back as floats".into(),
            )),
        }
    }

    /// Depth and MSAA attachments held for reuse.
    pub fn cached_attachments(&self) -> usize {
        self.targets.held()
    }
}

/// Pixels read back from a headless render.
#[derive(Clone, Debug)]
pub struct Pixels {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// The values, rows top-down.
    pub data: PixelData,
    /// Timings of the frame.
    pub stats: FrameStats,
}

/// Pixel storage of [`Pixels`].
#[derive(Clone, Debug)]
pub enum PixelData {
    /// 8-bit RGBA (display).
    Rgba8(Vec<u8>),
    /// f32 RGBA (linear and debug outputs).
    RgbaF32(Vec<f32>),
}

impl Pixels {
    /// RGBA of pixel (x, y) as floats (8-bit values divided by 255).
    pub fn get(&self, x: u32, y: u32) -> [f32; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        match &self.data {
            PixelData::Rgba8(b) => [0, 1, 2, 3].map(|k| b[i + k] as f32 / 255.0),
            PixelData::RgbaF32(f) => [f[i], f[i + 1], f[i + 2], f[i + 3]],
        }
    }
}

/// The finest mip level that `object` (drawn with `material`) can need in `scene`'s view over
/// `viewport`: only trilinear filtering reads levels by the footprint (nearest and bilinear read
/// level 0); the bound is btf-core's `mip::finest_level_needed`, from the object's bounding
/// sphere (its nearest point to the camera, its farthest angle from the view axis) and the
/// mesh's sparsest texels.
/// Group 0: the frame and light uniforms and the environment.
fn frame_bind_group(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    frame: &wgpu::Buffer,
    lights: &wgpu::Buffer,
    environment: &GpuEnvironment,
) -> wgpu::BindGroup {
    crate::pipelines::bind_group(
        device,
        "frame",
        layout,
        &[
            (bindings::FRAME, frame.as_entire_binding()),
            (bindings::LIGHTS, lights.as_entire_binding()),
            (
                bindings::ENVIRONMENT_MAP,
                wgpu::BindingResource::TextureView(&environment.view),
            ),
            (
                bindings::ENVIRONMENT_SAMPLER,
                wgpu::BindingResource::Sampler(&environment.sampler),
            ),
            (
                bindings::SPECULAR_MAP,
                wgpu::BindingResource::TextureView(&environment.specular),
            ),
            (
                bindings::ALBEDO_TABLE,
                wgpu::BindingResource::TextureView(&environment.albedo_table),
            ),
            (
                bindings::ENVIRONMENT_TERMS,
                environment.terms.as_entire_binding(),
            ),
        ],
    )
}

fn finest_level_needed(
    scene: &Scene,
    mesh: &Mesh,
    object: &crate::scene::Object,
    material: &crate::scene::BtfMaterial,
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
