//! GPU frame times of each sampling mode, and of `ii/bilinear` under each lookup-map tap
//! threshold, against the GGX shader, same adapter and run: a sphere covering a 1280x720 frame
//! under one directional light, the synthetic fabric at 128 x 128.

use super::study::{Mode, RANK_MODE};
use btf_core::angular_map::MapSpec;
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::{Encoding, LayoutSpec};
use render::timing::{FrameTimer, reference_pbr, sphere_scene};
use render::{BtfMaterial, Material, RenderOptions, Renderer};
use std::collections::HashMap;
use std::sync::Arc;

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 720;
const FRAMES: usize = 5;

/// Frame times: `(layout, mode label) -> (ms, multiple of the GGX shader)`, the GGX time, and the
/// adapter's description.
pub struct GpuTimes {
    /// Per layout and mode.
    pub by_mode: HashMap<(String, String), (f64, f64)>,
    /// `ii/bilinear` per layout and map configuration ([`map_key`]).
    pub by_map: HashMap<(String, String), (f64, f64)>,
    /// The GGX shader's frame time, ms (median over the rows' interleaved timings).
    pub pbr_ms: f64,
    /// Adapter and clock.
    pub adapter: String,
}

/// The key of a map configuration in [`GpuTimes::by_map`] (the renderer's maps differ only in
/// the tap threshold; other configurations are reported under the default's time).
pub fn map_key(spec: &MapSpec) -> String {
    format!("{}", spec.tap_threshold)
}

/// Measures every layout x mode, and `ii/bilinear` at each tap threshold in `maps`.
pub fn measure(
    layouts: &[LayoutSpec],
    maps: &[MapSpec],
    progress: &dyn Fn(),
) -> anyhow::Result<GpuTimes> {
    let mut renderer = Renderer::headless()?;
    let timer = FrameTimer::new(&mut renderer, WIDTH, HEIGHT);
    let adapter = format!(
        "{} ({})",
        renderer.context().describe(),
        FrameTimer::clock(&renderer)
    );
    let pbr_scene = sphere_scene(reference_pbr(), RenderOptions::default());
    // Each row is timed interleaved with the GGX shader (FrameTimer::interleaved_ms).
    let mut pbr = Vec::new();
    let mut time = |renderer: &mut Renderer, scene: &render::Scene| -> anyhow::Result<(f64, f64)> {
        let (ms, p) = timer.interleaved_ms(renderer, scene, &pbr_scene, FRAMES)?;
        pbr.push(p);
        Ok((ms, ms / p))
    };
    let mut by_mode = HashMap::new();
    let mut by_map = HashMap::new();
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
                sampling: mode.options(),
                ..Default::default()
            };
            let scene = sphere_scene(Material::Btf(material.clone()), options);
            by_mode.insert(
                (layout.to_string(), mode.label()),
                time(&mut renderer, &scene)?,
            );
            progress();
        }
        for spec in maps {
            let options = RenderOptions {
                sampling: RANK_MODE.options(),
                tap_threshold: spec.tap_threshold,
                ..Default::default()
            };
            if let std::collections::hash_map::Entry::Vacant(e) =
                by_map.entry((layout.to_string(), map_key(spec)))
            {
                let scene = sphere_scene(Material::Btf(material.clone()), options);
                e.insert(time(&mut renderer, &scene)?);
            }
            progress();
        }
    }
    pbr.sort_by(f64::total_cmp);
    let pbr_ms = pbr.get(pbr.len() / 2).copied().unwrap_or(0.0);
    Ok(GpuTimes {
        by_mode,
        by_map,
        pbr_ms,
        adapter,
    })
}
