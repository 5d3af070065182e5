//! # render
//!
//! The wgpu BTF renderer. Scenes ([`scene`]) of meshes ([`mesh`]) with BTF or GGX materials under
//! directional, point and spot lights are drawn by [`Renderer`], to a window's surface or headless
//! ([`Renderer::render_to_image`]). The WGSL in `shaders/` ([`shaders`]) is the GPU twin of
//! btf-core's reference sampler; every sampling mode is tested against it.
//!
//! Only the light slices a scene needs are on the GPU: the renderer works them out from the
//! lights and each mesh's tangent frames (btf-core's `residency`), streams them in under a memory
//! budget, and reports resident bytes against the full material ([`ResidencyReport`]).
//! Factorised materials keep every light resident at once. An environment lights factorised and
//! PBR materials and is drawn behind the scene.
//!
//! The public surface is what an engine uses: the [`Renderer`] and its frame types
//! ([`renderer`]), scenes and materials ([`scene`]), meshes ([`mesh`]), the device
//! ([`context`]), the one error type ([`error`]), what the renderer reports ([`notes`]), the demo
//! scenes ([`demo`]), the structs and constants shared with WGSL ([`gpu_data`]) and the WGSL
//! itself ([`shaders`]), headless readback ([`readback`]) and frame timing for measurements
//! ([`timing`]). The GPU objects behind them (pipelines, targets, uniforms, lookup maps, slice
//! and factor textures, the environment's textures, GPU timers) are the crate's own.

pub(crate) mod btf_gpu;
pub mod context;
pub mod demo;
pub(crate) mod environment;
pub mod error;
pub(crate) mod factorised;
pub mod gltf_scene;
pub mod gpu_data;
pub(crate) mod gpu_timer;
pub(crate) mod maps;
pub mod mesh;
pub mod notes;
pub(crate) mod pipelines;
pub mod readback;
pub mod renderer;
pub mod scene;
pub mod shaders;
pub(crate) mod targets;
pub mod timing;
pub(crate) mod uniforms;

pub use btf_gpu::{COARSER_AFTER_FRAMES, GpuBtf, GpuEncoding, ResidencyReport};
pub use context::GpuContext;
pub use error::{MeshProblem, RenderError, ShaderError};
pub use factorised::environment_unsupported;
pub use gltf_scene::GltfScene;
pub use gpu_timer::GpuTiming;
pub use mesh::Mesh;
pub use renderer::{
    FrameStats, LogEntry, OutputMode, PendingInspection, PixelData, PixelInspection, Pixels,
    RenderTarget, Renderer,
};
pub use scene::{
    BtfMaterial, Camera, Emitter, FactorisedMaterial, Light, Material, MaterialId, Object,
    RenderOptions, Scene, SceneEnvironment, TexturedMaterial,
};
