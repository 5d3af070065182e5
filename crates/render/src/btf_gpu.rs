//! A BTF material stored as images, on the GPU: its lookup maps (baked by btf-core), one texture
//! array with one layer per resident light slice (the slice's view images as the cells of an
//! atlas with gutters, btf-core's `SliceAtlas`, each level of the mip chain packed the same way),
//! the slot table that tells the shader where each light slice is (or which resident slice stands
//! in for it), and the streaming of slices in and out under a memory budget without stalling
//! frames (a loader thread reads slices and packs them as the texture stores them, RGBA or
//! block-compressed; in a browser, which has no threads, the render thread does it, one slice
//! per frame; each frame uploads at most a few).

use crate::error::RenderError;
use crate::gpu_data::{BtfParams, SLOT_TABLE_LIGHTS, SlotTable};
use crate::maps::GpuMaps;
use crate::notes::Note;
use crate::scene::BtfMaterial;
use btf_core::SpatialFilter;
use btf_core::angular_map::{LookupMaps, MapSpec};
use btf_core::atlas::SliceAtlas;
use btf_core::bc::BlockFormat;
use btf_core::{Encoding, Layout, LightSlice, SliceSource};
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};

/// Slices uploaded per frame at most while streaming (keeps frames smooth).
pub const UPLOADS_PER_FRAME: usize = 4;

/// Frames a view must want a coarser resident resolution before it is taken.
pub const COARSER_AFTER_FRAMES: u32 = 30;

/// The texture format of an encoding (HDR data is stored as half floats; f32 materials saturate
/// at 65504 on upload, the CPU twin reads them the same way).
pub fn texture_format(encoding: Encoding) -> wgpu::TextureFormat {
    match encoding {
        Encoding::Srgb8 => wgpu::TextureFormat::Rgba8UnormSrgb,
        Encoding::LinearF16 | Encoding::LinearF32 => wgpu::TextureFormat::Rgba16Float,
    }
}

/// The texture format of a block format (the sRGB variants for the 8-bit ones, as for RGBA8).
pub fn block_texture_format(format: BlockFormat) -> wgpu::TextureFormat {
    match format {
        BlockFormat::Bc1 => wgpu::TextureFormat::Bc1RgbaUnormSrgb,
        BlockFormat::Bc7 => wgpu::TextureFormat::Bc7RgbaUnormSrgb,
        BlockFormat::Bc6h => wgpu::TextureFormat::Bc6hRgbUfloat,
    }
}

/// How one light slice is laid out and stored in its texture layer.
#[derive(Clone, Copy, Debug, PartialEq)]
struct LayerFormat {
    /// The layer's atlas: the whole material's from `base` down.
    atlas: SliceAtlas,
    /// The mip level of the slices that is the layer's level 0 (finer ones are not resident).
    base: u32,
    /// Block-compressed in this format, or RGBA.
    block: Option<BlockFormat>,
    texture: wgpu::TextureFormat,
}

impl LayerFormat {
    /// The layer format of `material` on `device`: its block format where the device, the
    /// encoding and the image sides allow it, else RGBA and the reason.
    fn choose(
        device: &wgpu::Device,
        material: &BtfMaterial,
        views: u32,
    ) -> (LayerFormat, Option<String>) {
        let info = material.info();
        let (w, h) = (info.image_width, info.image_height);
        let rgba = LayerFormat {
            atlas: SliceAtlas::new(views, w, h),
            base: 0,
            block: None,
            texture: texture_format(info.encoding),
        };
        let Some(format) = material.block_format else {
            return (rgba, None);
        };
        let refusal = if !device
            .features()
            .contains(wgpu::Features::TEXTURE_COMPRESSION_BC)
        {
            "this device has no BC texture compression".to_string()
        } else if !format.holds(info.encoding) {
            format!("{format} does not hold {} slices", info.encoding)
        } else if let Some(atlas) = SliceAtlas::block_aligned(views, w, h) {
            let block = LayerFormat {
                atlas,
                base: 0,
                block: Some(format),
                texture: block_texture_format(format),
            };
            return (block, None);
        } else {
            format!("its {w}x{h} images are not whole 4x4 blocks")
        };
        (
            rgba,
            Some(format!("slices stored as RGBA, not {format}: {refusal}")),
        )
    }

