//! The GPU device: adapter selection (honouring `WGPU_BACKEND` and `WGPU_ADAPTER_NAME`), device
//! creation with the optional features the renderer uses, and device-loss reporting.

use crate::error::RenderError;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A device and queue with what the renderer needs to know about them.
pub struct GpuContext {
    /// The adapter.
    pub adapter: wgpu::Adapter,
    /// The device.
    pub device: wgpu::Device,
    /// The queue.
    pub queue: wgpu::Queue,
    /// Whether timestamp queries work (GPU frame times).
    pub timestamps: bool,
    lost: Arc<AtomicBool>,
    lost_reason: Arc<std::sync::Mutex<String>>,
    errors: Arc<std::sync::Mutex<Vec<String>>>,
}

impl GpuContext {
    /// A headless device. Fails with a message saying how to install lavapipe when there is no
    /// adapter at all.
    ///
    /// # Errors
    ///
    /// [`RenderError::NoAdapter`] when there is no Vulkan, Metal or DX12 adapter, or none whose
    /// name matches `WGPU_ADAPTER_NAME`; [`RenderError::Device`] when the chosen adapter refuses
    /// the device (see [`GpuContext::from_adapter`]).
    pub fn headless() -> Result<GpuContext, RenderError> {
        pollster::block_on(Self::create())
    }

