//! A factorised BTF material on the GPU: every light resident at once, as its spatial maps (RGB,
//! packed four terms to three `rgba16float` layers), the angular coefficients of every (light,
//! view) pair (half floats, eight to an `rgba32uint` texel of a 2D texture) and the lookup maps the
//! image path uses. No storage buffers: the same bindings work where fragment shaders cannot read
//! them (WebGL2). The packing only moves the factors' half floats, so the CPU twin
//! (`FactorisedBtf::sample_weighted`) reads the same values. Uploaded once, whole; its bytes are
//! reported against the budget.

use crate::btf_gpu::ResidencyReport;
use crate::error::RenderError;
use crate::gpu_data::{COEFFICIENT_WIDTH, FactorParams, codes};
use crate::maps::GpuMaps;
use crate::scene::FactoredMaterial;
use btf_core::SpatialFilter;
use btf_core::angular_map::{LookupMaps, MapSpec};
use btf_core::factor::FactorSpace;
use half::f16;
use std::sync::Arc;
use wgpu::util::DeviceExt;

/// One factorised material's GPU objects.
pub struct GpuFactored {
    material: Arc<FactoredMaterial>,
    maps: GpuMaps,
    params_buffer: wgpu::Buffer,
    coefficients: wgpu::TextureView,
    spatial_maps: wgpu::TextureView,
    /// Bytes on the GPU (maps as RGBA halves, coefficients as halves, lookup maps).
    pub gpu_bytes: u64,
    bind_groups: [Option<wgpu::BindGroup>; 2],
}

/// `SPACE_*` of a factor space.
pub fn space_code(space: FactorSpace) -> u32 {
    match space {
        FactorSpace::Srgb => codes::SPACE_SRGB,
        FactorSpace::Linear => codes::SPACE_LINEAR,
    }
}

