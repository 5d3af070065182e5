//! The web viewer in a real browser: builds the site (`scripts/web.sh build`), serves it on
//! localhost, and drives the system's headless Chromium over the DevTools protocol (JSON over a
//! WebSocket, `tungstenite`): opens a page at a given viewport size, collects its console, waits
//! for a console line and takes screenshots. Used by the web test and the web benchmark.
#![allow(dead_code)]

use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use viewer::materials::MaterialLibrary;
use viewer::web::WEB_BUILTIN_SIZE;

/// Builds the site into `target/web` (incremental; installs the wasm target and a pinned
/// wasm-bindgen-cli where missing) and returns its directory.
pub fn build_site() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    // The environment factors as `viewer --write-web-factors` makes them, by the same library
    // call: web.sh then builds no native viewer (a second build of the GPU stack, with other
    // features than this test binary's).
    let factors = target.join("web-environment-factors");
    MaterialLibrary::write_environment_factors(&factors, WEB_BUILTIN_SIZE)
        .unwrap_or_else(|e| panic!("the site's environment factors: {e}"));
    let out = Command::new("bash")
        .arg(root.join("scripts/web.sh"))
        .args(["build", "--factors-from"])
        .arg(&factors)
        .current_dir(root)
        .output()
        .expect("bash runs scripts/web.sh");
    assert!(
        out.status.success(),
        "scripts/web.sh build failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let site = target.join("web");
    assert!(
        site.join("index.html").is_file(),
        "{} has no index.html",
        site.display()
    );
    site
}

/// Serves the files of `roots` (the first that has a path wins) on `http://127.0.0.1:PORT/` from
/// a thread, for the test's life.
pub fn serve(roots: Vec<PathBuf>) -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").expect("a local port");
    let port = listener.local_addr().expect("bound").port();
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let roots = roots.clone();
            std::thread::spawn(move || answer(stream, &roots));
        }
    });
    port
}

/// One GET: the file under one of `roots` (no `..`), with the MIME type that streaming wasm
/// needs.
fn answer(mut stream: TcpStream, roots: &[PathBuf]) {
    let mut request_line = String::new();
    let mut reader = BufReader::new(stream.try_clone().expect("clone"));
    if reader.read_line(&mut request_line).is_err() {
        return;
    }
    // The headers end at an empty line; nothing else of the request matters.
    let mut line = String::new();
    while reader.read_line(&mut line).is_ok_and(|n| n > 2) {
        line.clear();
    }
    let path = request_line.split_whitespace().nth(1).unwrap_or("/");
    let path = path
        .split('?')
        .next()
        .unwrap_or("/")
        .trim_start_matches('/');
    let path = if path.is_empty() { "index.html" } else { path };
    let file = Path::new(path);
    let body = roots
        .iter()
        .filter(|_| !path.contains(".."))
        .find_map(|root| std::fs::read(root.join(path)).ok());
    let (status, body) = match body {
        Some(b) => ("200 OK", b),
        None => ("404 Not Found", b"not found".to_vec()),
    };
    let mime = match file.extension().and_then(|e| e.to_str()) {
        Some("html") => "text/html; charset=utf-8",
        Some("js") => "text/javascript",
        Some("wasm") => "application/wasm",
        _ => "application/octet-stream",
    };
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {mime}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ = stream.write_all(head.as_bytes());
    let _ = stream.write_all(&body);
}

/// One console message (or uncaught exception, or browser log entry) of the page.
#[derive(Clone, Debug)]
pub struct ConsoleLine {
    /// `log`, `info`, `warning`, `error`, ... (exceptions are `error`).
    pub level: String,
    /// Its text.
    pub text: String,
}

/// The system's Chromium, headless, with one page attached.
pub struct Browser {
    child: Child,
    socket: tungstenite::WebSocket<TcpStream>,
    session: String,
    next_id: u64,
    /// Everything the page wrote to its console so far.
    pub console: Vec<ConsoleLine>,
    _profile: tempfile::TempDir,
}

