//! Where the rendered image lives: natively, a texture on eframe's own device that the renderer
//! draws into and egui samples (no second device, no readback); without a window, an egui
//! texture each frame is read back into.

use eframe::egui_wgpu;

/// Where the rendered image lives.
pub(super) enum Canvas {
    /// eframe's device: the renderer draws into a texture registered with egui's renderer.
    Native {
        render_state: Box<egui_wgpu::RenderState>,
        target: Option<NativeTarget>,
    },
    /// A headless device (no window): each frame is read back into an egui texture.
    Readback { image: Option<egui::TextureHandle> },
}

/// The texture the renderer draws into and egui samples.
pub(super) struct NativeTarget {
    pub(super) texture: wgpu::Texture,
    pub(super) view: wgpu::TextureView,
    id: egui::TextureId,
    size: [u32; 2],
}

/// Format the renderer writes: display-encoded bytes (the shader encodes sRGB itself), which is
/// what egui's own textures hold and its shader expects.
pub(super) const TARGET_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
impl Canvas {
    pub(super) fn texture_id(&self) -> Option<egui::TextureId> {
        match self {
            Canvas::Native { target, .. } => target.as_ref().map(|t| t.id),
            Canvas::Readback { image } => image.as_ref().map(|t| t.id()),
        }
    }
}

/// The native target of `size`, made (and registered with egui) or resized as needed.
#[expect(
    clippy::expect_used,
    reason = "the target is made above when missing or stale"
)]
pub(super) fn native_target<'a>(
    state: &egui_wgpu::RenderState,
    target: &'a mut Option<NativeTarget>,
    size: [u32; 2],
) -> &'a NativeTarget {
    if target.as_ref().is_none_or(|t| t.size != size) {
        let texture = state.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("viewer image"),
            size: wgpu::Extent3d {
                width: size[0],
                height: size[1],
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: TARGET_FORMAT,
            // COPY_SRC: window screenshots and tests read it; frames never do.
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let mut egui_renderer = state.renderer.write();
        let id = match target.take() {
            Some(old) => {
                egui_renderer.update_egui_texture_from_wgpu_texture(
                    &state.device,
                    &view,
                    wgpu::FilterMode::Nearest,
                    old.id,
                );
                old.id
            }
            None => egui_renderer.register_native_texture(
                &state.device,
                &view,
                wgpu::FilterMode::Nearest,
            ),
        };
        *target = Some(NativeTarget {
            texture,
            view,
            id,
            size,
        });
    }
    target.as_ref().expect("made above")
}
