//! Shader modules and render pipelines: one module per program (its WGSL resolved and checked by
//! naga first), one pipeline per (program, pass, specialisation), made on first use; the bind
//! group layouts every program shares and the entries each kind of material builds its own
//! group 2 from, with the slots of [`crate::gpu_data::bindings`]. A program that fails to
//! compile is reported once and replaced by the fallback program by the caller.

use crate::environment::ACCUMULATION_FORMAT;
use crate::error::{RenderError, ShaderError};
use crate::gpu_data::{Specialisation, Vertex, bindings as b};
use crate::shaders::{self, Program};
use std::collections::HashMap;

/// Depth buffer format of every pass.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Colour targets of the inspector's pass (`Inspected` in common.wgsl).
pub const INSPECT_TARGETS: usize = 4;

/// Colour format of the inspector's single-pixel targets: f32 where the device takes 64 bytes of
/// colour per sample, else f16 (WebGPU's default limit is 32).
pub fn inspect_format(device: &wgpu::Device) -> wgpu::TextureFormat {
    if device.limits().max_color_attachment_bytes_per_sample >= 64 {
        wgpu::TextureFormat::Rgba32Float
    } else {
        wgpu::TextureFormat::Rgba16Float
    }
}

/// What a pipeline draws into.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pass {
    /// `fs_main` into one target.
    Main {
        /// Colour format.
        format: wgpu::TextureFormat,
        /// MSAA samples (1 or 4).
        samples: u32,
    },
    /// `fs_inspect` into [`INSPECT_TARGETS`] targets of [`inspect_format`].
    Inspect,
    /// The progressive resolve: the new mean ([`ACCUMULATION_FORMAT`]) and the output.
    Resolve {
        /// The output's colour format.
        format: wgpu::TextureFormat,
    },
}

/// Which pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PipelineKey {
    /// The program.
    pub program: Program,
    /// The pass.
    pub pass: Pass,
    /// Its overridable constants.
    pub specialisation: Specialisation,
}

/// The bind group layouts every program shares: group 0 (frame, lights, environment), group 1
/// (the object) and the resolve pass's group 2. Each kind of material owns its own group 2
/// (`renderer::image_btf`, `renderer::factorised`, `renderer::pbr`, `renderer::uniform`) and
/// registers it here.
pub struct SharedLayouts {
    /// Group 0: frame and lights.
    pub frame: wgpu::BindGroupLayout,
    /// Group 1: the object.
    pub object: wgpu::BindGroupLayout,
    /// Group 2 of the resolve program: this frame and the mean before it.
    pub resolve: wgpu::BindGroupLayout,
}

/// A bind group layout of `entries`.
pub fn layout(
    device: &wgpu::Device,
    label: &str,
    entries: &[wgpu::BindGroupLayoutEntry],
) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries,
    })
}

/// A uniform buffer entry.
pub fn uniform(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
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

/// A fragment stage 2D texture array entry.
pub fn texture_array(
    binding: u32,
    sample_type: wgpu::TextureSampleType,
) -> wgpu::BindGroupLayoutEntry {
    texture(binding, sample_type, wgpu::TextureViewDimension::D2Array)
}

/// A fragment stage texture entry.
pub fn texture(
    binding: u32,
    sample_type: wgpu::TextureSampleType,
    view_dimension: wgpu::TextureViewDimension,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type,
            view_dimension,
            multisampled: false,
        },
        count: None,
    }
}

/// A fragment stage filtering sampler entry.
pub fn sampler(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
        count: None,
    }
}

