//! The BTF Visualizer window: menus (File, Scenes, Materials, View), the rendered image in the
//! central panel (orbit with the right mouse button, zoom with the wheel, W/A/S/D rotate, click to
//! inspect a pixel, drop a mesh or a material folder on it), the panels around it, and Esc to quit.
//!
//! In the window the renderer draws on eframe's own device into a texture that egui shows as it is
//! (no second device, no readback); without one (UI tests) it renders on a headless device and
//! each frame is read back into an egui texture. Slices stream in: the first frame shows at once
//! with what is resident, and the image fills in as the loader finishes slices. The pixel
//! inspector reads back only the pixel it shows, from one single-pixel pass (collected on a later
//! frame in a browser, which cannot wait for the GPU).

mod canvas;
mod input;

use crate::error::ViewerError;
use crate::file_dialog::FileDialog;
use crate::materials::{MaterialChoice, MaterialLibrary};
use crate::panels::{self, FrameHistory, FrameSample, Inspection, LogLine};
use crate::settings::{EnvironmentChoice, ViewerSettings};
use btf_core::Dir;
use btf_core::environment::EnvironmentMode;
use canvas::{Canvas, TARGET_FORMAT, native_target};
use eframe::egui_wgpu;
use render::demo::DemoScene;
use render::notes::{Note, Unlit};
use render::{GpuTiming, Material, OutputMode, PixelData, RenderTarget, Renderer};
use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::Arc;
// std's Instant panics in a browser; web-time is std's own on native targets.
use web_time::Instant;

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

/// Frames progressive mode accumulates before it stops drawing (the mean is exact once every
/// light direction has been taken equally often: 81 frames at one a frame for UTIA's 81).
pub const PROGRESSIVE_FRAMES: u32 = 256;

/// The application state.
pub struct ViewerApp {
    /// What is shown.
    pub settings: ViewerSettings,
    library: MaterialLibrary,
    renderer: Option<Renderer>,
    canvas: Canvas,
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
    /// The pixel being inspected, while the GPU's answer is on its way.
    pending_inspection: Option<((u32, u32), render::PendingInspection)>,
    atlas: Option<(u32, egui::TextureHandle)>,
    dialog: Option<FileDialog>,
    /// Open panels.
    pub panels: Panels,
    /// Set by Esc or File > Close.
    pub quit: bool,
    /// Render every frame (for FPS measurements) instead of only on change.
    pub continuous: bool,
    /// Only the rendered image, filling the window: no menus or panels (the web page's `?bare`,
    /// which the browser test compares with the native renderer's image).
    pub bare: bool,
    /// Files dropped on the web page, whose bytes the page reads asynchronously and hands to
    /// [`ViewerApp::open_bytes`].
    #[cfg(target_arch = "wasm32")]
    pub dropped: Vec<egui::DroppedFileHandle>,
    /// The shown BTF material (image or factorised), for the residency panel and the inspector.
    shown: Option<Shown>,
    /// The camera of the last frame drawn (where the orbit camera starts from a scene's own).
    shown_camera: render::Camera,
    started: Instant,
    /// Time from start to the first frame with every needed slice resident (and, under an
    /// environment, the image material's factorised form in place).
    pub first_complete_frame: Option<f64>,
}

/// The BTF material on screen, as the inspector reads it: its GPU id, its slices (an image
/// material's source, or a factorised one's reconstruction) and its tiling.
#[derive(Clone)]
struct Shown {
    id: render::MaterialId,
    source: Arc<dyn btf_core::SliceSource + Send + Sync>,
    uv_scale: f32,
}

impl Shown {
    fn of(material: &Material) -> Option<Shown> {
        match material {
            Material::Btf(m) => Some(Shown {
                id: m.id(),
                source: m.source.clone(),
                uv_scale: m.uv_scale,
            }),
            Material::Factorised(m) => Some(Shown {
                id: m.id(),
                source: m.btf.clone(),
                uv_scale: m.uv_scale,
            }),
            _ => None,
        }
    }
}

