//! The BTF Visualizer window: menus (File, Scenes, Materials, View), the rendered image in the
//! central panel (orbit with the right mouse button, zoom with the wheel, W/A/S/D rotate, click to
//! inspect a pixel, drop a mesh or a material folder on it), the panels around it, and Esc to quit.
//!
//! The renderer draws on its own device and the image is read back into an egui texture, which
//! works the same in the window and in UI tests. Slices stream in: the first frame shows at once
//! with what is resident, and the image fills in as the loader finishes slices.

use crate::file_dialog::{FileDialog, Pick};
use crate::materials::{MaterialChoice, MaterialLibrary};
use crate::panels::{self, FrameHistory, FrameSample, Inspection, LogLine};
use crate::settings::ViewerSettings;
use btf_core::synth::MaterialKind;
use btf_core::{Dir, SampleOptions};
use glam::Vec3;
use render::demo::DemoScene;
use render::{BtfMaterial, Material, OutputMode, PixelData, Renderer};
use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Which panels are open.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Panels {
    /// Light and sampling controls.
    pub controls: bool,
    /// FPS and frame times.
    pub stats: bool,
    /// Resident slices.
    pub residency: bool,
    /// The pixel inspector.
    pub inspector: bool,
    /// The log.
    pub log: bool,
}

impl Default for Panels {
    fn default() -> Self {
        Panels {
            controls: true,
            stats: true,
            residency: true,
            inspector: true,
            log: true,
        }
    }
}

/// The application state.
pub struct ViewerApp {
    /// What is shown.
    pub settings: ViewerSettings,
    library: MaterialLibrary,
    renderer: Option<Renderer>,
    image: Option<egui::TextureHandle>,
    image_size: [u32; 2],
    dirty: bool,
    /// Frame timings.
    pub history: FrameHistory,
    last_frame: Option<Instant>,
    /// Log lines (renderer errors, files that failed to load).
    pub log: Vec<LogLine>,
    logged: HashSet<String>,
    /// The last inspected pixel.
    pub inspection: Option<Inspection>,
    atlas: Option<(u32, egui::TextureHandle)>,
    dialog: Option<FileDialog>,
    /// Open panels.
    pub panels: Panels,
    /// Set by Esc or File > Close.
    pub quit: bool,
    /// Render every frame (for FPS measurements) instead of only on change.
    pub continuous: bool,
    material: Option<Arc<BtfMaterial>>,
    /// The shown material's id (image or factorised), for the residency panel.
    material_id: Option<u64>,
    started: Instant,
    /// Time from start to the first frame with every needed slice resident.
    pub first_complete_frame: Option<f64>,
}

impl ViewerApp {
    /// A viewer on `settings`, caching built-in materials under `cache_root`.
    pub fn new(settings: ViewerSettings, cache_root: PathBuf) -> ViewerApp {
        ViewerApp::with_library(settings, MaterialLibrary::new(cache_root))
    }

    /// A viewer with a given material library.
    pub fn with_library(settings: ViewerSettings, library: MaterialLibrary) -> ViewerApp {
        let mut app = ViewerApp {
            settings,
            library,
            renderer: None,
            image: None,
            image_size: [0, 0],
            dirty: true,
            history: FrameHistory::default(),
            last_frame: None,
            log: Vec::new(),
            logged: HashSet::new(),
            inspection: None,
            atlas: None,
            dialog: None,
            panels: Panels::default(),
            quit: false,
            continuous: false,
            material: None,
            material_id: None,
            started: Instant::now(),
            first_complete_frame: None,
        };
        match Renderer::headless() {
            Ok(mut r) => {
                app.note(
                    log::Level::Info,
                    format!("adapter: {}", r.context().describe()),
                );
                // The image is read back every frame anyway, so waiting for timestamps costs nothing.
                r.measure_gpu_time = r.context().timestamps;
                app.renderer = Some(r);
            }
            Err(e) => app.note(log::Level::Error, e.to_string()),
        }
        app
    }

    /// Adds a log line (each distinct message once).
    pub fn note(&mut self, level: log::Level, message: String) {
        if self.logged.insert(message.clone()) {
            self.log.push(LogLine { level, message });
        }
    }

    /// Changes the scene or material (the next frame shows it).
    pub fn set_scene(&mut self, scene: DemoScene) {
        self.settings.scene = scene;
        self.changed();
    }

