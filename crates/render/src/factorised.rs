//! A factorised BTF material on the GPU: every light resident at once, as its spatial maps
//! (`rgba16float` layers: shared RGB terms four to three layers, per-channel terms four to a
//! layer), the angular coefficients of every (light, view) pair (half floats, eight to an
//! `rgba32uint` texel of a 2D texture; one set per cluster of texels for local PCA, with each
//! texel's cluster in an `r8uint` map), the lookup maps the image path uses and the
//! environment table (the quadrature), all packed by btf-core (`gpu::FactorLayout`,
//! `gpu::environment_table_texels`). No storage buffers: the same bindings work where fragment
//! shaders cannot read them (WebGL2). The packing only moves the factors' half floats (and the
//! fitted mode's moments, made from them: `FittedMoments`), so the CPU twin
//! (`FactorisedBtf::sample_weighted`) reads the same values. Uploaded once, whole, and its
//! bytes reported against the budget; the fitted mode's blended moment map joins the
//! coefficients the first time a scene needs it.

use crate::btf_gpu::{GpuEncoding, ResidencyReport};
use crate::error::RenderError;
use crate::gpu_data::{COEFFICIENT_WIDTH, codes};
use crate::maps::GpuMaps;
use crate::notes::UnsummedFactors;
use crate::scene::FactorisedMaterial;
use btf_core::SpatialFilter;
use btf_core::angular_map::{LookupMaps, MapSpec};
use btf_core::environment::Quadrature;
use btf_core::factor::{ColorBasis, ColorModel, FactorSpace, FactorisedBtf, MapFormat, Terms};
use btf_core::gpu::{FactorLayout, MapTextureFormat};
use std::sync::Arc;
use wgpu::util::DeviceExt;

/// One factorised material's GPU objects.
pub struct GpuFactorised {
    material: Arc<FactorisedMaterial>,
    maps: GpuMaps,
    params_buffer: wgpu::Buffer,
    /// The coefficient texture's layout: the blended moment map in it once fitted mode with
    /// interpolated views has drawn the material ([`GpuFactorised::ensure_moment_map`]).
    layout: FactorLayout,
    coefficients: wgpu::TextureView,
    spatial_maps: wgpu::TextureView,
    cluster_map: wgpu::TextureView,
    quadrature: wgpu::TextureView,
    /// Bytes on the GPU (maps as RGBA halves, coefficients as halves, lookup maps).
    pub gpu_bytes: u64,
    /// Why the maps are not in their stored format, if they are not (a warning for the log).
    pub fallback: Option<String>,
    bind_groups: [Option<wgpu::BindGroup>; 2],
}

/// `SPACE_*` of a material's terms (how the shader decodes them).
pub fn space_code(terms: &Terms) -> u32 {
    match terms {
        Terms::Shared {
            space: FactorSpace::Srgb,
            ..
        } => codes::SPACE_SRGB,
        Terms::Shared {
            space: FactorSpace::Linear,
            ..
        } => codes::SPACE_LINEAR,
        Terms::PerChannel {
            color_model: ColorModel::Rgb,
            ..
        } => codes::SPACE_RGB_CHANNELS,
        Terms::PerChannel {
            color_model: ColorModel::LogYuv,
            ..
        } => codes::SPACE_LOG_YUV,
        Terms::Quantised(q) => match q.space() {
            FactorSpace::Srgb => codes::SPACE_SRGB,
            FactorSpace::Linear => codes::SPACE_LINEAR,
        },
    }
}

/// `FACTOR_SPACE`, `CLUSTERED`, `QUANTISED` and `COLOR_BASIS` of a material's terms, in
/// `Specialisation::FACTORS` order.
pub fn factor_codes(f: &FactorisedBtf) -> [u32; 4] {
    let (quantised, basis) = match f.terms() {
        Terms::Quantised(q) => (
            match q.map_format() {
                MapFormat::Unorm8 => codes::QUANTISED_UNORM8,
                MapFormat::Bc5 => codes::QUANTISED_BC5,
            },
            match q.basis() {
                ColorBasis::Rgb => codes::BASIS_RGB,
                ColorBasis::Ycc => codes::BASIS_YCC,
            },
        ),
        _ => (codes::QUANTISED_NONE, codes::BASIS_RGB),
    };
    let clustered = matches!(f.terms(), Terms::Shared { clusters, .. } if *clusters > 1);
    [
        space_code(f.terms()),
        u32::from(clustered),
        quantised,
        basis,
    ]
}

/// Why the GPU cannot light `f` by an environment, if it cannot: the shader's environment sum
/// takes one global basis of shared terms up to rank 4 `MAX_ENV_GROUPS`.
pub fn environment_unsupported(f: &FactorisedBtf) -> Option<UnsummedFactors> {
    let max_rank = 4 * codes::MAX_ENV_GROUPS;
    match f.terms() {
        Terms::PerChannel { .. } => Some(UnsummedFactors::PerChannel),
        Terms::Quantised(q) => Some(UnsummedFactors::Quantised {
            clusters: q.clusters(),
        }),
        Terms::Shared { clusters, .. } if *clusters > 1 => Some(UnsummedFactors::LocalPca {
            clusters: *clusters,
        }),
        Terms::Shared { rank, .. } if *rank > max_rank => Some(UnsummedFactors::RankOver {
            rank: *rank,
            max_rank,
        }),
        Terms::Shared { .. } => None,
    }
}

