//! The side panels: light and sampling controls, frame statistics with a history plot, the
//! residency of the material's light slices, the inspector of one pixel's lookup, and the log.

use crate::settings::{
    EnvironmentChoice, EnvironmentSettings, LightSettings, LightType, ViewerSettings,
};
use btf_core::bc::BlockFormat;
use btf_core::environment::EnvironmentMode;
use btf_core::sampler::{AngularMode, HorizonPolicy, SpatialFilter};
use btf_core::tonemap::ToneMap;
use btf_core::{Layout, Spherical};
use egui::{Color32, Vec2};
use render::ResidencyReport;
use render::notes::{EnvironmentLight, Unlit};
use std::collections::VecDeque;
use std::sync::Arc;

/// One frame's timings.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameSample {
    /// Time since the previous frame, ms.
    pub interval_ms: f64,
    /// CPU time of the render call, ms.
    pub cpu_ms: f64,
    /// GPU time from timestamps, ms, when available.
    pub gpu_ms: Option<f64>,
}

/// The last frames' timings.
#[derive(Clone, Debug, Default)]
pub struct FrameHistory {
    /// Most recent last.
    pub samples: VecDeque<FrameSample>,
}

impl FrameHistory {
    const LEN: usize = 120;

    /// Records a frame.
    pub fn push(&mut self, s: FrameSample) {
        if self.samples.len() == Self::LEN {
            self.samples.pop_front();
        }
        self.samples.push_back(s);
    }

    /// Frames per second over the history.
    pub fn fps(&self) -> f64 {
        let total: f64 = self.samples.iter().map(|s| s.interval_ms).sum();
        if total > 0.0 {
            self.samples.len() as f64 * 1000.0 / total
        } else {
            0.0
        }
    }
}

/// One pixel's lookup, for the inspector.
#[derive(Clone, Debug, PartialEq)]
pub struct Inspection {
    /// The pixel.
    pub pixel: (u32, u32),
    /// BTF texture coordinate (tiling applied).
    pub uv: [f32; 2],
    /// First light's direction in the pixel's tangent frame.
    pub light: Spherical,
    /// View direction in the pixel's tangent frame.
    pub view: Spherical,
    /// Light-axis (index, weight).
    pub light_weights: Vec<(u32, f32)>,
    /// View-axis (index, weight).
    pub view_weights: Vec<(u32, f32)>,
    /// Horizon fade (0 for a light below the horizon).
    pub scale: f32,
    /// Linear radiance the GPU computed at the pixel (all lights).
    pub radiance: [f32; 3],
    /// The material's light layout (shared with it).
    pub light_layout: Arc<Layout>,
    /// The material's view layout.
    pub view_layout: Arc<Layout>,
}

fn combo<T: PartialEq + Copy>(
    ui: &mut egui::Ui,
    label: &str,
    value: &mut T,
    options: &[(T, &str)],
) -> bool {
    combo_with_id(ui, label, label, value, options)
}

fn combo_with_id<T: PartialEq + Copy>(
    ui: &mut egui::Ui,
    id: impl std::hash::Hash + std::fmt::Debug,
    label: &str,
    value: &mut T,
    options: &[(T, &str)],
) -> bool {
    let current = options
        .iter()
        .find(|(v, _)| v == value)
        .map(|(_, n)| *n)
        .unwrap_or("?");
    let mut changed = false;
    egui::ComboBox::new(id, label)
        .selected_text(current)
        .show_ui(ui, |ui| {
            for (v, name) in options {
                changed |= ui.selectable_value(value, *v, *name).changed();
            }
        });
    changed
}