impl SharedLayouts {
    fn new(device: &wgpu::Device) -> SharedLayouts {
        let fragment = wgpu::ShaderStages::FRAGMENT;
        let both = wgpu::ShaderStages::VERTEX | fragment;
        let filterable = wgpu::TextureSampleType::Float { filterable: true };
        let unfilterable = wgpu::TextureSampleType::Float { filterable: false };
        let d2 = wgpu::TextureViewDimension::D2;
        SharedLayouts {
            frame: layout(
                device,
                "frame",
                &[
                    uniform(b::FRAME, both),
                    uniform(b::LIGHTS, both),
                    texture(b::ENVIRONMENT_MAP, filterable, d2),
                    sampler(b::ENVIRONMENT_SAMPLER),
                    texture(b::SPECULAR_MAP, filterable, d2),
                    texture(b::ALBEDO_TABLE, filterable, d2),
                    uniform(b::ENVIRONMENT_TERMS, fragment),
                ],
            ),
            object: layout(device, "object", &[uniform(b::OBJECT, both)]),
            resolve: layout(
                device,
                "progressive resolve",
                &[
                    texture(b::RESOLVE_SAMPLE, unfilterable, d2),
                    texture(b::RESOLVE_ACCUMULATED, unfilterable, d2),
                ],
            ),
        }
    }
}

/// Group 2 of each material program, as its kind made it (`renderer::image_btf`,
/// `renderer::factorised`, `renderer::pbr`, `renderer::uniform`): one field per program, so none
/// can be missing.
pub struct MaterialLayouts {
    /// [`Program::Btf`]'s.
    pub btf: wgpu::BindGroupLayout,
    /// [`Program::Factorised`]'s.
    pub factorised: wgpu::BindGroupLayout,
    /// [`Program::Pbr`]'s: a uniform, five textures and their samplers.
    pub pbr: wgpu::BindGroupLayout,
    /// [`Program::Fallback`]'s: one uniform.
    pub uniform: wgpu::BindGroupLayout,
}