    /// Changes the material.
    pub fn set_material(&mut self, material: MaterialChoice) {
        self.settings.material = material;
        self.changed();
    }

    fn changed(&mut self) {
        self.dirty = true;
        self.inspection = None;
        self.atlas = None;
    }

    /// Size of the rendered image, pixels.
    pub fn image_size(&self) -> [u32; 2] {
        self.image_size
    }

    /// The residency of the shown material, if any.
    pub fn residency(&self) -> Option<render::btf_gpu::ResidencyReport> {
        self.renderer.as_ref()?.residency(self.material_id?)
    }

    /// Renders the scene at `w x h` into the image texture.
    pub fn render(&mut self, ctx: &egui::Context, w: u32, h: u32) {
        let (scene, problems) = self.settings.scene(&mut self.library);
        for p in problems {
            self.note(log::Level::Error, p);
        }
        self.material = scene.objects.iter().find_map(|o| match &o.material {
            Material::Btf(m) => Some(m.clone()),
            _ => None,
        });
        self.material_id = scene.objects.iter().find_map(|o| match &o.material {
            Material::Btf(m) => Some(m.id()),
            Material::Factored(m) => Some(m.id()),
            _ => None,
        });
        let Some(renderer) = self.renderer.as_mut() else {
            return;
        };
        let start = Instant::now();
        let result = renderer.render_image(&scene, w, h, OutputMode::Display, false);
        let cpu_ms = start.elapsed().as_secs_f64() * 1e3;
        let entries = renderer.take_log();
        for e in entries {
            self.note(e.level, e.message);
        }
        match result {
            Ok(pixels) => {
                if let PixelData::Rgba8(bytes) = &pixels.data {
                    let image =
                        egui::ColorImage::from_rgba_unmultiplied([w as usize, h as usize], bytes);
                    match &mut self.image {
                        Some(t) => t.set(image, egui::TextureOptions::NEAREST),
                        None => {
                            self.image = Some(ctx.load_texture(
                                "render",
                                image,
                                egui::TextureOptions::NEAREST,
                            ))
                        }
                    }
                }
                let now = Instant::now();
                let interval_ms = self
                    .last_frame
                    .map(|t| (now - t).as_secs_f64() * 1e3)
                    .unwrap_or(cpu_ms);
                self.last_frame = Some(now);
                self.history.push(FrameSample {
                    interval_ms,
                    cpu_ms,
                    gpu_ms: pixels.stats.gpu_ms,
                });
            }
            Err(e) => self.note(log::Level::Error, format!("render failed: {e}")),
        }
        self.image_size = [w, h];
        let pending = self.residency().map(|r| r.pending).unwrap_or(0);
        if pending > 0 {
            ctx.request_repaint();
        } else {
            self.dirty = false;
            if self.first_complete_frame.is_none() {
                self.first_complete_frame = Some(self.started.elapsed().as_secs_f64());
            }
        }
    }

    /// Inspects pixel `(x, y)` of the current image: its tangent-frame directions and the
    /// measured directions and weights the lookup uses.
    pub fn inspect(&mut self, x: u32, y: u32) {
        let [w, h] = self.image_size;
        let (Some(_), Some(material)) = (self.renderer.as_ref(), self.material.clone()) else {
            self.inspection = None;
            return;
        };
        if x >= w || y >= h {
            return;
        }
        let (scene, _) = self.settings.scene(&mut self.library);
        let renderer = self.renderer.as_mut().expect("checked above");
        let mut read = |mode| {
            renderer
                .render_image(&scene, w, h, mode, false)
                .map(|p| p.get(x, y))
        };
        let (uv, l, v) = match (
            read(OutputMode::UvLod),
            read(OutputMode::LightInTangent),
            read(OutputMode::ViewInTangent),
        ) {
            (Ok(uv), Ok(l), Ok(v)) => (uv, l, v),
            _ => return,
        };
        if uv[3] < 0.5 {
            self.inspection = None;
            self.note(
                log::Level::Info,
                format!("pixel ({x}, {y}) shows no object"),
            );
            return;
        }
        let Ok(btf) = btf_core::Btf::new(material.info().clone()) else {
            return;
        };
        let o = self.settings.options;
        let options = SampleOptions {
            view: o.view_mode,
            light: o.light_mode,
            spatial: btf_core::SpatialFilter::Bilinear,
            view_horizon: o.view_horizon,
            light_horizon: o.light_horizon,
        };
        let (ld, vd) = (
            Dir::new(Vec3::new(l[0], l[1], l[2])),
            Dir::new(Vec3::new(v[0], v[1], v[2])),
        );
        let weights = btf_core::sampler::sample_weights(&btf, ld, vd, &options);
        let mut light_weights: Vec<(u32, f32)> = weights.light.iter().collect();
        light_weights.sort_by(|a, b| b.1.total_cmp(&a.1));
        let view_weights: Vec<(u32, f32)> = weights.view.iter().collect();
        self.inspection = Some(Inspection {
            pixel: (x, y),
            uv: [uv[0] * material.uv_scale, uv[1] * material.uv_scale],
            light: ld.spherical(),
            view: vd.spherical(),
            light_weights,
            view_weights,
            scale: weights.scale,
            layouts: (btf.light_layout().clone(), btf.view_layout().clone()),
        });
        self.atlas = None;
    }

