//! Each object's slot: its transform's uniform and its material's uniform (a PBR material's,
//! `renderer::pbr`, or the fallback's); the fallback, painting one loud colour (a material that
//! failed to load, a program that failed to compile).

use super::{Binding, Renderer};
use crate::gpu_data::{Fallback, Object, PbrMaterial, Specialisation, bindings};
use crate::shaders::Program;

/// Each object's slot, and group 2 of the fallback program (one uniform), which those slots
/// hold.
pub(super) struct ObjectSlots {
    /// Group 2 of the fallback program.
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

/// Per-object GPU state: its transform's uniform and its material's (PBR or fallback).
pub(super) struct ObjectSlot {
    pub(super) buffer: wgpu::Buffer,
    pub(super) bind_group: wgpu::BindGroup,
    pub(super) material: wgpu::Buffer,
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

    /// The fallback program painting `colour`, in object `index`'s slot.
    pub(super) fn fallback_binding(
        &mut self,
        index: usize,
        color: [f32; 4],
        common: Specialisation,
    ) -> Binding {
        self.object_slot(index);
        let slot = &self.objects.slots[index];
        let uniform = Fallback { color };
        self.ctx
            .queue
            .write_buffer(&slot.material, 0, bytemuck::bytes_of(&uniform));
        Binding {
            program: Program::Fallback,
            specialisation: common,
            bind_group: slot.material_group.clone(),
        }
    }
}
