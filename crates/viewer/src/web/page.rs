//! The page's side: eframe's web runner, the page's options, fetched and dropped files, and the
//! console announcements.

use super::{FIRST_FRAME_SIGNAL, FPS_SIGNAL, INSPECT_SIGNAL, WEB_BUILTIN_SIZE};
use crate::ViewerApp;
use crate::cli::Args;
use crate::error::ViewerError;
use crate::materials::MaterialLibrary;
use clap::Parser;
use eframe::egui_wgpu;
use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;
use wasm_bindgen::JsCast;
use web_time::Instant;

/// A material whose bytes arrived (fetched or dropped), for the next frame to open.
enum Arrival {
    /// One file (a `.btf` or a `.zip` archive), by its name.
    File(String, Result<Vec<u8>, ViewerError>),
    /// A package (of images or factors): its files by their names in the package.
    Package(String, Result<HashMap<String, Vec<u8>>, ViewerError>),
}

/// What arrived since the last frame.
type Inbox = Rc<RefCell<Vec<Arrival>>>;

/// Starts the viewer on the page's `#btf-viewer` canvas. Failures (bad options, no WebGPU or
/// WebGL2) are shown in the page's `#status` element and the console.
pub fn start() {
    let _ = eframe::WebLogger::init(log::LevelFilter::Info);
    wasm_bindgen_futures::spawn_local(async {
        if let Err(e) = run().await {
            let message = e.to_string();
            log::error!("{message}");
            show_status(&message);
        }
    });
}

/// The page's options: the native options, and the web's own.
struct PageOptions {
    args: Args,
    bare: bool,
    backends: wgpu::Backends,
    material_url: Option<String>,
    builtin_size: u32,
}

fn page_options() -> Result<PageOptions, ViewerError> {
    let search = web_sys::window()
        .and_then(|w| w.location().search().ok())
        .unwrap_or_default();
    let mut argv = vec!["viewer".to_string()];
    let (mut bare, mut backends, mut material_url) = (false, None, None);
    for pair in search
        .trim_start_matches('?')
        .split('&')
        .filter(|p| !p.is_empty())
    {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        let decode = |s: &str| {
            js_sys::decode_uri_component(&s.replace('+', " "))
                .map(String::from)
                .map_err(|_| {
                    ViewerError::InvalidValue(format!(
                        "the page's option {key}: '{s}' is not URL-encoded text"
                    ))
                })
        };
        let value = decode(value)?;
        match key {
            "bare" => bare = true,
            "backend" => {
                backends = Some(match value.as_str() {
                    "webgpu" => wgpu::Backends::BROWSER_WEBGPU,
                    "webgl" => wgpu::Backends::GL,
                    other => {
                        return Err(ViewerError::InvalidValue(format!(
                            "backend={other}: expected webgpu or webgl"
                        )));
                    }
                })
            }
            // A URL (or a path on this server) rather than a built-in's name.
            "material" if value.contains('/') || value.contains('.') => material_url = Some(value),
            _ => {
                argv.push(format!("--{key}"));
                if !value.is_empty() {
                    argv.push(value);
                }
            }
        }
    }
    let args = Args::try_parse_from(&argv)
        .map_err(|e| ViewerError::InvalidValue(format!("the page's options: {e}")))?;
    Ok(PageOptions {
        builtin_size: args.builtin_size.unwrap_or(WEB_BUILTIN_SIZE),
        args,
        bare,
        backends: backends.unwrap_or(wgpu::Backends::BROWSER_WEBGPU | wgpu::Backends::GL),
        material_url,
    })
}

