//! Attachments a pass needs besides its colour target: depth and MSAA buffers, made once per
//! (size, samples, format) and kept while they are in use (the viewer resizes now and then; a
//! frame must not allocate).

use crate::pipelines::DEPTH_FORMAT;

/// Attachments kept per kind: the current size and the previous one.
const KEPT: usize = 2;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Key {
    width: u32,
    height: u32,
    samples: u32,
    format: wgpu::TextureFormat,
}

/// The cache.
#[derive(Default)]
pub struct Targets {
    depth: Vec<(Key, wgpu::TextureView)>,
    msaa: Vec<(Key, wgpu::TextureView)>,
}

fn get<'a>(
    list: &'a mut Vec<(Key, wgpu::TextureView)>,
    device: &wgpu::Device,
    key: Key,
    label: &str,
) -> &'a wgpu::TextureView {
    if let Some(i) = list.iter().position(|(k, _)| *k == key) {
        // Most recently used last.
        let entry = list.remove(i);
        list.push(entry);
    } else {
        if list.len() >= KEPT {
            list.remove(0);
        }
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: key.width,
                height: key.height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: key.samples,
            dimension: wgpu::TextureDimension::D2,
            format: key.format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        list.push((key, texture.create_view(&Default::default())));
    }
    // The entry asked for is last either way (never empty: one was just pushed).
    &list[list.len() - 1].1
}

impl Targets {
    /// The depth buffer for a `width x height` target with `samples` samples.
    pub fn depth(
        &mut self,
        device: &wgpu::Device,
        width: u32,
        height: u32,
        samples: u32,
    ) -> &wgpu::TextureView {
        let key = Key {
            width,
            height,
            samples,
            format: DEPTH_FORMAT,
        };
        get(&mut self.depth, device, key, "depth")
    }

    /// The multisampled colour buffer resolved into a `format` target.
    pub fn msaa(
        &mut self,
        device: &wgpu::Device,
        width: u32,
        height: u32,
        samples: u32,
        format: wgpu::TextureFormat,
    ) -> &wgpu::TextureView {
        let key = Key {
            width,
            height,
            samples,
            format,
        };
        get(&mut self.msaa, device, key, "msaa colour")
    }

    /// Attachments held now (for tests).
    pub fn held(&self) -> usize {
        self.depth.len() + self.msaa.len()
    }
}
