//! The viewer in a web browser (`scripts/web.sh`): eframe's web runner on the page's canvas
//! (`#btf-viewer`), WebGPU where the browser has it and WebGL2 otherwise. The page's query string
//! holds the native command line's options (`?scene=object&light=30,45&mode=nearest`), plus
//! `bare` (only the rendered image), `backend=webgpu|webgl` and `material=URL` (a Bonn `.btf`
//! file, a Bonn UBO2003 / ATRIUM `.zip` archive or a package fetched over HTTP). Built-in materials are generated in the page, in memory,
//! at [`WEB_BUILTIN_SIZE`] unless `builtin-size=N` says otherwise, and lit by an environment
//! through their environment factors fetched from [`WEB_FACTORS_DIR`]; a `.btf` file or a `.zip`
//! archive dropped on the page opens too. The log reaches the browser console, and the console says when the first
//! complete frame is on screen (what the browser test waits for), with `frames=N` the frame
//! rate, and with `inspect=X,Y` what the pixel inspector found there.

#[cfg(target_arch = "wasm32")]
mod page;
#[cfg(target_arch = "wasm32")]
pub(crate) use page::fetch_package;
#[cfg(target_arch = "wasm32")]
pub use page::start;

/// Image size of the built-in materials in the browser: generated there on one thread, so smaller
/// than the native viewer's, for a first complete frame within seconds.
pub const WEB_BUILTIN_SIZE: u32 = 64;

/// Where on the site the page fetches the built-ins' environment factors from (relative to the
/// page): a copy of the cache that `viewer --write-web-factors` writes (`scripts/web.sh build`),
/// laid out as the native viewer's cache keeps them.
pub const WEB_FACTORS_DIR: &str = "environment-factors";

/// Starts the console line that announces the first complete frame on screen (the browser test
/// waits for it): `btf-viewer: first complete frame after S s (...)`.
pub const FIRST_FRAME_SIGNAL: &str = "btf-viewer: first complete frame";

/// Starts the console line with the frame rate of `frames=N`: `btf-viewer: frame rate F fps ...`.
pub const FPS_SIGNAL: &str = "btf-viewer: frame rate";

/// Starts the console line with the result of `inspect=X,Y`: `btf-viewer: inspected pixel (X, Y):
/// radiance R G B, light POLAR AZIMUTH, view POLAR AZIMUTH` (degrees).
pub const INSPECT_SIGNAL: &str = "btf-viewer: inspected pixel";