async fn run() -> Result<(), ViewerError> {
    let page = page_options()?;
    let canvas = web_sys::window()
        .and_then(|w| w.document())
        .and_then(|d| d.get_element_by_id("btf-viewer"))
        .and_then(|e| e.dyn_into::<web_sys::HtmlCanvasElement>().ok())
        .ok_or_else(|| ViewerError::Browser("the page has no <canvas id=\"btf-viewer\">".into()))?;
    let mut setup = egui_wgpu::WgpuSetupCreateNew::without_display_handle();
    setup.instance_descriptor.backends = page.backends;
    // eframe's device is made with what the renderer asks of a device, as on native.
    setup.device_descriptor = std::sync::Arc::new(render::GpuContext::device_descriptor);
    let options = eframe::WebOptions {
        wgpu_options: egui_wgpu::WgpuConfiguration {
            wgpu_setup: egui_wgpu::WgpuSetup::CreateNew(setup),
            ..Default::default()
        },
        ..Default::default()
    };
    let inbox: Inbox = Rc::default();
    let frames = page.args.frames;
    let inspect = page.args.inspect;
    let settings = page.args.settings();
    let started = Instant::now();
    eframe::WebRunner::new()
        .start(
            canvas,
            options,
            Box::new(move |cc| {
                let mut app = ViewerApp::in_window(
                    settings,
                    MaterialLibrary::in_memory(page.builtin_size),
                    cc.wgpu_render_state.clone(),
                );
                app.bare = page.bare;
                app.continuous = frames.is_some();
                if let Some(url) = page.material_url.clone() {
                    let (inbox, ctx) = (inbox.clone(), cc.egui_ctx.clone());
                    wasm_bindgen_futures::spawn_local(async move {
                        let arrival = fetch_material(&url).await;
                        inbox.borrow_mut().push(arrival);
                        // Nothing else may be drawing: wake the page to open it.
                        ctx.request_repaint();
                    });
                }
                Ok(Box::new(WebApp {
                    app,
                    awaiting_material: page.material_url.is_some(),
                    inbox,
                    started,
                    logged: 0,
                    complete_at_frame: None,
                    announced: false,
                    frames,
                    inspect,
                    counted: None,
                    inspection_logged: false,
                    frame: 0,
                }))
            }),
        )
        .await
        .map_err(|e| {
            ViewerError::Browser(format!(
                "this viewer needs WebGPU or WebGL2, and the browser offered neither: {}",
                e.as_string().unwrap_or_else(|| format!("{e:?}"))
            ))
        })
}

/// The viewer, the files arriving for it, and the console announcements.
struct WebApp {
    app: ViewerApp,
    /// A material from a URL is on its way: the first complete frame is the one that shows it.
    awaiting_material: bool,
    inbox: Inbox,
    started: Instant,
    /// Log lines already copied to the console.
    logged: usize,
    /// The frame that first drew with every needed slice resident (shown on the next one).
    complete_at_frame: Option<u64>,
    announced: bool,
    /// `frames=N`: frames to time once the first complete frame is shown.
    frames: Option<usize>,
    /// `inspect=X,Y`: the pixel to inspect once the first complete frame is shown; its result
    /// goes to the console.
    inspect: Option<(u32, u32)>,
    counted: Option<(Instant, usize)>,
    inspection_logged: bool,
    frame: u64,
}

impl eframe::App for WebApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.frame += 1;
        if self.frame == 1 {
            show_status("");
        }
        let arrived: Vec<_> = self.inbox.borrow_mut().drain(..).collect();
        for arrival in arrived {
            if std::mem::take(&mut self.awaiting_material) {
                // The frames so far showed the default material.
                self.app.first_complete_frame = None;
            }
            match arrival {
                Arrival::File(name, Ok(bytes)) => self.app.open_bytes(&name, &bytes),
                Arrival::Package(name, Ok(files)) => self.app.open_package(&name, files),
                Arrival::File(_, Err(e)) | Arrival::Package(_, Err(e)) => {
                    self.app.note(log::Level::Error, e.to_string())
                }
            }
        }
        for file in std::mem::take(&mut self.app.dropped) {
            let (inbox, ctx) = (self.inbox.clone(), ui.ctx().clone());
            wasm_bindgen_futures::spawn_local(async move {
                let name = file.path().to_string_lossy().into_owned();
                let bytes = file.bytes_async().await.map_err(ViewerError::Browser);
                inbox.borrow_mut().push(Arrival::File(name, bytes));
                ctx.request_repaint();
            });
        }
        if !self.inbox.borrow().is_empty() {
            ui.ctx().request_repaint();
        }
        self.app.ui(ui);
        for line in &self.app.log[self.logged..] {
            log::log!(line.level, "{}", line.message);
        }
        self.logged = self.app.log.len();
        self.announce(ui.ctx());
    }
}

