//! Everything shared with WGSL matches naga's reflection of the shaders: every `#[repr(C)]`
//! struct's size and member offsets, every resource's (group, binding), every shader code and the
//! pipeline-overridable constants of each program.

use render::gpu_data::*;
use render::shaders::{Program, program_source, validate};
use std::mem::{offset_of, size_of};

fn module(program: Program) -> naga::Module {
    validate(program.file(), &program_source(program).unwrap()).unwrap()
}

fn reflect(program: Program, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = module(program);
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("{name} not in {}", program.file()));
    match &ty.inner {
        naga::TypeInner::Struct { members, span } => (
            *span,
            members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                .collect(),
        ),
        other => panic!("{name} is {other:?}"),
    }
}

macro_rules! check {
    ($program:expr, $ty:ident, [$($field:ident),+]) => {{
        let (span, members) = reflect($program, stringify!($ty));
        assert_eq!(span as usize, size_of::<$ty>(), "size of {}", stringify!($ty));
        let rust = [$((stringify!($field), offset_of!($ty, $field))),+];
        assert_eq!(members.len(), rust.len(), "member count of {}", stringify!($ty));
        for ((wgsl_name, wgsl_offset), (rust_name, rust_offset)) in members.iter().zip(rust) {
            assert_eq!(wgsl_name, rust_name, "member order of {}", stringify!($ty));
            assert_eq!(*wgsl_offset as usize, rust_offset, "offset of {}.{}", stringify!($ty), rust_name);
        }
    }};
}

#[test]
fn shared_structs_match_the_shaders() {
    check!(
        Program::Btf,
        Frame,
        [
            view_proj,
            inverse_view_proj,
            camera_position,
            simple_view_origin,
            environment,
            exposure,
            light_count,
            progressive_frame,
            progressive_per_frame
        ]
    );
    check!(
        Program::Btf,
        Light,
        [
            position_or_direction,
            spot_direction,
            radiance,
            kind,
            cos_inner,
            cos_outer,
            _pad
        ]
    );
    check!(Program::Btf, Lights, [items]);
    check!(
        Program::Pbr,
        EnvironmentTerms,
        [
            irradiance_sh,
            radiance_quadratic,
            sun_direction,
            sun_radiance
        ]
    );
    check!(Program::Btf, Object, [model, normal_matrix]);
    check!(
        Program::Btf,
        BtfParams,
        [
            inv_atlas_size,
            uv_scale,
            max_lod,
            map_resolution,
            atlas_columns,
            inv_atlas_columns,
            image_width,
            image_height,
            cell_width,
            cell_height,
            gutter
        ]
    );
    check!(Program::Btf, SlotTable, [entries]);
    check!(
        Program::Factorised,
        FactorParams,
        [
            uv_scale,
            groups,
            map_resolution,
            views,
            image_width,
            image_height,
            clusters,
            pairs,
            channel_groups,
            quantised,
            map_ranges,
            cluster_words
        ]
    );
    check!(
        Program::Pbr,
        PbrMaterial,
        [
            base_color,
            emissive,
            metallic,
            roughness,
            normal_scale,
            occlusion_strength,
            alpha_cutoff,
            textured,
            _pad0,
            _pad1,
            uv_transforms
        ]
    );
    check!(Program::Fallback, Fallback, [color]);
    // The vertex layout matches VertexIn's locations.
    let (_, members) = reflect(Program::Btf, "VertexIn");
    assert_eq!(members.len(), Vertex::ATTRIBUTES.len());
    assert_eq!(size_of::<Vertex>(), 48);
}

