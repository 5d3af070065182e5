//! # render
//!
//! The wgpu BTF renderer. Scenes ([`scene`]) of meshes ([`mesh`]) with BTF or GGX materials under
//! directional, point and spot lights are drawn by [`Renderer`], to a window's surface or headless
//! ([`Renderer::render_to_image`]). The WGSL in `shaders/` ([`shaders`]) is the GPU twin of
//! btf-core's reference sampler; every sampling mode is tested against it.
//!
//! Only the light slices a scene needs are on the GPU ([`btf_gpu`]): the renderer works them out
//! from the lights and each mesh's tangent frames (btf-core's `residency`), streams them in under
//! a memory budget, and reports resident bytes against the full material. Factorised materials
//! ([`factored`]) keep every light resident at once. An environment ([`environment`]) lights
//! factorised and PBR materials and is drawn behind the scene.

pub mod btf_gpu;
pub mod context;
pub mod demo;
pub mod environment;
pub mod error;
pub mod factored;
pub mod gpu_data;
pub mod gpu_timer;
pub mod maps;
pub mod mesh;
pub mod notes;
pub mod pipelines;
pub mod readback;
pub mod renderer;
pub mod scene;
pub mod shaders;
pub mod targets;
pub mod timing;
pub mod uniforms;

pub use context::GpuContext;
pub use error::RenderError;
pub use gpu_timer::GpuTiming;
pub use mesh::Mesh;
pub use renderer::{
    FrameStats, LogEntry, OutputMode, PendingInspection, PixelData, PixelInspection, Pixels,
    RenderTarget, Renderer,
};
pub use scene::{
    BtfMaterial, Camera, FactoredMaterial, Light, LightKind, Material, Object, RenderOptions,
    Scene, SceneEnvironment,
};
