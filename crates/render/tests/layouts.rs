//! Every `#[repr(C)]` struct shared with WGSL matches naga's reflection of the shader: size and
//! the offset of every member.

use render::gpu_data::*;
use render::shaders::{Program, program_source, validate};
use std::mem::{offset_of, size_of};

fn reflect(program: Program, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = validate(program.file(), &program_source(program).unwrap()).unwrap();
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
            camera_position,
            simple_view_origin,
            exposure,
            tone_map,
            output_mode,
            light_count
        ]
    );
    check!(
        Program::Btf,
        Light,
        [position_or_direction, spot_direction, radiance, params]
    );
    check!(Program::Btf, Lights, [items]);
    check!(Program::Btf, Object, [model, normal_matrix]);
    check!(
        Program::Btf,
        LayoutInfo,
        [
            count,
            kind,
            triangle_count,
            hull_count,
            directions_offset,
            triangles_offset,
            cells_offset,
            hull_offset,
            seeds_offset,
            covers_offset,
            neighbors_offset,
            grid_azimuth_steps,
            grid_polar_steps,
            grid_polar_step_rad,
            max_polar_rad,
            _pad
        ]
    );
    check!(
        Program::Btf,
        BtfParams,
        [
            light,
            view,
            views_per_slot,
            light_mode,
            view_mode,
            spatial,
            light_horizon,
            view_horizon,
            uv_scale,
            slots_per_array
        ]
    );
    check!(
        Program::Factored,
        FactorParams,
        [
            light,
            view,
            rank,
            space,
            light_mode,
            view_mode,
            spatial,
            light_horizon,
            view_horizon,
            uv_scale
        ]
    );
    check!(
        Program::Pbr,
        PbrMaterial,
        [base_color, metallic, roughness, _pad0, _pad1]
    );
    check!(Program::Fallback, Fallback, [colour]);
    // The vertex layout matches VertexIn's locations.
    let (_, members) = reflect(Program::Btf, "VertexIn");
    assert_eq!(members.len(), Vertex::ATTRIBUTES.len());
    assert_eq!(size_of::<Vertex>(), 48);
}
