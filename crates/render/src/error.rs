//! The render crate's error type.

use std::path::PathBuf;

/// Errors from the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No GPU adapter (in CI: lavapipe is missing).
    #[error(
        "no GPU adapter found ({0}). On Linux without a GPU install Mesa's software Vulkan driver: \
         apt-get install -y mesa-vulkan-drivers (lavapipe); WGPU_BACKEND / WGPU_ADAPTER_NAME select one"
    )]
    NoAdapter(String),
    /// The adapter refused to create a device.
    #[error("cannot create a GPU device: {0}")]
    Device(String),
    /// The device was lost (driver reset, GPU removed); rendering cannot continue.
    #[error("the GPU device was lost: {0}")]
    DeviceLost(String),
    /// A WGSL source that does not parse or validate (the renderer falls back, see `shaders`).
    #[error("shader {name}: {message}")]
    Shader {
        /// The shader file.
        name: String,
        /// naga's diagnostic.
        message: String,
    },
    /// A mesh file that cannot be used.
    #[error("{}: {message}", path.display())]
    Mesh {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An error from btf-core (a material file, a slice that failed to load).
    #[error(transparent)]
    Btf(#[from] btf_core::BtfError),
    /// Reading rendered pixels back failed.
    #[error("readback failed: {0}")]
    Readback(String),
    /// A material beyond what this device's textures (or the slot table) can hold.
    #[error("{what} exceeds {limit}")]
    TooLarge {
        /// What is too large, with its size.
        what: String,
        /// The limit, with its value.
        limit: String,
    },
    /// A material whose GPU form does not fit the memory budget.
    #[error("needs {needed} bytes on the GPU, over the budget of {budget}")]
    OverBudget {
        /// Bytes it needs.
        needed: u64,
        /// The budget (`RenderOptions::slice_budget_bytes`).
        budget: u64,
    },
    /// The thread that loads light slices could not be started.
    #[error("cannot start the slice loader: {0}")]
    Loader(std::io::Error),
}
