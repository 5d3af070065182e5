//! The cross-crate tests, as one test binary: each file below was its own binary once, and each
//! linked wgpu, egui and the viewer (eleven link steps in a clean CI build). Run one group by its
//! module path, e.g. `cargo test --test integration golden::` or
//! `cargo test --test integration gpu_cpu::environment`.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a test reads best as one story"
)]

mod bonn_reference;
mod common;
mod dfmf_reference;
mod faults;
mod golden;
mod gpu_cpu;
mod renderer;
mod residency;
mod robustness;
mod web;
mod workspace;
