//! Reading textures back to the CPU (headless renders, the inspector's pixel): copy into a
//! buffer with rows padded to wgpu's alignment, map it, and strip the padding.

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
pub fn read_textures(
    ctx: &GpuContext,
    textures: &[&wgpu::Texture],
    width: u32,
    height: u32,
    texel_bytes: u32,
) -> Result<Vec<Vec<u8>>, RenderError> {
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
    let slice = buffer.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    rx.recv()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    let data = slice
        .get_mapped_range()
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    let tight = (width * texel_bytes) as usize;
    let out = (0..textures.len())
        .map(|i| {
            let base = stride as usize * i;
            (0..height as usize)
                .flat_map(|y| {
                    let start = base + y * row as usize;
                    data[start..start + tight].iter().copied()
                })
                .collect()
        })
        .collect();
    drop(data);
    buffer.unmap();
    Ok(out)
}
