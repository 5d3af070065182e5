//! # btf-core
//!
//! The pure-Rust core of the BTF renderer, with no GPU dependency, so another engine can depend
//! on it alone. Its folders are its layers, bottom up; no file imports from a layer above its
//! own:
//! - plain types: errors ([`error`]), the sizes accepted ([`limits`]), names ([`names`]), tone
//!   curves ([`tonemap`]);
//! - [`hemisphere`]: directions, tangent frames, measured layouts and their angular weights,
//!   the atlas grid, lights as the shaders see them;
//! - [`materials`]: texels and images, materials in memory and their slice sources, atlases and
//!   mips, block compression, image files, packages, UTIA-style folders, the disk cache, the one
//!   atomic write;
//! - [`sampling`]: the reference CPU sampler every GPU path is checked against, the lookup maps
//!   the GPU reads its weights from, the residency of light slices;
//! - [`environment`]: image-based lighting (the environment, the GGX split sum in `pbr`);
//! - [`factor`]: factorised materials that keep every light resident, their files and Bonn's
//!   DFMF files, the factorised shader's CPU twin and its environment sum;
//! - [`gpu`]: the GPU's packed uniforms and textures; [`open`]: every kind of material opened by
//!   one function ([`open_material`]);
//! - behind features: the synthetic capture rig (`synth`) and image metrics (`metrics`).
//!
//! Each layer's modules are also at the crate root (`btf_core::layout`, `btf_core::sampler`,
//! ...), the paths the rest of the workspace and an engine use.
//!
//! Cargo features (all on by default; an engine sets `default-features = false` and picks, see
//! `examples/engine.rs`): `synth` (the synthetic capture rig), `compress` (factorising by SVD),
//! `metrics` (PSNR, SSIM, ΔE2000), `exr` (OpenEXR slices), `checksums` (SHA-256 of slice files,
//! and the package writers), `parallel` (rayon), `bc` (decoding BC1/BC7/BC6H). Not on by default:
//! `bc-encode` (encoding them). Without any, btf-core is layouts, weights, lookup
//! maps, atlases, frames, the sampler, tone maps and reading PNG packages, factorised packages
//! and DFMF files.
//!
//! Conventions in one place: the tangent frame has x = tangent, y = bitangent, z = normal;
//! directions point away from the surface; spherical form is (polar from the normal, azimuth from
//! the tangent counter-clockwise seen from above); texture uv has its origin at the bottom-left
//! of an image.

// The layers, bottom up: plain types (errors, limits, tone curves), the hemisphere, materials
// and their storage, sampling, the environment, factorisation, the GPU's data; the synthetic
// capture rig and the metrics on top. No file imports from a layer above its own.
pub mod error;
pub mod limits;
pub mod names;
mod parallel;
pub mod tonemap;

pub mod hemisphere;
pub mod materials;
pub mod sampling;

pub mod environment;
pub mod factor;
pub mod gpu;
pub mod open;

#[cfg(feature = "metrics")]
pub mod metrics;
#[cfg(feature = "synth")]
pub mod synth;

// Each layer's modules at the crate root too: the paths an engine uses (`btf_core::layout`,
// `btf_core::sampler`, ...).
pub use environment::{pbr, pbr_texture};
pub use factor::dfmf;
pub use hemisphere::{direction, frame, grid, layout, light};
#[cfg(feature = "archives")]
pub use materials::bonn_archive;
pub use materials::{atlas, atomic, bc, cache, codec, material, mip, package, texels, utia_dir};
pub use sampling::{angular_map, residency, sampler};

pub use direction::{Dir, Spherical};
pub use error::{BtfError, Problem, UnknownName};
pub use layout::{AngularMethod, AngularWeights, Layout, LayoutSpec, UniformGrid};
pub use material::{Btf, Encoding, LightSlice, MaterialInfo, SliceSource};
pub use open::{AnyMaterial, open_material, open_package_files};
pub use sampler::{AngularMode, HorizonPolicy, SampleOptions, SpatialFilter, fetch_at_lod, sample};