fn light_controls(ui: &mut egui::Ui, index: usize, light: &mut LightSettings) -> bool {
    let mut changed = false;
    ui.label(format!("Light {}", index + 1));
    changed |= combo_with_id(
        ui,
        ("light type", index),
        "type",
        &mut light.kind,
        &[
            (LightType::Directional, "directional"),
            (LightType::Point, "point"),
            (LightType::Spot, "spot"),
        ],
    );
    ui.horizontal(|ui| {
        changed |= crate::hemisphere::drag_direction(
            ui,
            &mut light.polar_deg,
            &mut light.azimuth_deg,
            90.0,
        );
        ui.vertical(|ui| {
            changed |= ui
                .add(egui::Slider::new(&mut light.polar_deg, 0.0..=90.0).text("polar °"))
                .changed();
            changed |= ui
                .add(egui::Slider::new(&mut light.azimuth_deg, 0.0..=360.0).text("azimuth °"))
                .changed();
            changed |= ui
                .add(egui::Slider::new(&mut light.intensity, 0.0..=10.0).text("intensity"))
                .changed();
            if light.kind != LightType::Directional {
                changed |= ui
                    .add(egui::Slider::new(&mut light.distance, 0.5..=10.0).text("distance"))
                    .changed();
            }
            if light.kind == LightType::Spot {
                changed |= ui
                    .add(egui::Slider::new(&mut light.cone_deg, 2.0..=80.0).text("cone °"))
                    .changed();
            }
            ui.horizontal(|ui| {
                ui.label("colour");
                changed |= ui.color_edit_button_rgb(&mut light.color).changed();
            });
        });
    });
    changed
}

/// The environment's controls (which one is chosen in the menu). Returns true when anything
/// changed.
fn environment_controls(ui: &mut egui::Ui, e: &mut EnvironmentSettings) -> bool {
    ui.label(format!("Environment: {}", e.choice.label()));
    if e.choice == EnvironmentChoice::None {
        ui.label("(choose one in the Environment menu)");
        return false;
    }
    let mut changed = false;
    let light = &mut e.light;
    changed |= ui
        .add(egui::Slider::new(&mut light.rotation_deg, -180.0..=180.0).text("rotation °"))
        .changed();
    changed |= ui
        .add(
            egui::Slider::new(&mut light.intensity, 0.0..=8.0)
                .logarithmic(true)
                .text("intensity"),
        )
        .changed();
    changed |= ui.checkbox(&mut e.background, "background").changed();
    if e.background {
        changed |= ui
            .add(egui::Slider::new(&mut e.background_lod, 0.0..=8.0).text("background blur"))
            .changed();
    }
    let before = light.mode;
    ui.horizontal(|ui| {
        ui.radio_value(&mut light.mode, EnvironmentMode::Exact, "exact");
        let progressive = matches!(light.mode, EnvironmentMode::Progressive { .. });
        if ui.radio(progressive, "progressive").clicked() && !progressive {
            light.mode = EnvironmentMode::Progressive { per_frame: 4 };
        }
        ui.radio_value(&mut light.mode, EnvironmentMode::Fitted, "fitted")
            .on_hover_text("the sun as a light and a quadratic for the rest: fast, approximate");
    });
    if let EnvironmentMode::Progressive { per_frame } = &mut light.mode {
        ui.add(egui::Slider::new(per_frame, 1..=32).text("directions / frame"));
    }
    changed | (light.mode != before)
}

