//! The hemisphere and its directions, the bottom layer: direction conventions ([`direction`]),
//! tangent frames ([`frame`]), measured layouts and the angular weights between their
//! directions ([`layout`]), the atlas grid a layout's images fill ([`grid`]), and lights as the
//! shaders see them ([`light`]). Nothing here knows of texels or materials.

pub mod direction;
pub mod frame;
pub mod grid;
pub mod layout;
pub mod light;
