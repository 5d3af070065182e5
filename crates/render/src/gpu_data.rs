//! Everything that crosses into WGSL, with one Rust twin each: the structs (`#[repr(C)]`,
//! `Pod`; the material ones are btf-core's `gpu`, re-exported), the bind group slots, the shader
//! codes and the pipeline-overridable constants. Keep in sync with `crates/render/shaders/`;
//! `tests/render/layouts.rs` checks every struct's size and offsets, every binding and every code and
//! override against naga's reflection of the shaders.

use btf_core::sampler::{AngularMode, HorizonPolicy, SpatialFilter};
use btf_core::tonemap::ToneMap;
use bytemuck::{Pod, Zeroable};

// The material uniforms and the packed textures are btf-core's (vello's shape: the CPU crate
// emits what the GPU reads); they cross into WGSL from there.
pub use btf_core::gpu::{
    BtfParams, COEFFICIENT_WIDTH, FactorParams, MOMENT_MAP_RESOLUTION, SLOT_TABLE_LIGHTS,
    SlotTable, TABLE_MOMENTS_ROW,
};

/// Most lights a frame holds (`MAX_LIGHTS` in common.wgsl).
pub const MAX_LIGHTS: usize = 8;

/// Bind group slots: `(group, binding)` of every resource, named as in the WGSL.
pub mod bindings {
    /// Per-frame uniforms (`frame`, `lights`).
    pub const FRAME_GROUP: u32 = 0;
    /// `frame: Frame`.
    pub const FRAME: u32 = 0;
    /// `lights: Lights`.
    pub const LIGHTS: u32 = 1;
    /// `environment_map` (the environment's mip chain; a black texel without one).
    pub const ENVIRONMENT_MAP: u32 = 2;
    /// `environment_sampler`.
    pub const ENVIRONMENT_SAMPLER: u32 = 3;
    /// `specular_map` (the split sum's prefiltered environment).
    pub const SPECULAR_MAP: u32 = 4;
    /// `albedo_table` (the split sum's directional albedo).
    pub const ALBEDO_TABLE: u32 = 5;
    /// `environment_terms: EnvironmentTerms`.
    pub const ENVIRONMENT_TERMS: u32 = 6;
    /// Per-object uniforms.
    pub const OBJECT_GROUP: u32 = 1;
    /// `object: Object`.
    pub const OBJECT: u32 = 0;
    /// The material's resources.
    pub const MATERIAL_GROUP: u32 = 2;
    /// `btf: BtfParams` (image BTF).
    pub const BTF_PARAMS: u32 = 0;
    /// `slot_table: SlotTable` (image BTF).
    pub const BTF_SLOT_TABLE: u32 = 1;
    /// `lookup_maps` (image BTF).
    pub const BTF_LOOKUP_MAPS: u32 = 2;
    /// `slices` (image BTF).
    pub const BTF_SLICES: u32 = 3;
    /// `slice_sampler` (image BTF).
    pub const BTF_SAMPLER: u32 = 4;
    /// `factors: FactorParams` (factorised BTF).
    pub const FACTOR_PARAMS: u32 = 0;
    /// `lookup_maps` (factorised BTF).
    pub const FACTOR_LOOKUP_MAPS: u32 = 1;
    /// `coefficients` (factorised BTF).
    pub const FACTOR_COEFFICIENTS: u32 = 2;
    /// `spatial_maps` (factorised BTF).
    pub const FACTOR_SPATIAL_MAPS: u32 = 3;
    /// `map_sampler` (factorised BTF).
    pub const FACTOR_SAMPLER: u32 = 4;
    /// `cluster_map` (factorised BTF).
    pub const FACTOR_CLUSTER_MAP: u32 = 5;
    /// `quadrature` (factorised BTF): the environment sum's directions.
    pub const FACTOR_QUADRATURE: u32 = 6;
    /// The progressive resolve's textures (group 2 of the resolve program; it has no group 1).
    pub const RESOLVE_GROUP: u32 = 2;
    /// `frame_sample`: this frame's linear radiance.
    pub const RESOLVE_SAMPLE: u32 = 0;
    /// `accumulated`: the mean of the frames before it.
    pub const RESOLVE_ACCUMULATED: u32 = 1;
    /// `material: PbrMaterial` or `fallback: Fallback`.
    pub const UNIFORM_MATERIAL: u32 = 0;
    /// The first of the PBR program's textures (`base_color_texture`, then in
    /// `PBR_TEXTURE_NAMES` order).
    pub const PBR_TEXTURES: u32 = 1;
    /// The first of their samplers (`base_color_sampler`, ...).
    pub const PBR_SAMPLERS: u32 = 6;
}

