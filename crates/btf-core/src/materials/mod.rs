//! Materials and their storage: texels and images ([`texels`]), materials in memory and the
//! sources that load their light slices ([`material`]), atlas indexing and the GPU's slice
//! atlases ([`atlas`]), mip chains ([`mip`]), block compression ([`bc`]), image files
//! ([`codec`]), packages ([`package`]), images named by their angles in folders and Bonn's zip
//! archives ([`utia_dir`], written by [`bonn_archive`]), the disk cache of
//! generated slices ([`cache`]) and the one atomic write ([`atomic`]). Built on the hemisphere
//! layer; factorised materials and their files are in [`crate::factor`] above it.

pub mod atlas;
pub mod atomic;
pub mod bc;
#[cfg(feature = "archives")]
pub mod bonn_archive;
pub mod cache;
pub mod codec;
pub mod material;
pub mod mip;
pub mod package;
pub mod texels;
pub mod utia_dir;