impl GpuFactored {
    /// Uploads `material`; fails (with the reason) when it exceeds `budget_bytes` or the
    /// device's limits.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        material: Arc<FactoredMaterial>,
        budget_bytes: u64,
    ) -> Result<GpuFactored, RenderError> {
        let f = &material.btf;
        let info = f.info();
        let (w, h, rank) = (info.image_width, info.image_height, f.rank());
        let views = f.view_layout().len() as u32;
        let pairs = f.light_layout().len() as u64 * views as u64;
        let groups = rank.div_ceil(4);
        let texels_per_pair = groups.div_ceil(2) as u64;
        let coefficient_rows = (pairs * texels_per_pair).div_ceil(COEFFICIENT_WIDTH as u64);
        let layers = 3 * groups;
        let limits = device.limits();
        let max = limits.max_texture_dimension_2d as u64;
        if layers > limits.max_texture_array_layers || w as u64 > max || h as u64 > max {
            return Err(RenderError::TooLarge {
                what: format!("{layers} layers of {w}x{h} spatial maps (rank {rank})"),
                limit: format!(
                    "this device's limits of {} layers and {max} texels a side",
                    limits.max_texture_array_layers
                ),
            });
        }
        if coefficient_rows > max {
            return Err(RenderError::TooLarge {
                what: format!("{pairs} direction pairs x {rank} coefficients"),
                limit: format!("this device's texture size limit of {max} rows"),
            });
        }
        let maps = GpuMaps::new(
            device,
            queue,
            f.light_layout(),
            f.view_layout(),
            MapSpec::default(),
        );
        let maps_bytes = w as u64 * h as u64 * layers as u64 * 8;
        let coefficient_bytes = coefficient_rows * COEFFICIENT_WIDTH as u64 * 16;
        let gpu_bytes = maps_bytes + coefficient_bytes + maps.gpu_bytes();
        if gpu_bytes > budget_bytes {
            return Err(RenderError::OverBudget {
                needed: gpu_bytes,
                budget: budget_bytes,
            });
        }
        // Pair p's terms in groups of four, zero-padded: eight halves to a texel, texel
        // p * texels_per_pair + group / 2.
        let k = rank as usize;
        let per_pair = texels_per_pair as usize * 8;
        let mut halves =
            vec![f16::ZERO; (coefficient_rows * COEFFICIENT_WIDTH as u64 * 8) as usize];
        for (pair, c) in f.angular().chunks_exact(k).enumerate() {
            halves[pair * per_pair..pair * per_pair + k].copy_from_slice(c);
        }
        let bytes = |h: &[f16]| -> Vec<u8> { h.iter().flat_map(|v| v.to_le_bytes()).collect() };
        let texture = |label: String, width, height, layers, format, data: &[u8]| {
            device.create_texture_with_data(
                queue,
                &wgpu::TextureDescriptor {
                    label: Some(&label),
                    size: wgpu::Extent3d {
                        width,
                        height,
                        depth_or_array_layers: layers,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                    view_formats: &[],
                },
                wgpu::util::TextureDataOrder::LayerMajor,
                data,
            )
        };
        let coefficients = texture(
            format!("factored coefficients: {}", material.name),
            COEFFICIENT_WIDTH,
            coefficient_rows as u32,
            1,
            wgpu::TextureFormat::Rgba32Uint,
            &bytes(&halves),
        )
        .create_view(&Default::default());
        // Term 4g + j's RGB are channels 3j..3j + 2 of layers 3g..3g + 2 (texel-interleaved).
        let texels = (w * h) as usize;
        let mut packed = vec![f16::ZERO; texels * 4 * layers as usize];
        for (term, map) in f.spatial().chunks_exact(texels * 3).enumerate() {
            let (group, j) = (term / 4, term % 4);
            for (t, rgb) in map.chunks_exact(3).enumerate() {
                for (c, value) in rgb.iter().enumerate() {
                    let channel = 3 * j + c;
                    let layer = 3 * group + channel / 4;
                    packed[(layer * texels + t) * 4 + channel % 4] = *value;
                }
            }
        }
        let spatial_maps = texture(
            format!("factored maps: {}", material.name),
            w,
            h,
            layers,
            wgpu::TextureFormat::Rgba16Float,
            &bytes(&packed),
        )
        .create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let params = FactorParams {
            uv_scale: material.uv_scale,
            groups,
            map_resolution: maps.maps.light.nearest.resolution(),
            views,
            image_width: w,
            image_height: h,
            _pad0: 0,
            _pad1: 0,
        };
        let params_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("factored params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        Ok(GpuFactored {
            material,
            maps,
            params_buffer,
            coefficients,
            spatial_maps,
            gpu_bytes,
            bind_groups: [None, None],
        })
    }

    /// The lookup maps the shader reads.
    pub fn maps(&self) -> &Arc<LookupMaps> {
        &self.maps.maps
    }

    /// Rebakes the lookup maps when the tap threshold changes.
    pub fn set_tap_threshold(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, tau: f32) {
        let f = &self.material.btf;
        let (light, view) = (f.light_layout(), f.view_layout());
        if self.maps.set_tap_threshold(device, queue, light, view, tau) {
            self.bind_groups = [None, None];
        }
    }

    /// `SPACE_*` of the material's factors.
    pub fn space_code(&self) -> u32 {
        space_code(self.material.btf.space())
    }

    /// Every light resident; `full_bytes_storage` is the raw 8-bit size it stands for.
    pub fn report(&self) -> ResidencyReport {
        let f = &self.material.btf;
        let lights = f.light_layout().len() as u32;
        ResidencyReport {
            resident_lights: (0..lights).collect(),
            resident_bytes: self.gpu_bytes,
            full_bytes: self.gpu_bytes,
            full_bytes_storage: f.raw_8bit_bytes() as u64,
            capacity: lights as usize,
            ..Default::default()
        }
    }

    /// The bind group for `spatial` (trilinear falls back to bilinear: the maps have no mips).
    pub(crate) fn bind_group(
        &mut self,
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        sampler: &wgpu::Sampler,
        spatial: SpatialFilter,
    ) -> wgpu::BindGroup {
        let index = usize::from(spatial != SpatialFilter::Nearest);
        if let Some(group) = &self.bind_groups[index] {
            return group.clone();
        }
        use crate::gpu_data::bindings as b;
        let group = crate::pipelines::bind_group(
            device,
            "factored material",
            layout,
            &[
                (b::FACTOR_PARAMS, self.params_buffer.as_entire_binding()),
                (
                    b::FACTOR_LOOKUP_MAPS,
                    wgpu::BindingResource::TextureView(&self.maps.view),
                ),
                (
                    b::FACTOR_COEFFICIENTS,
                    wgpu::BindingResource::TextureView(&self.coefficients),
                ),
                (
                    b::FACTOR_SPATIAL_MAPS,
                    wgpu::BindingResource::TextureView(&self.spatial_maps),
                ),
                (b::FACTOR_SAMPLER, wgpu::BindingResource::Sampler(sampler)),
            ],
        );
        self.bind_groups[index] = Some(group.clone());
        group
    }
}
