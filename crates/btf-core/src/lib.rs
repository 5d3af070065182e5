//! # btf-core
//!
//! The pure-Rust core of the BTF renderer, with no GPU dependency, so another engine can depend
//! on it alone: direction conventions ([`direction`]), hemisphere layouts and angular
//! interpolation ([`layout`]), lights as the shaders see them ([`light`]) and the lookup maps the GPU reads it from ([`angular_map`]), the GPU's packed uniforms and textures ([`gpu`]), atlas indexing ([`atlas`]), tangent frames ([`frame`]), the
//! reference CPU sampler every GPU path is checked against ([`sampler`]), factorised materials
//! that keep every light resident ([`factor`]), tone mapping ([`tonemap`]), and materials in
//! memory ([`material`]) and on disk ([`package`], [`utia_dir`], [`codec`], Bonn's [`dfmf`]),
//! every kind opened by one function ([`open_material`]), and block compression of slices
//! (`bc`).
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

pub mod angular_map;
pub mod atlas;
pub mod atomic;
pub mod bc;
pub mod cache;
pub mod codec;
pub mod dfmf;
pub mod direction;
pub mod environment;
pub mod error;
pub mod factor;
pub mod frame;
pub mod gpu;
pub mod grid;
pub mod layout;
pub mod light;
pub mod limits;
pub mod material;
#[cfg(feature = "metrics")]
pub mod metrics;
pub mod mip;
pub mod open;
pub mod package;
mod parallel;
pub mod pbr;
pub mod residency;
pub mod sampler;
#[cfg(feature = "synth")]
pub mod synth;
pub mod texels;
pub mod tonemap;
pub mod utia_dir;

pub use direction::{Dir, Spherical};
pub use error::{BtfError, Problem, UnknownName};
pub use layout::{AngularMethod, AngularWeights, Layout, LayoutSpec, UniformGrid};
pub use material::{Btf, Encoding, LightSlice, MaterialInfo, SliceSource};
pub use open::{AnyMaterial, open_material, open_package_files};
pub use sampler::{AngularMode, HorizonPolicy, SampleOptions, SpatialFilter, fetch_at_lod, sample};
