//! A factorised BTF material on the GPU: every light resident at once, as `rank` spatial maps
//! (one `rgba16float` texture-array layer each) and the angular coefficients of every (light,
//! view) pair in a storage buffer, with the layout tables `btf_factored.wgsl` shares with the
//! image path. Uploaded once, whole; its bytes are reported against the budget.

use crate::btf_gpu::{horizon_code, mode_code, pack_layout, spatial_code};
use crate::gpu_data::{FactorParams, LayoutInfo};
use crate::scene::{FactoredMaterial, RenderOptions};
use btf_core::factor::FactorSpace;
use half::f16;
use std::sync::Arc;
use wgpu::util::DeviceExt;

/// One factorised material's GPU objects.
pub struct GpuFactored {
    material: Arc<FactoredMaterial>,
    layout_info: (LayoutInfo, LayoutInfo),
    pub(crate) params_buffer: wgpu::Buffer,
    pub(crate) tables: wgpu::Buffer,
    pub(crate) coefficients: wgpu::Buffer,
    pub(crate) maps: wgpu::TextureView,
    /// Bytes on the GPU (maps as RGBA halves, coefficients as f32, tables).
    pub gpu_bytes: u64,
    pub(crate) bind_group: Option<(crate::scene::Spatial, wgpu::BindGroup)>,
}

impl GpuFactored {
    /// Uploads `material`; fails (with the reason) when it exceeds `budget_bytes` or the
    /// device's limits.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        material: Arc<FactoredMaterial>,
        budget_bytes: u64,
    ) -> Result<GpuFactored, String> {
        let f = &material.btf;
        let info = f.info();
        let (w, h, rank) = (info.image_width, info.image_height, f.rank());
        let maps_bytes = w as u64 * h as u64 * rank as u64 * 8;
        let coefficient_bytes = f.angular().len() as u64 * 4;
        let limits = device.limits();
        if rank > limits.max_texture_array_layers
            || w > limits.max_texture_dimension_2d
            || h > limits.max_texture_dimension_2d
        {
            return Err(format!(
                "{w}x{h} maps x {rank} exceed this device's texture limits"
            ));
        }
        if coefficient_bytes > limits.max_storage_buffer_binding_size {
            return Err(format!(
                "{coefficient_bytes} bytes of coefficients exceed this device's storage buffer limit"
            ));
        }
        let mut words = Vec::new();
        let light_info = pack_layout(f.light_layout(), &mut words);
        let view_info = pack_layout(f.view_layout(), &mut words);
        let gpu_bytes = maps_bytes + coefficient_bytes + words.len() as u64 * 16;
        if gpu_bytes > budget_bytes {
            return Err(format!(
                "needs {gpu_bytes} bytes on the GPU, over the budget of {budget_bytes}"
            ));
        }
        let tables = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("factored layout tables"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let angular: Vec<f32> = f.angular().iter().map(|c| c.to_f32()).collect();
        let coefficients = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("factored coefficients"),
            contents: bytemuck::cast_slice(&angular),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some(&format!("factored maps: {}", material.name)),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: rank,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba16Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let rgba: Vec<u8> = f
            .spatial()
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], f16::ZERO])
            .flat_map(|v| v.to_le_bytes())
            .collect();
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            &rgba,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(w * 8),
                rows_per_image: Some(h),
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: rank,
            },
        );
        let maps = texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let params_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("factored params"),
            size: std::mem::size_of::<FactorParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(GpuFactored {
            material,
            layout_info: (light_info, view_info),
            params_buffer,
            tables,
            coefficients,
            maps,
            gpu_bytes,
            bind_group: None,
        })
    }

    /// Every light resident; `full_bytes_storage` is the raw 8-bit size it stands for.
    pub fn report(&self) -> crate::btf_gpu::ResidencyReport {
        let f = &self.material.btf;
        let lights = f.light_layout().len() as u32;
        crate::btf_gpu::ResidencyReport {
            resident_lights: (0..lights).collect(),
            resident_bytes: self.gpu_bytes,
            full_bytes: self.gpu_bytes,
            full_bytes_storage: f.raw_8bit_bytes() as u64,
            capacity: lights as usize,
            ..Default::default()
        }
    }

    /// The shader parameters for `options` (trilinear filtering falls back to bilinear: the
    /// maps have no mips).
    pub fn params(&self, options: &RenderOptions) -> FactorParams {
        let f = &self.material.btf;
        FactorParams {
            light: self.layout_info.0,
            view: self.layout_info.1,
            rank: f.rank(),
            space: match f.space() {
                FactorSpace::Srgb => 0,
                FactorSpace::Linear => 1,
            },
            light_mode: mode_code(options.light_mode),
            view_mode: mode_code(options.view_mode),
            spatial: spatial_code(options.spatial),
            light_horizon: horizon_code(options.light_horizon),
            view_horizon: horizon_code(options.view_horizon),
            uv_scale: self.material.uv_scale,
        }
    }
}
