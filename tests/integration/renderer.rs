//! The renderer's own bookkeeping: the inspector's single-pixel pass sees what the full render
//! shows at that pixel, and depth and MSAA attachments are made once per size, not per frame.

use crate::common;

use btf_core::synth::MaterialKind;
use btf_core::{Encoding, LayoutSpec};
use render::{Material, OutputMode, RenderOptions};

#[test]
fn the_inspected_pixel_is_the_rendered_pixel() {
    let mut renderer = common::renderer();
    let (material, _) = common::synth(
        MaterialKind::Fabric,
        LayoutSpec::Utia81,
        16,
        Encoding::Srgb8,
    );
    let scene = common::sphere_scene(Material::Btf(material), RenderOptions::default());
    let (w, h) = (64, 48);
    let mut full = |mode| renderer.render_pixels(&scene, w, h, mode).unwrap();
    let outputs = [
        full(OutputMode::Linear),
        full(OutputMode::UvLod),
        full(OutputMode::LightInTangent),
        full(OutputMode::ViewInTangent),
    ];
    // f32 targets where the device takes 64 bytes per sample, else f16.
    let tolerance = 2e-3;
    let (mut covered, mut empty) = (0, 0);
    for (x, y) in [(32, 24), (20, 30), (45, 12), (0, 0), (63, 47), (31, 40)] {
        let inspected = renderer.inspect_pixel(&scene, w, h, x, y).unwrap();
        let uv = outputs[1].get(x, y);
        match inspected {
            None => {
                assert!(uv[3] < 0.5, "({x}, {y}) is covered in the full render");
                empty += 1;
            }
            Some(p) => {
                assert!(uv[3] > 0.5, "({x}, {y}) is background in the full render");
                let pairs = [
                    (p.radiance, &outputs[0]),
                    (p.uv_lod, &outputs[1]),
                    (p.light_in_tangent, &outputs[2]),
                    (p.view_in_tangent, &outputs[3]),
                ];
                for (k, (value, image)) in pairs.iter().enumerate() {
                    let expected = glam::Vec3::from_slice(&image.get(x, y)[..3]);
                    let scale = expected.abs().max_element().max(1.0);
                    assert!(
                        (*value - expected).abs().max_element() <= tolerance * scale,
                        "({x}, {y}) output {k}: inspected {value}, rendered {expected}"
                    );
                }
                covered += 1;
            }
        }
    }
    assert!(
        covered >= 3 && empty >= 2,
        "{covered} covered, {empty} empty"
    );
}

#[test]
fn depth_and_msaa_attachments_are_made_once_per_size() {
    let mut renderer = common::renderer();
    let scene = common::sphere_scene(
        Material::Pbr {
            base_color: glam::Vec3::splat(0.5),
            metallic: 0.0,
            roughness: 0.5,
        },
        RenderOptions::default(),
    );
    renderer.render_to_image(&scene, 64, 48).unwrap();
    let one = renderer.cached_attachments();
    renderer.render_to_image(&scene, 64, 48).unwrap();
    assert_eq!(
        renderer.cached_attachments(),
        one,
        "a second frame made new ones"
    );
    let msaa = render::Scene {
        options: RenderOptions {
            msaa_samples: 4,
            ..Default::default()
        },
        ..scene.clone()
    };
    renderer.render_to_image(&msaa, 64, 48).unwrap();
    renderer.render_to_image(&msaa, 64, 48).unwrap();
    assert_eq!(
        renderer.cached_attachments(),
        one + 2,
        "MSAA depth and colour, once"
    );
    for size in [32, 40, 48, 56] {
        renderer.render_to_image(&scene, size, size).unwrap();
    }
    assert!(renderer.cached_attachments() <= 4, "old sizes are dropped");
}