/// Shader codes: the WGSL `const`s of the same names.
pub mod codes {
    /// `TEX_BASE_COLOR` .. `TEX_EMISSIVE` (pbr.wgsl): indices into
    /// [`super::PBR_TEXTURE_NAMES`].
    pub const TEX_BASE_COLOR: u32 = 0;
    /// The metallic-roughness texture.
    pub const TEX_METALLIC_ROUGHNESS: u32 = 1;
    /// The normal texture.
    pub const TEX_NORMAL: u32 = 2;
    /// The occlusion texture.
    pub const TEX_OCCLUSION: u32 = 3;
    /// The emissive texture.
    pub const TEX_EMISSIVE: u32 = 4;
    /// `OUTPUT_*`: what `fs_main` writes.
    pub const OUTPUT_DISPLAY: u32 = 0;
    /// Linear radiance.
    pub const OUTPUT_LINEAR: u32 = 1;
    /// (u, v, mip lod).
    pub const OUTPUT_UV_LOD: u32 = 2;
    /// First light's direction in the tangent frame.
    pub const OUTPUT_LIGHT0: u32 = 3;
    /// View direction in the tangent frame.
    pub const OUTPUT_VIEW: u32 = 4;
    /// `TONE_*`.
    pub const TONE_NONE: u32 = 0;
    /// Hejl-Burgess-Dawson.
    pub const TONE_HEJL: u32 = 1;
    /// ACES fitted.
    pub const TONE_ACES: u32 = 2;
    /// `LIGHT_*`: `Light::kind`.
    pub const LIGHT_DIRECTIONAL: u32 = 0;
    /// Point light.
    pub const LIGHT_POINT: u32 = 1;
    /// Spot light.
    pub const LIGHT_SPOT: u32 = 2;
    /// `ENV_*`: how programs take the environment's light. None.
    pub const ENV_NONE: u32 = 0;
    /// Every quadrature direction each frame.
    pub const ENV_EXACT: u32 = 1;
    /// A few directions per pixel per frame, accumulated.
    pub const ENV_PROGRESSIVE: u32 = 2;
    /// Fitted: the environment's sun as a directional light and a quadratic for the rest,
    /// summed against the material's moments (btf-core `environment::fit`, `FittedMoments`).
    pub const ENV_FITTED: u32 = 3;
    /// Prefiltered levels of the specular map.
    pub const SPECULAR_LEVELS: u32 = btf_core::pbr::SPECULAR_LEVELS;
    /// Texels per side of the albedo table.
    pub const LUT_SIZE: u32 = btf_core::pbr::LUT_SIZE;
    /// The largest rank the environment sum of the factorised program takes (groups of four
    /// held in registers: `MAX_ENV_GROUPS`).
    pub const MAX_ENV_GROUPS: u32 = 8;
    /// `MODE_*`: angular modes.
    pub const MODE_NEAREST: u32 = 0;
    /// Interpolated.
    pub const MODE_INTERPOLATED: u32 = 1;
    /// `SPATIAL_*`.
    pub const SPATIAL_NEAREST: u32 = 0;
    /// Bilinear.
    pub const SPATIAL_BILINEAR: u32 = 1;
    /// Trilinear.
    pub const SPATIAL_TRILINEAR: u32 = 2;
    /// `HORIZON_*`.
    pub const HORIZON_CLAMP: u32 = 0;
    /// Fade.
    pub const HORIZON_FADE: u32 = 1;
    /// `SPACE_*`: how factors decode. Shared terms in the sRGB factor space.
    pub const SPACE_SRGB: u32 = 0;
    /// Shared terms in the linear factor space.
    pub const SPACE_LINEAR: u32 = 1;
    /// Per-channel terms, colour model RGB.
    pub const SPACE_RGB_CHANNELS: u32 = 2;
    /// Per-channel terms, colour model log-luminance YUV.
    pub const SPACE_LOG_YUV: u32 = 3;
    /// `QUANTISED_*`: quantised terms' maps (`btf_core::factor::MapFormat`). Not quantised.
    pub const QUANTISED_NONE: u32 = 0;
    /// Bytes, `rgba8unorm` layers of four terms.
    pub const QUANTISED_UNORM8: u32 = 1;
    /// BC5 layers of two terms.
    pub const QUANTISED_BC5: u32 = 2;
    /// Groups of four quantised terms whose map ranges `FactorParams` holds.
    pub const QUANTISED_MAX_GROUPS: u32 = btf_core::gpu::QUANTISED_MAX_GROUPS;
    /// Clusters whose coefficients' place `FactorParams` holds.
    pub const QUANTISED_MAX_CLUSTERS: u32 = btf_core::gpu::QUANTISED_CLUSTER_WORDS as u32;
    /// `BASIS_*`: quantised terms' colour basis (`btf_core::factor::ColorBasis`). RGB.
    pub const BASIS_RGB: u32 = 0;
    /// Luma and weighted chroma.
    pub const BASIS_YCC: u32 = 1;
    /// The most (light, view) pairs a fragment blends.
    pub const MAX_PAIRS: u32 = btf_core::angular_map::MAX_PAIRS;
    /// Layer of the light axis's maps in `lookup_maps` (plus the `MODE_*`).
    pub const MAP_LAYER_LIGHT: u32 = 0;
    /// Layer of the view axis's maps.
    pub const MAP_LAYER_VIEW: u32 = 2;
    /// The weight 1 in a lookup map texel.
    pub const WEIGHT_ONE: u32 = btf_core::angular_map::WEIGHT_ONE;
    pub use btf_core::gpu::{SLOT_INDEX, SLOT_NONE, SLOT_RESIDENT};
}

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