    /// This format (of the whole material) from mip level `base` down, or from the nearest finer
    /// level a block format can start at (its level 0 must be whole blocks).
    fn starting_at(&self, base: u32) -> LayerFormat {
        let mut base = base.min(self.atlas.levels - 1);
        if self.block.is_some() {
            let whole = |b: u32| {
                let a = self.atlas.starting_at(b);
                a.width().is_multiple_of(4) && a.height().is_multiple_of(4)
            };
            while base > 0 && !whole(base) {
                base -= 1;
            }
        }
        LayerFormat {
            atlas: self.atlas.starting_at(base),
            base,
            ..*self
        }
    }

    /// The texels of level `level` as uploaded (whole blocks for block formats).
    fn level_size(&self, level: u32) -> (u32, u32) {
        match self.block {
            Some(_) => btf_core::bc::layer_level_size(&self.atlas, level),
            None => (self.atlas.width() >> level, self.atlas.height() >> level),
        }
    }

    /// Bytes of one row of texels (of blocks, for block formats) of level `level`, and rows.
    fn level_rows(&self, level: u32) -> (u32, u32) {
        let (w, h) = self.level_size(level);
        match self.block {
            Some(f) => ((w / 4) * f.block_bytes() as u32, h / 4),
            None => (w * self.texture.block_copy_size(None).unwrap_or(4), h),
        }
    }

    /// Bytes of one layer, every level.
    fn layer_bytes(&self) -> u64 {
        match self.block {
            Some(f) => btf_core::bc::layer_bytes(&self.atlas, f),
            None => {
                let texel_bytes = self.texture.block_copy_size(None).unwrap_or(4);
                self.atlas.rgba_layer_bytes(texel_bytes as u64)
            }
        }
    }

    /// `slice` packed as the layer stores it, level by level (from its mip `base`).
    fn pack(&self, slice: &LightSlice) -> Result<Layer, SliceFailure> {
        let base;
        let slice = match self.base {
            0 => slice,
            b => {
                base = btf_core::mip::build_mips(slice).swap_remove(b as usize - 1);
                &base
            }
        };
        match self.block {
            Some(f) => Ok(btf_core::bc::encode_layer(
                &self.atlas,
                slice,
                f,
                f.upload_effort(),
            )?),
            None => {
                let mips = btf_core::mip::build_mips(slice);
                Ok(std::iter::once(slice)
                    .chain(mips.iter())
                    .take(self.atlas.levels as usize)
                    .enumerate()
                    .map(|(level, data)| self.atlas.rgba_level(data, level as u32))
                    .collect())
            }
        }
    }

    /// The block format, or the RGBA texel type.
    fn encoding(&self) -> GpuEncoding {
        match self.block {
            Some(f) => GpuEncoding::Block(f),
            None if self.texture == wgpu::TextureFormat::Rgba8UnormSrgb => GpuEncoding::Rgba8,
            None => GpuEncoding::Rgba16Float,
        }
    }
}

/// One light slice's texture layer, level by level, as uploaded.
type Layer = Vec<Vec<u8>>;

/// A finished load: the light, the base level it was packed from, and its layer, or why it
/// failed.
struct Loaded {
    light: u32,
    base: u32,
    layer: Result<Layer, SliceFailure>,
}

/// Why a light slice did not load.
#[derive(Debug, thiserror::Error)]
enum SliceFailure {
    /// The source's error (a missing or damaged file).
    #[error(transparent)]
    Source(#[from] btf_core::BtfError),
    /// The source panicked (with its message).
    #[error("the slice source panicked: {0}")]
    Panicked(String),
}

/// Reads requested light slices: on a thread of its own where the platform has threads, else (a
/// browser) on the render thread, one slice per frame, so that frames keep coming.
enum Loader {
    Thread {
        requests: Sender<(u32, LayerFormat)>,
        results: Receiver<Loaded>,
    },
    Inline {
        source: Arc<dyn SliceSource + Send + Sync>,
        whole: LayerFormat,
        queue: VecDeque<(u32, LayerFormat)>,
    },
}

impl Loader {
    fn new(material: &BtfMaterial, whole: LayerFormat) -> Result<Loader, RenderError> {
        let (requests, loader_in) = channel::<(u32, LayerFormat)>();
        let (loader_out, results) = channel();
        let source = material.source.clone();
        let spawned = std::thread::Builder::new()
            .name(format!("btf loader: {}", material.name))
            .spawn(move || {
                for (light, format) in loader_in {
                    let layer = load(&*source, light, &whole, &format);
                    let loaded = Loaded {
                        light,
                        base: format.base,
                        layer,
                    };
                    if loader_out.send(loaded).is_err() {
                        break;
                    }
                }
            });
        match spawned {
            Ok(_) => Ok(Loader::Thread { requests, results }),
            Err(e) if e.kind() == std::io::ErrorKind::Unsupported => Ok(Loader::Inline {
                source: material.source.clone(),
                whole,
                queue: VecDeque::new(),
            }),
            Err(e) => Err(RenderError::Loader(e)),
        }
    }

