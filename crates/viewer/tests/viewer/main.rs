//! The viewer's own tests, one binary (one link of wgpu and egui): the application driven
//! headless, egui painting into the viewer's device, and the headless command line.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking"
)]

mod app;
mod egui_painting;
mod headless_cli;
