//! The progressive environment mode's frame: the scene's linear radiance into the sample
//! target, then the resolve pass folding it into the running mean and writing the output.

use super::{Color, FrameStats, OutputMode, RenderTarget, Renderer};
use crate::environment::{Accumulation, SAMPLE_FORMAT, progressive_key};
use crate::error::RenderError;
use crate::gpu_data::{Specialisation, bindings, output_code, tone_code};
use crate::gpu_timer::GpuTiming;
use crate::pipelines::{Pass, PipelineKey};
use crate::scene::Scene;
use crate::shaders::Program;

impl Renderer {
    /// A progressive frame: the scene's linear radiance into the sample target, then the
    /// resolve pass (the new mean, and `output` of it into `target`).
    pub(super) fn draw_progressive(
        &mut self,
        scene: &Scene,
        target: &RenderTarget,
        output: OutputMode,
    ) -> Result<FrameStats, RenderError> {
        self.ctx.check_lost()?;
        let (width, height) = (target.width, target.height);
        let device = self.ctx.device.clone();
        if self
            .accumulation
            .as_ref()
            .is_some_and(|a| a.size() != (width, height))
        {
            self.accumulation = None;
        }
        let accumulation = self
            .accumulation
            .get_or_insert_with(|| Accumulation::new(&device, width, height));
        let frames = accumulation.begin(progressive_key(scene, width, height));
        let sample = accumulation.sample.clone();
        let (before, after) = accumulation.swap();
        let (before, after) = (before.clone(), after.clone());
        let sample_target = RenderTarget {
            view: &sample,
            format: SAMPLE_FORMAT,
            width,
            height,
        };
        let mut stats = self.draw_scene(
            scene,
            Color::Target(&sample_target),
            OutputMode::Linear,
            None,
            frames,
        )?;
        let key = PipelineKey {
            program: Program::Resolve,
            pass: Pass::Resolve {
                format: target.format,
            },
            specialisation: Specialisation {
                output: output_code(output),
                tone_map: tone_code(scene.options.tone_map),
                ..Default::default()
            },
        };
        let group = crate::pipelines::bind_group(
            &device,
            "progressive resolve",
            &self.pipelines.layouts.resolve,
            &[
                (
                    bindings::RESOLVE_SAMPLE,
                    wgpu::BindingResource::TextureView(&sample),
                ),
                (
                    bindings::RESOLVE_ACCUMULATED,
                    wgpu::BindingResource::TextureView(&before),
                ),
            ],
        );
        let pipeline = self
            .pipelines
            .get(&device, key)
            .map_err(RenderError::from)?;
        let clear = |view| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let mut encoder = device.create_command_encoder(&Default::default());
        let timer = self
            .resolve_timer
            .as_mut()
            .filter(|_| self.gpu_timing != GpuTiming::Off);
        let timestamp_writes = timer.as_ref().and_then(|t| t.pass_writes());
        let timed = timestamp_writes.is_some();
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("progressive resolve"),
                color_attachments: &[clear(&after), clear(target.view)],
                depth_stencil_attachment: None,
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(bindings::FRAME_GROUP, &self.frame_bind_group, &[]);
            pass.set_bind_group(bindings::RESOLVE_GROUP, &group, &[]);
            pass.draw(0..3, 0..1);
        }
        if let Some(t) = timer.as_ref().filter(|_| timed) {
            t.resolve(&mut encoder);
        }
        self.ctx.queue.submit([encoder.finish()]);
        let wait = self.gpu_timing == GpuTiming::Blocking;
        let resolve_ms = timer.and_then(|t| t.collect(&self.ctx, timed, wait));
        // A progressive frame costs both passes.
        stats.gpu_ms = stats.gpu_ms.zip(resolve_ms).map(|(a, b)| a + b);
        Ok(stats)
    }

    /// Frames in the progressive mode's mean, counting the last one drawn (0 before any).
    pub fn progressive_frames(&self) -> u32 {
        self.accumulation.as_ref().map_or(0, |a| a.frames + 1)
    }
}