/// `OUTPUT_*` of an output mode.
pub fn output_code(output: OutputMode) -> u32 {
    match output {
        OutputMode::Display => codes::OUTPUT_DISPLAY,
        OutputMode::Linear => codes::OUTPUT_LINEAR,
        OutputMode::UvLod => codes::OUTPUT_UV_LOD,
        OutputMode::LightInTangent => codes::OUTPUT_LIGHT0,
        OutputMode::ViewInTangent => codes::OUTPUT_VIEW,
    }
}

/// `TONE_*` of a tone curve.
pub fn tone_code(tone: ToneMap) -> u32 {
    match tone {
        ToneMap::None => codes::TONE_NONE,
        ToneMap::HejlBurgessDawson => codes::TONE_HEJL,
        ToneMap::AcesFitted => codes::TONE_ACES,
    }
}

/// `ENV_*` of an environment's mode (`ENV_NONE` without one).
pub fn environment_code(mode: Option<btf_core::environment::EnvironmentMode>) -> u32 {
    use btf_core::environment::EnvironmentMode;
    match mode {
        None => codes::ENV_NONE,
        Some(EnvironmentMode::Exact) => codes::ENV_EXACT,
        Some(EnvironmentMode::Progressive { .. }) => codes::ENV_PROGRESSIVE,
        Some(EnvironmentMode::Fitted) => codes::ENV_FITTED,
    }
}