/// A resource's name and `(group, binding)`.
type Slot<'a> = (&'a str, (u32, u32));
/// Named codes.
type Codes<'a> = &'a [(&'a str, u32)];

/// `(group, binding)` of a global variable.
fn binding_of(module: &naga::Module, name: &str) -> Option<(u32, u32)> {
    module
        .global_variables
        .iter()
        .find(|(_, v)| v.name.as_deref() == Some(name))
        .and_then(|(_, v)| v.binding.as_ref().map(|b| (b.group, b.binding)))
}

#[test]
fn bindings_match_the_shaders() {
    use bindings as b;
    let common = [
        ("frame", (b::FRAME_GROUP, b::FRAME)),
        ("lights", (b::FRAME_GROUP, b::LIGHTS)),
        ("environment_map", (b::FRAME_GROUP, b::ENVIRONMENT_MAP)),
        (
            "environment_sampler",
            (b::FRAME_GROUP, b::ENVIRONMENT_SAMPLER),
        ),
        ("specular_map", (b::FRAME_GROUP, b::SPECULAR_MAP)),
        ("albedo_table", (b::FRAME_GROUP, b::ALBEDO_TABLE)),
        ("environment_terms", (b::FRAME_GROUP, b::ENVIRONMENT_TERMS)),
        ("object", (b::OBJECT_GROUP, b::OBJECT)),
    ];
    let material = b::MATERIAL_GROUP;
    let per_program: [(Program, Vec<Slot>); 6] = [
        (
            Program::Btf,
            vec![
                ("btf", (material, b::BTF_PARAMS)),
                ("slot_table", (material, b::BTF_SLOT_TABLE)),
                ("lookup_maps", (material, b::BTF_LOOKUP_MAPS)),
                ("slices", (material, b::BTF_SLICES)),
                ("slice_sampler", (material, b::BTF_SAMPLER)),
            ],
        ),
        (
            Program::Factorised,
            vec![
                ("factors", (material, b::FACTOR_PARAMS)),
                ("lookup_maps", (material, b::FACTOR_LOOKUP_MAPS)),
                ("coefficients", (material, b::FACTOR_COEFFICIENTS)),
                ("spatial_maps", (material, b::FACTOR_SPATIAL_MAPS)),
                ("map_sampler", (material, b::FACTOR_SAMPLER)),
                ("cluster_map", (material, b::FACTOR_CLUSTER_MAP)),
                ("quadrature", (material, b::FACTOR_QUADRATURE)),
            ],
        ),
        (
            Program::Pbr,
            std::iter::once(("material".to_string(), b::UNIFORM_MATERIAL))
                .chain(PBR_TEXTURE_NAMES.iter().enumerate().flat_map(|(k, name)| {
                    let k = k as u32;
                    [
                        (format!("{name}_texture"), b::PBR_TEXTURES + k),
                        (format!("{name}_sampler"), b::PBR_SAMPLERS + k),
                    ]
                }))
                .map(|(name, binding)| (&*name.leak(), (material, binding)))
                .collect(),
        ),
        (
            Program::Fallback,
            vec![("fallback", (material, b::UNIFORM_MATERIAL))],
        ),
        (Program::Background, vec![]),
        (
            Program::Resolve,
            vec![
                ("frame_sample", (b::RESOLVE_GROUP, b::RESOLVE_SAMPLE)),
                ("accumulated", (b::RESOLVE_GROUP, b::RESOLVE_ACCUMULATED)),
            ],
        ),
    ];
    for (program, own) in per_program {
        let m = module(program);
        let expected: Vec<_> = common.iter().chain(own.iter()).collect();
        for (name, slot) in &expected {
            assert_eq!(
                binding_of(&m, name),
                Some(*slot),
                "{name} in {}",
                program.file()
            );
        }
        let bound = m
            .global_variables
            .iter()
            .filter(|(_, v)| v.binding.is_some())
            .count();
        assert_eq!(bound, expected.len(), "resources of {}", program.file());
    }
}

/// The value of a WGSL `const` of scalar type, as f64.
fn const_value(module: &naga::Module, name: &str) -> Option<f64> {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))?;
    match module.global_expressions[c.init] {
        naga::Expression::Literal(l) => Some(match l {
            naga::Literal::U32(v) => v as f64,
            naga::Literal::I32(v) => v as f64,
            naga::Literal::F32(v) => v as f64,
            _ => return None,
        }),
        _ => None,
    }
}

