//! The environment on the GPU: its mip chain (`rgba16float`, btf-core's `Environment` levels as
//! they are), the split sum's parts (btf-core's `SplitSum`: the prefiltered map, the albedo
//! table, the irradiance's SH coefficients), the sampler that reads them as btf-core's lookups
//! do (repeat in azimuth, clamp at the poles, trilinear), and the progressive mode's
//! accumulation: the running mean of linear frames, reset whenever what the frame shows
//! changes.

use crate::gpu_data::EnvironmentTerms;
use crate::scene::{Material, Scene};
use btf_core::environment::{Environment, EnvironmentFit, Level};
use btf_core::pbr::SplitSum;
use std::hash::{Hash, Hasher};
use std::sync::Arc;
use wgpu::util::DeviceExt;

/// Linear radiance of one progressive frame (multisampled where the scene asks for it).
pub const SAMPLE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// The running mean (f32: a mean of many frames keeps its low bits).
pub const ACCUMULATION_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

/// The environment map as bound in the frame's bind group.
pub struct GpuEnvironment {
    /// The environment uploaded (`None`: one black texel).
    source: Option<Arc<Environment>>,
    /// Its mip chain.
    pub view: wgpu::TextureView,
    /// The split sum's GGX-prefiltered chain.
    pub specular: wgpu::TextureView,
    /// The split sum's albedo table.
    pub albedo_table: wgpu::TextureView,
    /// The irradiance's SH coefficients and the fitted mode's sun and quadratic.
    pub terms: wgpu::Buffer,
    /// Repeat / clamp, trilinear.
    pub sampler: wgpu::Sampler,
}

/// A texture of `levels` (a mip chain; rows from the top, RGBA half floats).
fn upload(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    label: &str,
    levels: &[Level],
) -> wgpu::TextureView {
    let data: Vec<u8> = levels
        .iter()
        .flat_map(btf_core::gpu::environment_level_bytes)
        .collect();
    let texture = device.create_texture_with_data(
        queue,
        &wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: levels[0].width,
                height: levels[0].height,
                depth_or_array_layers: 1,
            },
            mip_level_count: levels.len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba16Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        &data,
    );
    texture.create_view(&Default::default())
}

