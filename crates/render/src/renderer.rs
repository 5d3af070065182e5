//! The renderer: pipelines for the BTF, PBR and fallback programs, per-frame uniforms, mesh
//! buffers, residency of BTF light slices, drawing to any target, and headless rendering with
//! readback. Nothing here panics on bad input: broken meshes are replaced by a default cube,
//! materials that fail to load are drawn in magenta, a shader that fails to compile is replaced
//! by the fallback program painting one loud colour; each logs the cause.

use crate::btf_gpu::{GpuBtf, ResidencyReport};
use crate::context::GpuContext;
use crate::error::RenderError;
use crate::factored::GpuFactored;
use crate::gpu_data::{self, Fallback, Frame, Lights, Object, PbrMaterial, Vertex};
use crate::mesh::Mesh;
use crate::scene::{LightKind, Material, Scene, Spatial};
use crate::shaders::{self, Program};
use btf_core::frame::TangentFrame;
use btf_core::residency::{LightSample, SurfaceSample, required_lights};
use btf_core::tonemap::ToneMap;
use glam::{Mat3, Mat4, Vec3, Vec4};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

/// Colour of an object whose material failed to load.
pub const MISSING_MATERIAL_COLOUR: [f32; 4] = [1.0, 0.0, 1.0, 1.0];
/// Colour painted in place of a program that failed to compile.
pub const BROKEN_SHADER_COLOUR: [f32; 4] = [0.6, 1.0, 0.0, 1.0];
/// Colour format of headless display renders.
pub const DISPLAY_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Colour format of headless linear / debug renders.
pub const HDR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Vertices sampled per object for residency planning (a stride over larger meshes).
const RESIDENCY_SAMPLES: usize = 4096;

/// What the fragment stage writes (see `common.wgsl`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OutputMode {
    /// Tone-mapped, display-encoded.
    Display = 0,
    /// Linear radiance.
    Linear = 1,
    /// (u, v, mip lod) of the BTF lookup.
    UvLod = 2,
    /// First light's direction in the tangent frame.
    LightInTangent = 3,
    /// View direction in the tangent frame.
    ViewInTangent = 4,
}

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

struct BindGroupLayouts {
    frame: wgpu::BindGroupLayout,
    object: wgpu::BindGroupLayout,
    btf: wgpu::BindGroupLayout,
    factored: wgpu::BindGroupLayout,
    uniform_material: wgpu::BindGroupLayout,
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

struct ObjectSlot {
    buffer: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    material: wgpu::Buffer,
}

/// The renderer. Create one per device.
pub struct Renderer {
    ctx: GpuContext,
    layouts: BindGroupLayouts,
    modules: HashMap<Program, Result<wgpu::ShaderModule, String>>,
    overrides: HashMap<Program, String>,
    pipelines: HashMap<(Program, wgpu::TextureFormat, u32), wgpu::RenderPipeline>,
    frame_buffer: wgpu::Buffer,
    lights_buffer: wgpu::Buffer,
    frame_bind_group: wgpu::BindGroup,
    meshes: HashMap<usize, GpuMesh>,
    default_mesh: Arc<Mesh>,
    objects: Vec<ObjectSlot>,
    btfs: HashMap<u64, GpuBtf>,
    factored: HashMap<u64, Result<GpuFactored, String>>,
    samplers: HashMap<Spatial, wgpu::Sampler>,
    frame_index: u64,
    log: Vec<LogEntry>,
    logged: std::collections::HashSet<String>,
    timestamps: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
    /// Measure GPU time with timestamp queries (waits for the GPU each frame: benchmarks only).
    pub measure_gpu_time: bool,
}

fn uniform_entry(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn storage_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn texture_array_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2Array,
            multisampled: false,
        },
        count: None,
    }
}

fn sampler_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
        count: None,
    }
}

fn tone_map_code(t: ToneMap) -> u32 {
    match t {
        ToneMap::None => 0,
        ToneMap::HejlBurgessDawson => 1,
        ToneMap::AcesFitted => 2,
    }
}

impl Renderer {
    /// A renderer on a headless device (see [`GpuContext::headless`]).
    pub fn headless() -> Result<Renderer, RenderError> {
        Ok(Renderer::new(GpuContext::headless()?))
    }

