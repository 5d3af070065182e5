//! GPU time of the scene pass from timestamp queries, read back either at once (benchmarks:
//! waits for the GPU) or whenever it is ready (the viewer: never stalls a frame; the figure is
//! a frame or two old).

use crate::context::GpuContext;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};

/// How frame times are measured on the GPU.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GpuTiming {
    /// Not measured.
    #[default]
    Off,
    /// Each frame waits for its own GPU time (benchmarks).
    Blocking,
    /// Each frame reports the latest GPU time that has arrived, without waiting.
    Latest,
}

const IDLE: u8 = 0;
const MAPPING: u8 = 1;
const MAPPED: u8 = 2;

/// The query set and buffers, and what the readback buffer is doing.
pub struct GpuTimer {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
    state: Arc<AtomicU8>,
    latest_ms: Option<f64>,
}

impl GpuTimer {
    /// A timer, when the device has timestamp queries.
    pub fn new(ctx: &GpuContext) -> Option<GpuTimer> {
        if !ctx.timestamps {
            return None;
        }
        let device = &ctx.device;
        let buffer = |label, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 16,
                usage,
                mapped_at_creation: false,
            })
        };
        Some(GpuTimer {
            set: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("frame time"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }),
            resolve: buffer(
                "timestamps",
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            ),
            read: buffer(
                "timestamps readback",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            state: Arc::new(AtomicU8::new(IDLE)),
            latest_ms: None,
        })
    }

    /// The pass's timestamp writes, when this frame can be measured (not while the previous
    /// figure is still on its way back).
    pub fn pass_writes(&self) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        (self.state.load(Ordering::Acquire) == IDLE).then_some(wgpu::RenderPassTimestampWrites {
            query_set: &self.set,
            beginning_of_pass_write_index: Some(0),
            end_of_pass_write_index: Some(1),
        })
    }

    /// Copies the timestamps out (after the pass, when it wrote them).
    pub fn resolve(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.resolve_query_set(&self.set, 0..2, &self.resolve, 0);
        encoder.copy_buffer_to_buffer(&self.resolve, 0, &self.read, 0, 16);
    }

    /// After the submission that resolved them: starts reading them back, and with `wait`
    /// waits for them. Returns the latest GPU time that has arrived.
    pub fn collect(&mut self, ctx: &GpuContext, submitted: bool, wait: bool) -> Option<f64> {
        if submitted && self.state.load(Ordering::Acquire) == IDLE {
            self.state.store(MAPPING, Ordering::Release);
            let state = self.state.clone();
            self.read
                .slice(..)
                .map_async(wgpu::MapMode::Read, move |result| {
                    state.store(
                        if result.is_ok() { MAPPED } else { IDLE },
                        Ordering::Release,
                    );
                });
        }
        if wait {
            let _ = ctx.wait();
        } else {
            let _ = ctx.device.poll(wgpu::PollType::Poll);
        }
        if self.state.load(Ordering::Acquire) == MAPPED {
            let ticks: Option<[u64; 2]> = self
                .read
                .slice(..)
                .get_mapped_range()
                .ok()
                .map(|data| bytemuck::pod_read_unaligned(&data[..16]));
            self.read.unmap();
            self.state.store(IDLE, Ordering::Release);
            let period = ctx.queue.get_timestamp_period() as f64;
            if let Some(t) = ticks {
                self.latest_ms = Some(t[1].saturating_sub(t[0]) as f64 * period / 1e6);
            }
        }
        self.latest_ms
    }
}