/// Light and sampling controls. Returns true when anything changed.
pub fn controls(ui: &mut egui::Ui, s: &mut ViewerSettings) -> bool {
    let mut changed = environment_controls(ui, &mut s.environment);
    ui.separator();
    let mut remove = None;
    for (i, light) in s.lights.iter_mut().enumerate() {
        changed |= light_controls(ui, i, light);
        if i > 0 && ui.button(format!("Remove light {}", i + 1)).clicked() {
            remove = Some(i);
        }
        ui.separator();
    }
    if let Some(i) = remove {
        s.lights.remove(i);
        changed = true;
    }
    if s.lights.len() < render::gpu_data::MAX_LIGHTS && ui.button("Add light").clicked() {
        s.lights.push(LightSettings {
            azimuth_deg: 230.0,
            intensity: 0.5,
            ..Default::default()
        });
        changed = true;
    }
    ui.separator();
    ui.label("Sampling");
    let sampling = &mut s.options.sampling;
    let axis = [
        (AngularMode::Nearest, "nearest"),
        (AngularMode::Interpolated, "interpolated"),
    ];
    changed |= combo(ui, "view axis", &mut sampling.view, &axis);
    changed |= combo(ui, "light axis", &mut sampling.light, &axis);
    changed |= combo(
        ui,
        "spatial",
        &mut sampling.spatial,
        &[
            (SpatialFilter::Nearest, "nearest"),
            (SpatialFilter::Bilinear, "bilinear"),
            (SpatialFilter::Trilinear, "trilinear (mip)"),
        ],
    );
    let horizon = [
        (HorizonPolicy::Clamp, "clamp"),
        (HorizonPolicy::Fade, "fade"),
    ];
    changed |= combo(
        ui,
        "lights past the last ring",
        &mut sampling.light_horizon,
        &horizon,
    );
    changed |= combo(
        ui,
        "views past the last ring",
        &mut sampling.view_horizon,
        &horizon,
    );
    let o = &mut s.options;
    changed |= ui
        .add(
            egui::Slider::new(
                &mut o.tap_threshold,
                0.0..=btf_core::angular_map::MAX_TAP_THRESHOLD,
            )
            .text("tap threshold τ"),
        )
        .on_hover_text(
            "0: exact interpolation. Above 0, taps lighter than τ drop out (fewer texture \
             fetches, a measured error: docs/tradeoff)",
        )
        .changed();
    changed |= ui
        .checkbox(&mut o.simple_view_vector, "simple view vector (thesis)")
        .changed();
    changed |= combo(
        ui,
        "tone map",
        &mut o.tone_map,
        &[
            (ToneMap::None, "none"),
            (ToneMap::HejlBurgessDawson, "filmic (thesis)"),
            (ToneMap::AcesFitted, "ACES"),
        ],
    );
    changed |= ui
        .add(
            egui::Slider::new(&mut o.exposure, 0.05..=8.0)
                .logarithmic(true)
                .text("exposure"),
        )
        .changed();
    changed |= combo(
        ui,
        "slices on the GPU",
        &mut s.block_format,
        &[
            (None, "as stored"),
            (Some(BlockFormat::Bc1), "BC1 (8-bit)"),
            (Some(BlockFormat::Bc7), "BC7 (8-bit)"),
            (Some(BlockFormat::Bc6h), "BC6H (HDR)"),
        ],
    );
    let o = &mut s.options;
    let mut msaa = o.msaa_samples > 1;
    if ui.checkbox(&mut msaa, "MSAA 4x").changed() {
        o.msaa_samples = if msaa { 4 } else { 1 };
        changed = true;
    }
    changed
}

/// FPS, CPU and GPU time, and a plot of the frame intervals.
pub fn stats(ui: &mut egui::Ui, history: &FrameHistory) {
    let last = history.samples.back().copied().unwrap_or_default();
    ui.label(format!("FPS {:.1}", history.fps()));
    ui.label(format!("CPU {:.2} ms", last.cpu_ms));
    match last.gpu_ms {
        Some(g) => ui.label(format!("GPU {g:.2} ms (timestamps)")),
        None => ui.label("GPU time: no timestamp queries on this adapter"),
    };
    let (rect, _) = ui.allocate_exact_size(
        Vec2::new(ui.available_width().min(260.0), 60.0),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, Color32::from_gray(24));
    let max = history
        .samples
        .iter()
        .map(|s| s.interval_ms)
        .fold(1.0, f64::max);
    let n = history.samples.len().max(2);
    let points: Vec<egui::Pos2> = history
        .samples
        .iter()
        .enumerate()
        .map(|(i, s)| {
            egui::pos2(
                rect.left() + rect.width() * i as f32 / (n - 1) as f32,
                rect.bottom() - rect.height() * (s.interval_ms / max) as f32,
            )
        })
        .collect();
    painter.add(egui::Shape::line(
        points,
        egui::Stroke::new(1.5, Color32::LIGHT_GREEN),
    ));
    painter.text(
        rect.left_top(),
        egui::Align2::LEFT_TOP,
        format!("{max:.0} ms"),
        egui::FontId::monospace(10.0),
        Color32::GRAY,
    );
}