    async fn create() -> Result<GpuContext, RenderError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        if std::env::var_os("WGPU_BACKEND").is_none() {
            // Vulkan, Metal and DX12 only: the GL backend is unreliable on software rasterisers.
            desc.backends = wgpu::Backends::PRIMARY;
        }
        let instance = wgpu::Instance::new(desc);
        let adapter = Self::pick_adapter(&instance).await?;
        Self::from_adapter(adapter).await
    }

    async fn pick_adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter, RenderError> {
        let adapters = instance.enumerate_adapters(wgpu::Backends::all()).await;
        let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
        if let Ok(wanted) = std::env::var("WGPU_ADAPTER_NAME") {
            let wanted = wanted.to_lowercase();
            return adapters
                .into_iter()
                .find(|a| a.get_info().name.to_lowercase().contains(&wanted))
                .ok_or_else(|| {
                    RenderError::NoAdapter(format!(
                        "WGPU_ADAPTER_NAME={wanted} matches none of {names:?}"
                    ))
                });
        }
        let rank = |a: &wgpu::Adapter| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        adapters
            .into_iter()
            .min_by_key(rank)
            .ok_or_else(|| RenderError::NoAdapter("no Vulkan, Metal or DX12 adapter".into()))
    }

    /// What the renderer asks of a device on `adapter`: timestamp queries and BC texture compression
    /// where there are any,
    /// and the adapter's own texture limits over WebGL2-level defaults. The viewer asks eframe
    /// for the same, so that it draws into eframe's device.
    pub fn device_descriptor(adapter: &wgpu::Adapter) -> wgpu::DeviceDescriptor<'static> {
        let mut required_features = wgpu::Features::empty();
        for optional in [
            wgpu::Features::TIMESTAMP_QUERY,
            // Block-compressed slices (BC1, BC7, BC6H); materials fall back to RGBA without it.
            wgpu::Features::TEXTURE_COMPRESSION_BC,
        ] {
            if adapter.features().contains(optional) {
                required_features |= optional;
            }
        }
        let limits = adapter.limits();
        // WebGL2 has no compute or storage at all; the renderer uses neither.
        let base = if adapter.get_info().backend == wgpu::Backend::Gl {
            wgpu::Limits::downlevel_webgl2_defaults()
        } else {
            wgpu::Limits::downlevel_defaults()
        };
        wgpu::DeviceDescriptor {
            label: Some("btf renderer"),
            required_features,
            required_limits: wgpu::Limits {
                max_texture_array_layers: limits.max_texture_array_layers,
                max_texture_dimension_2d: limits.max_texture_dimension_2d,
                max_buffer_size: limits.max_buffer_size,
                // The inspector's pass writes four f32 targets where the adapter allows it.
                max_color_attachment_bytes_per_sample: limits.max_color_attachment_bytes_per_sample,
                ..base
            },
            ..Default::default()
        }
    }

    /// A device on a given adapter.
    ///
    /// # Errors
    ///
    /// [`RenderError::Device`] with wgpu's message when the adapter refuses the features and
    /// limits of [`GpuContext::device_descriptor`].
    pub async fn from_adapter(adapter: wgpu::Adapter) -> Result<GpuContext, RenderError> {
        let (device, queue) = adapter
            .request_device(&Self::device_descriptor(&adapter))
            .await
            .map_err(|e| RenderError::Device(e.to_string()))?;
        Ok(Self::wrap(adapter, device, queue))
    }

    /// Wraps an existing device (the viewer's eframe device).
    pub fn wrap(adapter: wgpu::Adapter, device: wgpu::Device, queue: wgpu::Queue) -> GpuContext {
        let timestamps = device.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let lost = Arc::new(AtomicBool::new(false));
        let lost_reason = Arc::new(std::sync::Mutex::new(String::new()));
        {
            let (lost, reason) = (lost.clone(), lost_reason.clone());
            device.set_device_lost_callback(move |why, message| {
                lost.store(true, Ordering::SeqCst);
                if let Ok(mut r) = reason.lock() {
                    *r = format!("{why:?}: {message}");
                }
            });
        }
        // wgpu's default handler panics; collect the errors for the log instead.
        let errors = Arc::new(std::sync::Mutex::new(Vec::new()));
        {
            let errors = errors.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut list) = errors.lock() {
                    list.push(e.to_string());
                }
            }));
        }
        GpuContext {
            adapter,
            device,
            queue,
            timestamps,
            lost,
            lost_reason,
            errors,
        }
    }

    /// GPU errors reported since the last call (validation errors outside an error scope).
    pub fn take_errors(&self) -> Vec<String> {
        self.errors
            .lock()
            .map(|mut e| std::mem::take(&mut *e))
            .unwrap_or_default()
    }

    /// `Err` once the device has been lost.
    ///
    /// # Errors
    ///
    /// [`RenderError::DeviceLost`], with the reason the driver gave, once the device-lost
    /// callback has fired.
    pub fn check_lost(&self) -> Result<(), RenderError> {
        if self.lost.load(Ordering::SeqCst) {
            let reason = self
                .lost_reason
                .lock()
                .map(|r| r.clone())
                .unwrap_or_default();
            return Err(RenderError::DeviceLost(reason));
        }
        Ok(())
    }

    /// Adapter name and backend, for reports.
    pub fn describe(&self) -> String {
        let info = self.adapter.get_info();
        format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
    }

    /// Blocks until the GPU is idle (generous timeout: lavapipe is slow).
    ///
    /// # Errors
    ///
    /// [`RenderError::Readback`] with wgpu's message when polling the device fails, e.g. the
    /// work is not done within 120 seconds or the device has been lost.
    pub fn wait(&self) -> Result<(), RenderError> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: Some(std::time::Duration::from_secs(120)),
            })
            .map(|_| ())
            .map_err(|e| RenderError::Readback(e.to_string()))
    }
}

/// The layers to allocate for an array of `layers` layers of `width` x `height`: one more where
/// wgpu's GL backend would take the texture for a cube map array (square, a multiple of 6
/// layers: wgpu-hal's GLES heuristic), on which the shaders' 2D array views fail (WebGL2). The
/// extra layer is never written or read.
pub(crate) fn array_layers(width: u32, height: u32, layers: u32) -> u32 {
    if width == height && layers.is_multiple_of(6) {
        layers + 1
    } else {
        layers
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn arrays_are_never_cube_compatible() {
        assert_eq!(super::array_layers(64, 64, 12), 13);
        assert_eq!(super::array_layers(64, 64, 6), 7);
        assert_eq!(super::array_layers(64, 64, 4), 4);
        assert_eq!(super::array_layers(64, 32, 12), 12);
        assert_eq!(super::array_layers(64, 64, 1), 1);
    }
}
