//! Shared by the GPU tests: the renderer (failing, never skipping, without an adapter), small
//! synthetic materials, the demo scenes, and image comparison helpers.
#![allow(dead_code)]

pub mod browser;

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

/// A synthetic material captured on `layout` at `size` x `size` (slices rendered on demand), one
/// ray per texel: these tests compare samplers of the same stored texels, for which the capture's
/// antialiasing is irrelevant, and its 16 rays per texel at 32 x 32 were most of their run time.
pub fn synth(
    kind: MaterialKind,
    layout: LayoutSpec,
    size: u32,
    encoding: Encoding,
) -> (Arc<BtfMaterial>, Arc<SynthSource>) {
    let source = Arc::new(
        SynthSource::new(kind, 1, layout.clone(), layout, size, encoding)
            .unwrap()
            .with_rays_per_pixel_side(1),
    );
    (
        BtfMaterial::new(kind.to_string(), source.clone(), 2.0),
        source,
    )
}

/// Synthetic fabric at 32 x 32 captured on 24 light directions (8 azimuths x 3 rings to 70°,
/// UTIA views): small enough to factorise in a test.
pub fn fabric_on_24_lights(encoding: Encoding) -> btf_core::Btf {
    let lights = LayoutSpec::Uniform(btf_core::UniformGrid {
        azimuth_steps: 8,
        polar_steps: 3,
        max_polar_deg: 70.0,
    });
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        lights,
        LayoutSpec::Utia81,
        32,
        encoding,
    )
    .unwrap();
    btf_core::synth::capture(&source, &(0..24).collect::<Vec<u32>>()).unwrap()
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
        environment: None,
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
        environment: None,
        camera: Camera {
            position: Vec3::new(0.0, 0.6, 2.6),
            ..Default::default()
        },
        options,
    }
}

/// Mean FLIP error of `test` against `reference` (NVIDIA's FLIP, default viewing distance), and
/// the error map (magma).
pub fn mean_flip(reference: &image::RgbImage, test: &image::RgbImage) -> (f32, image::RgbImage) {
    let (w, h) = reference.dimensions();
    let a = nv_flip::FlipImageRgb8::with_data(w, h, reference.as_raw());
    let b = nv_flip::FlipImageRgb8::with_data(w, h, test.as_raw());
    let error = nv_flip::flip(a, b, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    let values = error.to_vec();
    let mean = values.iter().sum::<f32>() / values.len() as f32;
    let map = error.apply_color_lut(&nv_flip::magma_lut());
    (
        mean,
        image::RgbImage::from_raw(w, h, map.to_vec()).expect("same size"),
    )
}