/// `MODE_*` of an angular mode.
pub fn mode_code(mode: AngularMode) -> u32 {
    match mode {
        AngularMode::Nearest => codes::MODE_NEAREST,
        AngularMode::Interpolated => codes::MODE_INTERPOLATED,
    }
}

/// `HORIZON_*` of a horizon policy.
pub fn horizon_code(policy: HorizonPolicy) -> u32 {
    match policy {
        HorizonPolicy::Clamp => codes::HORIZON_CLAMP,
        HorizonPolicy::Fade => codes::HORIZON_FADE,
    }
}

/// `SPATIAL_*` of a spatial filter.
pub fn spatial_code(spatial: SpatialFilter) -> u32 {
    match spatial {
        SpatialFilter::Nearest => codes::SPATIAL_NEAREST,
        SpatialFilter::Bilinear => codes::SPATIAL_BILINEAR,
        SpatialFilter::Trilinear => codes::SPATIAL_TRILINEAR,
    }
}

/// The values of a program's pipeline-overridable constants: one pipeline per combination in
/// use, so that the shader compiles only the paths it takes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Specialisation {
    /// `OUTPUT`.
    pub output: u32,
    /// `TONE_MAP`.
    pub tone_map: u32,
    /// `ENVIRONMENT`.
    pub environment: u32,
    /// `LIGHT_MODE`, `VIEW_MODE`, `SPATIAL`, `LIGHT_HORIZON`, `VIEW_HORIZON` (BTF programs).
    pub sampling: Option<[u32; 5]>,
    /// `FACTOR_SPACE`, `CLUSTERED`, `QUANTISED` and `COLOR_BASIS` (factorised program), in
    /// [`Self::FACTORS`] order.
    pub factors: Option<[u32; 4]>,
    /// `PBR_TEXTURED` (PBR program): 1 for a textured, emissive or masked material, 0 for the
    /// constant GGX reference (whose pipeline then compiles no texture code).
    pub pbr_textured: Option<u32>,
}

impl Specialisation {
    /// Override names of every program (common.wgsl).
    pub const COMMON: [&'static str; 3] = ["OUTPUT", "TONE_MAP", "ENVIRONMENT"];
    /// Override names of the BTF programs (angular.wgsl), in `sampling` order.
    pub const SAMPLING: [&'static str; 5] = [
        "LIGHT_MODE",
        "VIEW_MODE",
        "SPATIAL",
        "LIGHT_HORIZON",
        "VIEW_HORIZON",
    ];
    /// Override names of the factorised program, in `factors` order.
    pub const FACTORS: [&'static str; 4] =
        ["FACTOR_SPACE", "CLUSTERED", "QUANTISED", "COLOR_BASIS"];
    /// Override name of the PBR program.
    pub const PBR: &'static str = "PBR_TEXTURED";

    /// As wgpu takes them.
    pub fn constants(&self) -> Vec<(&'static str, f64)> {
        let mut c = vec![
            (Self::COMMON[0], self.output as f64),
            (Self::COMMON[1], self.tone_map as f64),
            (Self::COMMON[2], self.environment as f64),
        ];
        if let Some(s) = self.sampling {
            c.extend(Self::SAMPLING.iter().zip(s).map(|(n, v)| (*n, v as f64)));
        }
        if let Some(f) = self.factors {
            c.extend(Self::FACTORS.iter().zip(f).map(|(n, v)| (*n, v as f64)));
        }
        if let Some(t) = self.pbr_textured {
            c.push((Self::PBR, t as f64));
        }
        c
    }
}

/// `Frame` (group 0, binding 0).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Frame {
    /// Clip from world.
    pub view_proj: [[f32; 4]; 4],
    /// World from clip (the background's rays).
    pub inverse_view_proj: [[f32; 4]; 4],
    /// Camera position (w = 1).
    pub camera_position: [f32; 4],
    /// Origin of the "simple view vector"; w = 1 when it is on.
    pub simple_view_origin: [f32; 4],
    /// The environment: rotation in turns, intensity (0 without one), the solid angle of a
    /// base texel at the equator (sr), and the background's mip level.
    pub environment: [f32; 4],
    /// Exposure multiplier.
    pub exposure: f32,
    /// Lights in use.
    pub light_count: u32,
    /// Progressive mode: frames accumulated before this one (0 after a reset).
    pub progressive_frame: u32,
    /// Progressive mode: quadrature directions per pixel per frame.
    pub progressive_per_frame: u32,
}

/// `EnvironmentTerms` (group 0, binding `ENVIRONMENT_TERMS`): btf-core's
/// `SplitSum::irradiance_sh` and `EnvironmentFit`, in map coordinates, without intensity.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct EnvironmentTerms {
    /// SH bands 0 to 2, convolved with the cosine lobe; RGB in xyz.
    pub irradiance_sh: [[f32; 4]; 9],
    /// `Quadratic::coefficients` of the radiance without the sun; RGB in xyz.
    pub radiance_quadratic: [[f32; 4]; 10],
    /// Towards the sun (unit, xyz).
    pub sun_direction: [f32; 4],
    /// The sun as a directional light's radiance (RGB in xyz; zero without a sun).
    pub sun_radiance: [f32; 4],
}