    fn atlas_texture(&mut self, ctx: &egui::Context) -> Option<egui::TextureHandle> {
        let light = self.inspection.as_ref()?.light_weights.first()?.0;
        if let Some((l, t)) = &self.atlas
            && *l == light
        {
            return Some(t.clone());
        }
        let material = self.material.clone()?;
        let slice = match material.source.load_slice(light) {
            Ok(s) => s,
            Err(e) => {
                self.note(log::Level::Error, e.to_string());
                return None;
            }
        };
        let grid = self.inspection.as_ref()?.layouts.1.atlas_grid();
        let atlas = btf_core::package::slice_to_atlas(&slice, grid);
        let (w, h) = (atlas.width as usize, atlas.height as usize);
        let rgba: Vec<u8> = (0..w * h)
            .flat_map(|i| {
                let c = [0, 1, 2].map(|k| atlas.data.linear(i * 3 + k));
                let [r, g, b] = btf_core::tonemap::ToneMap::None
                    .apply(c, 1.0)
                    .map(|x| (x * 255.0).round() as u8);
                [r, g, b, 255]
            })
            .collect();
        let texture = ctx.load_texture(
            "atlas",
            egui::ColorImage::from_rgba_unmultiplied([w, h], &rgba),
            egui::TextureOptions::LINEAR,
        );
        self.atlas = Some((light, texture.clone()));
        Some(texture)
    }

