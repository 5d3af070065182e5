//! `cargo bench --bench web`: the web viewer's figures (docs/web.md): the wasm's size, raw and
//! gzip'd; the time from opening the page to its first complete frame in headless Chromium (the
//! default scene with every panel, under the sky, a fresh browser each run, so the wasm is fetched
//! and compiled each time); and the frame rate there, rendering continuously, under the sky and
//! without an environment. WebGPU (SwiftShader) and WebGL2.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a benchmark stops at its first failure, and its table of rows reads as one list"
)]

#[path = "../tests/integration/common/browser.rs"]
mod browser;

use browser::{Browser, build_site, serve};
use std::time::{Duration, Instant};
use viewer::web::{FIRST_FRAME_SIGNAL, FPS_SIGNAL};

const RUNS: usize = 3;
const FRAMES: usize = 60;
/// The viewer's window size in the native figures (docs/viewer.md).
const SIZE: (u32, u32) = (1280, 720);

fn main() {
    let site = build_site();
    let wasm = std::fs::read(site.join("viewer_bg.wasm")).expect("the site's wasm");
    let gzip = {
        use std::io::Write;
        let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        encoder.write_all(&wasm).unwrap();
        encoder.finish().unwrap().len()
    };
    let mib = |b: usize| b as f64 / (1 << 20) as f64;
    println!(
        "wasm: {:.2} MiB raw, {:.2} MiB gzip'd (level 9)",
        mib(wasm.len()),
        mib(gzip)
    );
    let port = serve(vec![site]);
    for (backend, query) in [("WebGPU", "backend=webgpu"), ("WebGL2", "backend=webgl")] {
        let mut first = Vec::new();
        let mut reported = Vec::new();
        for _ in 0..RUNS {
            let mut b = Browser::launch(SIZE.0, SIZE.1);
            let start = Instant::now();
            b.open(&format!("http://127.0.0.1:{port}/?{query}"));
            let line = b.wait_for_console(FIRST_FRAME_SIGNAL, Duration::from_secs(300));
            first.push(start.elapsed().as_secs_f64());
            reported.push(from_signal(&line, FIRST_FRAME_SIGNAL).to_string());
        }
        first.sort_by(f64::total_cmp);
        println!(
            "{backend}: first complete frame {:.2} s after opening the page (median of {RUNS}; \
             min {:.2}, max {:.2}); the page said: {}",
            first[RUNS / 2],
            first[0],
            first[RUNS - 1],
            reported[0]
        );
        for (look, options) in [
            ("under the sky, the default", ""),
            ("no environment", "&environment=none"),
        ] {
            let mut b = Browser::launch(SIZE.0, SIZE.1);
            b.open(&format!(
                "http://127.0.0.1:{port}/?{query}{options}&frames={FRAMES}"
            ));
            let fps = b.wait_for_console(FPS_SIGNAL, Duration::from_secs(600));
            println!(
                "{backend}, {look}: {} ({}x{} page, every panel open)",
                from_signal(&fps, FPS_SIGNAL),
                SIZE.0,
                SIZE.1
            );
        }
    }
}

/// `line` from `signal` on (the logger prefixes the module and source line).
fn from_signal<'a>(line: &'a str, signal: &str) -> &'a str {
    line.find(signal).map_or(line, |i| &line[i..])
}