/// With several image BTFs in the scene: each one's share of the one budget, the slices it
/// holds and how many it draws by stand-ins beyond its share (the shown one's details follow).
pub fn scene_budget(ui: &mut egui::Ui, drawn: &[(String, ResidencyReport)]) {
    if drawn.len() < 2 {
        return;
    }
    let mib = |b: u64| b as f64 / 1048576.0;
    let total: u64 = drawn.iter().map(|(_, r)| r.budget_bytes).sum();
    ui.label(format!(
        "{} measured materials share {:.1} MiB:",
        drawn.len(),
        mib(total)
    ));
    egui::Grid::new("scene budget")
        .striped(true)
        .show(ui, |ui| {
            for h in ["material", "share", "held", "stand-ins", "loading"] {
                ui.label(h);
            }
            ui.end_row();
            for (name, r) in drawn {
                ui.label(name);
                ui.label(format!("{:.1} MiB", mib(r.budget_bytes)));
                ui.label(format!("{} slices", r.resident_lights.len()));
                let stood_in = format!("{}", r.over_budget);
                if r.over_budget > 0 {
                    ui.colored_label(Color32::YELLOW, stood_in);
                } else {
                    ui.label(stood_in);
                }
                ui.label(format!("{}", r.pending));
                ui.end_row();
            }
        });
    ui.separator();
}

