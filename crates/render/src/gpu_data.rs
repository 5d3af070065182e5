//! Rust twins of the structs that cross into WGSL. Keep in sync with `shaders/common.wgsl`,
//! `shaders/btf_sample.wgsl` and `shaders/pbr.wgsl`; `tests/layouts.rs` checks every size and
//! offset against naga's reflection of the shaders.

use bytemuck::{Pod, Zeroable};

/// Most lights a frame holds (`MAX_LIGHTS` in common.wgsl).
pub const MAX_LIGHTS: usize = 8;

/// `Frame` (group 0, binding 0).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Frame {
    /// Clip from world.
    pub view_proj: [[f32; 4]; 4],
    /// Camera position (w = 1).
    pub camera_position: [f32; 4],
    /// Origin of the "simple view vector"; w = 1 when it is on.
    pub simple_view_origin: [f32; 4],
    /// Exposure multiplier.
    pub exposure: f32,
    /// 0 none, 1 Hejl-Burgess-Dawson, 2 ACES fitted.
    pub tone_map: u32,
    /// 0 display, 1 linear, 2 uv+lod, 3 first light in tangent space, 4 view in tangent space.
    pub output_mode: u32,
    /// Lights in use.
    pub light_count: u32,
}

/// `Light`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct Light {
    /// Directional: travel direction; point and spot: position.
    pub position_or_direction: [f32; 4],
    /// Spot axis (travel direction).
    pub spot_direction: [f32; 4],
    /// Linear RGB times intensity.
    pub radiance: [f32; 4],
    /// x = kind (0 directional, 1 point, 2 spot), y = cos inner, z = cos outer.
    pub params: [f32; 4],
}

/// `Lights` (group 0, binding 1).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Lights {
    /// The lights; `Frame::light_count` are used.
    pub items: [Light; MAX_LIGHTS],
}

/// `Object` (group 1, binding 0).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Object {
    /// World from model.
    pub model: [[f32; 4]; 4],
    /// Inverse transpose of the model's upper 3x3.
    pub normal_matrix: [[f32; 4]; 4],
}

/// `LayoutInfo`: where one layout's tables sit in the packed table buffer.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct LayoutInfo {
    /// Directions.
    pub count: u32,
    /// 0 triangulated, 1 uniform grid.
    pub kind: u32,
    /// Triangles.
    pub triangle_count: u32,
    /// Hull edges.
    pub hull_count: u32,
    /// Offset of the directions (vec4 units).
    pub directions_offset: u32,
    /// Offset of the triangles.
    pub triangles_offset: u32,
    /// Offset of the point-location grid.
    pub cells_offset: u32,
    /// Offset of the hull edges.
    pub hull_offset: u32,
    /// Offset of the per-cell walk seeds (words, 4 a vec4).
    pub seeds_offset: u32,
    /// Offset of the per-cell covering triangles (words).
    pub covers_offset: u32,
    /// Offset of the Delaunay neighbour lists (start[count + 1] then the lists, words).
    pub neighbors_offset: u32,
    /// Uniform grid: azimuth columns.
    pub grid_azimuth_steps: u32,
    /// Uniform grid: polar rows.
    pub grid_polar_steps: u32,
    /// Uniform grid: polar step, radians.
    pub grid_polar_step_rad: f32,
    /// Last ring's polar angle, radians.
    pub max_polar_rad: f32,
    /// Padding (uniform structs are 16-byte multiples).
    pub _pad: u32,
}

/// `BtfParams` (group 2, binding 0 of the BTF program).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct BtfParams {
    /// Light layout tables.
    pub light: LayoutInfo,
    /// View layout tables.
    pub view: LayoutInfo,
    /// Texture-array layers per slot (= views).
    pub views_per_slot: u32,
    /// 0 nearest, 1 interpolated.
    pub light_mode: u32,
    /// 0 nearest, 1 interpolated.
    pub view_mode: u32,
    /// 0 nearest, 1 bilinear, 2 trilinear.
    pub spatial: u32,
    /// 0 clamp, 1 fade.
    pub light_horizon: u32,
    /// 0 clamp, 1 fade.
    pub view_horizon: u32,
    /// Mesh uv times this is BTF uv (tiling).
    pub uv_scale: f32,
    /// Slots per texture array.
    pub slots_per_array: u32,
}

/// `FactorParams` (group 2, binding 0 of the factorised program).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct FactorParams {
    /// Light layout tables.
    pub light: LayoutInfo,
    /// View layout tables.
    pub view: LayoutInfo,
    /// Terms: spatial maps, and coefficients per (light, view) pair.
    pub rank: u32,
    /// 0 sRGB, 1 linear (`FactorSpace`).
    pub space: u32,
    /// 0 nearest, 1 interpolated.
    pub light_mode: u32,
    /// 0 nearest, 1 interpolated.
    pub view_mode: u32,
    /// 0 nearest, otherwise bilinear (no mips).
    pub spatial: u32,
    /// 0 clamp, 1 fade.
    pub light_horizon: u32,
    /// 0 clamp, 1 fade.
    pub view_horizon: u32,
    /// Mesh uv times this is BTF uv (tiling).
    pub uv_scale: f32,
}

/// `PbrMaterial` (group 2, binding 0 of the PBR program).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct PbrMaterial {
    /// Linear base colour (w unused).
    pub base_color: [f32; 4],
    /// 0 dielectric .. 1 metal.
    pub metallic: f32,
    /// Perceptual roughness (alpha = roughness²).
    pub roughness: f32,
    /// Padding.
    pub _pad0: f32,
    /// Padding.
    pub _pad1: f32,
}

/// `Fallback` (group 2, binding 0 of the fallback program).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Fallback {
    /// The loud colour.
    pub colour: [f32; 4],
}

/// One mesh vertex (vertex buffer layout of `VertexIn`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Vertex {
    /// Position.
    pub position: [f32; 3],
    /// Normal.
    pub normal: [f32; 3],
    /// Texture coordinate, BTF convention (origin bottom-left).
    pub uv: [f32; 2],
    /// Tangent xyz and bitangent sign w (glTF convention).
    pub tangent: [f32; 4],
}

impl Vertex {
    /// The vertex buffer layout.
    pub const ATTRIBUTES: [wgpu::VertexAttribute; 4] =
        wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Float32x4];

    /// The layout for pipelines.
    pub fn layout() -> wgpu::VertexBufferLayout<'static> {
        wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &Vertex::ATTRIBUTES,
        }
    }
}