    /// Asks for `light` packed as `format`; false if the loader thread has stopped.
    fn request(&mut self, light: u32, format: LayerFormat) -> bool {
        match self {
            Loader::Thread { requests, .. } => requests.send((light, format)).is_ok(),
            Loader::Inline { queue, .. } => {
                queue.push_back((light, format));
                true
            }
        }
    }

    /// Slices taken per frame when not blocking.
    fn per_frame(&self) -> usize {
        match self {
            Loader::Thread { .. } => UPLOADS_PER_FRAME,
            Loader::Inline { .. } => 1,
        }
    }

    /// The next finished slice: waiting for one if `blocking`, else only one that is ready (the
    /// inline loader reads it now).
    fn next(&mut self, blocking: bool) -> Option<Loaded> {
        match self {
            Loader::Thread { results, .. } if blocking => results.recv().ok(),
            Loader::Thread { results, .. } => results.try_recv().ok(),
            Loader::Inline {
                source,
                whole,
                queue,
            } => {
                let (light, format) = queue.pop_front()?;
                Some(Loaded {
                    light,
                    base: format.base,
                    layer: load(&**source, light, whole, &format),
                })
            }
        }
    }
}

/// Reads one slice and packs it as `format`, a layer of `whole` from a base level (or reads the
/// layer where the source stores it in that block format). A source that panics fails that
/// slice, not the loader: the others still stream, and the failure reaches the log like any bad
/// file.
fn load(
    source: &(dyn SliceSource + Send + Sync),
    light: u32,
    whole: &LayerFormat,
    format: &LayerFormat,
) -> Result<Layer, SliceFailure> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        // A block-compressed package holds the whole layer as it is uploaded; a layer from a
        // coarser base is its levels from there (the layout scales with the level).
        let stored = format
            .block
            .and_then(|f| source.encoded_layer(light, &whole.atlas, f));
        match stored {
            Some(layer) => {
                let mut layer = layer?;
                Ok(layer.split_off(format.base as usize))
            }
            None => format.pack(&source.load_slice(light)?),
        }
    }))
    .unwrap_or_else(|panic| {
        let message = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        Err(SliceFailure::Panicked(message))
    })
}

/// How the GPU stores a material. `Display` is what the stats call it: `rgba8`, `rgba16f`, a block
/// format (`bc1`, `bc7`, `bc6h`), or the factorised form.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum GpuEncoding {
    /// Light slices as 8-bit sRGB texels.
    #[default]
    Rgba8,
    /// Light slices as half floats.
    Rgba16Float,
    /// Light slices block-compressed.
    Block(BlockFormat),
    /// One global basis of factors: every light resident.
    Factorised {
        /// Terms.
        rank: u32,
    },
    /// Clustered factors (local PCA): every light resident.
    LocalPca {
        /// Clusters.
        clusters: u32,
        /// Terms per cluster.
        rank: u32,
    },
    /// Quantised clustered factors, as their terms describe themselves.
    Quantised(String),
}

impl GpuEncoding {
    /// Whether the material is on the GPU as factors (every light resident; no slices, no mips).
    pub fn is_factorised(&self) -> bool {
        matches!(
            self,
            GpuEncoding::Factorised { .. }
                | GpuEncoding::LocalPca { .. }
                | GpuEncoding::Quantised(_)
        )
    }
}

