//! The renderer: draws scenes (BTF images, factorised BTFs, the PBR reference, the fallback) to
//! any target on one device, streams BTF light slices in as the scene needs them, and reads
//! headless renders and single pixels back. Nothing here panics on bad input: broken meshes are
//! replaced by a default cube, materials that fail to load are drawn in magenta, a shader that
//! fails to compile is replaced by the fallback program painting one loud colour; each logs the
//! cause once.
//!
//! One renderer per kind of thing drawn, each owning its GPU state, its material bind group
//! layout (group 2, registered with the shared pipeline cache) and how its objects are bound:
//! `image_btf` (light slices streamed by the scene's needs), `factorised` (every light resident
//! as factors), `uniform` (the GGX reference and the fallback colour); around them
//! `meshes` (vertex buffers), `progressive` (the environment's running mean) and
//! `headless` (images and pixels read back). This file keeps the frame: its uniforms, the
//! dispatch of each object to its kind, and the scene pass. What it has to say is typed
//! ([`crate::notes`]); the caller turns it into text.

mod factorised;
mod headless;
mod image_btf;
mod meshes;
mod pbr;
mod progressive;
mod uniform;

pub use crate::gpu_data::OutputMode;
use factorised::FactorisedBtfs;
pub use headless::{PendingInspection, PixelData, PixelInspection, Pixels};
use image_btf::ImageBtfs;
use meshes::GpuMesh;
use pbr::{PbrMaterials, constant_pbr};
use uniform::ObjectSlots;

use crate::btf_gpu::{GpuBtf, ResidencyReport};
use crate::context::GpuContext;
use crate::environment::{Accumulation, GpuEnvironment};
use crate::error::RenderError;
use crate::gpu_data::{
    self, Lights, Specialisation, bindings, horizon_code, mode_code, output_code, spatial_code,
    tone_code,
};
use crate::gpu_timer::{GpuTimer, GpuTiming};
use crate::mesh::Mesh;
use crate::notes::{EnvironmentLight, Note};
use crate::pipelines::{MaterialLayouts, Pass, PipelineKey, Pipelines};
use crate::scene::{Material, MaterialId, RenderOptions, Scene};
use crate::shaders::Program;
use crate::targets::Targets;
use crate::uniforms::{self, PixelCrop};
use btf_core::SpatialFilter;
use btf_core::angular_map::LookupMaps;
use btf_core::environment::EnvironmentMode;
use std::collections::HashMap;
use std::sync::Arc;
// std's Instant panics in a browser; web-time is std's own on native targets.
use web_time::Instant;

/// Colour of an object whose material failed to load.
pub const MISSING_MATERIAL_COLOR: [f32; 4] = [1.0, 0.0, 1.0, 1.0];
/// Colour painted in place of a program that failed to compile.
pub const BROKEN_SHADER_COLOR: [f32; 4] = [0.6, 1.0, 0.0, 1.0];
/// Colour format of headless display renders.
pub const DISPLAY_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Colour format of headless linear / debug renders.
pub const HDR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

/// A log line for the viewer's log panel.
#[derive(Clone, Debug, PartialEq)]
pub struct LogEntry {
    /// Error or warning.
    pub level: log::Level,
    /// What happened.
    pub note: Note,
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

/// A material's program, specialisation and bind group.
struct Binding {
    program: Program,
    specialisation: Specialisation,
    bind_group: wgpu::BindGroup,
}

/// One draw call, everything resolved before the pass borrows it.
struct Draw {
    mesh: usize,
    object: usize,
    pipeline: wgpu::RenderPipeline,
    material: wgpu::BindGroup,
}

/// Where a pass writes colour.
enum Color<'a> {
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
    environment_light: HashMap<MaterialId, EnvironmentLight>,
    accumulation: Option<Accumulation>,
    meshes: HashMap<usize, GpuMesh>,
    default_mesh: Arc<Mesh>,
    /// Each object's slot (its transform; a PBR or fallback material's uniform).
    objects: ObjectSlots,
    pbr: PbrMaterials,
    image_btfs: ImageBtfs,
    factorised: FactorisedBtfs,
    targets: Targets,
    frame_index: u64,
    log: Vec<LogEntry>,
    logged: std::collections::HashSet<Note>,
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
    ///
    /// # Errors
    ///
    /// The errors of [`GpuContext::headless`]: [`RenderError::NoAdapter`] when no adapter is
    /// found, [`RenderError::Device`] when it refuses the device.
    pub fn headless() -> Result<Renderer, RenderError> {
        Ok(Renderer::new(GpuContext::headless()?))
    }

