//! Materials that are one uniform: the GGX PBR reference and the fallback painting one loud
//! colour (a material that failed to load, a program that failed to compile); with each
//! object's slot, its transform and that uniform.

use super::{Binding, Renderer};
use crate::gpu_data::{Fallback, Object, PbrMaterial, Specialisation, bindings, environment_code};
use crate::shaders::Program;
use btf_core::environment::EnvironmentMode;
use glam::Vec3;

/// Each object's slot, and group 2 of the PBR and fallback programs (one uniform), which those
/// slots hold.
pub(super) struct ObjectSlots {
    /// Group 2 of the PBR and fallback programs.
    pub(super) material_layout: wgpu::BindGroupLayout,
    /// By object index.
    pub(super) slots: Vec<ObjectSlot>,
}

impl ObjectSlots {
    pub(super) fn new(device: &wgpu::Device) -> ObjectSlots {
        let material_layout = crate::pipelines::layout(
            device,
            "uniform material",
            &[crate::pipelines::uniform(
                bindings::UNIFORM_MATERIAL,
                wgpu::ShaderStages::FRAGMENT,
            )],
        );
        ObjectSlots {
            material_layout,
            slots: Vec::new(),
        }
    }
}

/// Per-object GPU state: its transform uniform and the uniform of a PBR or fallback material.
pub(super) struct ObjectSlot {
    pub(super) buffer: wgpu::Buffer,
    pub(super) bind_group: wgpu::BindGroup,
    material: wgpu::Buffer,
    material_group: wgpu::BindGroup,
}

impl Renderer {
    pub(super) fn object_slot(&mut self, index: usize) -> &ObjectSlot {
        while self.objects.slots.len() <= index {
            let device = &self.ctx.device;
            let buffer = |label, size: usize| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: size as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            };
            let group = |layout, binding, buffer: &wgpu::Buffer| {
                crate::pipelines::bind_group(
                    device,
                    "object",
                    layout,
                    &[(binding, buffer.as_entire_binding())],
                )
            };
            let object = buffer("object", std::mem::size_of::<Object>());
            let size = std::mem::size_of::<PbrMaterial>().max(std::mem::size_of::<Fallback>());
            let material = buffer("object material", size);
            let object_layout = &self.pipelines.layouts.object;
            self.objects.slots.push(ObjectSlot {
                bind_group: group(object_layout, bindings::OBJECT, &object),
                material_group: group(
                    &self.objects.material_layout,
                    bindings::UNIFORM_MATERIAL,
                    &material,
                ),
                buffer: object,
                material,
            });
        }
        &self.objects.slots[index]
    }

    /// A program whose material is one uniform (PBR, fallback), in object `index`'s buffer.
    pub(super) fn uniform_binding(
        &mut self,
        index: usize,
        program: Program,
        bytes: &[u8],
        common: Specialisation,
    ) -> Binding {
        self.object_slot(index);
        let slot = &self.objects.slots[index];
        self.ctx.queue.write_buffer(&slot.material, 0, bytes);
        Binding {
            program,
            specialisation: common,
            bind_group: slot.material_group.clone(),
        }
    }

    /// The fallback program painting `colour`.
    pub(super) fn fallback_binding(
        &mut self,
        index: usize,
        color: [f32; 4],
        common: Specialisation,
    ) -> Binding {
        let uniform = Fallback { color };
        self.uniform_binding(
            index,
            Program::Fallback,
            bytemuck::bytes_of(&uniform),
            common,
        )
    }

    /// The GGX reference with `base_color`, `metallic` and `roughness`, in object `index`'s slot.
    pub(super) fn pbr_binding(
        &mut self,
        index: usize,
        base_color: Vec3,
        metallic: f32,
        roughness: f32,
        environment: Option<EnvironmentMode>,
        common: Specialisation,
    ) -> Binding {
        let uniform = PbrMaterial {
            base_color: base_color.extend(1.0).to_array(),
            metallic,
            roughness,
            _pad0: 0.0,
            _pad1: 0.0,
        };
        let spec = Specialisation {
            environment: environment_code(environment),
            ..common
        };
        self.uniform_binding(index, Program::Pbr, bytemuck::bytes_of(&uniform), spec)
    }
}