impl std::fmt::Display for GpuEncoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GpuEncoding::Rgba8 => f.write_str("rgba8"),
            GpuEncoding::Rgba16Float => f.write_str("rgba16f"),
            GpuEncoding::Block(b) => write!(f, "{b}"),
            GpuEncoding::Factorised { rank } => write!(f, "factorised, rank {rank}"),
            GpuEncoding::LocalPca { clusters, rank } => {
                write!(f, "local PCA, {clusters} clusters of rank {rank}")
            }
            GpuEncoding::Quantised(terms) => f.write_str(terms),
        }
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
    /// How the GPU stores the material.
    pub gpu_encoding: GpuEncoding,
    /// The slices' mip level resident as the layers' level 0 (0: full resolution; coarser when
    /// the view needs no finer level).
    pub base_level: u32,
    /// The images' size at that level.
    pub resident_image_size: (u32, u32),
    /// Bytes of the resident slices on the GPU (atlases with gutters and mips, as stored).
    pub resident_bytes: u64,
    /// Bytes of the whole material if every slice were resident at full resolution (as stored,
    /// gutters and mips).
    pub full_bytes: u64,
    /// Bytes of the whole material at its storage encoding (RGB, no mips).
    pub full_bytes_storage: u64,
    /// Slot capacity under the budget.
    pub capacity: usize,
    /// This material's share of the scene's budget, bytes (`RenderOptions::slice_budget_bytes`
    /// shared between the scene's image BTFs, `btf_core::residency::share_budget`).
    pub budget_bytes: u64,
    /// Slices that failed to load (the material is drawn in the fallback colour).
    pub failed: Vec<u32>,
    /// Under an environment: whether the material takes its light, and why not (an image BTF
    /// would need every light slice resident); `None` without an environment.
    pub environment: Option<crate::notes::EnvironmentLight>,
}

/// One BTF material's GPU objects and residency state.
pub struct GpuBtf {
    pub(crate) material: Arc<BtfMaterial>,
    pub(crate) light_layout: Arc<Layout>,
    view_layout: Arc<Layout>,
    maps: GpuMaps,
    views: u32,
    /// The layers of the whole material (every level).
    whole: LayerFormat,
    /// The layers as resident now: `whole` from the base level the view needs.
    format: LayerFormat,
    budget_bytes: u64,
    /// Frames running that the view has wanted a coarser base level.
    coarser_frames: u32,
    /// Why the material's block format was not used, if it was not.
    fallback: Option<String>,
    slices: wgpu::Texture,
    /// Level 0 only (nearest and bilinear: llvmpipe samples a single-level view much faster).
    base_view: wgpu::TextureView,
    /// Every level (trilinear).
    mip_view: wgpu::TextureView,
    slot_buffer: wgpu::Buffer,
    params_buffer: wgpu::Buffer,
    params: BtfParams,
    light_in_slot: Vec<Option<u32>>,
    slot_of_light: Vec<Option<usize>>,
    last_used: Vec<u64>,
    capacity: usize,
    pending: Vec<u32>,
    failed: Vec<u32>,
    over_budget: usize,
    loader: Loader,
    slots_dirty: bool,
    bind_groups: [Option<wgpu::BindGroup>; 3],
}

