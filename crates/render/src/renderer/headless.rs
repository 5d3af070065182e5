//! Headless renders and single pixels, read back: the image of a scene at a size (8-bit display
//! values or f32 radiance), and the inspector's one-pixel pass of every output at once.

use super::{Color, DISPLAY_FORMAT, FrameStats, HDR_FORMAT, OutputMode, RenderTarget, Renderer};
use crate::error::RenderError;
use crate::pipelines::{INSPECT_TARGETS, inspect_format};
use crate::scene::Scene;
use crate::uniforms::PixelCrop;
use glam::Vec3;

/// Everything the GPU computed for one pixel (the inspector's readback).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelInspection {
    /// Linear radiance.
    pub radiance: Vec3,
    /// Mesh uv (before the material's uv scale) and the mip level of detail.
    pub uv_lod: Vec3,
    /// First light's direction in the tangent frame (not normalised on the GPU).
    pub light_in_tangent: Vec3,
    /// View direction in the tangent frame.
    pub view_in_tangent: Vec3,
}

/// A pixel inspection on its way ([`Renderer::start_inspect_pixel`]).
pub struct PendingInspection {
    read: crate::readback::PendingRead,
    format: wgpu::TextureFormat,
}

impl PendingInspection {
    /// The inspection once the GPU's answer is back (`Ok(None)`: no object covers the pixel),
    /// `None` before: call again on a later frame (natively, once the device was polled).
    pub fn try_finish(&self) -> Option<Result<Option<PixelInspection>, RenderError>> {
        let data = match self.read.try_finish()? {
            Ok(d) => d,
            Err(e) => return Some(Err(e)),
        };
        let values: Vec<[f32; 4]> = data
            .iter()
            .map(|bytes| match self.format {
                wgpu::TextureFormat::Rgba32Float => bytemuck::pod_read_unaligned(&bytes[..16]),
                _ => [0, 2, 4, 6]
                    .map(|i| half::f16::from_le_bytes([bytes[i], bytes[i + 1]]).to_f32()),
            })
            .collect();
        if values[1][3] < 0.5 {
            return Some(Ok(None));
        }
        let v3 = |v: [f32; 4]| Vec3::new(v[0], v[1], v[2]);
        Some(Ok(Some(PixelInspection {
            radiance: v3(values[0]),
            uv_lod: v3(values[1]),
            light_in_tangent: v3(values[2]),
            view_in_tangent: v3(values[3]),
        })))
    }
}

/// Pixels read back from a headless render.
#[derive(Clone, Debug)]
pub struct Pixels {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// The values, rows top-down.
    pub data: PixelData,
    /// Timings of the frame.
    pub stats: FrameStats,
}

/// Pixel storage of [`Pixels`].
#[derive(Clone, Debug)]
pub enum PixelData {
    /// 8-bit RGBA (display).
    Rgba8(Vec<u8>),
    /// f32 RGBA (linear and debug outputs).
    RgbaF32(Vec<f32>),
}

impl Pixels {
    /// RGBA of pixel (x, y) as floats (8-bit values divided by 255).
    pub fn get(&self, x: u32, y: u32) -> [f32; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        match &self.data {
            PixelData::Rgba8(b) => [0, 1, 2, 3].map(|k| b[i + k] as f32 / 255.0),
            PixelData::RgbaF32(f) => [f[i], f[i + 1], f[i + 2], f[i + 3]],
        }
    }
}

impl Renderer {
    /// What the GPU computes for pixel `(x, y)` of a `width x height` render of `scene`: one
    /// 1 x 1 pass of every output at once, read back. `None` where no object covers the pixel.
    /// Slices stream as in [`Renderer::render`], so this inspects what is shown.
    ///
    /// # Errors
    ///
    /// The errors of [`Renderer::render`] for the pass, and [`RenderError::Readback`] when
    /// waiting for the GPU or mapping the pixel's buffer fails.
    pub fn inspect_pixel(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        x: u32,
        y: u32,
    ) -> Result<Option<PixelInspection>, RenderError> {
        let pending = self.start_inspect_pixel(scene, width, height, x, y)?;
        self.ctx.wait()?;
        pending.try_finish().unwrap_or_else(|| {
            Err(RenderError::Readback(
                "the pixel's mapping did not finish".into(),
            ))
        })
    }

