//! # btf-core
//!
//! The pure-Rust core of the BTF renderer, with no GPU dependency, so another engine can depend
//! on it alone: direction conventions ([`direction`]), hemisphere layouts and angular
//! interpolation ([`layout`]) and the lookup maps the GPU reads it from ([`angular_map`]), atlas indexing ([`atlas`]), tangent frames ([`frame`]), the
//! reference CPU sampler every GPU path is checked against ([`sampler`]), factorised materials
//! that keep every light resident ([`factor`]), tone mapping ([`tonemap`]), and materials in
//! memory ([`material`]) and on disk ([`package`], [`utia_dir`], [`codec`], Bonn's [`dfmf`]).
//!
//! Conventions in one place: the tangent frame has x = tangent, y = bitangent, z = normal;
//! directions point away from the surface; spherical form is (polar from the normal, azimuth from
//! the tangent counter-clockwise seen from above); texture uv has its origin at the bottom-left
//! of an image.

pub mod angular_map;
pub mod atlas;
pub mod atomic;
pub mod cache;
pub mod codec;
pub mod dfmf;
pub mod direction;
pub mod error;
pub mod factor;
pub mod frame;
pub mod layout;
pub mod material;
pub mod metrics;
pub mod mip;
pub mod package;
pub mod pbr;
pub mod residency;
pub mod sampler;
pub mod synth;
pub mod tonemap;
pub mod utia_dir;

pub use direction::{Dir, Spherical};
pub use error::{BtfError, Problem};
pub use layout::{AngularMethod, AngularWeights, Layout, LayoutSpec, UniformGrid};
pub use material::{Btf, Encoding, LightSlice, MaterialInfo, SliceSource};
pub use sampler::{AngularMode, HorizonPolicy, SampleOptions, SpatialFilter, sample};
