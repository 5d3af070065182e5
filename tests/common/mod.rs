//! Shared by the GPU tests: the renderer (failing, never skipping, without an adapter), small
//! synthetic materials, the demo scenes, and image comparison helpers.
#![allow(dead_code)]

use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::{Encoding, LayoutSpec};
use glam::{Mat4, Vec3};
use render::{BtfMaterial, Camera, Light, Material, Mesh, Object, RenderOptions, Renderer, Scene};
use std::sync::Arc;

/// A headless renderer. Without an adapter the test fails with the install hint.
pub fn renderer() -> Renderer {
    Renderer::headless()
        .unwrap_or_else(|e| panic!("GPU tests need a GPU adapter and found none: {e}"))
}

/// A synthetic material captured on `layout` at `size` x `size` (slices rendered on demand).
pub fn synth(
    kind: MaterialKind,
    layout: LayoutSpec,
    size: u32,
    encoding: Encoding,
) -> (Arc<BtfMaterial>, Arc<SynthSource>) {
    let source =
        Arc::new(SynthSource::new(kind, 1, layout.clone(), layout, size, encoding).unwrap());
    (
        BtfMaterial::new(kind.to_string(), source.clone(), 2.0),
        source,
    )
}

/// A 2 x 2 plane seen from the front and above, under one directional light.
pub fn plane_scene(material: Material, options: RenderOptions) -> Scene {
    Scene {
        objects: vec![Object {
            mesh: Arc::new(Mesh::plane(2.0)),
            transform: Mat4::IDENTITY,
            material,
        }],
        lights: vec![Light::directional_from(35.0, 50.0, 1.0)],
        camera: Camera {
            position: Vec3::new(0.3, 1.4, 1.5),
            target: Vec3::new(0.0, 0.0, -0.1),
            ..Default::default()
        },
        options,
    }
}

/// A sphere under a directional light: every fragment sees its own local light direction.
pub fn sphere_scene(material: Material, options: RenderOptions) -> Scene {
    Scene {
        objects: vec![Object {
            mesh: Arc::new(Mesh::uv_sphere(0.8, 48, 24)),
            transform: Mat4::from_rotation_y(0.4),
            material,
        }],
        lights: vec![Light::directional_from(40.0, 70.0, 1.0)],
        camera: Camera {
            position: Vec3::new(0.0, 0.6, 2.6),
            ..Default::default()
        },
        options,
    }
}