impl GpuEnvironment {
    /// Uploads `source` and prefilters it for the split sum (black for `None`).
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        source: Option<Arc<Environment>>,
    ) -> GpuEnvironment {
        let black = [Level {
            width: 1,
            height: 1,
            texels: vec![[half::f16::ZERO; 4]],
        }];
        let split = source.as_deref().map(SplitSum::new);
        let levels = source.as_ref().map_or(&black[..], |e| e.levels());
        let view = upload(device, queue, "environment", levels);
        let specular = upload(
            device,
            queue,
            "environment, GGX prefiltered",
            split.as_ref().map_or(&black[..], |s| s.specular.levels()),
        );
        let albedo_table = upload(
            device,
            queue,
            "GGX albedo table",
            split
                .as_ref()
                .map_or(&black[..], |s| std::slice::from_ref(&s.lut)),
        );
        let fit = source.as_deref().map(EnvironmentFit::of);
        let sun = fit.and_then(|f| f.sun);
        let terms = EnvironmentTerms {
            irradiance_sh: split.as_ref().map_or([[0.0; 4]; 9], |s| s.irradiance_sh),
            radiance_quadratic: fit.map_or([[0.0; 4]; 10], |f| {
                f.quadratic.coefficients.map(|c| c.extend(0.0).to_array())
            }),
            sun_direction: sun.map_or([0.0, 1.0, 0.0, 0.0], |s| s.direction.extend(0.0).to_array()),
            sun_radiance: sun.map_or([0.0; 4], |s| s.radiance.extend(0.0).to_array()),
        };
        let terms = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("environment terms"),
            contents: bytemuck::bytes_of(&terms),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("environment"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        GpuEnvironment {
            source,
            view,
            specular,
            albedo_table,
            terms,
            sampler,
        }
    }

    /// Whether this is the upload of `source`.
    pub fn is(&self, source: Option<&Arc<Environment>>) -> bool {
        match (&self.source, source) {
            (None, None) => true,
            (Some(a), Some(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}

/// What a progressive frame shows: equal keys, and the frames average.
pub fn progressive_key(scene: &Scene, width: u32, height: u32) -> u64 {
    use crate::scene::Emitter;
    let mut h = std::collections::hash_map::DefaultHasher::new();
    // Floats by their bits: a scene rebuilt with the same values keeps its key.
    fn floats(h: &mut impl Hasher, values: &[f32]) {
        values.iter().for_each(|v| v.to_bits().hash(h));
    }
    (width, height).hash(&mut h);
    let c = &scene.camera;
    for v in [c.position, c.target, c.up] {
        floats(&mut h, &v.to_array());
    }
    floats(&mut h, &[c.fov_y_deg, c.near, c.far]);
    for light in &scene.lights {
        match light.kind {
            Emitter::Directional { direction } => {
                0u8.hash(&mut h);
                floats(&mut h, &direction.to_array());
            }
            Emitter::Point { position } => {
                1u8.hash(&mut h);
                floats(&mut h, &position.to_array());
            }
            Emitter::Spot {
                position,
                direction,
                inner_deg,
                outer_deg,
            } => {
                2u8.hash(&mut h);
                floats(&mut h, &position.to_array());
                floats(&mut h, &direction.to_array());
                floats(&mut h, &[inner_deg, outer_deg]);
            }
        }
        floats(&mut h, &light.color.to_array());
        floats(&mut h, &[light.intensity]);
    }
    let o = &scene.options;
    (o.sampling, o.simple_view_vector, o.tone_map, o.msaa_samples).hash(&mut h);
    o.slice_budget_bytes.hash(&mut h);
    floats(&mut h, &[o.tap_threshold, o.exposure]);
    if let Some(e) = &scene.environment {
        Arc::as_ptr(&e.map).hash(&mut h);
        (e.light.mode, e.background).hash(&mut h);
        floats(
            &mut h,
            &[e.light.rotation_deg, e.light.intensity, e.background_lod],
        );
    }
    for object in &scene.objects {
        match &object.material {
            Material::Btf(m) => (0u8, m.id()).hash(&mut h),
            Material::Factorised(m) => (1u8, m.id()).hash(&mut h),
            Material::Pbr {
                base_color,
                metallic,
                roughness,
            } => {
                2u8.hash(&mut h);
                floats(&mut h, &base_color.to_array());
                floats(&mut h, &[*metallic, *roughness]);
            }
            Material::Missing(why) => (3u8, why).hash(&mut h),
            Material::Textured(m) => (4u8, m.id()).hash(&mut h),
        }
        // A mesh by its name, sizes and a few vertices, not its address: scenes are rebuilt
        // each frame with new meshes of the same content.
        let m = &object.mesh;
        (&m.name, m.vertices.len(), m.indices.len()).hash(&mut h);
        for i in [0, m.vertices.len() / 2, m.vertices.len().saturating_sub(1)] {
            if let Some(v) = m.vertices.get(i) {
                bytemuck::bytes_of(v).hash(&mut h);
            }
        }
        floats(&mut h, &object.transform.to_cols_array());
    }
    h.finish()
}

/// The progressive mode's targets and count.
pub struct Accumulation {
    size: (u32, u32),
    key: Option<u64>,
    /// Frames in the mean so far.
    pub frames: u32,
    /// This frame's linear radiance.
    pub sample: wgpu::TextureView,
    /// The mean before this frame and after it, swapped each frame.
    means: [wgpu::TextureView; 2],
    current: usize,
}

impl Accumulation {
    /// Targets for `width x height`.
    pub fn new(device: &wgpu::Device, width: u32, height: u32) -> Accumulation {
        let target = |label, format| {
            device
                .create_texture(&wgpu::TextureDescriptor {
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
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                        | wgpu::TextureUsages::TEXTURE_BINDING,
                    view_formats: &[],
                })
                .create_view(&Default::default())
        };
        Accumulation {
            size: (width, height),
            key: None,
            frames: 0,
            sample: target("progressive sample", SAMPLE_FORMAT),
            means: [
                target("progressive mean", ACCUMULATION_FORMAT),
                target("progressive mean", ACCUMULATION_FORMAT),
            ],
            current: 0,
        }
    }

    /// The size of the targets.
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    /// Starts a frame showing `key`: the frames before it count when it shows what they did,
    /// else the mean starts again. Returns the frames already in the mean.
    pub fn begin(&mut self, key: u64) -> u32 {
        if self.key == Some(key) {
            self.frames = self.frames.saturating_add(1);
        } else {
            self.key = Some(key);
            self.frames = 0;
        }
        self.frames
    }

    /// The mean so far (read) and the target of the new mean (written); swaps them.
    pub fn swap(&mut self) -> (&wgpu::TextureView, &wgpu::TextureView) {
        let before = self.current;
        self.current = 1 - self.current;
        (&self.means[before], &self.means[self.current])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::{DemoScene, scene};
    use crate::scene::RenderOptions;

    #[test]
    fn a_rebuilt_scene_keeps_its_progressive_key_and_a_change_restarts_it() {
        let build = || {
            let material = Material::Pbr {
                base_color: glam::Vec3::splat(0.5),
                metallic: 0.0,
                roughness: 0.5,
            };
            scene(&DemoScene::Object, material, RenderOptions::default()).0
        };
        let (a, b) = (build(), build());
        // New meshes of the same content, as the viewer makes every frame.
        assert!(!Arc::ptr_eq(&a.objects[1].mesh, &b.objects[1].mesh));
        assert_eq!(progressive_key(&a, 64, 48), progressive_key(&b, 64, 48));
        let mut moved = b.clone();
        moved.camera.position.x += 0.01;
        assert_ne!(progressive_key(&a, 64, 48), progressive_key(&moved, 64, 48));
        assert_ne!(progressive_key(&a, 64, 48), progressive_key(&a, 64, 49));
        let mut lit = a.clone();
        lit.lights[0].intensity = 2.0;
        assert_ne!(progressive_key(&a, 64, 48), progressive_key(&lit, 64, 48));
    }
}