/// `Light`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Light {
    /// Directional: travel direction; point and spot: position.
    pub position_or_direction: [f32; 4],
    /// Spot axis (travel direction).
    pub spot_direction: [f32; 4],
    /// Linear RGB times intensity.
    pub radiance: [f32; 4],
    /// `LIGHT_*`.
    pub kind: u32,
    /// Spot: cosine of the inner (full intensity) half-angle.
    pub cos_inner: f32,
    /// Spot: cosine of the outer (dark) half-angle.
    pub cos_outer: f32,
    /// Padding.
    pub _pad: u32,
}

/// `Lights` (group 0, binding 1).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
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

/// Textures of a PBR material, by index: bit `k` of [`PbrMaterial::textured`], rows `2k` and
/// `2k + 1` of [`PbrMaterial::uv_transforms`], binding `PBR_TEXTURES + k` and its sampler's
/// `PBR_SAMPLERS + k` (pbr.wgsl's `TEX_*`).
pub const PBR_TEXTURE_NAMES: [&str; 5] = [
    "base_color",
    "metallic_roughness",
    "normal",
    "occlusion",
    "emissive",
];

/// `PbrMaterial` (group 2, binding 0 of the PBR program): glTF's factors, which textures there
/// are and their uv transforms (btf-core `pbr_texture`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct PbrMaterial {
    /// Linear RGBA base colour factor.
    pub base_color: [f32; 4],
    /// Linear RGB emissive factor (w unused).
    pub emissive: [f32; 4],
    /// 0 dielectric .. 1 metal.
    pub metallic: f32,
    /// Perceptual roughness (alpha = roughness², at least 0.002).
    pub roughness: f32,
    /// The normal texture's x and y scale.
    pub normal_scale: f32,
    /// The occlusion texture's strength.
    pub occlusion_strength: f32,
    /// Fragments with less alpha are not drawn (alpha mode `MASK`); negative when opaque.
    pub alpha_cutoff: f32,
    /// Bit `k`: texture `k` of [`PBR_TEXTURE_NAMES`] is there (else its factor alone).
    pub textured: u32,
    /// Padding.
    pub _pad0: f32,
    /// Padding.
    pub _pad1: f32,
    /// Texture `k`'s `KHR_texture_transform` rows `(a, b, c, stretch)` and `(d, e, f, 0)`
    /// (btf-core `UvTransform::rows` and `stretch`).
    pub uv_transforms: [[f32; 4]; 10],
}

/// `Fallback` (group 2, binding 0 of the fallback program).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Fallback {
    /// The loud colour.
    pub color: [f32; 4],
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
