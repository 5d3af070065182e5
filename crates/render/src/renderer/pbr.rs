//! PBR materials, glTF's textured ones and the constant ones (`Material::Pbr`) alike: their
//! group 2 layout (the uniform, five textures, five samplers), each textured material's textures
//! and samplers on the GPU, and the bind group an object in one is drawn with. The texels and
//! mips uploaded are btf-core's `pbr_texture::TextureImage`, which the CPU twin samples.

use super::{Binding, Renderer};
use crate::gpu_data::environment_code;
use crate::gpu_data::{PBR_TEXTURE_NAMES, PbrMaterial, Specialisation, bindings as b};
use crate::notes::Note;
use crate::pipelines;
use crate::scene::MaterialId;
use crate::shaders::Program;
use btf_core::environment::EnvironmentMode;
use btf_core::pbr_texture::{Filter, SamplerSpec, TextureImage, TextureRef, TexturedPbr, Wrap};
use std::collections::HashMap;
use std::sync::Arc;
use wgpu::util::DeviceExt;

/// Group 2 of [`Program::Pbr`] and what its bind groups hold.
pub(super) struct PbrMaterials {
    /// Group 2 of the PBR program.
    pub(super) layout: wgpu::BindGroupLayout,
    /// Bound where a material has no texture (never sampled: its bit in `textured` is clear).
    placeholder: wgpu::TextureView,
    /// Each sampler made, by its spec.
    samplers: HashMap<SamplerSpec, wgpu::Sampler>,
    /// Uploaded images by address, each kept so that its address stays its own; materials that
    /// share an image share its texture.
    images: HashMap<usize, (Arc<TextureImage>, wgpu::Texture)>,
    /// Each object slot's bind group and the material it was made for (`None`: constant).
    groups: HashMap<usize, (Option<MaterialId>, wgpu::BindGroup)>,
}

impl PbrMaterials {
    pub(super) fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> PbrMaterials {
        let filterable = wgpu::TextureSampleType::Float { filterable: true };
        let d2 = wgpu::TextureViewDimension::D2;
        let mut entries = vec![pipelines::uniform(
            b::UNIFORM_MATERIAL,
            wgpu::ShaderStages::FRAGMENT,
        )];
        for k in 0..PBR_TEXTURE_NAMES.len() as u32 {
            entries.push(pipelines::texture(b::PBR_TEXTURES + k, filterable, d2));
            entries.push(pipelines::sampler(b::PBR_SAMPLERS + k));
        }
        let layout = pipelines::layout(device, "pbr material", &entries);
        let placeholder = upload(device, queue, &TextureImage::solid([255; 4], false))
            .create_view(&Default::default());
        PbrMaterials {
            layout,
            placeholder,
            samplers: HashMap::new(),
            images: HashMap::new(),
            groups: HashMap::new(),
        }
    }
}