impl GpuFactorised {
    /// Uploads `material`; fails (with the reason) when it exceeds `budget_bytes` or the
    /// device's limits.
    ///
    /// # Errors
    ///
    /// [`RenderError::TooLarge`] when its spatial maps or coefficient rows exceed the device's
    /// texture limits; [`RenderError::OverBudget`] when its textures need more than
    /// `budget_bytes`; [`RenderError::Btf`] when BC5 maps, decoded for a device without BC
    /// compression, have the wrong size.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        material: Arc<FactorisedMaterial>,
        budget_bytes: u64,
    ) -> Result<GpuFactorised, RenderError> {
        let f = &material.btf;
        let info = f.info();
        let (w, h, rank) = (info.image_width, info.image_height, f.rank());
        let layout = FactorLayout::of(f);
        let (coefficient_rows, layers) = (layout.coefficient_rows, layout.map_layers);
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
                what: format!(
                    "{} direction pairs x {rank} coefficients x {} clusters",
                    f.light_layout().len() * f.view_layout().len(),
                    f.clusters()
                ),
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
        // The environment table: the quadrature and its moments, rgba32float.
        let cells = Quadrature::voronoi(f.light_layout());
        let (table_width, table) = btf_core::gpu::environment_table_texels(&cells);
        let table_bytes = table.len() as u64 * 16;
        let gpu_bytes = layout.gpu_bytes(f) + maps.gpu_bytes() + table_bytes;
        if gpu_bytes > budget_bytes {
            return Err(RenderError::OverBudget {
                needed: gpu_bytes,
                budget: budget_bytes,
            });
        }
        let texture = |label: String, width, height, layers, format, data: &[u8]| {
            upload(device, queue, &label, [width, height, layers], format, data)
        };
        let coefficients =
            coefficient_texture(device, queue, &material, &layout, maps.maps.view.as_ref());
        let (map_format, map_bytes, fallback) = spatial_maps(device, f, &layout)?;
        let spatial_maps = texture(
            format!("factorised maps: {}", material.name),
            w,
            h,
            layers,
            map_format,
            &map_bytes,
        )
        .create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let (cluster_width, cluster_height) = FactorLayout::cluster_map_size(f);
        let cluster_map = texture(
            format!("factorised clusters: {}", material.name),
            cluster_width,
            cluster_height,
            1,
            wgpu::TextureFormat::R8Uint,
            &FactorLayout::cluster_map_bytes(f),
        )
        .create_view(&Default::default());
        let quadrature = texture(
            format!("factorised environment table: {}", material.name),
            table_width,
            3,
            1,
            wgpu::TextureFormat::Rgba32Float,
            bytemuck::cast_slice(&table),
        )
        .create_view(&Default::default());
        let params = layout.params(f, maps.maps.light.nearest.resolution(), material.uv_scale);
        let params_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("factorised params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        Ok(GpuFactorised {
            material,
            maps,
            params_buffer,
            layout,
            coefficients,
            spatial_maps,
            cluster_map,
            quadrature,
            gpu_bytes,
            fallback,
            bind_groups: [None, None],
        })
    }

    /// Adds the blended moment map to the coefficients (fitted mode with interpolated views
    /// reads it), once: without an environment a material does not pay its bytes. It is
    /// blended over the view taps of the lookup maps of the time.
    pub fn ensure_moment_map(&mut self, device: &wgpu::Device, queue: &wgpu::Queue) {
        let with = self.layout.with_moment_map(&self.material.btf);
        if with == self.layout {
            return;
        }
        self.gpu_bytes +=
            (with.coefficient_rows - self.layout.coefficient_rows) * COEFFICIENT_WIDTH as u64 * 16;
        self.layout = with;
        self.upload_coefficients(device, queue);
    }

    /// Uploads the coefficient texture of the current layout and lookup maps.
    fn upload_coefficients(&mut self, device: &wgpu::Device, queue: &wgpu::Queue) {
        self.coefficients = coefficient_texture(
            device,
            queue,
            &self.material,
            &self.layout,
            &self.maps.maps.view,
        );
        self.bind_groups = [None, None];
    }

    /// The lookup maps the shader reads.
    pub fn maps(&self) -> &Arc<LookupMaps> {
        &self.maps.maps
    }

    /// Rebakes the lookup maps when the tap threshold changes, and the moment map blended over
    /// their view taps with them.
    pub fn set_tap_threshold(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, tau: f32) {
        let f = &self.material.btf;
        let (light, view) = (f.light_layout(), f.view_layout());
        if self.maps.set_tap_threshold(device, queue, light, view, tau) {
            self.bind_groups = [None, None];
            if self.layout.moment_map_pairs > 0 {
                self.upload_coefficients(device, queue);
            }
        }
    }

    /// Why the GPU cannot light this material by an environment, if it cannot
    /// ([`environment_unsupported`]).
    pub fn environment_unsupported(&self) -> Option<UnsummedFactors> {
        environment_unsupported(&self.material.btf)
    }

    /// Every light resident; `full_bytes_storage` is the raw 8-bit size it stands for.
    pub fn report(&self) -> ResidencyReport {
        let f = &self.material.btf;
        let lights = f.light_layout().len() as u32;
        ResidencyReport {
            gpu_encoding: match (f.terms(), f.clusters()) {
                (Terms::Quantised(_), _) => GpuEncoding::Quantised(f.terms().to_string()),
                (_, 1) => GpuEncoding::Factorised { rank: f.rank() },
                (_, clusters) => GpuEncoding::LocalPca {
                    clusters,
                    rank: f.rank(),
                },
            },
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
            "factorised material",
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
                (
                    b::FACTOR_CLUSTER_MAP,
                    wgpu::BindingResource::TextureView(&self.cluster_map),
                ),
                (
                    b::FACTOR_QUADRATURE,
                    wgpu::BindingResource::TextureView(&self.quadrature),
                ),
            ],
        );
        self.bind_groups[index] = Some(group.clone());
        group
    }
}