/// The Chromium executable: `$BTF_CHROMIUM`, or the first of chromium, chromium-browser,
/// google-chrome on the PATH.
fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("BTF_CHROMIUM") {
        return PathBuf::from(p);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        for dir in std::env::split_paths(&path) {
            if dir.join(name).is_file() {
                return dir.join(name);
            }
        }
    }
    panic!(
        "the web test needs Chromium and found none on the PATH (apt-get install -y chromium, or \
         set BTF_CHROMIUM)"
    )
}

impl Browser {
    /// Starts headless Chromium with WebGPU and WebGL2 on SwiftShader, a fresh profile, and one page whose
    /// viewport is `width` x `height` CSS pixels at one device pixel each.
    pub fn launch(width: u32, height: u32) -> Browser {
        let profile = tempfile::tempdir().expect("a temporary profile");
        let mut child = Command::new(chromium())
            .args([
                "--headless=new",
                "--no-sandbox",
                "--enable-unsafe-webgpu",
                "--enable-features=Vulkan",
                "--use-vulkan=swiftshader",
                // WebGL2 on SwiftShader through ANGLE (Chromium allows it only when asked).
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--force-color-profile=srgb",
                "--no-first-run",
                "--no-default-browser-check",
                "--remote-debugging-port=0",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg(format!("--window-size={width},{height}"))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("Chromium starts");
        // Chromium names its DevTools endpoint on stderr; the rest of stderr is drained.
        let stderr = child.stderr.take().expect("piped");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some(url) = line.strip_prefix("DevTools listening on ") {
                    let _ = tx.send(url.trim().to_string());
                }
            }
        });
        let url = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("Chromium names its DevTools endpoint within a minute");
        let address = url
            .trim_start_matches("ws://")
            .split('/')
            .next()
            .expect("host:port")
            .to_string();
        let stream = TcpStream::connect(&address).expect("DevTools endpoint accepts");
        let (socket, _) = tungstenite::client(url.as_str(), stream).expect("WebSocket handshake");
        socket
            .get_ref()
            .set_read_timeout(Some(Duration::from_millis(200)))
            .expect("read timeout");
        let mut browser = Browser {
            child,
            socket,
            session: String::new(),
            next_id: 0,
            console: Vec::new(),
            _profile: profile,
        };
        let target = browser.call("Target.createTarget", json!({"url": "about:blank"}));
        let target_id = target["targetId"]
            .as_str()
            .expect("a target id")
            .to_string();
        let attached = browser.call(
            "Target.attachToTarget",
            json!({"targetId": target_id, "flatten": true}),
        );
        browser.session = attached["sessionId"]
            .as_str()
            .expect("a session")
            .to_string();
        for domain in ["Runtime.enable", "Log.enable", "Page.enable"] {
            browser.call(domain, json!({}));
        }
        browser.call(
            "Emulation.setDeviceMetricsOverride",
            json!({"width": width, "height": height, "deviceScaleFactor": 1, "mobile": false}),
        );
        browser
    }

    /// Sends a command (to the page once attached) and returns its result, collecting the
    /// events that arrive meanwhile.
    pub fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut message = json!({"id": id, "method": method, "params": params});
        if !self.session.is_empty() {
            message["sessionId"] = json!(self.session);
        }
        self.socket
            .send(tungstenite::Message::text(message.to_string()))
            .expect("DevTools accepts a command");
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            assert!(Instant::now() < deadline, "{method}: no answer in 120 s");
            let Some(reply) = self.receive() else {
                continue;
            };
            if reply["id"].as_u64() == Some(id) {
                assert!(
                    reply.get("error").is_none(),
                    "{method} failed: {}",
                    reply["error"]
                );
                return reply["result"].clone();
            }
        }
    }

    /// The next message, if one came within the read timeout (events are recorded).
    fn receive(&mut self) -> Option<Value> {
        let message = match self.socket.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return None;
            }
            Err(e) => panic!("the DevTools connection broke: {e}"),
        };
        let text = message.into_text().ok()?;
        let value: Value = serde_json::from_str(text.as_str()).ok()?;
        self.record(&value);
        Some(value)
    }

    fn record(&mut self, event: &Value) {
        let p = &event["params"];
        let line = match event["method"].as_str() {
            Some("Runtime.consoleAPICalled") => {
                let text: Vec<String> = p["args"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(|a| match &a["value"] {
                        Value::String(s) => s.clone(),
                        Value::Null => a["description"].as_str().unwrap_or("").to_string(),
                        v => v.to_string(),
                    })
                    .collect();
                let text = text.join(" ");
                // eframe's logger writes `log::error!` as a warning starting "ERROR:" (its
                // source says console.error crashed for it): an error all the same.
                let level = match p["type"].as_str().unwrap_or("log") {
                    "warning" if text.starts_with("ERROR:") => "error",
                    other => other,
                };
                ConsoleLine {
                    level: level.to_string(),
                    text,
                }
            }
            Some("Runtime.exceptionThrown") => ConsoleLine {
                level: "error".into(),
                text: format!(
                    "{} {}",
                    p["exceptionDetails"]["text"].as_str().unwrap_or(""),
                    p["exceptionDetails"]["exception"]["description"]
                        .as_str()
                        .unwrap_or("")
                ),
            },
            Some("Log.entryAdded") => ConsoleLine {
                level: p["entry"]["level"].as_str().unwrap_or("info").to_string(),
                text: p["entry"]["text"].as_str().unwrap_or("").to_string(),
            },
            _ => return,
        };
        self.console.push(line);
    }

    /// Opens `url` in the page.
    pub fn open(&mut self, url: &str) {
        self.call("Page.navigate", json!({"url": url}));
    }

    /// Waits up to `timeout` for a console line containing `needle` and returns it; panics with
    /// the console so far when none comes, or when an error is logged first.
    pub fn wait_for_console(&mut self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        let mut seen = 0;
        loop {
            for line in &self.console[seen..] {
                assert!(
                    line.level != "error",
                    "the page logged an error before '{needle}': {}\nconsole:\n{}",
                    line.text,
                    self.transcript()
                );
                if line.text.contains(needle) {
                    return line.text.clone();
                }
            }
            seen = self.console.len();
            assert!(
                Instant::now() < deadline,
                "no console line with '{needle}' within {timeout:?}; console:\n{}",
                self.transcript()
            );
            self.receive();
        }
    }

    /// Waits up to `timeout` for an error line containing `needle` and returns it.
    pub fn wait_for_error(&mut self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(line) = self.errors().into_iter().find(|l| l.text.contains(needle)) {
                return line.text.clone();
            }
            assert!(
                Instant::now() < deadline,
                "no error with '{needle}' within {timeout:?}; console:\n{}",
                self.transcript()
            );
            self.receive();
        }
    }

    /// The value of a JavaScript expression in the page.
    pub fn evaluate(&mut self, expression: &str) -> Value {
        let result = self.call(
            "Runtime.evaluate",
            json!({"expression": expression, "returnByValue": true}),
        );
        result["result"]["value"].clone()
    }

    /// Keeps collecting console lines for `duration`.
    pub fn idle(&mut self, duration: Duration) {
        let end = Instant::now() + duration;
        while Instant::now() < end {
            self.receive();
        }
    }

    /// The console so far, one line per message.
    pub fn transcript(&self) -> String {
        self.console
            .iter()
            .map(|l| format!("[{}] {}", l.level, l.text))
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// The lines logged as errors.
    pub fn errors(&self) -> Vec<&ConsoleLine> {
        self.console.iter().filter(|l| l.level == "error").collect()
    }

    /// A screenshot of the viewport.
    pub fn screenshot(&mut self) -> image::RgbImage {
        use base64::Engine;
        let shot = self.call("Page.captureScreenshot", json!({"format": "png"}));
        let png = base64::engine::general_purpose::STANDARD
            .decode(shot["data"].as_str().expect("screenshot data"))
            .expect("base64");
        image::load_from_memory(&png).expect("a PNG").to_rgb8()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
