//! Sampling a material: the reference CPU sampler every GPU path is checked against
//! ([`sampler`]), the lookup maps the GPU reads its angular weights from and their CPU twin
//! ([`angular_map`]), and which light slices a scene needs resident ([`residency`]). Built on
//! the materials and hemisphere layers.

pub mod angular_map;
pub mod residency;
pub mod sampler;