/// A texture of `image`'s levels.
fn upload(device: &wgpu::Device, queue: &wgpu::Queue, image: &TextureImage) -> wgpu::Texture {
    let data: Vec<u8> = image.levels.iter().flatten().flatten().copied().collect();
    device.create_texture_with_data(
        queue,
        &wgpu::TextureDescriptor {
            label: Some("pbr texture"),
            size: wgpu::Extent3d {
                width: image.width,
                height: image.height,
                depth_or_array_layers: 1,
            },
            mip_level_count: image.levels.len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: if image.srgb {
                wgpu::TextureFormat::Rgba8UnormSrgb
            } else {
                wgpu::TextureFormat::Rgba8Unorm
            },
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        &data,
    )
}

fn address(w: Wrap) -> wgpu::AddressMode {
    match w {
        Wrap::Repeat => wgpu::AddressMode::Repeat,
        Wrap::MirroredRepeat => wgpu::AddressMode::MirrorRepeat,
        Wrap::ClampToEdge => wgpu::AddressMode::ClampToEdge,
    }
}

fn filter(f: Filter) -> wgpu::FilterMode {
    match f {
        Filter::Nearest => wgpu::FilterMode::Nearest,
        Filter::Linear => wgpu::FilterMode::Linear,
    }
}

/// The uniform of `pbr`: its factors, which textures it has and their transforms.
pub(crate) fn uniform(pbr: &TexturedPbr) -> PbrMaterial {
    let f = &pbr.factors;
    let mut u = PbrMaterial {
        base_color: f.base_color,
        emissive: [f.emissive[0], f.emissive[1], f.emissive[2], 0.0],
        metallic: f.metallic,
        roughness: f.roughness,
        normal_scale: f.normal_scale,
        occlusion_strength: f.occlusion_strength,
        alpha_cutoff: f.alpha_cutoff.unwrap_or(-1.0),
        textured: 0,
        _pad0: 0.0,
        _pad1: 0.0,
        uv_transforms: [[0.0; 4]; 10],
    };
    for (k, t) in textures(pbr).iter().enumerate() {
        if let Some(t) = t {
            u.textured |= 1 << k;
            let [r0, r1] = t.transform.rows();
            u.uv_transforms[2 * k] = [r0[0], r0[1], r0[2], t.transform.stretch()];
            u.uv_transforms[2 * k + 1] = [r1[0], r1[1], r1[2], 0.0];
        }
    }
    u
}

/// `Material::Pbr`'s constants as an untextured glTF material (opaque, no emission).
pub(super) fn constant_pbr(base_color: glam::Vec3, metallic: f32, roughness: f32) -> TexturedPbr {
    TexturedPbr {
        factors: btf_core::pbr_texture::PbrFactors {
            base_color: base_color.extend(1.0).to_array(),
            metallic,
            roughness,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// `pbr`'s textures in [`PBR_TEXTURE_NAMES`] order.
fn textures(pbr: &TexturedPbr) -> [&Option<TextureRef>; 5] {
    [
        &pbr.base_color,
        &pbr.metallic_roughness,
        &pbr.normal,
        &pbr.occlusion,
        &pbr.emissive,
    ]
}

impl Renderer {
    /// The PBR program drawing `pbr` (the textures of material `id`, or none) in object
    /// `index`'s slot; `None` (and a note) when a texture exceeds what the device can hold.
    pub(super) fn pbr_binding(
        &mut self,
        index: usize,
        pbr: &TexturedPbr,
        id: Option<MaterialId>,
        environment: Option<EnvironmentMode>,
        common: Specialisation,
    ) -> Option<Binding> {
        let limit = self.ctx.device.limits().max_texture_dimension_2d;
        let unusable = textures(pbr)
            .into_iter()
            .flatten()
            .find(|t| t.image.width.max(t.image.height) > limit || !t.image.is_whole());
        if let Some(t) = unusable {
            let (w, h) = (t.image.width, t.image.height);
            let why = if t.image.is_whole() {
                format!("a {w} x {h} texture, over this device's {limit} texels a side")
            } else {
                format!("a {w} x {h} texture whose levels do not hold its texels")
            };
            self.log(Note::MaterialMissing { why });
            return None;
        }
        self.object_slot(index);
        let uniform = uniform(pbr);
        let buffer = self.objects.slots[index].material.clone();
        self.ctx
            .queue
            .write_buffer(&buffer, 0, bytemuck::bytes_of(&uniform));
        let current = self
            .pbr
            .groups
            .get(&index)
            .filter(|(made_for, _)| *made_for == id);
        let bind_group = match current {
            Some((_, group)) => group.clone(),
            None => {
                let group = self.pbr_group(pbr, &buffer);
                self.pbr.groups.insert(index, (id, group.clone()));
                group
            }
        };
        // The constant reference (no texture, emission or mask) compiles none of their code.
        let textured =
            uniform.textured != 0 || uniform.alpha_cutoff >= 0.0 || uniform.emissive != [0.0; 4];
        Some(Binding {
            program: Program::Pbr,
            specialisation: Specialisation {
                environment: environment_code(environment),
                pbr_textured: Some(u32::from(textured)),
                ..common
            },
            bind_group,
        })
    }

    /// A bind group of `buffer` and `pbr`'s textures (uploading the images not yet on the GPU).
    fn pbr_group(&mut self, pbr: &TexturedPbr, buffer: &wgpu::Buffer) -> wgpu::BindGroup {
        let (device, queue) = (&self.ctx.device, &self.ctx.queue);
        let p = &mut self.pbr;
        let mut views = Vec::new();
        let mut samplers = Vec::new();
        for t in textures(pbr) {
            let spec = t.as_ref().map(|t| t.sampler).unwrap_or_default();
            let sampler = p.samplers.entry(spec).or_insert_with(|| {
                device.create_sampler(&wgpu::SamplerDescriptor {
                    label: Some("pbr sampler"),
                    address_mode_u: address(spec.wrap_u),
                    address_mode_v: address(spec.wrap_v),
                    mag_filter: filter(spec.mag),
                    min_filter: filter(spec.min),
                    mipmap_filter: match spec.mip {
                        Some(Filter::Linear) => wgpu::MipmapFilterMode::Linear,
                        _ => wgpu::MipmapFilterMode::Nearest,
                    },
                    ..Default::default()
                })
            });
            samplers.push(sampler.clone());
            views.push(match t {
                None => p.placeholder.clone(),
                Some(t) => {
                    let key = Arc::as_ptr(&t.image) as usize;
                    let (_, texture) = p
                        .images
                        .entry(key)
                        .or_insert_with(|| (t.image.clone(), upload(device, queue, &t.image)));
                    // Without a mip filter only level 0 is sampled (pbr_texture's twin).
                    texture.create_view(&wgpu::TextureViewDescriptor {
                        mip_level_count: t.sampler.mip.map_or(Some(1), |_| None),
                        ..Default::default()
                    })
                }
            });
        }
        let mut entries = vec![(b::UNIFORM_MATERIAL, buffer.as_entire_binding())];
        for k in 0..views.len() {
            entries.push((
                b::PBR_TEXTURES + k as u32,
                wgpu::BindingResource::TextureView(&views[k]),
            ));
            entries.push((
                b::PBR_SAMPLERS + k as u32,
                wgpu::BindingResource::Sampler(&samplers[k]),
            ));
        }
        pipelines::bind_group(device, "pbr material", &p.layout, &entries)
    }
}
