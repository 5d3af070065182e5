//! Reading textures back to the CPU (headless renders, the inspector's pixel): copy into a
//! buffer with rows padded to wgpu's alignment, map it, and strip the padding. Blocking
//! ([`read_textures`]), or started now and collected later ([`PendingRead`]), since a browser
//! maps buffers only between frames and cannot be waited for.

use crate::context::GpuContext;
use crate::error::RenderError;

/// A `width x height` colour target that can be read back.
pub fn readable_target(
    device: &wgpu::Device,
    label: &str,
    width: u32,
    height: u32,
    format: wgpu::TextureFormat,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    })
}

/// Copies each of `textures` (all `width x height`, `texel_bytes` per texel) into one buffer in
/// one submission and returns their texels, rows top-down without padding.
///
/// # Errors
///
/// [`RenderError::Readback`] when waiting for the GPU fails ([`GpuContext::wait`]), the buffer
/// cannot be mapped, or its mapping has not finished once the GPU is idle.
pub fn read_textures(
    ctx: &GpuContext,
    textures: &[&wgpu::Texture],
    width: u32,
    height: u32,
    texel_bytes: u32,
) -> Result<Vec<Vec<u8>>, RenderError> {
    let pending = PendingRead::start(ctx, textures, width, height, texel_bytes);
    ctx.wait()?;
    pending
        .try_finish()
        .unwrap_or_else(|| Err(RenderError::Readback("the mapping did not finish".into())))
}

/// A readback on its way: the copies are submitted and the buffer's mapping requested.
pub struct PendingRead {
    buffer: wgpu::Buffer,
    mapped: std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
    count: usize,
    width: u32,
    height: u32,
    texel_bytes: u32,
    row: u32,
}

impl PendingRead {
    /// Submits the copies of `textures` (all `width x height`, `texel_bytes` per texel) into one
    /// buffer and asks for it to be mapped.
    pub fn start(
        ctx: &GpuContext,
        textures: &[&wgpu::Texture],
        width: u32,
        height: u32,
        texel_bytes: u32,
    ) -> PendingRead {
        let row = (width * texel_bytes).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let stride = row as u64 * height as u64;
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: stride * textures.len() as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        for (i, texture) in textures.iter().enumerate() {
            encoder.copy_texture_to_buffer(
                texture.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: stride * i as u64,
                        bytes_per_row: Some(row),
                        rows_per_image: Some(height),
                    },
                },
                wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
            );
        }
        ctx.queue.submit([encoder.finish()]);
        let (tx, mapped) = std::sync::mpsc::channel();
        buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        PendingRead {
            buffer,
            mapped,
            count: textures.len(),
            width,
            height,
            texel_bytes,
            row,
        }
    }

    /// The textures' texels (rows top-down, no padding) once the buffer is mapped, `None` before
    /// (call again on a later frame; natively, after the device is polled).
    pub fn try_finish(&self) -> Option<Result<Vec<Vec<u8>>, RenderError>> {
        let mapped = match self.mapped.try_recv() {
            Ok(r) => r,
            Err(std::sync::mpsc::TryRecvError::Empty) => return None,
            Err(e) => return Some(Err(RenderError::Readback(e.to_string()))),
        };
        Some(
            mapped
                .map_err(|e| RenderError::Readback(e.to_string()))
                .and_then(|()| self.copy_out()),
        )
    }

    fn copy_out(&self) -> Result<Vec<Vec<u8>>, RenderError> {
        let slice = self.buffer.slice(..);
        let data = slice
            .get_mapped_range()
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let (row, height) = (self.row as usize, self.height as usize);
        let tight = (self.width * self.texel_bytes) as usize;
        let out = (0..self.count)
            .map(|i| {
                let base = row * height * i;
                (0..height)
                    .flat_map(|y| {
                        let start = base + y * row;
                        data[start..start + tight].iter().copied()
                    })
                    .collect()
            })
            .collect();
        drop(data);
        self.buffer.unmap();
        Ok(out)
    }
}
