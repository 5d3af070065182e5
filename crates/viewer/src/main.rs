//! `viewer`: opens the BTF Visualizer window, renders one frame headless with `--screenshot`, or
//! writes the web page's environment factors with `--write-web-factors`.
//! Built for `wasm32-unknown-unknown` (`scripts/web.sh`), it starts the viewer in the web page.

#[cfg(not(target_arch = "wasm32"))]
use clap::Parser;
#[cfg(not(target_arch = "wasm32"))]
use eframe::egui_wgpu;
#[cfg(not(target_arch = "wasm32"))]
use viewer::cli::Args;
#[cfg(not(target_arch = "wasm32"))]
use viewer::materials::{MaterialLibrary, cache_root};

#[cfg(target_arch = "wasm32")]
fn main() {
    viewer::web::start();
}

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let settings = args.settings();
    if let Some(root) = &args.write_web_factors {
        let size = args.builtin_size.unwrap_or(viewer::web::WEB_BUILTIN_SIZE);
        return match MaterialLibrary::write_environment_factors(root, size) {
            Ok(lines) => {
                lines.iter().for_each(|line| println!("{line}"));
                std::process::ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: the web page's environment factors: {e}");
                std::process::ExitCode::FAILURE
            }
        };
    }
    let builtin_size = args.builtin_size.unwrap_or(viewer::materials::BUILTIN_SIZE);
    if let Some(out) = &args.screenshot {
        let mut library = MaterialLibrary::with_builtin_size(cache_root(), builtin_size);
        return match viewer::headless::screenshot(&settings, args.size, out, &mut library) {
            Ok(problems) if problems.is_empty() => std::process::ExitCode::SUCCESS,
            Ok(problems) => {
                for p in problems {
                    eprintln!("error: {p}");
                }
                std::process::ExitCode::FAILURE
            }
            Err(e) => {
                eprintln!("error: {e:#}");
                std::process::ExitCode::FAILURE
            }
        };
    }
    let continuous = args.continuous || args.frames.is_some();
    let quit_after = args.quit_after;
    let frames = args.frames;
    let window_screenshot = args.window_screenshot.clone();
    let inspect = args.inspect;
    // eframe's device is made with what the renderer asks of a device, so it can draw there.
    let mut setup = egui_wgpu::WgpuSetupCreateNew::without_display_handle();
    setup.device_descriptor = std::sync::Arc::new(render::GpuContext::device_descriptor);
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("BTF Visualizer")
            .with_inner_size([args.size.0 as f32, args.size.1 as f32]),
        renderer: eframe::Renderer::Wgpu,
        wgpu_options: egui_wgpu::WgpuConfiguration {
            // Measured frame rates are the renderer's, not the display's refresh.
            surface: egui_wgpu::SurfaceConfig {
                present_mode: wgpu::PresentMode::AutoNoVsync,
                ..egui_wgpu::SurfaceConfig::HIGH_THROUGHPUT
            },
            wgpu_setup: egui_wgpu::WgpuSetup::CreateNew(setup),
            ..Default::default()
        },
        ..Default::default()
    };
    let result = eframe::run_native(
        "BTF Visualizer",
        options,
        Box::new(move |cc| {
            let mut app = viewer::ViewerApp::in_window(
                settings,
                MaterialLibrary::with_builtin_size(cache_root(), builtin_size),
                cc.wgpu_render_state.clone(),
            );
            app.continuous = continuous;
            Ok(Box::new(TimedApp {
                app,
                quit_after,
                frames,
                counted: None,
                window_screenshot,
                inspect,
                start: std::time::Instant::now(),
                requested: false,
                saved: Default::default(),
            }))
        }),
    );
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: cannot open the window: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// The app with an optional time or frame limit that prints the frame statistics when it ends
/// (and can save a screenshot of the window first).
#[cfg(not(target_arch = "wasm32"))]
struct TimedApp {
    app: viewer::ViewerApp,
    quit_after: Option<f64>,
    /// `--frames N`: frames to time once every slice the scene needs is resident.
    frames: Option<usize>,
    /// When the timed frames began, and how many were drawn since.
    counted: Option<(std::time::Instant, usize)>,
    window_screenshot: Option<std::path::PathBuf>,
    inspect: Option<(u32, u32)>,
    start: std::time::Instant,
    requested: bool,
    saved: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

#[cfg(not(target_arch = "wasm32"))]
impl eframe::App for TimedApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        eframe::App::ui(&mut self.app, ui, frame);
        if let Some((x, y)) = self.inspect
            && self.app.first_complete_frame.is_some()
        {
            self.app.inspect(x, y);
            self.inspect = None;
        }
        if let Some(n) = self.frames
            && self.app.first_complete_frame.is_some()
        {
            ui.ctx().request_repaint();
            let (since, count) = self.counted.get_or_insert((std::time::Instant::now(), 0));
            *count += 1;
            // The first counted frame starts the clock; N intervals follow it.
            if *count == n + 1 {
                let seconds = since.elapsed().as_secs_f64();
                let h = &self.app.history;
                let recent: Vec<_> = h.samples.iter().rev().take(n).collect();
                let mean = |f: &dyn Fn(&viewer::panels::FrameSample) -> Option<f64>| {
                    let v: Vec<f64> = recent.iter().filter_map(|s| f(s)).collect();
                    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
                };
                let cpu = mean(&|s| Some(s.cpu_ms)).unwrap_or(f64::NAN);
                let gpu = mean(&|s| s.gpu_ms)
                    .map(|g| format!("{g:.1} ms"))
                    .unwrap_or_else(|| "not measured".into());
                let [w, h] = self.app.image_size();
                println!(
                    "{} · {}: {:.2} fps over {n} frames ({w}x{h} image in the window), render \
                     {cpu:.1} ms CPU and {gpu} GPU per frame; first complete frame after {:.2} s",
                    self.app.settings.scene.name(),
                    self.app.settings.material.label(),
                    n as f64 / seconds,
                    self.app.first_complete_frame.unwrap_or(f64::NAN)
                );
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            }
            return;
        }
        if let Some(limit) = self.quit_after {
            ui.ctx().request_repaint();
            if self.start.elapsed().as_secs_f64() > limit && self.window_screenshot.is_some() {
                if !self.requested
                    && let Some(path) = self.window_screenshot.clone()
                {
                    let done = self.saved.clone();
                    let save = egui::ScreenshotCallback::new(move |image| {
                        let [w, h] = image.size;
                        let bytes: Vec<u8> =
                            image.pixels.iter().flat_map(|c| c.to_array()).collect();
                        let written = image::RgbaImage::from_raw(w as u32, h as u32, bytes)
                            .ok_or_else(|| anyhow::anyhow!("the window's pixels do not fit"))
                            .and_then(|i| viewer::headless::write_png(&path, &i));
                        if let Err(e) = written {
                            eprintln!("error: {e:#}");
                        }
                        done.store(true, std::sync::atomic::Ordering::SeqCst);
                    });
                    ui.ctx()
                        .send_viewport_cmd(egui::ViewportCommand::Screenshot(save));
                    self.requested = true;
                }
                if self.saved.load(std::sync::atomic::Ordering::SeqCst) {
                    self.window_screenshot = None;
                }
            } else if self.start.elapsed().as_secs_f64() > limit {
                let h = &self.app.history;
                let cpu: f64 =
                    h.samples.iter().map(|s| s.cpu_ms).sum::<f64>() / h.samples.len().max(1) as f64;
                println!(
                    "{} · {}: {:.2} FPS over the last {} frames, render {cpu:.1} ms per frame; first complete frame after {:.2} s",
                    self.app.settings.scene.name(),
                    self.app.settings.material.label(),
                    h.fps(),
                    h.samples.len(),
                    self.app.first_complete_frame.unwrap_or(f64::NAN)
                );
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            }
        }
    }
}
