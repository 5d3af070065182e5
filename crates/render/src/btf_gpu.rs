//! A BTF material on the GPU: its layout tables (packed for `btf_sample.wgsl`), a texture array
//! with one layer per view image of each resident light slice (so filtering never bleeds between
//! images; each layer has its own mip chain), the light -> slot map, and the streaming of slices
//! in and out under a memory budget without stalling frames (a loader thread reads slices; each
//! frame uploads at most a few).

use crate::gpu_data::{BtfParams, LayoutInfo};
use crate::scene::{BtfMaterial, RenderOptions, Spatial};
use btf_core::layout::{LOCATE_GRID_SIZE, Layout, LayoutSpec};
use btf_core::material::SliceData;
use btf_core::sampler::{AngularMode, HorizonPolicy};
use btf_core::{BtfError, Encoding, LightSlice};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};

/// Slices uploaded per frame at most while streaming (keeps frames smooth).
pub const UPLOADS_PER_FRAME: usize = 4;
/// Texture arrays bound per material (`slices0..slices7` in btf_sample.wgsl).
pub const MAX_ARRAYS: usize = 8;

fn f32_bits(v: [f32; 3], w: u32) -> [u32; 4] {
    [v[0].to_bits(), v[1].to_bits(), v[2].to_bits(), w]
}

/// Appends one layout's tables to `out` (vec4 words) and describes where they are.
pub fn pack_layout(layout: &Layout, out: &mut Vec<[u32; 4]>) -> LayoutInfo {
    let t = layout.triangulation();
    let mut info = LayoutInfo {
        count: layout.len() as u32,
        triangle_count: t.triangles.len() as u32,
        hull_count: t.hull_edges.len() as u32,
        max_polar_rad: layout.max_polar_rad(),
        ..Default::default()
    };
    if let LayoutSpec::Uniform(g) = layout.spec() {
        info.kind = 1;
        info.grid_azimuth_steps = g.azimuth_steps;
        info.grid_polar_steps = g.polar_steps;
        info.grid_polar_step_rad = g.max_polar_deg.to_radians() / g.polar_steps as f32;
    }
    info.directions_offset = out.len() as u32;
    for i in 0..layout.len() as u32 {
        out.push(f32_bits(
            layout.vector(i).to_array(),
            layout.canonical_index(i),
        ));
    }
    info.triangles_offset = out.len() as u32;
    for tri in &t.triangles {
        out.push([tri.vertices[0], tri.vertices[1], tri.vertices[2], 0]);
        for row in tri.dual {
            out.push(f32_bits(row.to_array(), 0));
        }
    }
    // Word lists, packed 4 to a vec4.
    let push_words = |words: &[u32], out: &mut Vec<[u32; 4]>| {
        let offset = out.len() as u32;
        for chunk in words.chunks(4) {
            let mut v = [0u32; 4];
            v[..chunk.len()].copy_from_slice(chunk);
            out.push(v);
        }
        offset
    };
    let cells = (LOCATE_GRID_SIZE * LOCATE_GRID_SIZE) as usize;
    let mut words: Vec<u32> = if t.cell_start.is_empty() {
        vec![0; cells + 1]
    } else {
        t.cell_start.clone()
    };
    words.extend_from_slice(&t.cell_triangles);
    info.cells_offset = push_words(&words, out);
    let seeds = if t.cell_seed.is_empty() {
        vec![0; cells]
    } else {
        t.cell_seed.clone()
    };
    info.seeds_offset = push_words(&seeds, out);
    let covers = if t.cell_cover.is_empty() {
        vec![u32::MAX; cells]
    } else {
        t.cell_cover.clone()
    };
    info.covers_offset = push_words(&covers, out);
    let mut neighbors = if t.neighbor_start.is_empty() {
        vec![0; layout.len() + 1]
    } else {
        t.neighbor_start.clone()
    };
    neighbors.extend_from_slice(&t.neighbors);
    info.neighbors_offset = push_words(&neighbors, out);
    info.hull_offset = out.len() as u32;
    for e in &t.hull_edges {
        out.push([e.vertices[0], e.vertices[1], 0, 0]);
        out.push(f32_bits(e.ends[0].to_array(), 0));
        out.push(f32_bits(e.ends[1].to_array(), 0));
    }
    info
}