impl WebApp {
    /// Says in the console when the first complete frame is on screen (the frame after the one
    /// that drew it), then, with `frames=N`, times N more.
    fn announce(&mut self, ctx: &egui::Context) {
        if self.app.first_complete_frame.is_none() || self.awaiting_material {
            return;
        }
        let Some(complete) = self.complete_at_frame else {
            self.complete_at_frame = Some(self.frame);
            ctx.request_repaint();
            return;
        };
        if !self.announced && self.frame > complete {
            self.announced = true;
            let [w, h] = self.app.image_size();
            log::info!(
                "{FIRST_FRAME_SIGNAL} after {:.2} s ({} · {}, {w}x{h}, {})",
                self.started.elapsed().as_secs_f64(),
                self.app.settings.scene.name(),
                self.app.settings.material.label(),
                self.app.adapter_description()
            );
        }
        if let Some((x, y)) = self.inspect.take() {
            self.app.inspect(x, y);
            ctx.request_repaint();
        }
        if let Some(i) = self.app.inspection.as_ref()
            && !self.inspection_logged
        {
            self.inspection_logged = true;
            let [r, g, b] = i.radiance;
            log::info!(
                "{INSPECT_SIGNAL} ({}, {}): radiance {r:.6} {g:.6} {b:.6}, light {:.2} {:.2}, view {:.2} {:.2}",
                i.pixel.0,
                i.pixel.1,
                i.light.polar_deg(),
                i.light.azimuth_deg(),
                i.view.polar_deg(),
                i.view.azimuth_deg()
            );
        }
        if let Some(n) = self.frames {
            let (since, count) = self.counted.get_or_insert((Instant::now(), 0));
            *count += 1;
            if *count == n + 1 {
                let seconds = since.elapsed().as_secs_f64();
                log::info!(
                    "{FPS_SIGNAL} {:.2} fps over {n} frames",
                    n as f64 / seconds.max(1e-9)
                );
                self.frames = None;
                self.app.continuous = false;
            } else {
                ctx.request_repaint();
            }
        }
    }
}

/// The material at `url`: a `.btf` file or a `.zip` archive, or else a package directory.
async fn fetch_material(url: &str) -> Arrival {
    // Named by the URL in errors; the viewer labels it with the last part.
    let base = url.trim_end_matches("material.json").trim_end_matches('/');
    if base.to_lowercase().ends_with(".btf") || base.to_lowercase().ends_with(".zip") {
        return Arrival::File(url.into(), fetch(url).await.map_err(|e| at(url, e)));
    }
    Arrival::Package(base.into(), fetch_package(base).await)
}

/// The files of the package at `base`: its `material.json`, then every file it lists, with
/// progress in the page's status line. btf-core checks them when it opens the package.
pub(crate) async fn fetch_package(base: &str) -> Result<HashMap<String, Vec<u8>>, ViewerError> {
    let manifest_url = format!("{base}/{}", btf_core::package::MANIFEST_FILE);
    let manifest = fetch(&manifest_url)
        .await
        .map_err(|e| at(&manifest_url, e))?;
    let listed = btf_core::package::listed_files(&String::from_utf8_lossy(&manifest));
    let mut files = HashMap::from([(btf_core::package::MANIFEST_FILE.to_string(), manifest)]);
    let mut fetched = Ok(());
    for (i, file) in listed.iter().enumerate() {
        show_status(&format!(
            "fetching {base}: file {} of {}",
            i + 1,
            listed.len()
        ));
        let file_url = format!("{base}/{file}");
        match fetch(&file_url).await {
            Ok(bytes) => files.insert(file.clone(), bytes),
            Err(e) => {
                fetched = Err(at(&file_url, e));
                break;
            }
        };
    }
    show_status("");
    fetched.map(|()| files)
}

/// A fetch's failure, named by its URL.
fn at(url: &str, e: ViewerError) -> ViewerError {
    ViewerError::Browser(format!("{url}: {e}"))
}

/// The bytes at `url`.
async fn fetch(url: &str) -> Result<Vec<u8>, ViewerError> {
    use wasm_bindgen_futures::JsFuture;
    let js = |e: wasm_bindgen::JsValue| {
        ViewerError::Browser(e.as_string().unwrap_or_else(|| format!("{e:?}")))
    };
    let window = web_sys::window().ok_or_else(|| ViewerError::Browser("no window".into()))?;
    let response: web_sys::Response = JsFuture::from(window.fetch_with_str(url))
        .await
        .map_err(js)?
        .dyn_into()
        .map_err(js)?;
    if !response.ok() {
        return Err(ViewerError::Browser(format!(
            "HTTP {} {}",
            response.status(),
            response.status_text()
        )));
    }
    let buffer = JsFuture::from(response.array_buffer().map_err(js)?)
        .await
        .map_err(js)?;
    Ok(js_sys::Uint8Array::new(&buffer).to_vec())
}

/// Shows `message` in the page's `#status` element.
fn show_status(message: &str) {
    if let Some(status) = web_sys::window()
        .and_then(|w| w.document())
        .and_then(|d| d.get_element_by_id("status"))
    {
        status.set_text_content(Some(message));
    }
}