/// A bind group of `(binding, resource)` entries.
pub fn bind_group(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    entries: &[(u32, wgpu::BindingResource)],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = entries
        .iter()
        .map(|(binding, resource)| wgpu::BindGroupEntry {
            binding: *binding,
            resource: resource.clone(),
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// The programs' modules and pipelines on one device.
pub struct Pipelines {
    /// The bind group layouts every program shares.
    pub layouts: SharedLayouts,
    /// Group 2 of each material program, as its kind registered it.
    material_layouts: MaterialLayouts,
    modules: HashMap<Program, Result<wgpu::ShaderModule, ShaderError>>,
    sources: HashMap<Program, String>,
    /// Made pipelines, and the problem of each that could not be made (not retried).
    pipelines: HashMap<PipelineKey, Result<wgpu::RenderPipeline, ShaderError>>,
}

impl Pipelines {
    /// Compiles every program, the material programs' group 2 being `material_layouts`
    /// (each kind's own); returns the problems met (each program that failed).
    pub fn new(
        device: &wgpu::Device,
        material_layouts: MaterialLayouts,
    ) -> (Pipelines, Vec<ShaderError>) {
        let mut p = Pipelines {
            layouts: SharedLayouts::new(device),
            material_layouts,
            modules: HashMap::new(),
            sources: HashMap::new(),
            pipelines: HashMap::new(),
        };
        let problems = Program::ALL
            .into_iter()
            .filter_map(|program| p.compile(device, program))
            .collect();
        (p, problems)
    }

    /// Replaces a program's WGSL (its `#include`s resolve as usual) and recompiles it; returns
    /// the problem when it fails.
    pub fn override_shader(
        &mut self,
        device: &wgpu::Device,
        program: Program,
        source: String,
    ) -> Option<ShaderError> {
        self.sources.insert(program, source);
        self.pipelines.retain(|k, _| k.program != program);
        self.compile(device, program)
    }

    fn compile(&mut self, device: &wgpu::Device, program: Program) -> Option<ShaderError> {
        let source = match self.sources.get(&program) {
            Some(s) => shaders::resolve_source(program.file(), s),
            None => shaders::program_source(program),
        };
        let result = source
            .and_then(|s| shaders::validate(program.file(), &s).map(|_| s))
            .map(|s| {
                device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(program.file()),
                    source: wgpu::ShaderSource::Wgsl(s.into()),
                })
            })
            .map_err(|e| match e {
                RenderError::Shader { name, message } => ShaderError { name, message },
                other => ShaderError {
                    name: program.file().into(),
                    message: other.to_string(),
                },
            });
        let problem = result.as_ref().err().cloned();
        self.modules.insert(program, result);
        problem
    }

    /// The bind group layouts of `program`'s pipelines, by group.
    fn layouts_of(&self, program: Program) -> Vec<Option<&wgpu::BindGroupLayout>> {
        let (shared, materials) = (&self.layouts, &self.material_layouts);
        let material = match program {
            Program::Background => return vec![Some(&shared.frame)],
            Program::Resolve => return vec![Some(&shared.frame), None, Some(&shared.resolve)],
            Program::Btf => &materials.btf,
            Program::Factorised => &materials.factorised,
            Program::Pbr => &materials.pbr,
            Program::Fallback => &materials.uniform,
        };
        vec![Some(&shared.frame), Some(&shared.object), Some(material)]
    }

    /// Whether `program` compiled.
    pub fn usable(&self, program: Program) -> bool {
        matches!(self.modules.get(&program), Some(Ok(_)))
    }

    /// The pipeline for `key`, made on first use, or the problem that kept it from being made.
    ///
    /// # Errors
    ///
    /// A [`ShaderError`] naming the shader file when its program did not compile or wgpu's
    /// validation rejected the pipeline; the failure is cached, so later calls return the same.
    pub fn get(
        &mut self,
        device: &wgpu::Device,
        key: PipelineKey,
    ) -> Result<&wgpu::RenderPipeline, ShaderError> {
        if !self.pipelines.contains_key(&key) {
            let pipeline = self.create(device, key);
            self.pipelines.insert(key, pipeline);
        }
        self.pipelines[&key].as_ref().map_err(Clone::clone)
    }

    fn create(
        &self,
        device: &wgpu::Device,
        key: PipelineKey,
    ) -> Result<wgpu::RenderPipeline, ShaderError> {
        let program = key.program;
        let Some(Ok(module)) = self.modules.get(&program) else {
            return Err(ShaderError {
                name: program.file().into(),
                message: "did not compile".into(),
            });
        };
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(program.file()),
            bind_group_layouts: &self.layouts_of(program),
            immediate_size: 0,
        });
        let constants = key.specialisation.constants();
        let options = wgpu::PipelineCompilationOptions {
            constants: &constants,
            ..Default::default()
        };
        let (entry, targets, samples) = match key.pass {
            Pass::Main { format, samples } => ("fs_main", vec![Some(format.into())], samples),
            Pass::Inspect => (
                "fs_inspect",
                vec![Some(inspect_format(device).into()); INSPECT_TARGETS],
                1,
            ),
            Pass::Resolve { format } => (
                "fs_main",
                vec![Some(ACCUMULATION_FORMAT.into()), Some(format.into())],
                1,
            ),
        };
        // Meshes write and test depth; the background, at the far plane after them, tests and
        // writes none; the resolve pass has no depth buffer.
        let depth_stencil = match program {
            Program::Resolve => None,
            _ => Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(!program.is_screen()),
                depth_compare: Some(if program.is_screen() {
                    wgpu::CompareFunction::LessEqual
                } else {
                    wgpu::CompareFunction::Less
                }),
                stencil: Default::default(),
                bias: Default::default(),
            }),
        };
        let vertex_layout = [Some(Vertex::layout())];
        let (vertex_entry, buffers): (_, &[_]) = if program.is_screen() {
            ("vs_screen", &[])
        } else {
            ("vs_main", &vertex_layout)
        };
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(program.file()),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module,
                entry_point: Some(vertex_entry),
                compilation_options: options.clone(),
                buffers,
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil,
            multisample: wgpu::MultisampleState {
                count: samples,
                ..Default::default()
            },
            fragment: Some(wgpu::FragmentState {
                module,
                entry_point: Some(entry),
                compilation_options: options,
                targets: &targets,
            }),
            multiview_mask: None,
            cache: None,
        });
        // A browser answers the scope asynchronously and cannot be waited for: there the error
        // reaches the device's uncaptured-error log instead.
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(ShaderError {
                name: program.file().into(),
                message: format!("pipeline creation failed: {e}"),
            });
        }
        #[cfg(target_arch = "wasm32")]
        drop(scope);
        Ok(pipeline)
    }
}
