//! GPU frame times of each sampling mode against the GGX shader, same adapter and run: a sphere
//! covering a 1280x720 frame under one directional light, the synthetic fabric at 128 x 128.

use super::study::{Mode, Spatial};
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::{Encoding, LayoutSpec};
use render::timing::{FrameTimer, reference_pbr, sphere_scene};
use render::{BtfMaterial, Material, RenderOptions, Renderer};
use std::collections::HashMap;
use std::sync::Arc;

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 720;
const FRAMES: usize = 3;

/// Frame times: `(layout, mode label) -> (ms, multiple of the GGX shader)`, the GGX time, and the
/// adapter's description.
pub struct GpuTimes {
    /// Per layout and mode.
    pub by_mode: HashMap<(String, String), (f64, f64)>,
    /// The GGX shader's frame time, ms.
    pub pbr_ms: f64,
    /// Adapter and clock.
    pub adapter: String,
}

/// Measures every layout x mode.
pub fn measure(layouts: &[LayoutSpec], progress: &dyn Fn()) -> anyhow::Result<GpuTimes> {
    let mut renderer = Renderer::headless()?;
    let timer = FrameTimer::new(&mut renderer, WIDTH, HEIGHT);
    let adapter = format!(
        "{} ({})",
        renderer.context().describe(),
        FrameTimer::clock(&renderer)
    );
    let pbr_scene = sphere_scene(reference_pbr(), RenderOptions::default());
    let pbr_ms = timer.median_ms(&mut renderer, &pbr_scene, FRAMES)?;
    let mut by_mode = HashMap::new();
    for layout in layouts {
        let source = SynthSource::new(
            MaterialKind::Fabric,
            1,
            layout.clone(),
            layout.clone(),
            128,
            Encoding::Srgb8,
        )?;
        let material = BtfMaterial::new("fabric", Arc::new(source), 2.0);
        for mode in Mode::all() {
            let options = RenderOptions {
                view_mode: mode.view,
                light_mode: mode.light,
                spatial: match mode.spatial {
                    Spatial::Nearest => render::Spatial::Nearest,
                    Spatial::Bilinear => render::Spatial::Bilinear,
                    Spatial::Mip => render::Spatial::Trilinear,
                },
                ..Default::default()
            };
            let scene = sphere_scene(Material::Btf(material.clone()), options);
            let ms = timer.median_ms(&mut renderer, &scene, FRAMES)?;
            by_mode.insert((layout.to_string(), mode.label()), (ms, ms / pbr_ms));
            progress();
        }
    }
    Ok(GpuTimes {
        by_mode,
        pbr_ms,
        adapter,
    })
}