/// Resident bytes against the full material, and which slices are loaded.
pub fn residency(ui: &mut egui::Ui, report: Option<&ResidencyReport>, lights: usize) {
    let Some(r) = report else {
        ui.label("No BTF material in this scene.");
        return;
    };
    let mib = |b: u64| b as f64 / 1048576.0;
    ui.label(format!(
        "{} of {lights} light slices resident",
        r.resident_lights.len()
    ));
    ui.label(format!(
        "{:.1} MiB of {:.1} MiB on the GPU as {} ({:.1} %)",
        mib(r.resident_bytes),
        mib(r.full_bytes),
        r.gpu_encoding,
        100.0 * r.resident_bytes as f64 / r.full_bytes.max(1) as f64
    ));
    // Factors have no slices and no mips: only image materials have a resident resolution.
    if !r.gpu_encoding.is_factorised() {
        let (w, h) = r.resident_image_size;
        ui.label(format!(
            "images resident at {w}x{h} (mip level {}: what the view needs)",
            r.base_level
        ));
    }
    ui.label(format!(
        "budget: {} slots, {} loading, {} over budget",
        r.capacity, r.pending, r.over_budget
    ));
    if !r.failed.is_empty() {
        ui.colored_label(Color32::LIGHT_RED, format!("failed: {:?}", r.failed));
    }
    // One square per light slice, in storage order.
    let cols = (lights as f32).sqrt().ceil().max(1.0) as usize;
    let size = 9.0;
    let (rect, _) = ui.allocate_exact_size(
        Vec2::new(cols as f32 * size, lights.div_ceil(cols) as f32 * size),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    for l in 0..lights {
        let (c, row) = (l % cols, l / cols);
        let cell = egui::Rect::from_min_size(
            rect.min + Vec2::new(c as f32 * size, row as f32 * size),
            Vec2::splat(size - 1.0),
        );
        let resident = r.resident_lights.contains(&(l as u32));
        painter.rect_filled(
            cell,
            1.0,
            if resident {
                Color32::from_rgb(90, 200, 90)
            } else {
                Color32::from_gray(50)
            },
        );
    }
    match &r.environment {
        Some(e @ EnvironmentLight::Unlit(Unlit::ImageBtf { .. })) => {
            ui.label(format!("environment: {e}; factorise the material"));
        }
        Some(e) => {
            ui.label(format!("environment: {e}"));
        }
        None => {}
    }
    ui.label(format!("resident: {:?}", r.resident_lights));
}

/// The clicked pixel's directions, chosen measured directions and weights, hemisphere plots, and
/// the first light slice's atlas with the sampled cells highlighted.
pub fn inspector(
    ui: &mut egui::Ui,
    inspection: Option<&Inspection>,
    atlas: Option<&egui::TextureHandle>,
) {
    let Some(i) = inspection else {
        ui.label("Click a pixel of the image to inspect its lookup.");
        return;
    };
    ui.label(format!(
        "pixel {:?}, uv ({:.4}, {:.4})",
        i.pixel, i.uv[0], i.uv[1]
    ));
    ui.label(format!(
        "light: polar {:.2}°, azimuth {:.2}°",
        i.light.polar_deg(),
        i.light.azimuth_deg()
    ));
    ui.label(format!(
        "view: polar {:.2}°, azimuth {:.2}°",
        i.view.polar_deg(),
        i.view.azimuth_deg()
    ));
    let sum = |w: &[(u32, f32)]| w.iter().map(|(_, x)| x).sum::<f32>();
    ui.label(format!(
        "light weights (sum {:.4}): {:?}",
        sum(&i.light_weights),
        i.light_weights
    ));
    ui.label(format!(
        "view weights (sum {:.4}): {:?}",
        sum(&i.view_weights),
        i.view_weights
    ));
    ui.label(format!("horizon scale {:.3}", i.scale));
    ui.label(format!(
        "radiance (GPU, linear): {:.4} {:.4} {:.4}",
        i.radiance[0], i.radiance[1], i.radiance[2]
    ));
    ui.horizontal(|ui| {
        ui.vertical(|ui| {
            ui.label("light layout");
            crate::hemisphere::plot_weights(ui, &i.light_layout, &i.light_weights, i.light, 150.0);
        });
        ui.vertical(|ui| {
            ui.label("view layout");
            crate::hemisphere::plot_weights(ui, &i.view_layout, &i.view_weights, i.view, 150.0);
        });
    });
    if let (Some(tex), Some((light, _))) = (atlas, i.light_weights.first()) {
        ui.label(format!(
            "atlas of light slice {light}, sampled view cells outlined"
        ));
        let grid = i.view_layout.atlas_grid();
        let size = Vec2::splat(ui.available_width().min(300.0));
        let response = ui.image(egui::load::SizedTexture::new(tex.id(), size));
        let painter = ui.painter_at(response.rect);
        for (view, weight) in &i.view_weights {
            if let Some(cell) = grid.cell(*view) {
                let (cw, ch) = (size.x / grid.columns as f32, size.y / grid.rows as f32);
                let min = response.rect.min
                    + Vec2::new(
                        cell.column as f32 * cw,
                        (grid.rows - 1 - cell.row_from_bottom) as f32 * ch,
                    );
                let r = egui::Rect::from_min_size(min, Vec2::new(cw, ch));
                painter.rect_stroke(
                    r,
                    0.0,
                    egui::Stroke::new(1.0 + 3.0 * weight, Color32::from_rgb(255, 170, 0)),
                    egui::StrokeKind::Inside,
                );
            }
        }
    }
}

/// A log line.
#[derive(Clone, Debug, PartialEq)]
pub struct LogLine {
    /// Error, warning or info.
    pub level: log::Level,
    /// The message.
    pub message: String,
}

/// The log, newest last.
pub fn log_panel(ui: &mut egui::Ui, lines: &[LogLine]) {
    if lines.is_empty() {
        ui.label("No problems.");
    }
    egui::ScrollArea::vertical()
        .stick_to_bottom(true)
        .max_height(160.0)
        .show(ui, |ui| {
            for l in lines {
                let color = match l.level {
                    log::Level::Error => Color32::LIGHT_RED,
                    log::Level::Warn => Color32::YELLOW,
                    _ => Color32::LIGHT_GRAY,
                };
                ui.colored_label(color, &l.message);
            }
        });
}
