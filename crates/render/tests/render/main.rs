//! render's own tests, one binary (one link of wgpu): the structs and bindings shared with WGSL
//! against naga's reflection, meshes and their tangent frames, and every shader validated by naga.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking"
)]

mod gltf_scenes;
mod layouts;
mod meshes;
mod shaders;