#[test]
fn shader_codes_match_the_rust_constants() {
    use codes::*;
    let shared: &[(&str, u32)] = &[
        ("OUTPUT_DISPLAY", OUTPUT_DISPLAY),
        ("OUTPUT_LINEAR", OUTPUT_LINEAR),
        ("OUTPUT_UV_LOD", OUTPUT_UV_LOD),
        ("OUTPUT_LIGHT0", OUTPUT_LIGHT0),
        ("OUTPUT_VIEW", OUTPUT_VIEW),
        ("TONE_NONE", TONE_NONE),
        ("TONE_HEJL", TONE_HEJL),
        ("TONE_ACES", TONE_ACES),
        ("LIGHT_DIRECTIONAL", LIGHT_DIRECTIONAL),
        ("LIGHT_POINT", LIGHT_POINT),
        ("LIGHT_SPOT", LIGHT_SPOT),
        ("MAX_LIGHTS", MAX_LIGHTS as u32),
        ("ENV_NONE", ENV_NONE),
        ("ENV_EXACT", ENV_EXACT),
        ("ENV_PROGRESSIVE", ENV_PROGRESSIVE),
        ("ENV_FITTED", ENV_FITTED),
        ("SPECULAR_LEVELS", SPECULAR_LEVELS),
        ("LUT_SIZE", LUT_SIZE),
    ];
    let angular: &[(&str, u32)] = &[
        ("MODE_NEAREST", MODE_NEAREST),
        ("MODE_INTERPOLATED", MODE_INTERPOLATED),
        ("SPATIAL_NEAREST", SPATIAL_NEAREST),
        ("SPATIAL_BILINEAR", SPATIAL_BILINEAR),
        ("SPATIAL_TRILINEAR", SPATIAL_TRILINEAR),
        ("HORIZON_CLAMP", HORIZON_CLAMP),
        ("HORIZON_FADE", HORIZON_FADE),
        ("MAP_LAYER_LIGHT", MAP_LAYER_LIGHT),
        ("MAP_LAYER_VIEW", MAP_LAYER_VIEW),
        ("WEIGHT_ONE", WEIGHT_ONE),
    ];
    let slots: &[(&str, u32)] = &[
        ("SLOT_RESIDENT", SLOT_RESIDENT),
        ("SLOT_INDEX", SLOT_INDEX),
        ("SLOT_NONE", SLOT_NONE),
    ];
    let spaces: &[(&str, u32)] = &[
        ("SPACE_SRGB", SPACE_SRGB),
        ("SPACE_LINEAR", SPACE_LINEAR),
        ("SPACE_RGB_CHANNELS", SPACE_RGB_CHANNELS),
        ("SPACE_LOG_YUV", SPACE_LOG_YUV),
        ("QUANTISED_NONE", QUANTISED_NONE),
        ("QUANTISED_UNORM8", QUANTISED_UNORM8),
        ("QUANTISED_BC5", QUANTISED_BC5),
        ("BASIS_RGB", BASIS_RGB),
        ("BASIS_YCC", BASIS_YCC),
        ("QUANTISED_MAX_GROUPS", QUANTISED_MAX_GROUPS),
        ("QUANTISED_MAX_CLUSTERS", QUANTISED_MAX_CLUSTERS),
        ("MAX_PAIRS", MAX_PAIRS),
        ("COEFFICIENT_WIDTH", COEFFICIENT_WIDTH),
        ("MAX_ENV_GROUPS", MAX_ENV_GROUPS),
        ("TABLE_MOMENTS_ROW", TABLE_MOMENTS_ROW),
        ("MOMENTS", btf_core::environment::MOMENTS as u32),
        ("MOMENT_MAP_RESOLUTION", MOMENT_MAP_RESOLUTION),
    ];
    let textures: &[(&str, u32)] = &[
        ("TEX_BASE_COLOR", TEX_BASE_COLOR),
        ("TEX_METALLIC_ROUGHNESS", TEX_METALLIC_ROUGHNESS),
        ("TEX_NORMAL", TEX_NORMAL),
        ("TEX_OCCLUSION", TEX_OCCLUSION),
        ("TEX_EMISSIVE", TEX_EMISSIVE),
    ];
    // Each index names its texture in PBR_TEXTURE_NAMES.
    for (name, k) in textures {
        let texture = PBR_TEXTURE_NAMES[*k as usize].to_ascii_uppercase();
        assert_eq!(name.strip_prefix("TEX_"), Some(texture.as_str()));
    }
    let checks: [(Program, Vec<Codes>); 6] = [
        (Program::Btf, vec![shared, angular, slots]),
        (Program::Factorised, vec![shared, angular, spaces]),
        (Program::Pbr, vec![shared, textures]),
        (Program::Fallback, vec![shared]),
        (Program::Background, vec![shared]),
        (Program::Resolve, vec![shared]),
    ];
    // Constants of pure math, with no Rust twin.
    const MATH: [&str; 2] = ["PI", "TAU"];
    // Floating-point constants with a Rust twin.
    let floats = [
        ("DRR_EPS", btf_core::dfmf::DRR_EPS),
        ("CHROMA_WEIGHT", btf_core::factor::ColorBasis::CHROMA_WEIGHT),
    ];
    let factorised = module(Program::Factorised);
    for (name, value) in floats {
        assert_eq!(const_value(&factorised, name), Some(value as f64), "{name}");
    }
    for (program, tables) in checks {
        let m = module(program);
        let mut checked: Vec<&str> = MATH.to_vec();
        checked.extend(floats.map(|(name, _)| name));
        for (name, value) in tables.into_iter().flatten() {
            assert_eq!(
                const_value(&m, name),
                Some(*value as f64),
                "{name} in {}",
                program.file()
            );
            checked.push(name);
        }
        // Every scalar `const` the program declares is one of them: a new code cannot be
        // added to a shader without its Rust twin.
        for (_, c) in m.constants.iter() {
            let Some(name) = c.name.as_deref() else {
                continue;
            };
            if const_value(&m, name).is_some() {
                assert!(
                    checked.contains(&name),
                    "const {name} in {} has no Rust twin in this test",
                    program.file()
                );
            }
        }
    }
    // The angular map's slot table fits the uniform the shader declares.
    assert_eq!(size_of::<SlotTable>(), 16 << 10);
    assert_eq!(SLOT_TABLE_LIGHTS * 2, size_of::<SlotTable>());
}

#[test]
fn each_program_declares_the_overrides_the_renderer_sets() {
    let names = |program| {
        let mut v: Vec<String> = module(program)
            .overrides
            .iter()
            .filter_map(|(_, o)| o.name.clone())
            .collect();
        v.sort();
        v
    };
    let expected = |s: Specialisation| {
        let mut v: Vec<String> = s.constants().iter().map(|(n, _)| n.to_string()).collect();
        v.sort();
        v
    };
    let sampling = Specialisation {
        sampling: Some([0; 5]),
        ..Default::default()
    };
    assert_eq!(names(Program::Btf), expected(sampling));
    assert_eq!(
        names(Program::Factorised),
        expected(Specialisation {
            factors: Some([0; 4]),
            ..sampling
        })
    );
    assert_eq!(
        names(Program::Pbr),
        expected(Specialisation {
            pbr_textured: Some(0),
            ..Default::default()
        })
    );
    for program in [Program::Fallback, Program::Background, Program::Resolve] {
        assert_eq!(names(program), expected(Specialisation::default()));
    }
}
