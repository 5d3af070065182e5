//! The lookup maps on the GPU: btf-core's `LookupMaps` as one `rgba32uint` texture array whose
//! layers are, in order, the light axis's nearest and interpolated maps and the view axis's
//! (`MAP_LAYER_*` and `MODE_*` in the codes), kept with the spec they were baked with.

use btf_core::Layout;
use btf_core::angular_map::{LookupMaps, MapSpec};
use std::sync::Arc;

/// A material's lookup maps, on the CPU (for its twin and residency) and on the GPU.
pub struct GpuMaps {
    /// The maps.
    pub maps: Arc<LookupMaps>,
    /// Their texture array.
    pub view: wgpu::TextureView,
    spec: MapSpec,
}

impl GpuMaps {
    /// Bakes and uploads the maps of both layouts.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        light: &Layout,
        view: &Layout,
        spec: MapSpec,
    ) -> GpuMaps {
        let maps = Arc::new(LookupMaps::bake(light, view, spec));
        GpuMaps {
            view: upload(device, queue, &maps),
            maps,
            spec,
        }
    }

    /// Rebakes the maps when the tap threshold changes; returns whether it did (bind groups
    /// holding the old texture must then be made again).
    pub fn set_tap_threshold(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        light: &Layout,
        view: &Layout,
        tau: f32,
    ) -> bool {
        if self.spec.tap_threshold == tau {
            return false;
        }
        let spec = MapSpec {
            tap_threshold: tau,
            ..self.spec
        };
        *self = GpuMaps::new(device, queue, light, view, spec);
        true
    }

    /// Bytes on the GPU.
    pub fn gpu_bytes(&self) -> u64 {
        gpu_bytes(&self.maps)
    }
}

/// Bytes of a material's maps on the GPU.
pub fn gpu_bytes(maps: &LookupMaps) -> u64 {
    4 * maps.light.nearest.byte_len() as u64
}

/// Uploads `maps`; returns the array view the shaders bind.
pub fn upload(device: &wgpu::Device, queue: &wgpu::Queue, maps: &LookupMaps) -> wgpu::TextureView {
    let resolution = maps.light.nearest.resolution();
    let layers = [
        &maps.light.nearest,
        &maps.light.interpolated,
        &maps.view.nearest,
        &maps.view.interpolated,
    ];
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("lookup maps"),
        size: wgpu::Extent3d {
            width: resolution,
            height: resolution,
            depth_or_array_layers: layers.len() as u32,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba32Uint,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    for (layer, map) in layers.iter().enumerate() {
        debug_assert_eq!(map.resolution(), resolution);
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: 0,
                origin: wgpu::Origin3d {
                    x: 0,
                    y: 0,
                    z: layer as u32,
                },
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(map.texels()),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(resolution * 16),
                rows_per_image: Some(resolution),
            },
            wgpu::Extent3d {
                width: resolution,
                height: resolution,
                depth_or_array_layers: 1,
            },
        );
    }
    texture.create_view(&wgpu::TextureViewDescriptor {
        dimension: Some(wgpu::TextureViewDimension::D2Array),
        ..Default::default()
    })
}