impl GpuBtf {
    /// Bakes the lookup maps and creates the texture array (as many layers as the budget and the
    /// device allow), the slot table and the loader thread. Fails, saying why, when the material
    /// cannot fit this device at all.
    ///
    /// # Errors
    ///
    /// [`RenderError::Btf`] when the material's light or view layout or image size is invalid;
    /// [`RenderError::TooLarge`] when it has more light directions than the slot table holds or
    /// a light slice's atlas exceeds the device's texture size limit; [`RenderError::Loader`]
    /// when the loader thread cannot be started.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        material: Arc<BtfMaterial>,
        budget_bytes: u64,
    ) -> Result<GpuBtf, RenderError> {
        let info = material.info().clone();
        let btf = btf_core::Btf::new(info.clone())?;
        let (light_layout, view_layout) = (btf.light_layout().clone(), btf.view_layout().clone());
        if light_layout.len() > SLOT_TABLE_LIGHTS {
            return Err(RenderError::TooLarge {
                what: format!("{} light directions", light_layout.len()),
                limit: format!("the slot table's {SLOT_TABLE_LIGHTS}"),
            });
        }
        let views = view_layout.len() as u32;
        let (format, fallback) = LayerFormat::choose(device, &material, views);
        let atlas = format.atlas;
        let limits = device.limits();
        if atlas.width().max(atlas.height()) > limits.max_texture_dimension_2d {
            return Err(RenderError::TooLarge {
                what: format!(
                    "a light slice's atlas of {views} views of {}x{} ({}x{} texels)",
                    info.image_width,
                    info.image_height,
                    atlas.width(),
                    atlas.height()
                ),
                limit: format!(
                    "this device's texture size limit of {}",
                    limits.max_texture_dimension_2d
                ),
            });
        }
        let (slices, base_view, mip_view, capacity) = allocate(
            device,
            &material.name,
            &format,
            budget_bytes,
            light_layout.len(),
        );
        let maps = GpuMaps::new(
            device,
            queue,
            &light_layout,
            &view_layout,
            MapSpec::default(),
        );
        use wgpu::util::DeviceExt;
        let slot_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("btf slot table"),
            contents: bytemuck::bytes_of(&SlotTable::empty(light_layout.len())),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let params = BtfParams::new(
            &atlas,
            maps.maps.light.nearest.resolution(),
            material.uv_scale,
        );
        let params_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("btf params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let loader = Loader::new(&material, format)?;
        Ok(GpuBtf {
            material,
            slot_of_light: vec![None; light_layout.len()],
            light_layout,
            view_layout,
            maps,
            views,
            whole: format,
            format,
            budget_bytes,
            coarser_frames: 0,
            fallback,
            slices,
            base_view,
            mip_view,
            slot_buffer,
            params_buffer,
            params,
            light_in_slot: vec![None; capacity],
            last_used: vec![0; capacity],
            capacity,
            pending: Vec::new(),
            failed: Vec::new(),
            over_budget: 0,
            loader,
            slots_dirty: false,
            bind_groups: [None, None, None],
        })
    }

    /// The lookup maps the shader reads (the CPU twin uses the same ones).
    pub fn maps(&self) -> &Arc<LookupMaps> {
        &self.maps.maps
    }

    /// Rebakes the lookup maps when the tap threshold changes.
    pub fn set_tap_threshold(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, tau: f32) {
        let (light, view) = (&self.light_layout, &self.view_layout);
        if self.maps.set_tap_threshold(device, queue, light, view, tau) {
            self.bind_groups = [None, None, None];
        }
    }

    /// How each light slice sits in its texture layer (from the resident base level).
    pub fn atlas(&self) -> SliceAtlas {
        self.format.atlas
    }

    /// The mip level of the slices that the layers hold as their level 0 (0: full resolution).
    pub fn base_level(&self) -> u32 {
        self.format.base
    }

    /// The levels of the whole material (the coarsest base level is `levels - 1`).
    pub fn levels(&self) -> u32 {
        self.whole.atlas.levels
    }

    /// Makes mip level `base` of the slices the layers' level 0 (or the nearest finer level a
    /// block format can start at): the layers are made again at that size, as many as the
    /// budget allows, and every slice streams in again. A finer level is taken at once (the
    /// view needs it); a coarser one only once the view has wanted it for
    /// [`COARSER_AFTER_FRAMES`] frames running, or when `blocking`, so that a moving camera
    /// does not reload the slices back and forth. True when the base changed.
    pub fn set_base_level(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        base: u32,
        blocking: bool,
    ) -> bool {
        let format = self.whole.starting_at(base);
        if format == self.format {
            self.coarser_frames = 0;
            return false;
        }
        if format.base > self.format.base && !blocking {
            self.coarser_frames += 1;
            if self.coarser_frames < COARSER_AFTER_FRAMES {
                return false;
            }
        }
        self.coarser_frames = 0;
        self.reallocate(device, queue, format);
        true
    }

    /// Bytes of one layer as the scene will hold it with mip level `base` as level 0: the larger
    /// of that and the layers held now (a coarser base is taken only after a while), so that a
    /// share worked out in these holds either.
    pub fn layer_bytes_for(&self, base: u32) -> u64 {
        self.whole
            .starting_at(base)
            .layer_bytes()
            .max(self.format.layer_bytes())
    }

    /// Bytes of the layers held now.
    pub fn held_bytes(&self) -> u64 {
        self.format.layer_bytes() * self.capacity as u64
    }

    /// This material's share of the scene's budget ([`btf_core::residency::share_budget`]). The
    /// layers are made again (every slice streams in again) only when the share holds fewer
    /// layers than now while the scene's materials hold more than the budget together
    /// (`over_budget`: it must give some back), or more while the scene needs more than are held
    /// (`needed` slices); otherwise the layers stay as they are. True when they were made again.
    pub fn set_budget(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        budget_bytes: u64,
        needed: usize,
        over_budget: bool,
    ) -> bool {
        self.budget_bytes = budget_bytes;
        let capacity = capacity_for(device, &self.format, budget_bytes, self.light_layout.len());
        let shrink = capacity < self.capacity && over_budget;
        let grow = capacity > self.capacity && needed > self.capacity;
        if shrink || grow {
            self.reallocate(device, queue, self.format);
            return true;
        }
        false
    }

    /// Makes the layers again for `format`, as many as the budget holds; every slice streams in
    /// again.
    fn reallocate(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, format: LayerFormat) {
        let lights = self.light_layout.len();
        let (slices, base_view, mip_view, capacity) = allocate(
            device,
            &self.material.name,
            &format,
            self.budget_bytes,
            lights,
        );
        (self.slices, self.base_view, self.mip_view) = (slices, base_view, mip_view);
        self.format = format;
        self.capacity = capacity;
        self.params = BtfParams::new(
            &format.atlas,
            self.maps.maps.light.nearest.resolution(),
            self.material.uv_scale,
        );
        queue.write_buffer(&self.params_buffer, 0, bytemuck::bytes_of(&self.params));
        self.light_in_slot = vec![None; capacity];
        self.last_used = vec![0; capacity];
        self.slot_of_light = vec![None; lights];
        // Layers in flight at the old size are dropped as they arrive.
        self.pending.clear();
        self.slots_dirty = true;
        self.bind_groups = [None, None, None];
    }

    /// The block format the layers are stored in (`None`: RGBA).
    pub fn block_format(&self) -> Option<BlockFormat> {
        self.format.block
    }

    /// Why the material's block format is not used on this device, if it is not.
    pub fn fallback(&self) -> Option<&str> {
        self.fallback.as_deref()
    }

    /// The shader parameters.
    pub fn params(&self) -> BtfParams {
        self.params
    }

    /// Brings the resident set towards `needed` (light, priority), highest priority first:
    /// requests missing slices from the loader, uploads finished ones (at most
    /// `UPLOADS_PER_FRAME`, or all of them and waiting for the loader when `blocking`), evicting
    /// the least recently used slices the scene no longer needs.
    pub fn update(
        &mut self,
        queue: &wgpu::Queue,
        needed: &[(u32, f32)],
        frame: u64,
        blocking: bool,
    ) -> Vec<Note> {
        let mut log = Vec::new();
        let wanted: Vec<u32> = needed.iter().take(self.capacity).map(|(l, _)| *l).collect();
        self.over_budget = needed.len().saturating_sub(self.capacity);
        for &l in &wanted {
            if let Some(slot) = self.slot_of_light[l as usize] {
                self.last_used[slot] = frame;
            } else if !self.pending.contains(&l) && !self.failed.contains(&l) {
                self.pending.push(l);
                if !self.loader.request(l, self.format) {
                    log.push(Note::LoaderStopped {
                        material: self.material.name.clone(),
                    });
                }
            }
        }
        let mut uploaded = 0;
        let per_frame = self.loader.per_frame();
        while !self.pending.is_empty() && (blocking || uploaded < per_frame) {
            let Some(Loaded {
                light,
                base,
                layer: result,
            }) = self.loader.next(blocking)
            else {
                break;
            };
            if base != self.format.base {
                continue; // packed for layers of another size
            }
            self.pending.retain(|&p| p != light);
            match result {
                Ok(layer) => {
                    if let Some(slot) = self.free_slot(&wanted) {
                        self.upload(queue, slot, light, &layer);
                        self.last_used[slot] = frame;
                        uploaded += 1;
                    }
                }
                Err(e) => {
                    log.push(Note::SliceFailed {
                        material: self.material.name.clone(),
                        light,
                        error: e.to_string(),
                    });
                    self.failed.push(light);
                }
            }
        }
        if self.slots_dirty {
            queue.write_buffer(&self.slot_buffer, 0, bytemuck::bytes_of(&self.slot_table()));
            self.slots_dirty = false;
        }
        log
    }

    /// The slot table for the resident set: each light's layer, or its stand-in's.
    fn slot_table(&self) -> SlotTable {
        SlotTable::for_resident(&self.light_layout, |l| self.slot_of_light[l as usize])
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
            self.slot_of_light[old as usize] = None;
        }
        Some(victim)
    }

    fn upload(&mut self, queue: &wgpu::Queue, slot: usize, light: u32, layer: &Layer) {
        for (level, data) in layer.iter().enumerate() {
            let level = level as u32;
            let (w, h) = self.format.level_size(level);
            let (bytes_per_row, rows) = self.format.level_rows(level);
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &self.slices,
                    mip_level: level,
                    origin: wgpu::Origin3d {
                        x: 0,
                        y: 0,
                        z: slot as u32,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                data,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(bytes_per_row),
                    rows_per_image: Some(rows),
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
            );
        }
        self.light_in_slot[slot] = Some(light);
        self.slot_of_light[light as usize] = Some(slot);
        self.slots_dirty = true;
    }

    /// The bind group for `spatial` (made once per filter).
    pub(crate) fn bind_group(
        &mut self,
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        sampler: &wgpu::Sampler,
        spatial: SpatialFilter,
    ) -> wgpu::BindGroup {
        let index = crate::gpu_data::spatial_code(spatial) as usize;
        if let Some(group) = &self.bind_groups[index] {
            return group.clone();
        }
        use crate::gpu_data::bindings as b;
        let slices = if spatial == SpatialFilter::Trilinear {
            &self.mip_view
        } else {
            &self.base_view
        };
        let group = crate::pipelines::bind_group(
            device,
            "btf material",
            layout,
            &[
                (b::BTF_PARAMS, self.params_buffer.as_entire_binding()),
                (b::BTF_SLOT_TABLE, self.slot_buffer.as_entire_binding()),
                (
                    b::BTF_LOOKUP_MAPS,
                    wgpu::BindingResource::TextureView(&self.maps.view),
                ),
                (b::BTF_SLICES, wgpu::BindingResource::TextureView(slices)),
                (b::BTF_SAMPLER, wgpu::BindingResource::Sampler(sampler)),
            ],
        );
        self.bind_groups[index] = Some(group.clone());
        group
    }

    /// Slices the scene needs that are loading.
    pub fn pending_slices(&self) -> usize {
        self.pending.len()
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
        let views = self.views as u64;
        let storage = info.image_width as u64
            * info.image_height as u64
            * 3
            * info.encoding.bytes_per_channel() as u64;
        let slot_bytes = self.format.layer_bytes();
        let atlas = self.format.atlas;
        ResidencyReport {
            gpu_encoding: self.format.encoding(),
            base_level: self.format.base,
            resident_image_size: (atlas.image_width, atlas.image_height),
            resident_bytes: resident.len() as u64 * slot_bytes,
            full_bytes: self.light_layout.len() as u64 * self.whole.layer_bytes(),
            full_bytes_storage: storage * views * self.light_layout.len() as u64,
            resident_lights: resident,
            pending: self.pending.len(),
            over_budget: self.over_budget,
            capacity: self.capacity,
            budget_bytes: self.budget_bytes,
            failed: self.failed.clone(),
            environment: None,
        }
    }
}

