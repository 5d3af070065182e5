//! Residency driven by the scene: only the light slices the scene needs are on the GPU, under a
//! budget, streamed in without waiting when lights move.

use crate::common;

use btf_core::synth::MaterialKind;
use btf_core::{Encoding, LayoutSpec};
use render::{Light, Material, OutputMode, RenderOptions};

#[test]
fn a_plane_under_one_directional_light_needs_at_most_three_slices() {
    let mut renderer = common::renderer();
    let (material, _) = common::synth(
        MaterialKind::Fabric,
        LayoutSpec::Utia81,
        16,
        Encoding::Srgb8,
    );
    let scene = common::plane_scene(Material::Btf(material.clone()), RenderOptions::default());
    renderer.render_to_image(&scene, 64, 48).unwrap();
    let r = renderer.residency(material.id()).unwrap();
    assert!(
        !r.resident_lights.is_empty() && r.resident_lights.len() <= 3,
        "{r:?}"
    );
    assert_eq!(
        r.full_bytes,
        81 * r.resident_bytes / r.resident_lights.len() as u64
    );
    assert_eq!(r.pending, 0);
    // Nearest on the light axis: one slice.
    let nearest = RenderOptions {
        sampling: btf_core::SampleOptions {
            light: btf_core::AngularMode::Nearest,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut renderer = common::renderer();
    renderer
        .render_to_image(
            &common::plane_scene(Material::Btf(material.clone()), nearest),
            64,
            48,
        )
        .unwrap();
    assert_eq!(
        renderer
            .residency(material.id())
            .unwrap()
            .resident_lights
            .len(),
        1
    );
}

#[test]
fn a_sphere_needs_many_slices_and_the_budget_is_respected() {
    let (material, _) = common::synth(MaterialKind::Test, LayoutSpec::Utia81, 16, Encoding::Srgb8);
    let mut renderer = common::renderer();
    let scene = common::sphere_scene(Material::Btf(material.clone()), RenderOptions::default());
    renderer.render_to_image(&scene, 64, 48).unwrap();
    let full = renderer.residency(material.id()).unwrap();
    assert!(full.resident_lights.len() > 10, "{full:?}");
    assert_eq!(full.over_budget, 0);
    // A budget of two slices: two resident, the rest reported over budget, still an image.
    let slot = full.resident_bytes / full.resident_lights.len() as u64;
    let tight = RenderOptions {
        slice_budget_bytes: 2 * slot,
        ..Default::default()
    };
    let (material, _) = common::synth(MaterialKind::Test, LayoutSpec::Utia81, 16, Encoding::Srgb8);
    let mut renderer = common::renderer();
    let scene = common::sphere_scene(Material::Btf(material.clone()), tight);
    let img = renderer.render_to_image(&scene, 64, 48).unwrap();
    let r = renderer.residency(material.id()).unwrap();
    assert_eq!((r.capacity, r.resident_lights.len()), (2, 2), "{r:?}");
    assert_eq!(r.over_budget, full.resident_lights.len() - 2);
    assert!(
        img.pixels().filter(|p| p[0] > 0).count() > 100,
        "the stand-in slices still shade the sphere"
    );
}

#[test]
fn moving_lights_stream_slices_in_without_waiting() {
    let (material, _) = common::synth(
        MaterialKind::Fabric,
        LayoutSpec::Utia81,
        16,
        Encoding::Srgb8,
    );
    let mut renderer = common::renderer();
    let mut scene = common::plane_scene(Material::Btf(material.clone()), RenderOptions::default());
    renderer.render_to_image(&scene, 64, 48).unwrap();
    let before = renderer.residency(material.id()).unwrap().resident_lights;
    // The light moves: the next frame is drawn at once with what is resident (the loader renders
    // the new slices in the background), and later frames pick them up.
    let texture = renderer
        .context()
        .device
        .create_texture(&wgpu::TextureDescriptor {
            label: None,
            size: wgpu::Extent3d {
                width: 64,
                height: 48,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: render::renderer::DISPLAY_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
    let view = texture.create_view(&Default::default());
    let target = render::RenderTarget {
        view: &view,
        format: render::renderer::DISPLAY_FORMAT,
        width: 64,
        height: 48,
    };
    scene.lights[0] = Light::directional_from(20.0, 300.0, 1.0);
    renderer
        .render(&scene, &target, OutputMode::Display)
        .unwrap();
    let first = renderer.residency(material.id()).unwrap();
    assert!(
        first.pending > 0,
        "the frame waited for the loader: {first:?}"
    );
    let mut frames = 0;
    while renderer.residency(material.id()).unwrap().pending > 0 && frames < 2000 {
        renderer
            .render(&scene, &target, OutputMode::Display)
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(5));
        frames += 1;
    }
    let after = renderer.residency(material.id()).unwrap();
    assert_eq!(after.pending, 0, "{after:?}");
    assert_ne!(after.resident_lights, before);
}

/// The showroom's four image BTFs share one budget (btf-core's `residency::share_budget`): with
/// room for all, each holds what it needs; with too little, the shares add up to the budget at
/// most, each material keeps slices (none vanishes) and reports what it lacks.
#[test]
fn materials_share_one_budget() {
    use render::demo::{DemoScene, builtin_material, scene_with};
    let builtins: Vec<_> = MaterialKind::ALL
        .into_iter()
        .map(|k| (k, builtin_material(k, 16).unwrap()))
        .collect();
    let showroom = |budget: u64| {
        let options = RenderOptions {
            slice_budget_bytes: budget,
            ..Default::default()
        };
        let (scene, _) = scene_with(
            &DemoScene::Showroom,
            Material::Missing("not drawn".into()),
            options,
            &mut |kind| Material::Btf(builtins.iter().find(|(k, _)| *k == kind).unwrap().1.clone()),
        );
        scene
    };
    let reports = |renderer: &render::Renderer| -> Vec<render::ResidencyReport> {
        builtins
            .iter()
            .map(|(_, m)| renderer.residency(m.id()).unwrap())
            .collect()
    };
    let mut renderer = common::renderer();
    renderer
        .render_to_image(&showroom(512 << 20), 96, 64)
        .unwrap();
    let roomy = reports(&renderer);
    for r in &roomy {
        assert_eq!((r.over_budget, r.pending), (0, 0), "{r:?}");
    }
    // A budget of a fifth of what they need together.
    let needed: u64 = roomy.iter().map(|r| r.resident_bytes).sum();
    let budget = needed / 5;
    let mut renderer = common::renderer();
    renderer.render_to_image(&showroom(budget), 96, 64).unwrap();
    let tight = reports(&renderer);
    let shared: u64 = tight.iter().map(|r| r.budget_bytes).sum();
    let resident: u64 = tight.iter().map(|r| r.resident_bytes).sum();
    assert!(
        shared <= budget && resident <= budget,
        "{shared} {resident} of {budget}: {tight:?}"
    );
    assert!(
        tight.iter().all(|r| !r.resident_lights.is_empty()),
        "{tight:?}"
    );
    assert!(
        tight.iter().map(|r| r.over_budget).sum::<usize>() > 0,
        "{tight:?}"
    );
}