/// `MODE_*` in angular.wgsl.
pub(crate) fn mode_code(mode: AngularMode) -> u32 {
    match mode {
        AngularMode::Nearest => 0,
        AngularMode::Interpolated => 1,
    }
}

/// `HORIZON_*` in angular.wgsl.
pub(crate) fn horizon_code(policy: HorizonPolicy) -> u32 {
    match policy {
        HorizonPolicy::Clamp => 0,
        HorizonPolicy::Fade => 1,
    }
}

/// `SPATIAL_*` in angular.wgsl.
pub(crate) fn spatial_code(spatial: Spatial) -> u32 {
    match spatial {
        Spatial::Nearest => 0,
        Spatial::Bilinear => 1,
        Spatial::Trilinear => 2,
    }
}

/// The texture format of an encoding (HDR data is stored as half floats; f32 materials saturate
/// at 65504 on upload, the CPU twin reads them the same way).
pub fn texture_format(encoding: Encoding) -> wgpu::TextureFormat {
    match encoding {
        Encoding::Srgb8 => wgpu::TextureFormat::Rgba8UnormSrgb,
        Encoding::LinearF16 | Encoding::LinearF32 => wgpu::TextureFormat::Rgba16Float,
    }
}

/// RGBA texels of every view of one level, as the texture stores them.
pub fn rgba_bytes(slice: &LightSlice) -> Vec<u8> {
    match slice.data() {
        SliceData::Srgb8(d) => d
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        SliceData::LinearF16(d) => d
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], half::f16::ONE])
            .flat_map(|h| h.to_le_bytes())
            .collect(),
        SliceData::LinearF32(d) => d
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 1.0])
            .flat_map(|v| half::f16::from_f32(v.clamp(-65504.0, 65504.0)).to_le_bytes())
            .collect(),
    }
}

/// What the residency of one material looks like now.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ResidencyReport {
    /// Light slices resident on the GPU, ascending.
    pub resident_lights: Vec<u32>,
    /// Slices the scene needs that are not resident yet (loading or waiting for a slot).
    pub pending: usize,
    /// Slices the scene needs beyond the budget (dropped by priority).
    pub over_budget: usize,
    /// Bytes of the resident slices on the GPU (RGBA, with mips).
    pub resident_bytes: u64,
    /// Bytes of the whole material if every slice were resident (RGBA, with mips).
    pub full_bytes: u64,
    /// Bytes of the whole material at its storage encoding (RGB, no mips).
    pub full_bytes_storage: u64,
    /// Slot capacity under the budget.
    pub capacity: usize,
    /// Slices that failed to load (the material is drawn in the fallback colour).
    pub failed: Vec<u32>,
}

/// One BTF material's GPU objects and residency state.
pub struct GpuBtf {
    pub(crate) material: Arc<BtfMaterial>,
    pub(crate) light_layout: Layout,
    views: u32,
    levels: u32,
    format: wgpu::TextureFormat,
    textures: Vec<wgpu::Texture>,
    /// One view per bound array; unused bindings get a 1-layer placeholder.
    pub(crate) views_bound: Vec<wgpu::TextureView>,
    slots_per_array: usize,
    pub(crate) tables: wgpu::Buffer,
    pub(crate) slots_buffer: wgpu::Buffer,
    pub(crate) params_buffer: wgpu::Buffer,
    layout_info: (LayoutInfo, LayoutInfo),
    slot_of_light: Vec<i32>,
    light_in_slot: Vec<Option<u32>>,
    last_used: Vec<u64>,
    capacity: usize,
    pending: Vec<u32>,
    failed: Vec<u32>,
    over_budget: usize,
    requests: Sender<u32>,
    results: Receiver<(u32, Result<LightSlice, BtfError>)>,
    slot_bytes: u64,
    slots_dirty: bool,
    pub(crate) bind_group: Option<(Spatial, wgpu::BindGroup)>,
}