/// Layers of `format` that `budget_bytes` and the device hold, at most `lights` and at least one.
fn capacity_for(
    device: &wgpu::Device,
    format: &LayerFormat,
    budget_bytes: u64,
    lights: usize,
) -> usize {
    ((budget_bytes / format.layer_bytes().max(1)) as usize)
        .min(device.limits().max_texture_array_layers as usize)
        .min(lights)
        .max(1)
}

/// The texture array for layers of `format`: as many layers as `budget_bytes` and the device
/// allow (at most `lights`), its single-level and every-level views, and the layer count.
fn allocate(
    device: &wgpu::Device,
    name: &str,
    format: &LayerFormat,
    budget_bytes: u64,
    lights: usize,
) -> (wgpu::Texture, wgpu::TextureView, wgpu::TextureView, usize) {
    let atlas = format.atlas;
    let capacity = capacity_for(device, format, budget_bytes, lights);
    let slices = device.create_texture(&wgpu::TextureDescriptor {
        label: Some(&format!("btf slices: {name}")),
        size: wgpu::Extent3d {
            width: atlas.width(),
            height: atlas.height(),
            depth_or_array_layers: crate::context::array_layers(
                atlas.width(),
                atlas.height(),
                capacity as u32,
            ),
        },
        mip_level_count: atlas.levels,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: format.texture,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let view = |levels| {
        slices.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            mip_level_count: levels,
            ..Default::default()
        })
    };
    let (base_view, mip_view) = (view(Some(1)), view(None));
    (slices, base_view, mip_view, capacity)
}