impl ViewerApp {
    /// A viewer in eframe's window, drawing on its device (`render_state`; without one, on a
    /// headless device).
    pub fn in_window(
        settings: ViewerSettings,
        library: MaterialLibrary,
        render_state: Option<egui_wgpu::RenderState>,
    ) -> ViewerApp {
        let Some(state) = render_state else {
            return ViewerApp::with_library(settings, library);
        };
        let ctx = render::GpuContext::wrap(
            state.adapter.clone(),
            state.device.clone(),
            state.queue.clone(),
        );
        let mut renderer = Renderer::new(ctx);
        // Never waits: the stats show the latest GPU time that has come back.
        renderer.gpu_timing = GpuTiming::Latest;
        let canvas = Canvas::Native {
            render_state: Box::new(state),
            target: None,
        };
        ViewerApp::build(settings, library, Ok(renderer), canvas)
    }

    /// A viewer on a headless device, with a given material library (UI tests).
    pub fn with_library(settings: ViewerSettings, library: MaterialLibrary) -> ViewerApp {
        let renderer = Renderer::headless().map(|mut r| {
            // The image is read back every frame anyway, so waiting for timestamps costs nothing.
            r.gpu_timing = GpuTiming::Blocking;
            r
        });
        ViewerApp::build(
            settings,
            library,
            renderer,
            Canvas::Readback { image: None },
        )
    }