    /// A folder or a `.btf` file is a material, anything else a mesh.
    fn open_path(&mut self, path: PathBuf) {
        if path.is_dir()
            || path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("btf"))
        {
            self.set_material(MaterialChoice::Path(path));
        } else {
            self.set_scene(DemoScene::Custom(path));
        }
    }

    fn menus(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open mesh...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Mesh));
                }
                if ui.button("Open material...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Material));
                }
                if ui.button("Close").clicked() {
                    self.quit = true;
                }
            });
            ui.menu_button("Scenes", |ui| {
                for (label, scene) in [
                    ("Default PBR", DemoScene::Pbr),
                    ("Plane", DemoScene::Plane),
                    ("Object", DemoScene::Object),
                ] {
                    if ui.button(label).clicked() {
                        self.set_scene(scene);
                    }
                }
                if ui.button("Custom...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Mesh));
                }
            });
            ui.menu_button("Materials", |ui| {
                for kind in MaterialKind::ALL {
                    if ui.button(kind.to_string()).clicked() {
                        self.set_material(MaterialChoice::Builtin(kind));
                    }
                }
                if ui.button("Open material...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Material));
                }
            });
            ui.menu_button("View", |ui| {
                let p = &mut self.panels;
                ui.checkbox(&mut p.controls, "Light & sampling");
                ui.checkbox(&mut p.stats, "Stats");
                ui.checkbox(&mut p.residency, "Residency");
                ui.checkbox(&mut p.inspector, "Inspector");
                ui.checkbox(&mut p.log, "Log");
            });
            ui.separator();
            ui.label(format!(
                "{} · {}",
                self.settings.scene.name(),
                self.settings.material.label()
            ));
        });
    }

    fn keyboard(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (esc, a, d, w, s) = ctx.input(|i| {
            (
                i.key_pressed(egui::Key::Escape),
                i.key_down(egui::Key::A),
                i.key_down(egui::Key::D),
                i.key_down(egui::Key::W),
                i.key_down(egui::Key::S),
            )
        });
        if esc {
            self.quit = true;
        }
        let step = 6.0;
        let (dx, dy) = (
            (d as i32 - a as i32) as f32 * step,
            (w as i32 - s as i32) as f32 * step,
        );
        if dx != 0.0 || dy != 0.0 {
            self.settings.camera.orbit(dx, dy);
            self.dirty = true;
            ctx.request_repaint();
        }
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .filter(|p| !p.as_os_str().is_empty())
                .collect()
        });
        for path in dropped {
            self.open_path(path);
        }
    }

    fn central(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        let available = ui.available_size();
        let ppp = ctx.pixels_per_point();
        let (w, h) = (
            ((available.x * ppp) as u32).clamp(16, 4096),
            ((available.y * ppp) as u32).clamp(16, 4096),
        );
        if self.renderer.is_none() {
            ui.colored_label(egui::Color32::LIGHT_RED, "No GPU adapter: see the log.");
            return;
        }
        if self.dirty || self.continuous || [w, h] != self.image_size {
            self.render(&ctx, w, h);
            if self.continuous {
                ctx.request_repaint();
            }
        }
        let Some(texture) = self.image.clone() else {
            return;
        };
        let response = ui.add(
            egui::Image::new(egui::load::SizedTexture::new(texture.id(), available))
                .sense(egui::Sense::click_and_drag()),
        );
        if response.dragged_by(egui::PointerButton::Secondary) {
            let d = response.drag_delta();
            self.settings.camera.orbit(d.x, d.y);
            self.dirty = true;
        }
        if response.hovered() {
            let scroll = ctx.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.settings.camera.zoom(scroll / 50.0);
                self.dirty = true;
            }
        }
        if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            let local = (p - response.rect.min) * ppp;
            self.inspect(local.x.max(0.0) as u32, local.y.max(0.0) as u32);
        }
        let pending = self.residency().map(|r| r.pending).unwrap_or(0);
        if pending > 0 {
            ui.painter().text(
                response.rect.left_top() + egui::vec2(8.0, 8.0),
                egui::Align2::LEFT_TOP,
                format!("loading {pending} light slices..."),
                egui::FontId::proportional(14.0),
                egui::Color32::YELLOW,
            );
        }
    }

    /// Draws the whole window into `ui`.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.keyboard(&ctx);
        if let Some(dialog) = &mut self.dialog
            && let Some(result) = dialog.show(&ctx)
        {
            self.dialog = None;
            if let Some(path) = result {
                self.open_path(path);
            }
        }
        egui::Panel::top("menu").show(ui, |ui| self.menus(ui));
        if self.panels.log {
            egui::Panel::bottom("log").resizable(true).show(ui, |ui| {
                ui.heading("Log");
                panels::log_panel(ui, &self.log);
            });
        }
        if self.panels.controls {
            egui::Panel::left("controls")
                .resizable(true)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| {
                        ui.heading("Light & sampling");
                        if panels::controls(ui, &mut self.settings) {
                            self.dirty = true;
                        }
                    });
                });
        }
        if self.panels.stats || self.panels.residency || self.panels.inspector {
            let report = self.residency();
            let lights = self
                .material
                .as_ref()
                .and_then(|m| btf_core::Layout::new(m.info().light_layout.clone()).ok())
                .map(|l| l.len())
                .unwrap_or(0);
            let atlas = if self.panels.inspector {
                self.atlas_texture(&ctx)
            } else {
                None
            };
            egui::Panel::right("info")
                .resizable(true)
                .default_size(330.0)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| {
                        if self.panels.stats {
                            egui::CollapsingHeader::new("Stats")
                                .default_open(true)
                                .show(ui, |ui| panels::stats(ui, &self.history));
                        }
                        if self.panels.residency {
                            egui::CollapsingHeader::new("Residency")
                                .default_open(true)
                                .show(ui, |ui| panels::residency(ui, report.as_ref(), lights));
                        }
                        if self.panels.inspector {
                            egui::CollapsingHeader::new("Inspector")
                                .default_open(true)
                                .show(ui, |ui| {
                                    panels::inspector(ui, self.inspection.as_ref(), atlas.as_ref())
                                });
                        }
                    });
                });
        }
        egui::CentralPanel::default().show(ui, |ui| self.central(ui));
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        ViewerApp::ui(self, ui);
        if self.quit {
            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }
}
