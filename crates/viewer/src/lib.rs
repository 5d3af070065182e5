//! The BTF Visualizer: an egui (eframe) application over the render crate. It shows the demo
//! scenes with the built-in synthetic materials (generated on demand, only the light slices the
//! scene needs, cached on disk) or materials and meshes from files, with controls for the lights
//! and every sampling option, and panels for frame statistics, slice residency, a pixel inspector
//! and the log. `viewer --screenshot` renders the same scenes without a window; `web` runs the
//! viewer in a browser.

pub mod app;
pub mod camera;
pub mod cli;
pub mod error;
pub mod file_dialog;
pub mod headless;
pub mod hemisphere;
pub mod materials;
pub mod panels;
pub mod settings;
pub mod web;

pub use app::ViewerApp;
pub use error::ViewerError;
pub use settings::ViewerSettings;