/// The spatial map texture of `f`: its format, its bytes, and why they are not as stored if
/// they are not (BC5 maps on a device without BC compression are decoded to `rg8unorm`, a
/// rounding of at most half a step of each map's 8-bit range).
fn spatial_maps(
    device: &wgpu::Device,
    f: &FactorisedBtf,
    layout: &FactorLayout,
) -> Result<(wgpu::TextureFormat, Vec<u8>, Option<String>), RenderError> {
    let bytes = layout.spatial_map_bytes(f);
    Ok(match FactorLayout::map_format(f) {
        MapTextureFormat::Rgba16Float => (wgpu::TextureFormat::Rgba16Float, bytes, None),
        MapTextureFormat::Rgba8Unorm => (wgpu::TextureFormat::Rgba8Unorm, bytes, None),
        MapTextureFormat::Bc5RgUnorm
            if device
                .features()
                .contains(wgpu::Features::TEXTURE_COMPRESSION_BC) =>
        {
            (wgpu::TextureFormat::Bc5RgUnorm, bytes, None)
        }
        MapTextureFormat::Bc5RgUnorm => {
            let (w, h) = (f.info().image_width, f.info().image_height);
            let layer = MapFormat::Bc5.layer_bytes(w, h);
            let mut decoded = Vec::with_capacity(bytes.len() / layer * (w * h * 2) as usize);
            for blocks in bytes.chunks_exact(layer) {
                let texels = btf_core::bc::decode_bc5(w, h, blocks)?;
                decoded.extend(
                    texels
                        .iter()
                        .flat_map(|rg| rg.map(|x| (x * 255.0).round() as u8)),
                );
            }
            (
                wgpu::TextureFormat::Rg8Unorm,
                decoded,
                Some(
                    "maps stored as rg8unorm, not BC5: this device has no BC texture compression"
                        .into(),
                ),
            )
        }
    })
}

/// The coefficient texture of `material` laid out as `layout` (with the fitted mode's moments,
/// blended over the view taps of `view_maps`' interpolated map).
fn coefficient_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    material: &FactorisedMaterial,
    layout: &FactorLayout,
    view_maps: &btf_core::angular_map::AxisMaps,
) -> wgpu::TextureView {
    let f = &material.btf;
    let cells = Quadrature::voronoi(f.light_layout());
    let moments = f.fitted_moments(&cells, view_maps.get(btf_core::AngularMode::Interpolated));
    upload(
        device,
        queue,
        &format!("factorised coefficients: {}", material.name),
        [COEFFICIENT_WIDTH, layout.coefficient_rows as u32, 1],
        wgpu::TextureFormat::Rgba32Uint,
        &layout.coefficient_bytes(f, moments.as_ref()),
    )
    .create_view(&Default::default())
}

/// A sampled 2D (array) texture of `[width, height, layers]` holding `data`, layer after layer
/// (with a layer more, unwritten, where GL would take it for a cube map array).
fn upload(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    label: &str,
    [width, height, layers]: [u32; 3],
    format: wgpu::TextureFormat,
    data: &[u8],
) -> wgpu::Texture {
    let size = |layers| wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: layers,
    };
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: size(crate::context::array_layers(width, height, layers)),
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    // Block-compressed formats are copied in rows of blocks.
    let (block_width, block_height) = format.block_dimensions();
    // Every format a factorised material uploads is a colour format, which has a block size.
    let bytes_per_row = width.div_ceil(block_width) * format.block_copy_size(None).unwrap_or(4);
    queue.write_texture(
        texture.as_image_copy(),
        data,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(bytes_per_row),
            rows_per_image: Some(height.div_ceil(block_height)),
        },
        size(layers),
    );
    texture
}
