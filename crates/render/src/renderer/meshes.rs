//! The meshes' vertex and index buffers, made once per mesh and dropped when no object has drawn
//! one for a while.

use super::Renderer;
use crate::mesh::Mesh;
use std::sync::Arc;

/// Frames a mesh's buffers are kept after the last object drew it.
const KEPT_FRAMES: u64 = 60;

/// A mesh's buffers on the GPU.
pub(super) struct GpuMesh {
    /// The mesh these buffers were made from: the cache is keyed by address, and an address can
    /// be reused once a mesh is dropped, so a hit must still point at the same mesh.
    mesh: std::sync::Weak<Mesh>,
    pub(super) vertices: wgpu::Buffer,
    pub(super) indices: wgpu::Buffer,
    pub(super) count: u32,
    used: u64,
}

impl Renderer {
    /// The key of `mesh`'s buffers, made if missing, marked used this frame.
    pub(super) fn gpu_mesh(&mut self, mesh: &Arc<Mesh>) -> usize {
        let key = Arc::as_ptr(mesh) as usize;
        let frame = self.frame_index;
        let device = &self.ctx.device;
        let stale = self.meshes.get(&key).is_some_and(|m| {
            !m.mesh
                .upgrade()
                .is_some_and(|live| Arc::ptr_eq(&live, mesh))
        });
        if stale {
            self.meshes.remove(&key);
        }
        let entry = self.meshes.entry(key).or_insert_with(|| {
            use wgpu::util::DeviceExt;
            GpuMesh {
                mesh: Arc::downgrade(mesh),
                vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(&mesh.name),
                    contents: bytemuck::cast_slice(&mesh.vertices),
                    usage: wgpu::BufferUsages::VERTEX,
                }),
                indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(&mesh.name),
                    contents: bytemuck::cast_slice(&mesh.indices),
                    usage: wgpu::BufferUsages::INDEX,
                }),
                count: mesh.indices.len() as u32,
                used: frame,
            }
        });
        entry.used = frame;
        key
    }

    /// Forgets meshes no object used for [`KEPT_FRAMES`] frames.
    pub(super) fn forget_unused_meshes(&mut self) {
        let frame_index = self.frame_index;
        self.meshes
            .retain(|_, m| frame_index.saturating_sub(m.used) < KEPT_FRAMES);
    }
}