    /// A renderer on `ctx` (its own headless device, or the viewer's).
    pub fn new(ctx: GpuContext) -> Renderer {
        let device = &ctx.device;
        // Each kind of material owns its group 2 and hands it to the pipelines.
        let image_btfs = ImageBtfs::new(device);
        let factorised = FactorisedBtfs::new(device);
        let objects = ObjectSlots::new(device);
        let pbr = PbrMaterials::new(device, &ctx.queue);
        let (pipelines, problems) = Pipelines::new(
            device,
            MaterialLayouts {
                btf: image_btfs.layout.clone(),
                factorised: factorised.layout.clone(),
                pbr: pbr.layout.clone(),
                uniform: objects.material_layout.clone(),
            },
        );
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
            objects,
            pbr,
            image_btfs,
            factorised,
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
            renderer.log(Note::Shader(p));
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
            self.log(Note::Shader(problem));
        }
    }

    /// Logs `note`, each distinct note once, not every frame.
    fn log(&mut self, note: Note) {
        if self.logged.insert(note.clone()) {
            let level = note.level();
            log::log!(level, "{note}");
            self.log.push(LogEntry { level, note });
        }
    }

    /// Takes the log entries written since the last call (including GPU errors).
    pub fn take_log(&mut self) -> Vec<LogEntry> {
        for e in self.ctx.take_errors() {
            self.log(Note::Gpu(e.to_string()));
        }
        std::mem::take(&mut self.log)
    }

    /// The residency of a material, if the renderer has seen it (a factorised material has
    /// every light resident, its bytes being those of its factors).
    pub fn residency(&self, material_id: MaterialId) -> Option<ResidencyReport> {
        self.residency_of(material_id)
    }

    /// The image BTFs the last frame drew, in the scene's order of first use, with their
    /// residency (the residency panel lists each).
    pub fn drawn_residency(&self) -> Vec<(String, ResidencyReport)> {
        self.image_btfs
            .drawn
            .iter()
            .filter_map(|id| {
                let g = self.image_btfs.gpu.get(id)?;
                Some((g.material.name.clone(), self.residency_of(*id)?))
            })
            .collect()
    }

    /// Light slices still loading for the materials the last frame drew (0: every one it needs
    /// is resident, or stood in for beyond the budget).
    pub fn pending_slices(&self) -> usize {
        self.image_btfs
            .drawn
            .iter()
            .filter_map(|id| self.image_btfs.gpu.get(id))
            .map(GpuBtf::pending_slices)
            .sum()
    }

    fn residency_of(&self, material_id: MaterialId) -> Option<ResidencyReport> {
        let mut report = match self.factorised.gpu.get(&material_id) {
            Some(Ok(f)) => f.report(),
            _ => self.image_btfs.gpu.get(&material_id).map(GpuBtf::report)?,
        };
        report.environment = self.environment_light.get(&material_id).cloned();
        Some(report)
    }

    /// GPU bytes of a factorised material the renderer has uploaded, if it has.
    pub fn factorised_bytes(&self, material_id: MaterialId) -> Option<u64> {
        match self.factorised.gpu.get(&material_id) {
            Some(Ok(g)) => Some(g.gpu_bytes),
            _ => None,
        }
    }

    /// The lookup maps the GPU reads for a material it has uploaded (what the CPU twin needs
    /// to reproduce its lookups).
    pub fn lookup_maps(&self, material_id: MaterialId) -> Option<Arc<LookupMaps>> {
        if let Some(Ok(f)) = self.factorised.gpu.get(&material_id) {
            return Some(f.maps().clone());
        }
        self.image_btfs
            .gpu
            .get(&material_id)
            .map(|g| g.maps().clone())
    }

    /// The BTF state of an image material the renderer has uploaded.
    pub fn gpu_btf(&self, material_id: MaterialId) -> Option<&GpuBtf> {
        self.image_btfs.gpu.get(&material_id)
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

    /// Makes the scene's materials resident: its environment, each factorised material, and the
    /// light slices its image BTFs need, streamed in without waiting (at most a few uploads per
    /// call) or, when `blocking`, until every needed slice is resident.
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
        self.prepare_factorised(scene);
        self.prepare_image_btfs(scene, blocking);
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
        let binding = match material {
            Material::Btf(m) => self.image_btf_binding(m, options, environment, common),
            Material::Factorised(m) => self.factorised_binding(m, options, environment, common),
            Material::Pbr {
                base_color,
                metallic,
                roughness,
            } => {
                let pbr = constant_pbr(*base_color, *metallic, *roughness);
                self.pbr_binding(index, &pbr, None, environment, common)
            }
            Material::Textured(m) => {
                self.pbr_binding(index, &m.pbr, Some(m.id()), environment, common)
            }
            Material::Missing(why) => {
                self.log(Note::MaterialMissing { why: why.clone() });
                None
            }
        };
        binding.unwrap_or_else(|| self.fallback_binding(index, MISSING_MATERIAL_COLOR, common))
    }

    /// Draws `scene` into `target` (streaming slices without waiting). `output` selects what the
    /// fragments write.
    ///
    /// # Errors
    ///
    /// [`RenderError::DeviceLost`] once the device has been lost; [`RenderError::Shader`] when
    /// the fallback pipeline (or the progressive resolve pipeline) cannot be made. Materials
    /// and shaders that fail otherwise are drawn with the fallback and logged instead.
    pub fn render(
        &mut self,
        scene: &Scene,
        target: &RenderTarget,
        output: OutputMode,
    ) -> Result<FrameStats, RenderError> {
        self.viewport = (target.width, target.height);
        self.prepare(scene, false);
        self.draw(scene, Color::Target(target), output, None)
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
                    self.log(Note::MeshReplaced {
                        mesh: object.mesh.name.clone(),
                        why,
                    });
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
            if !self.pipelines.usable(binding.program) {
                binding = self.fallback_binding(index, BROKEN_SHADER_COLOR, common);
            }
            loop {
                let Binding {
                    program,
                    specialisation,
                    bind_group: material,
                } = binding;
                let key = PipelineKey {
                    program,
                    pass,
                    specialisation,
                };
                match self.pipelines.get(&self.ctx.device, key) {
                    Ok(pipeline) => {
                        draws.push(Draw {
                            mesh,
                            object: index,
                            pipeline: pipeline.clone(),
                            material,
                        });
                        break;
                    }
                    Err(e) if program == Program::Fallback => return Err(e.into()),
                    Err(problem) => {
                        self.log(Note::Shader(problem));
                        binding = self.fallback_binding(index, BROKEN_SHADER_COLOR, common);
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
        color: Color,
        output: OutputMode,
        crop: Option<PixelCrop>,
    ) -> Result<FrameStats, RenderError> {
        let progressive = scene
            .environment
            .as_ref()
            .is_some_and(|e| matches!(e.light.mode, EnvironmentMode::Progressive { .. }));
        match color {
            Color::Target(target)
                if progressive && matches!(output, OutputMode::Display | OutputMode::Linear) =>
            {
                self.draw_progressive(scene, target, output)
            }
            color => self.draw_scene(scene, color, output, crop, 0),
        }
    }

    /// The scene pass: every object, then the background behind them (where the scene has one
    /// and `colour` shows radiance), `progressive_frame` frames into a progressive mean.
    fn draw_scene(
        &mut self,
        scene: &Scene,
        color: Color,
        output: OutputMode,
        crop: Option<PixelCrop>,
        progressive_frame: u32,
    ) -> Result<FrameStats, RenderError> {
        self.ctx.check_lost()?;
        let start = Instant::now();
        let (width, height, pass) = match &color {
            Color::Target(t) => {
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
            Color::Inspect(_) => (1, 1, Pass::Inspect),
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
        let background = match (&color, &scene.environment) {
            (Color::Target(_), Some(e))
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
                    Ok(pipeline) => Some(pipeline.clone()),
                    Err(problem) => {
                        self.log(Note::Shader(problem));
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
        let msaa = match (&color, samples > 1) {
            (Color::Target(t), true) => Some(
                self.targets
                    .msaa(device, width, height, samples, t.format)
                    .clone(),
            ),
            _ => None,
        };
        // Debug and inspection outputs clear to alpha 0 so covered pixels (alpha 1) stand out.
        let clear = match (&color, output) {
            (Color::Target(_), OutputMode::Display) => wgpu::Color::BLACK,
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
        let attachments: Vec<_> = match &color {
            Color::Target(t) => match &msaa {
                Some(m) => vec![attachment(m, Some(t.view))],
                None => vec![attachment(t.view, None)],
            },
            Color::Inspect(views) => views.iter().map(|v| attachment(v, None)).collect(),
        };
        let mut encoder = device.create_command_encoder(&Default::default());
        // Only whole frames are timed (not the inspector's pixel).
        let timer = self
            .timer
            .as_mut()
            .filter(|_| self.gpu_timing != GpuTiming::Off && matches!(color, Color::Target(_)));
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
                let mesh = &self.meshes[&d.mesh];
                pass.set_pipeline(&d.pipeline);
                pass.set_bind_group(
                    bindings::OBJECT_GROUP,
                    &self.objects.slots[d.object].bind_group,
                    &[],
                );
                pass.set_bind_group(bindings::MATERIAL_GROUP, &d.material, &[]);
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.count, 0, 0..1);
            }
            if let Some(pipeline) = &background {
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
        self.forget_unused_meshes();
        Ok(FrameStats {
            cpu_ms: start.elapsed().as_secs_f64() * 1e3,
            gpu_ms,
            draws: draws.len() as u32,
        })
    }

    /// Depth and MSAA attachments held for reuse.
    pub fn cached_attachments(&self) -> usize {
        self.targets.held()
    }
}

/// The sampling codes of `options` with spatial filter `spatial` (what the image and factorised
/// programs specialise on).
fn sampling_codes(options: &RenderOptions, spatial: SpatialFilter) -> Option<[u32; 5]> {
    Some([
        mode_code(options.sampling.light),
        mode_code(options.sampling.view),
        spatial_code(spatial),
        horizon_code(options.sampling.light_horizon),
        horizon_code(options.sampling.view_horizon),
    ])
}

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