    /// [`Renderer::inspect_pixel`] without waiting: the pass is submitted, and the result is
    /// collected from the returned handle on a later frame (a browser cannot be waited for).
    ///
    /// # Errors
    ///
    /// The errors of [`Renderer::render`]: [`RenderError::DeviceLost`] once the device has been
    /// lost, [`RenderError::Shader`] when the fallback pipeline cannot be made.
    pub fn start_inspect_pixel(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        x: u32,
        y: u32,
    ) -> Result<PendingInspection, RenderError> {
        self.viewport = (width, height);
        self.prepare(scene, false);
        let format = inspect_format(&self.ctx.device);
        let textures: Vec<wgpu::Texture> = (0..INSPECT_TARGETS)
            .map(|_| {
                crate::readback::readable_target(&self.ctx.device, "inspected pixel", 1, 1, format)
            })
            .collect();
        let views: Vec<wgpu::TextureView> = textures
            .iter()
            .map(|t| t.create_view(&Default::default()))
            .collect();
        let crop = PixelCrop {
            x,
            y,
            width,
            height,
        };
        self.draw(
            scene,
            Color::Inspect(&views),
            OutputMode::Linear,
            Some(crop),
        )?;
        let refs: Vec<&wgpu::Texture> = textures.iter().collect();
        let texel = format.block_copy_size(None).unwrap_or(16);
        Ok(PendingInspection {
            read: crate::readback::PendingRead::start(&self.ctx, &refs, 1, 1, texel),
            format,
        })
    }

    /// Renders headless and reads the pixels back as RGBA: 8-bit display values for
    /// [`OutputMode::Display`], f32 for the others. Every slice the scene needs is made resident
    /// first, so the image is deterministic.
    ///
    /// # Errors
    ///
    /// The errors of [`Renderer::render_image`].
    pub fn render_pixels(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        output: OutputMode,
    ) -> Result<Pixels, RenderError> {
        self.render_image(scene, width, height, output, true)
    }

    /// Like [`Renderer::render_pixels`]; with `blocking` false, slices stream in as in
    /// [`Renderer::render`] (the image shows what is resident now).
    ///
    /// # Errors
    ///
    /// The errors of [`Renderer::render`] for the frame, and [`RenderError::Readback`] when
    /// reading the target back fails ([`crate::readback::read_textures`]).
    pub fn render_image(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        output: OutputMode,
        blocking: bool,
    ) -> Result<Pixels, RenderError> {
        self.viewport = (width, height);
        self.prepare(scene, blocking);
        let format = if output == OutputMode::Display {
            DISPLAY_FORMAT
        } else {
            HDR_FORMAT
        };
        let texel = format.block_copy_size(None).unwrap_or(4);
        let texture = crate::readback::readable_target(
            &self.ctx.device,
            "headless target",
            width,
            height,
            format,
        );
        let view = texture.create_view(&Default::default());
        let target = RenderTarget {
            view: &view,
            format,
            width,
            height,
        };
        let stats = self.draw(scene, Color::Target(&target), output, None)?;
        let bytes = crate::readback::read_textures(&self.ctx, &[&texture], width, height, texel)?
            .pop()
            .unwrap_or_default();
        let data = if output == OutputMode::Display {
            PixelData::Rgba8(bytes)
        } else {
            PixelData::RgbaF32(bytemuck::pod_collect_to_vec(&bytes))
        };
        Ok(Pixels {
            width,
            height,
            data,
            stats,
        })
    }

    /// Renders headless to an 8-bit RGBA image (display output).
    ///
    /// # Errors
    ///
    /// The errors of [`Renderer::render_pixels`], and [`RenderError::Readback`] when the pixels
    /// read back do not fill a `width x height` image.
    pub fn render_to_image(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
    ) -> Result<image::RgbaImage, RenderError> {
        let pixels = self.render_pixels(scene, width, height, OutputMode::Display)?;
        match pixels.data {
            PixelData::Rgba8(bytes) => image::RgbaImage::from_raw(width, height, bytes)
                .ok_or_else(|| RenderError::Readback("pixel count mismatch".into())),
            PixelData::RgbaF32(_) => Err(RenderError::Readback(
                "display output came back as floats".into(),
            )),
        }
    }
}