    fn build(
        settings: ViewerSettings,
        library: MaterialLibrary,
        renderer: Result<Renderer, render::RenderError>,
        canvas: Canvas,
    ) -> ViewerApp {
        let mut app = ViewerApp {
            settings,
            library,
            renderer: None,
            canvas,
            image_size: [0, 0],
            dirty: true,
            history: FrameHistory::default(),
            last_frame: None,
            log: Vec::new(),
            logged: HashSet::new(),
            inspection: None,
            pending_inspection: None,
            atlas: None,
            dialog: None,
            panels: Panels::default(),
            quit: false,
            continuous: false,
            bare: false,
            #[cfg(target_arch = "wasm32")]
            dropped: Vec::new(),
            shown: None,
            shown_camera: render::Camera::default(),
            started: Instant::now(),
            first_complete_frame: None,
        };
        match renderer {
            Ok(r) => {
                let device = match app.canvas {
                    Canvas::Native { .. } => "the window's device",
                    Canvas::Readback { .. } => "a headless device",
                };
                app.note(
                    log::Level::Info,
                    format!("adapter: {} ({device})", r.context().describe()),
                );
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
        self.settings.open_scene(scene);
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

    /// The adapter the renderer draws with, in words.
    pub fn adapter_description(&self) -> String {
        self.renderer
            .as_ref()
            .map(|r| r.context().describe())
            .unwrap_or_else(|| "no adapter".into())
    }

    /// Size of the rendered image, pixels.
    pub fn image_size(&self) -> [u32; 2] {
        self.image_size
    }

    /// The texture the renderer draws into on the window's device (for tests and screenshots;
    /// `None` on a headless device).
    pub fn window_target(&self) -> Option<&wgpu::Texture> {
        match &self.canvas {
            Canvas::Native {
                target: Some(t), ..
            } => Some(&t.texture),
            _ => None,
        }
    }

    /// Frames in the progressive mode's mean so far (0 before any).
    pub fn progressive_frames(&self) -> u32 {
        self.renderer.as_ref().map_or(0, |r| r.progressive_frames())
    }

    /// The residency of the shown material, if any.
    pub fn residency(&self) -> Option<render::ResidencyReport> {
        self.renderer.as_ref()?.residency(self.shown.as_ref()?.id)
    }

    /// Renders the scene at `w x h` into the image texture.
    pub fn render(&mut self, ctx: &egui::Context, w: u32, h: u32) {
        let (scene, problems) = self.settings.scene(&mut self.library);
        for p in problems {
            self.note(log::Level::Error, p);
        }
        for (level, message) in self.library.take_notes() {
            self.note(level, message);
        }
        self.shown = scene.objects.iter().find_map(|o| Shown::of(&o.material));
        self.shown_camera = scene.camera;
        let Some(renderer) = self.renderer.as_mut() else {
            return;
        };
        let start = Instant::now();
        let result = match &mut self.canvas {
            Canvas::Native {
                render_state,
                target,
            } => {
                let t = native_target(render_state, target, [w, h]);
                let view = RenderTarget {
                    view: &t.view,
                    format: TARGET_FORMAT,
                    width: w,
                    height: h,
                };
                renderer.render(&scene, &view, OutputMode::Display)
            }
            Canvas::Readback { image } => renderer
                .render_image(&scene, w, h, OutputMode::Display, false)
                .map(|pixels| {
                    if let PixelData::Rgba8(bytes) = &pixels.data {
                        let size = [w as usize, h as usize];
                        let picture = egui::ColorImage::from_rgba_unmultiplied(size, bytes);
                        match image {
                            Some(t) => t.set(picture, egui::TextureOptions::NEAREST),
                            None => {
                                *image = Some(ctx.load_texture(
                                    "render",
                                    picture,
                                    egui::TextureOptions::NEAREST,
                                ))
                            }
                        }
                    }
                    pixels.stats
                }),
        };
        let cpu_ms = start.elapsed().as_secs_f64() * 1e3;
        let entries = renderer.take_log();
        for e in entries {
            // Its advice, to factorise the material, is being taken: the library said so.
            let unlit_image = matches!(
                e.note,
                Note::UnlitByEnvironment {
                    why: Unlit::ImageBtf { .. },
                    ..
                }
            );
            if unlit_image
                && self
                    .library
                    .has_environment_factors(&self.settings.material)
            {
                continue;
            }
            self.note(e.level, log_text(&e.note));
        }
        match result {
            Ok(stats) => {
                let now = Instant::now();
                let interval_ms = self
                    .last_frame
                    .map(|t| (now - t).as_secs_f64() * 1e3)
                    .unwrap_or(cpu_ms);
                self.last_frame = Some(now);
                self.history.push(FrameSample {
                    interval_ms,
                    cpu_ms,
                    gpu_ms: stats.gpu_ms,
                });
            }
            Err(e) => self.note(log::Level::Error, format!("render failed: {e}")),
        }
        self.image_size = [w, h];
        // Every material the frame drew, not only the shown one.
        let pending = self.renderer.as_ref().map_or(0, Renderer::pending_slices);
        // Progressive mode refines while nothing changes, up to PROGRESSIVE_FRAMES frames.
        let progressive = matches!(
            self.settings.environment.light.mode,
            EnvironmentMode::Progressive { .. }
        ) && self.settings.environment.choice != EnvironmentChoice::None;
        let refining = progressive
            && self
                .renderer
                .as_ref()
                .is_some_and(|r| r.progressive_frames() < PROGRESSIVE_FRAMES);
        if pending > 0 || refining {
            ctx.request_repaint();
        } else if self.library.factors_pending(&self.settings.material) {
            // Environment factors are on their way: stay dirty and look again for them soon.
            ctx.request_repaint_after(std::time::Duration::from_millis(250));
        } else {
            self.dirty = false;
            // Complete: the look the window settles on, environment factors included.
            if self.first_complete_frame.is_none() {
                self.first_complete_frame = Some(self.started.elapsed().as_secs_f64());
            }
        }
    }

    /// Inspects pixel `(x, y)` of the current image: what the GPU computed there (one
    /// single-pixel pass: its tangent-frame directions and radiance) and the measured directions
    /// and weights its lookup used (the CPU twin of the shader's, from the same maps and the
    /// resident slices). Natively the result is there when this returns; in a browser it comes
    /// on a later frame ([`ViewerApp::poll_inspection`]).
    pub fn inspect(&mut self, x: u32, y: u32) {
        let [w, h] = self.image_size;
        let (Some(renderer), Some(_)) = (self.renderer.as_mut(), &self.shown) else {
            self.inspection = None;
            return;
        };
        if x >= w || y >= h {
            return;
        }
        let (scene, _) = self.settings.scene(&mut self.library);
        match renderer.start_inspect_pixel(&scene, w, h, x, y) {
            Ok(pending) => self.pending_inspection = Some(((x, y), pending)),
            Err(e) => {
                self.note(log::Level::Error, format!("inspection failed: {e}"));
                return;
            }
        }
        // Natively the answer is waited for now; a browser gives it on a later frame.
        #[cfg(not(target_arch = "wasm32"))]
        if let Err(e) = renderer.context().wait() {
            self.note(log::Level::Error, format!("inspection failed: {e}"));
        }
        self.poll_inspection();
    }

    /// Completes the pending inspection if the GPU's answer is back; true while it is not.
    pub fn poll_inspection(&mut self) -> bool {
        let (Some(renderer), Some(((x, y), pending))) =
            (self.renderer.as_ref(), self.pending_inspection.as_ref())
        else {
            return false;
        };
        // Mapping callbacks fire when the device is polled (natively and on WebGL); a browser's
        // WebGPU answers on its own.
        let _ = renderer.context().device.poll(wgpu::PollType::Poll);
        let Some(result) = pending.try_finish() else {
            return true;
        };
        let (x, y) = (*x, *y);
        self.pending_inspection = None;
        let Some(material) = self.shown.clone() else {
            return false;
        };
        let Some(renderer) = self.renderer.as_ref() else {
            return false;
        };
        let pixel = match result {
            Ok(Some(p)) => p,
            Ok(None) => {
                self.inspection = None;
                self.note(
                    log::Level::Info,
                    format!("pixel ({x}, {y}) shows no object"),
                );
                return false;
            }
            Err(e) => {
                self.note(log::Level::Error, format!("inspection failed: {e}"));
                return false;
            }
        };
        let (Some(maps), Some(report), Ok(btf)) = (
            renderer.lookup_maps(material.id),
            renderer.residency(material.id),
            btf_core::Btf::new(material.source.info().clone()),
        ) else {
            return false;
        };
        let (ld, vd) = (
            Dir::new(pixel.light_in_tangent),
            Dir::new(pixel.view_in_tangent),
        );
        // Exactly the GPU's weights: its maps, its options, its resident slices.
        let weights = btf_core::angular_map::available_weights(
            &maps,
            btf.light_layout(),
            ld,
            vd,
            &self.settings.options.sampling,
            |l| report.resident_lights.binary_search(&l).is_ok(),
        );
        let mut light_weights: Vec<(u32, f32)> = weights.light.iter().collect();
        light_weights.sort_by(|a, b| b.1.total_cmp(&a.1));
        let view_weights: Vec<(u32, f32)> = weights.view.iter().collect();
        self.inspection = Some(Inspection {
            pixel: (x, y),
            uv: [
                pixel.uv_lod.x * material.uv_scale,
                pixel.uv_lod.y * material.uv_scale,
            ],
            light: ld.spherical(),
            view: vd.spherical(),
            light_weights,
            view_weights,
            scale: weights.scale,
            radiance: pixel.radiance.to_array(),
            light_layout: btf.light_layout().clone(),
            view_layout: btf.view_layout().clone(),
        });
        self.atlas = None;
        false
    }

    fn atlas_texture(&mut self, ctx: &egui::Context) -> Option<egui::TextureHandle> {
        let light = self.inspection.as_ref()?.light_weights.first()?.0;
        if let Some((l, t)) = &self.atlas
            && *l == light
        {
            return Some(t.clone());
        }
        let material = self.shown.clone()?;
        let slice = match material.source.load_slice(light) {
            Ok(s) => s,
            Err(e) => {
                self.note(log::Level::Error, e.to_string());
                return None;
            }
        };
        let grid = self.inspection.as_ref()?.view_layout.atlas_grid();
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

    /// Lights the scene by `choice`.
    pub fn set_environment(&mut self, choice: EnvironmentChoice) {
        self.settings.environment.choice = choice;
        self.changed();
    }

    /// A folder, a `.btf` file or a `.zip` archive is a material, an `.hdr` or `.exr` file an
    /// environment, a `.gltf` or `.glb` file a scene, anything else a mesh.
    fn open_path(&mut self, path: PathBuf) {
        if btf_core::environment::is_environment_file(&path) {
            self.set_environment(EnvironmentChoice::Path(path));
        } else if path.is_dir()
            || btf_core::utia_dir::is_zip(&path)
            || path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("btf"))
        {
            self.set_material(MaterialChoice::Path(path));
        } else if path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
        {
            self.set_scene(DemoScene::Gltf(path));
        } else {
            self.set_scene(DemoScene::Custom(path));
        }
    }

    /// A material from a file's bytes (a `.btf` or a Bonn `.zip` archive dropped on the web page
    /// or fetched from a URL); anything else is refused in the log.
    pub fn open_bytes(&mut self, name: &str, bytes: &[u8]) {
        if btf_core::environment::is_environment_file(std::path::Path::new(name)) {
            match self.library.insert_environment_bytes(name, bytes) {
                Ok(choice) => {
                    self.note(log::Level::Info, format!("opened {name}"));
                    self.set_environment(choice);
                }
                Err(e) => self.note(log::Level::Error, e.to_string()),
            }
            return;
        }
        let opened = self.library.insert_bytes(name, bytes);
        self.show_opened(name, opened);
    }

    /// An image package from its files' bytes (fetched by the web page from a URL).
    pub fn open_package(&mut self, name: &str, files: std::collections::HashMap<String, Vec<u8>>) {
        let opened = self.library.insert_package(name, files);
        self.show_opened(name, opened);
    }

    fn show_opened(&mut self, name: &str, opened: Result<MaterialChoice, ViewerError>) {
        match opened {
            Ok(choice) => {
                self.note(log::Level::Info, format!("opened {name}"));
                self.set_material(choice);
            }
            Err(e) => self.note(log::Level::Error, e.to_string()),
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
        let Some(texture) = self.canvas.texture_id() else {
            return;
        };
        let response = ui.add(
            egui::Image::new(egui::load::SizedTexture::new(texture, available))
                .sense(egui::Sense::click_and_drag()),
        );
        if response.dragged_by(egui::PointerButton::Secondary) {
            let d = response.drag_delta();
            self.settings.leave_scene_camera(&self.shown_camera);
            self.settings.camera.orbit(d.x, d.y);
            self.dirty = true;
        }
        if response.hovered() {
            let scroll = ctx.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.settings.leave_scene_camera(&self.shown_camera);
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
        let pending = self.renderer.as_ref().map_or(0, Renderer::pending_slices);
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
        if self.poll_inspection() {
            ctx.request_repaint();
        }
        self.keyboard(&ctx);
        if let Some(dialog) = &mut self.dialog
            && let Some(result) = dialog.show(&ctx)
        {
            self.dialog = None;
            if let Some(path) = result {
                self.open_path(path);
            }
        }
        if self.bare {
            egui::CentralPanel::default()
                .frame(egui::Frame::NONE)
                .show(ui, |ui| self.central(ui));
            return;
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
            let drawn = self
                .renderer
                .as_ref()
                .map(Renderer::drawn_residency)
                .unwrap_or_default();
            let lights = self
                .shown
                .as_ref()
                .and_then(|m| m.source.info().light_layout.direction_count().ok())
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
                                .show(ui, |ui| {
                                    panels::scene_budget(ui, &drawn);
                                    panels::residency(ui, report.as_ref(), lights);
                                });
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

/// A renderer note as the log shows it: its text, and the advice that goes with it.
pub fn log_text(note: &Note) -> String {
    match note {
        Note::UnlitByEnvironment {
            why: Unlit::ImageBtf { .. },
            ..
        } => format!(
            "{note}; factorise it (atlas-cli compress --method svd) to light it by the environment"
        ),
        _ => note.to_string(),
    }
}