    /// A renderer on `ctx`.
    pub fn new(ctx: GpuContext) -> Renderer {
        let device = &ctx.device;
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let layouts = BindGroupLayouts {
            frame: device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("frame"),
                entries: &[uniform_entry(0, vf), uniform_entry(1, vf)],
            }),
            object: device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("object"),
                entries: &[uniform_entry(0, vf)],
            }),
            btf: device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("btf material"),
                entries: &[
                    uniform_entry(0, wgpu::ShaderStages::FRAGMENT),
                    storage_entry(1),
                    storage_entry(2),
                    // btf_gpu::MAX_ARRAYS texture arrays at bindings 3..=10, then the sampler.
                    texture_array_entry(3),
                    texture_array_entry(4),
                    texture_array_entry(5),
                    texture_array_entry(6),
                    texture_array_entry(7),
                    texture_array_entry(8),
                    texture_array_entry(9),
                    texture_array_entry(10),
                    sampler_entry(11),
                ],
            }),
            factored: device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("factored material"),
                entries: &[
                    uniform_entry(0, wgpu::ShaderStages::FRAGMENT),
                    storage_entry(1),
                    storage_entry(2),
                    texture_array_entry(3),
                    sampler_entry(4),
                ],
            }),
            uniform_material: device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("uniform material"),
                entries: &[uniform_entry(0, wgpu::ShaderStages::FRAGMENT)],
            }),
        };
        let uniform = |label, size: usize| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let frame_buffer = uniform("frame", std::mem::size_of::<Frame>());
        let lights_buffer = uniform("lights", std::mem::size_of::<Lights>());
        let frame_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &layouts.frame,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: frame_buffer.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: lights_buffer.as_entire_binding(),
                },
            ],
        });
        let timestamps = ctx.timestamps.then(|| {
            let set = device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("frame time"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            });
            let resolve = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps"),
                size: 16,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let read = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps readback"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            (set, resolve, read)
        });
        let mut renderer = Renderer {
            ctx,
            layouts,
            modules: HashMap::new(),
            overrides: HashMap::new(),
            pipelines: HashMap::new(),
            frame_buffer,
            lights_buffer,
            frame_bind_group,
            meshes: HashMap::new(),
            default_mesh: Arc::new(Mesh::cube(1.0)),
            objects: Vec::new(),
            btfs: HashMap::new(),
            factored: HashMap::new(),
            samplers: HashMap::new(),
            frame_index: 0,
            log: Vec::new(),
            logged: Default::default(),
            timestamps,
            measure_gpu_time: false,
        };
        for p in Program::ALL {
            renderer.compile(p);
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
        self.overrides.insert(program, source);
        self.pipelines.retain(|k, _| k.0 != program);
        self.compile(program);
    }

    fn compile(&mut self, program: Program) {
        let source = match self.overrides.get(&program) {
            Some(s) => shaders::resolve_source(program.file(), s),
            None => shaders::program_source(program),
        };
        let result = source
            .and_then(|s| shaders::validate(program.file(), &s).map(|_| s))
            .map(|s| {
                self.ctx
                    .device
                    .create_shader_module(wgpu::ShaderModuleDescriptor {
                        label: Some(program.file()),
                        source: wgpu::ShaderSource::Wgsl(s.into()),
                    })
            })
            .map_err(|e| e.to_string());
        if let Err(e) = &result {
            self.error(format!("{e}; drawing its objects with the fallback colour"));
        }
        self.modules.insert(program, result);
    }

    fn error(&mut self, message: String) {
        // Each distinct problem once, not every frame.
        if self.logged.insert(message.clone()) {
            log::error!("{message}");
            self.log.push(LogEntry {
                level: log::Level::Error,
                message,
            });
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
        if let Some(Ok(f)) = self.factored.get(&material_id) {
            return Some(f.report());
        }
        self.btfs.get(&material_id).map(GpuBtf::report)
    }

    fn pipeline(
        &mut self,
        program: Program,
        format: wgpu::TextureFormat,
        samples: u32,
    ) -> Option<&wgpu::RenderPipeline> {
        let key = (program, format, samples);
        if !self.pipelines.contains_key(&key) {
            let module = self.modules.get(&program)?.as_ref().ok()?;
            let group2 = match program {
                Program::Btf => &self.layouts.btf,
                Program::Factored => &self.layouts.factored,
                Program::Pbr | Program::Fallback => &self.layouts.uniform_material,
            };
            let device = &self.ctx.device;
            let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(program.file()),
                bind_group_layouts: &[
                    Some(&self.layouts.frame),
                    Some(&self.layouts.object),
                    Some(group2),
                ],
                immediate_size: 0,
            });
            let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
            let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(program.file()),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(Vertex::layout())],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    ..Default::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            });
            if let Some(e) = pollster::block_on(scope.pop()) {
                let message = format!("{}: pipeline creation failed: {e}", program.file());
                self.error(message);
                self.modules
                    .insert(program, Err("pipeline creation failed".into()));
                return None;
            }
            self.pipelines.insert(key, pipeline);
        }
        self.pipelines.get(&key)
    }

    fn sampler(&mut self, spatial: Spatial) -> &wgpu::Sampler {
        let device = &self.ctx.device;
        self.samplers.entry(spatial).or_insert_with(|| {
            let (filter, mip) = match spatial {
                Spatial::Nearest => (wgpu::FilterMode::Nearest, wgpu::MipmapFilterMode::Nearest),
                Spatial::Bilinear => (wgpu::FilterMode::Linear, wgpu::MipmapFilterMode::Nearest),
                Spatial::Trilinear => (wgpu::FilterMode::Linear, wgpu::MipmapFilterMode::Linear),
            };
            device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some("btf slices"),
                address_mode_u: wgpu::AddressMode::Repeat,
                address_mode_v: wgpu::AddressMode::Repeat,
                address_mode_w: wgpu::AddressMode::ClampToEdge,
                mag_filter: filter,
                min_filter: filter,
                mipmap_filter: mip,
                ..Default::default()
            })
        })
    }

    /// Works out which light slices each BTF material in the scene needs and streams them in:
    /// without waiting (at most a few uploads per call) or, when `blocking`, until every needed
    /// slice is resident.
    pub fn prepare(&mut self, scene: &Scene, blocking: bool) {
        if self.ctx.check_lost().is_err() {
            return;
        }
        self.frame_index += 1;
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
        let mut per_material: HashMap<u64, (Arc<crate::scene::BtfMaterial>, Vec<SurfaceSample>)> =
            HashMap::new();
        for object in &scene.objects {
            if let Material::Factored(m) = &object.material
                && !self.factored.contains_key(&m.id())
            {
                let budget = scene.options.slice_budget_bytes;
                let result = GpuFactored::new(&self.ctx.device, &self.ctx.queue, m.clone(), budget);
                if let Err(e) = &result {
                    self.error(format!("{}: {e}", m.name));
                }
                self.factored.insert(m.id(), result);
            }
            let Material::Btf(material) = &object.material else {
                continue;
            };
            let entry = per_material
                .entry(material.id())
                .or_insert_with(|| (material.clone(), Vec::new()));
            let mesh = if object.mesh.validate().is_ok() {
                &object.mesh
            } else {
                &self.default_mesh
            };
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
        let light_mode = scene.options.light_mode;
        for (id, (material, samples)) in per_material {
            if !self.btfs.contains_key(&id) {
                match GpuBtf::new(&self.ctx.device, material.clone(), budget) {
                    Ok(g) => {
                        self.btfs.insert(id, g);
                    }
                    Err(e) => {
                        self.error(format!("{}: {e}", material.name));
                        continue;
                    }
                }
            }
            let gpu = self.btfs.get_mut(&id).expect("inserted above");
            let needed = required_lights(&samples, &lights, &gpu.light_layout, light_mode);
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
            let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("object"),
                size: std::mem::size_of::<Object>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("object"),
                layout: &self.layouts.object,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
                }],
            });
            let material = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("object material"),
                size: std::mem::size_of::<PbrMaterial>().max(std::mem::size_of::<Fallback>())
                    as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.objects.push(ObjectSlot {
                buffer,
                bind_group,
                material,
            });
        }
        &self.objects[index]
    }

    fn uniform_material_group(&self, buffer: &wgpu::Buffer) -> wgpu::BindGroup {
        self.ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("material"),
                layout: &self.layouts.uniform_material,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buffer.as_entire_binding(),
                }],
            })
    }

    /// Draws `scene` into `target` (streaming slices without waiting). `output` selects what the
    /// fragments write.
    pub fn render(
        &mut self,
        scene: &Scene,
        target: &RenderTarget,
        output: OutputMode,
    ) -> Result<FrameStats, RenderError> {
        self.prepare(scene, false);
        self.draw(scene, target, output)
    }

    fn draw(
        &mut self,
        scene: &Scene,
        target: &RenderTarget,
        output: OutputMode,
    ) -> Result<FrameStats, RenderError> {
        self.ctx.check_lost()?;
        let start = Instant::now();
        let options = scene.options;
        let samples = if options.msaa_samples >= 4 { 4 } else { 1 };
        let aspect = target.width as f32 / target.height.max(1) as f32;
        let view_proj = scene.camera.view_proj(aspect);
        let frame = Frame {
            view_proj: view_proj.to_cols_array_2d(),
            camera_position: scene.camera.position.extend(1.0).to_array(),
            simple_view_origin: [
                0.0,
                0.0,
                0.0,
                if options.simple_view_vector { 1.0 } else { 0.0 },
            ],
            exposure: options.exposure,
            tone_map: tone_map_code(options.tone_map),
            output_mode: output as u32,
            light_count: scene.lights.len().min(gpu_data::MAX_LIGHTS) as u32,
        };
        let mut lights = Lights {
            items: [gpu_data::Light::default(); gpu_data::MAX_LIGHTS],
        };
        for (slot, l) in lights.items.iter_mut().zip(&scene.lights) {
            let radiance = (l.color * l.intensity).extend(1.0).to_array();
            *slot = match l.kind {
                LightKind::Directional { direction } => gpu_data::Light {
                    position_or_direction: direction.extend(0.0).to_array(),
                    radiance,
                    params: [0.0, 1.0, 1.0, 0.0],
                    ..Default::default()
                },
                LightKind::Point { position } => gpu_data::Light {
                    position_or_direction: position.extend(1.0).to_array(),
                    radiance,
                    params: [1.0, 1.0, 1.0, 0.0],
                    ..Default::default()
                },
                LightKind::Spot {
                    position,
                    direction,
                    inner_deg,
                    outer_deg,
                } => gpu_data::Light {
                    position_or_direction: position.extend(1.0).to_array(),
                    spot_direction: direction.extend(0.0).to_array(),
                    radiance,
                    params: [
                        2.0,
                        inner_deg.to_radians().cos(),
                        outer_deg.max(inner_deg + 0.01).to_radians().cos(),
                        0.0,
                    ],
                },
            };
        }
        self.ctx
            .queue
            .write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(&frame));
        self.ctx
            .queue
            .write_buffer(&self.lights_buffer, 0, bytemuck::bytes_of(&lights));

        // Resolve every object's mesh, pipeline and bind groups before the pass borrows them.
        struct Draw {
            mesh: usize,
            program: Program,
            object: usize,
            material: wgpu::BindGroup,
        }
        let mut draws = Vec::new();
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
            let mesh_key = self.gpu_mesh(&mesh);
            let normal_matrix =
                Mat4::from_mat3(Mat3::from_mat4(object.transform).inverse().transpose());
            let uniforms = Object {
                model: object.transform.to_cols_array_2d(),
                normal_matrix: if normal_matrix.is_finite() {
                    normal_matrix
                } else {
                    Mat4::IDENTITY
                }
                .to_cols_array_2d(),
            };
            let slot_buffer = self.object_slot(index).buffer.clone();
            self.ctx
                .queue
                .write_buffer(&slot_buffer, 0, bytemuck::bytes_of(&uniforms));
            let fallback = |colour: [f32; 4]| {
                (
                    Program::Fallback,
                    bytemuck::bytes_of(&Fallback { colour }).to_vec(),
                )
            };
            let (program, uniform_bytes) = match &object.material {
                Material::Btf(m) => match self.btfs.get(&m.id()) {
                    Some(g) if !g.has_failures() => (Program::Btf, Vec::new()),
                    _ => {
                        self.error(format!(
                            "BTF material '{}' is not available; drawing it magenta",
                            m.name
                        ));
                        fallback(MISSING_MATERIAL_COLOUR)
                    }
                },
                Material::Factored(m) => match self.factored.get(&m.id()) {
                    Some(Ok(_)) => (Program::Factored, Vec::new()),
                    _ => {
                        self.error(format!(
                            "factorised material '{}' is not available; drawing it magenta",
                            m.name
                        ));
                        fallback(MISSING_MATERIAL_COLOUR)
                    }
                },
                Material::Pbr {
                    base_color,
                    metallic,
                    roughness,
                } => (
                    Program::Pbr,
                    bytemuck::bytes_of(&PbrMaterial {
                        base_color: base_color.extend(1.0).to_array(),
                        metallic: *metallic,
                        roughness: *roughness,
                        _pad0: 0.0,
                        _pad1: 0.0,
                    })
                    .to_vec(),
                ),
                Material::Missing(why) => {
                    self.error(format!(
                        "material failed to load ({why}); drawing it magenta"
                    ));
                    fallback(MISSING_MATERIAL_COLOUR)
                }
            };
            // A program that failed to compile is replaced by the fallback.
            let (program, uniform_bytes) =
                if self.pipeline(program, target.format, samples).is_some() {
                    (program, uniform_bytes)
                } else {
                    fallback(BROKEN_SHADER_COLOUR)
                };
            let material = if program == Program::Btf {
                let Material::Btf(m) = &object.material else {
                    unreachable!()
                };
                self.btf_bind_group(m.id(), options)
            } else if program == Program::Factored {
                let Material::Factored(m) = &object.material else {
                    unreachable!()
                };
                self.factored_bind_group(m.id(), options)
            } else {
                self.ctx
                    .queue
                    .write_buffer(&self.objects[index].material, 0, &uniform_bytes);
                self.uniform_material_group(&self.objects[index].material)
            };
            draws.push(Draw {
                mesh: mesh_key,
                program,
                object: index,
                material,
            });
        }
        for d in &draws {
            if self.pipeline(d.program, target.format, samples).is_none() {
                return Err(RenderError::Shader {
                    name: d.program.file().into(),
                    message: "the fallback program failed".into(),
                });
            }
        }

        let device = &self.ctx.device;
        let size = wgpu::Extent3d {
            width: target.width,
            height: target.height,
            depth_or_array_layers: 1,
        };
        let depth = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size,
            mip_level_count: 1,
            sample_count: samples,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let depth_view = depth.create_view(&Default::default());
        let msaa = (samples > 1).then(|| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some("msaa colour"),
                    size,
                    mip_level_count: 1,
                    sample_count: samples,
                    dimension: wgpu::TextureDimension::D2,
                    format: target.format,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                    view_formats: &[],
                })
                .create_view(&Default::default())
        });
        let clear = if output == OutputMode::Display {
            wgpu::Color::BLACK
        } else {
            wgpu::Color::TRANSPARENT
        };
        let mut encoder = device.create_command_encoder(&Default::default());
        let timestamps = self.timestamps.as_ref().filter(|_| self.measure_gpu_time);
        {
            let (view, resolve) = match &msaa {
                Some(m) => (m, Some(target.view)),
                None => (target.view, None),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("scene"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: resolve,
                    // Debug outputs clear to alpha 0 so covered pixels (alpha 1) can be told apart.
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(clear),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: timestamps.map(|(set, _, _)| wgpu::RenderPassTimestampWrites {
                    query_set: set,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                }),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.frame_bind_group, &[]);
            for d in &draws {
                let pipeline = &self.pipelines[&(d.program, target.format, samples)];
                let mesh = &self.meshes[&d.mesh];
                pass.set_pipeline(pipeline);
                pass.set_bind_group(1, &self.objects[d.object].bind_group, &[]);
                pass.set_bind_group(2, &d.material, &[]);
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.count, 0, 0..1);
            }
        }
        if let Some((set, resolve, read)) = timestamps {
            encoder.resolve_query_set(set, 0..2, resolve, 0);
            encoder.copy_buffer_to_buffer(resolve, 0, read, 0, 16);
        }
        self.ctx.queue.submit([encoder.finish()]);
        let gpu_ms = match timestamps {
            Some((_, _, read)) => self.read_timestamps(read),
            None => None,
        };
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

    fn read_timestamps(&self, read: &wgpu::Buffer) -> Option<f64> {
        let slice = read.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        self.ctx.wait().ok()?;
        let ticks: [u64; 2] = {
            let data = slice.get_mapped_range().ok()?;
            bytemuck::pod_read_unaligned(&data[..16])
        };
        read.unmap();
        let period = self.ctx.queue.get_timestamp_period() as f64;
        Some(ticks[1].saturating_sub(ticks[0]) as f64 * period / 1e6)
    }

    fn factored_bind_group(
        &mut self,
        id: u64,
        options: crate::scene::RenderOptions,
    ) -> wgpu::BindGroup {
        let sampler = self.sampler(options.spatial).clone();
        let Some(Ok(gpu)) = self.factored.get_mut(&id) else {
            unreachable!("checked by the caller")
        };
        self.ctx.queue.write_buffer(
            &gpu.params_buffer,
            0,
            bytemuck::bytes_of(&gpu.params(&options)),
        );
        if let Some((spatial, group)) = &gpu.bind_group
            && *spatial == options.spatial
        {
            return group.clone();
        }
        let group = self
            .ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("factored material"),
                layout: &self.layouts.factored,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: gpu.params_buffer.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: gpu.tables.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: gpu.coefficients.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: wgpu::BindingResource::TextureView(&gpu.maps),
                    },
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: wgpu::BindingResource::Sampler(&sampler),
                    },
                ],
            });
        gpu.bind_group = Some((options.spatial, group.clone()));
        group
    }

    /// GPU bytes of a factorised material the renderer has uploaded, if it has.
    pub fn factored_bytes(&self, material_id: u64) -> Option<u64> {
        match self.factored.get(&material_id) {
            Some(Ok(g)) => Some(g.gpu_bytes),
            _ => None,
        }
    }

    fn btf_bind_group(&mut self, id: u64, options: crate::scene::RenderOptions) -> wgpu::BindGroup {
        let sampler = self.sampler(options.spatial).clone();
        let gpu = self.btfs.get_mut(&id).expect("checked by the caller");
        self.ctx.queue.write_buffer(
            &gpu.params_buffer,
            0,
            bytemuck::bytes_of(&gpu.params(&options)),
        );
        if let Some((spatial, group)) = &gpu.bind_group
            && *spatial == options.spatial
        {
            return group.clone();
        }
        let mut entries = vec![
            wgpu::BindGroupEntry {
                binding: 0,
                resource: gpu.params_buffer.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: gpu.tables.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: gpu.slots_buffer.as_entire_binding(),
            },
        ];
        for (k, view) in gpu.views_bound.iter().enumerate() {
            entries.push(wgpu::BindGroupEntry {
                binding: 3 + k as u32,
                resource: wgpu::BindingResource::TextureView(view),
            });
        }
        entries.push(wgpu::BindGroupEntry {
            binding: 11,
            resource: wgpu::BindingResource::Sampler(&sampler),
        });
        let group = self
            .ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("btf material"),
                layout: &self.layouts.btf,
                entries: &entries,
            });
        gpu.bind_group = Some((options.spatial, group.clone()));
        group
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
        self.prepare(scene, blocking);
        let format = if output == OutputMode::Display {
            DISPLAY_FORMAT
        } else {
            HDR_FORMAT
        };
        let texel = format.block_copy_size(None).unwrap_or(4);
        let device = &self.ctx.device;
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("headless target"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let target = RenderTarget {
            view: &view,
            format,
            width,
            height,
        };
        let stats = self.draw(scene, &target, output)?;
        let row = (width * texel).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let device = &self.ctx.device;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: row as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = device.create_command_encoder(&Default::default());
        encoder.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(height),
                },
            },
            wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
        );
        self.ctx.queue.submit([encoder.finish()]);
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.ctx.wait()?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut bytes = Vec::with_capacity((width * height * texel) as usize);
        for y in 0..height as usize {
            let start = y * row as usize;
            bytes.extend_from_slice(&data[start..start + (width * texel) as usize]);
        }
        drop(data);
        buffer.unmap();
        let pixels = if output == OutputMode::Display {
            PixelData::Rgba8(bytes)
        } else {
            PixelData::RgbaF32(bytemuck::pod_collect_to_vec(&bytes))
        };
        Ok(Pixels {
            width,
            height,
            data: pixels,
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
            PixelData::RgbaF32(_) => unreachable!("display output is 8-bit"),
        }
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