impl GpuBtf {
    /// Creates the tables and a texture array sized by the budget.
    pub fn new(
        device: &wgpu::Device,
        material: Arc<BtfMaterial>,
        budget_bytes: u64,
    ) -> Result<GpuBtf, BtfError> {
        let info = material.info().clone();
        let btf = btf_core::Btf::new(info.clone())?;
        let (light_layout, view_layout) = (btf.light_layout().clone(), btf.view_layout().clone());
        let views = view_layout.len() as u32;
        let levels = btf_core::mip::level_count(info.image_width, info.image_height);
        let format = texture_format(info.encoding);
        let texel_bytes = format.block_copy_size(None).unwrap_or(4) as u64;
        let base = info.image_width as u64 * info.image_height as u64 * texel_bytes;
        // A full mip chain adds a third.
        let slot_bytes = views as u64 * (base + base / 3);
        let max_layers = device.limits().max_texture_array_layers.max(1);
        let slots_per_array = ((max_layers / views.max(1)) as usize).max(1);
        let capacity = ((budget_bytes / slot_bytes.max(1)) as usize)
            .min(slots_per_array * MAX_ARRAYS)
            .min(light_layout.len())
            .max(1);
        let array = |slots: usize, label: &str| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: info.image_width,
                    height: info.image_height,
                    depth_or_array_layers: (slots as u32 * views).max(1),
                },
                mip_level_count: levels,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            })
        };
        let label = format!("btf slices: {}", material.name);
        let textures: Vec<wgpu::Texture> = (0..capacity.div_ceil(slots_per_array))
            .map(|a| array(slots_per_array.min(capacity - a * slots_per_array), &label))
            .collect();
        let array_view = |t: &wgpu::Texture| {
            t.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            })
        };
        let placeholder = array(0, "unused btf array");
        let views_bound = (0..MAX_ARRAYS)
            .map(|a| array_view(textures.get(a).unwrap_or(&placeholder)))
            .collect();
        let mut words = Vec::new();
        let light_info = pack_layout(&light_layout, &mut words);
        let view_info = pack_layout(&view_layout, &mut words);
        use wgpu::util::DeviceExt;
        let tables = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("btf layout tables"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let slot_of_light = vec![-1i32; light_layout.len()];
        let slots_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("btf slot map"),
            contents: bytemuck::cast_slice(&slot_of_light),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        });
        let params_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("btf params"),
            size: std::mem::size_of::<BtfParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let (requests, loader_in) = channel::<u32>();
        let (loader_out, results) = channel();
        let source = material.source.clone();
        std::thread::Builder::new()
            .name(format!("btf loader: {}", material.name))
            .spawn(move || {
                for light in loader_in {
                    if loader_out.send((light, source.load_slice(light))).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| BtfError::Mismatch(format!("cannot start the slice loader: {e}")))?;
        Ok(GpuBtf {
            material,
            light_layout,
            views,
            levels,
            format,
            textures,
            views_bound,
            slots_per_array,
            tables,
            slots_buffer,
            params_buffer,
            layout_info: (light_info, view_info),
            slot_of_light,
            light_in_slot: vec![None; capacity],
            last_used: vec![0; capacity],
            capacity,
            pending: Vec::new(),
            failed: Vec::new(),
            over_budget: 0,
            requests,
            results,
            slot_bytes,
            slots_dirty: false,
            bind_group: None,
        })
    }

    /// The shader parameters for `options`.
    pub fn params(&self, options: &RenderOptions) -> BtfParams {
        BtfParams {
            light: self.layout_info.0,
            view: self.layout_info.1,
            views_per_slot: self.views,
            light_mode: mode_code(options.light_mode),
            view_mode: mode_code(options.view_mode),
            spatial: spatial_code(options.spatial),
            light_horizon: horizon_code(options.light_horizon),
            view_horizon: horizon_code(options.view_horizon),
            uv_scale: self.material.uv_scale,
            slots_per_array: self.slots_per_array as u32,
        }
    }

    /// Brings the resident set towards `needed` (light, priority), highest priority first:
    /// requests missing slices from the loader, uploads finished ones (at most
    /// [`UPLOADS_PER_FRAME`], or all of them and waiting for the loader when `blocking`), evicting
    /// the least recently used slices the scene no longer needs.
    pub fn update(
        &mut self,
        queue: &wgpu::Queue,
        needed: &[(u32, f32)],
        frame: u64,
        blocking: bool,
    ) -> Vec<String> {
        let mut log = Vec::new();
        let wanted: Vec<u32> = needed.iter().take(self.capacity).map(|(l, _)| *l).collect();
        self.over_budget = needed.len().saturating_sub(self.capacity);
        for &l in &wanted {
            let slot = self.slot_of_light[l as usize];
            if slot >= 0 {
                self.last_used[slot as usize] = frame;
            } else if !self.pending.contains(&l) && !self.failed.contains(&l) {
                self.pending.push(l);
                if self.requests.send(l).is_err() {
                    log.push(format!("{}: the slice loader stopped", self.material.name));
                }
            }
        }
        let mut uploaded = 0;
        while !self.pending.is_empty() && (blocking || uploaded < UPLOADS_PER_FRAME) {
            let next = if blocking {
                self.results.recv().ok()
            } else {
                self.results.try_recv().ok()
            };
            let Some((light, result)) = next else { break };
            self.pending.retain(|&p| p != light);
            match result {
                Ok(slice) => {
                    if let Some(slot) = self.free_slot(&wanted) {
                        self.upload(queue, slot, light, &slice);
                        self.last_used[slot] = frame;
                        uploaded += 1;
                    }
                }
                Err(e) => {
                    log.push(format!(
                        "{}: light slice {light} failed to load: {e}",
                        self.material.name
                    ));
                    self.failed.push(light);
                }
            }
        }
        if self.slots_dirty {
            queue.write_buffer(
                &self.slots_buffer,
                0,
                bytemuck::cast_slice(&self.slot_of_light),
            );
            self.slots_dirty = false;
        }
        log
    }

    /// An empty slot, or the least recently used one holding a slice not in `wanted`.
    fn free_slot(&mut self, wanted: &[u32]) -> Option<usize> {
        if let Some(s) = self.light_in_slot.iter().position(Option::is_none) {
            return Some(s);
        }
        let victim = (0..self.capacity)
            .filter(|&s| self.light_in_slot[s].is_some_and(|l| !wanted.contains(&l)))
            .min_by_key(|&s| self.last_used[s])?;
        if let Some(old) = self.light_in_slot[victim].take() {
            self.slot_of_light[old as usize] = -1;
        }
        Some(victim)
    }

    fn upload(&mut self, queue: &wgpu::Queue, slot: usize, light: u32, slice: &LightSlice) {
        let mips = btf_core::mip::build_mips(slice);
        let texel_bytes = self.format.block_copy_size(None).unwrap_or(4);
        let (array, local) = (slot / self.slots_per_array, slot % self.slots_per_array);
        for (level, data) in std::iter::once(slice)
            .chain(mips.iter())
            .enumerate()
            .take(self.levels as usize)
        {
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &self.textures[array],
                    mip_level: level as u32,
                    origin: wgpu::Origin3d {
                        x: 0,
                        y: 0,
                        z: local as u32 * self.views,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                &rgba_bytes(data),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(data.width() * texel_bytes),
                    rows_per_image: Some(data.height()),
                },
                wgpu::Extent3d {
                    width: data.width(),
                    height: data.height(),
                    depth_or_array_layers: self.views,
                },
            );
        }
        self.light_in_slot[slot] = Some(light);
        self.slot_of_light[light as usize] = slot as i32;
        self.slots_dirty = true;
    }

    /// Whether any slice the scene needs failed to load.
    pub fn has_failures(&self) -> bool {
        !self.failed.is_empty()
    }

    /// The residency report.
    pub fn report(&self) -> ResidencyReport {
        let mut resident: Vec<u32> = self.light_in_slot.iter().flatten().copied().collect();
        resident.sort_unstable();
        let info = self.material.info();
        let storage = info.image_width as u64
            * info.image_height as u64
            * 3
            * info.encoding.bytes_per_channel() as u64;
        ResidencyReport {
            resident_bytes: resident.len() as u64 * self.slot_bytes,
            full_bytes: self.light_layout.len() as u64 * self.slot_bytes,
            full_bytes_storage: storage * self.views as u64 * self.light_layout.len() as u64,
            resident_lights: resident,
            pending: self.pending.len(),
            over_budget: self.over_budget,
            capacity: self.capacity,
            failed: self.failed.clone(),
        }
    }
}
