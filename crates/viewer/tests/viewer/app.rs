//! The viewer's wiring: every scene and built-in material renders headless; scene, material and
//! option changes reach the renderer; the panels exist (egui_kittest); the inspector's weights sum
//! to 1; bad files end in a log entry and a fallback, not a crash.

use btf_core::SpatialFilter;
use btf_core::bc::BlockFormat;
use btf_core::synth::MaterialKind;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use render::Material;
use render::demo::DemoScene;
use viewer::materials::{MaterialChoice, MaterialLibrary};
use viewer::{ViewerApp, ViewerSettings};

fn library(dir: &std::path::Path) -> MaterialLibrary {
    MaterialLibrary::with_builtin_size(dir.to_path_buf(), 16)
}

#[test]
fn every_scene_and_builtin_material_renders_headless() {
    let tmp = tempfile::tempdir().unwrap();
    let mut lib = library(tmp.path());
    let mesh = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/meshes/BoxTextured/BoxTextured.gltf");
    for scene in [
        DemoScene::Pbr,
        DemoScene::Plane,
        DemoScene::Object,
        DemoScene::Custom(mesh),
    ] {
        for kind in MaterialKind::ALL {
            let settings = ViewerSettings {
                scene: scene.clone(),
                material: MaterialChoice::Builtin(kind),
                ..Default::default()
            };
            let out = tmp.path().join(format!("{}-{kind}.png", scene.name()));
            let problems =
                viewer::headless::screenshot(&settings, (64, 48), &out, &mut lib).unwrap();
            assert!(problems.is_empty(), "{} {kind}: {problems:?}", scene.name());
            let img = image::open(&out).unwrap().to_rgb8();
            assert!(
                img.pixels().any(|p| p.0 != [0, 0, 0]),
                "{} {kind} rendered black",
                scene.name()
            );
        }
    }
    // The built-ins were cached on disk, one file per generated slice.
    let cached: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_dir())
        .collect();
    assert_eq!(cached.len(), 4);
    // Under the default sky each was factorised once, and its factors kept beside its slices.
    for dir in &cached {
        let form = dir.path().join("environment-factors-r16");
        assert!(
            btf_core::factor::FactorisedBtf::open(&form).is_ok(),
            "{}",
            form.display()
        );
    }
}

#[test]
fn changes_reach_the_renderer() {
    let tmp = tempfile::tempdir().unwrap();
    let mut lib = library(tmp.path());
    let mut s = ViewerSettings::default();
    let (scene, _) = s.scene(&mut lib);
    assert_eq!(scene.objects.len(), 1);
    assert!(matches!(&scene.objects[0].material, Material::Btf(m) if m.name == "fabric"));
    s.scene = DemoScene::Object;
    s.material = MaterialChoice::Builtin(MaterialKind::Leather);
    s.options.sampling.spatial = SpatialFilter::Trilinear;
    s.options.exposure = 2.5;
    s.lights.push(viewer::settings::LightSettings {
        polar_deg: 70.0,
        ..Default::default()
    });
    let (scene, _) = s.scene(&mut lib);
    assert_eq!(scene.objects.len(), 2);
    assert!(matches!(&scene.objects[0].material, Material::Btf(m) if m.name == "leather"));
    assert_eq!(scene.options.sampling.spatial, SpatialFilter::Trilinear);
    assert_eq!(scene.options.exposure, 2.5);
    assert_eq!(scene.lights.len(), 2);
    s.scene = DemoScene::Pbr;
    let (scene, _) = s.scene(&mut lib);
    assert!(
        scene
            .objects
            .iter()
            .all(|o| matches!(o.material, Material::Pbr { .. }))
    );
}

fn harness(app: ViewerApp) -> Harness<'static, ViewerApp> {
    let mut h = Harness::builder()
        .with_size(egui::vec2(1200.0, 800.0))
        .build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app);
    h.run_steps(3);
    h
}

#[test]
fn the_panels_exist_and_the_inspector_weights_sum_to_one() {
    let tmp = tempfile::tempdir().unwrap();
    let app = ViewerApp::with_library(ViewerSettings::default(), library(tmp.path()));
    let mut h = harness(app);
    for label in [
        "Stats",
        "Residency",
        "Inspector",
        "Log",
        "Light & sampling",
        "File",
        "Scenes",
        "Materials",
    ] {
        h.get_by_label(label);
    }
    // Let the slices stream in, then click the middle of the image.
    for _ in 0..200 {
        h.run_steps(1);
        if h.state().residency().is_some_and(|r| r.pending == 0) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(
        !h.state().history.samples.is_empty(),
        "no frame was rendered"
    );
    let app = h.state_mut();
    assert!(
        app.residency().is_some(),
        "the plane's material has a residency report"
    );
    // The plane fills the lower middle of the default view.
    let [w, hgt] = app.image_size();
    app.inspect(w / 2, hgt * 3 / 5);
    let inspection = app
        .inspection
        .clone()
        .expect("the centre pixel shows the plane");
    let sum = |w: &[(u32, f32)]| w.iter().map(|(_, x)| x).sum::<f32>();
    assert!(
        (sum(&inspection.light_weights) - 1.0).abs() < 1e-4,
        "{inspection:?}"
    );
    assert!(
        (sum(&inspection.view_weights) - 1.0).abs() < 1e-4,
        "{inspection:?}"
    );
    assert!(inspection.view_weights.len() <= 3 && inspection.light_weights.len() <= 3);
    h.run_steps(2);
    h.get_by_label_contains("light weights (sum 1.0000)");
}

/// A headless device standing in for eframe's, and the render state egui paints with on it.
fn window_device() -> (render::GpuContext, eframe::egui_wgpu::RenderState) {
    use eframe::egui_wgpu;
    let ctx = render::GpuContext::headless().unwrap();
    let format = wgpu::TextureFormat::Rgba8Unorm;
    let state = egui_wgpu::RenderState {
        adapter: ctx.adapter.clone(),
        available_adapters: vec![ctx.adapter.clone()],
        instance: wgpu::Instance::default(),
        device: ctx.device.clone(),
        queue: ctx.queue.clone(),
        target_format: format,
        renderer: std::sync::Arc::new(egui::mutex::RwLock::new(egui_wgpu::Renderer::new(
            &ctx.device,
            format,
            Default::default(),
        ))),
    };
    (ctx, state)
}

/// In the window the renderer draws on the window's own device (here a headless one standing in
/// for eframe's) into a texture that egui shows as a native texture, and that image is the one
/// a headless screenshot of the same settings gives.
#[test]
fn the_window_draws_on_its_own_device_what_a_screenshot_shows() {
    let tmp = tempfile::tempdir().unwrap();
    let (ctx, state) = window_device();
    let app = ViewerApp::in_window(
        ViewerSettings::default(),
        library(tmp.path()),
        Some(state.clone()),
    );
    let mut h = harness(app);
    // The screenshot waits for the sky's factors; the window is compared once it has them too
    // (made in the background: seconds, longer while other tests share the cores).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    while std::time::Instant::now() < deadline {
        h.run_steps(1);
        let app = h.state();
        if app.residency().is_some_and(|r| r.pending == 0)
            && app
                .log
                .iter()
                .any(|l| l.message.contains("factorised for the environment"))
        {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    h.run_steps(2);
    let app = h.state();
    assert!(
        app.log.iter().all(|l| l.level != log::Level::Error),
        "{:?}",
        app.log
    );
    assert!(
        app.log
            .iter()
            .any(|l| l.message.contains("the window's device"))
    );
    let texture = app.window_target().expect("drawn on the window's device");
    let [w, hgt] = app.image_size();
    assert_eq!((texture.width(), texture.height()), (w, hgt));
    let window = render::readback::read_textures(&ctx, &[texture], w, hgt, 4)
        .unwrap()
        .pop()
        .unwrap();
    let out = tmp.path().join("shot.png");
    let mut lib = library(tmp.path());
    let problems =
        viewer::headless::screenshot(&ViewerSettings::default(), (w, hgt), &out, &mut lib).unwrap();
    assert!(problems.is_empty(), "{problems:?}");
    let shot = image::open(&out).unwrap().to_rgba8();
    let differing = window
        .chunks_exact(4)
        .zip(shot.pixels())
        .filter(|(a, b)| (0..3).any(|k| a[k].abs_diff(b.0[k]) > 2))
        .count();
    let lit = shot.pixels().filter(|p| p.0[..3] != [0, 0, 0]).count();
    assert!(lit > 1000, "the plane covers the image ({lit} px)");
    assert!(
        differing * 1000 <= lit,
        "{differing} of {lit} px differ from the screenshot"
    );
}

/// One triangle (positions then uvs) as a base64 data URI, and its length.
fn quad_buffer() -> (String, usize) {
    let values: [f32; 15] = [
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0,
    ];
    let bytes: &[u8] = bytemuck::cast_slice(&values);
    use base64::Engine;
    let encoded = base64::engine::general_purpose::STANDARD.encode(bytes);
    (
        format!("data:application/octet-stream;base64,{encoded}"),
        bytes.len(),
    )
}

/// The showroom (four measured materials, two textured PBR objects, its own lights and camera)
/// in the window converges to what a headless screenshot of it shows.
#[test]
fn the_showroom_draws_in_the_window_as_in_a_screenshot() {
    let tmp = tempfile::tempdir().unwrap();
    let (ctx, state) = window_device();
    let mut settings = ViewerSettings::default();
    settings.open_scene(DemoScene::Showroom);
    settings.environment.choice = viewer::settings::EnvironmentChoice::None;
    let app = ViewerApp::in_window(settings.clone(), library(tmp.path()), Some(state.clone()));
    let mut h = harness(app);
    let [w, hgt] = h.state().image_size();
    let out = tmp.path().join("shot.png");
    let mut lib = library(tmp.path());
    let problems = viewer::headless::screenshot(&settings, (w, hgt), &out, &mut lib).unwrap();
    assert!(problems.is_empty(), "{problems:?}");
    let shot = image::open(&out).unwrap().to_rgba8();
    let lit = shot.pixels().filter(|p| p.0[..3] != [0, 0, 0]).count();
    assert!(lit > 1000, "the showroom covers the image ({lit} px)");
    // The window streams its slices in over frames; it must reach the screenshot.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let mut differing = lit;
    while std::time::Instant::now() < deadline && differing * 1000 > lit {
        h.run_steps(5);
        let texture = h
            .state()
            .window_target()
            .expect("drawn on the window's device");
        let window = render::readback::read_textures(&ctx, &[texture], w, hgt, 4)
            .unwrap()
            .pop()
            .unwrap();
        differing = window
            .chunks_exact(4)
            .zip(shot.pixels())
            .filter(|(a, b)| (0..3).any(|k| a[k].abs_diff(b.0[k]) > 2))
            .count();
    }
    assert!(
        differing * 1000 <= lit,
        "{differing} of {lit} px differ from the screenshot"
    );
    assert!(
        h.state().log.iter().all(|l| l.level != log::Level::Error),
        "{:?}",
        h.state().log
    );
}

#[test]
fn bad_files_end_in_a_log_entry_and_a_fallback() {
    let tmp = tempfile::tempdir().unwrap();
    let app = ViewerApp::with_library(ViewerSettings::default(), library(tmp.path()));
    let mut h = harness(app);
    // A corrupt OBJ.
    let obj = tmp.path().join("broken.obj");
    std::fs::write(&obj, "v 0 0 0\nf 1 2 3\nthis is not obj\n").unwrap();
    h.state_mut().set_scene(DemoScene::Custom(obj));
    h.run_steps(2);
    assert!(
        h.state()
            .log
            .iter()
            .any(|l| l.message.contains("broken.obj") && l.message.contains("default cube")),
        "{:?}",
        h.state().log
    );
    // A glTF scene whose measured material cannot be opened: drawn by its fallback, and said.
    let gltf = tmp.path().join("scene.gltf");
    let (uri, length) = quad_buffer();
    let scene = serde_json::json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "floor"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "material": 0}]}],
        "materials": [{"name": "carpet", "extensions": {"BTFR_measured_material": {"uri": "nowhere.btf"}}}],
        "buffers": [{"uri": uri, "byteLength": length}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 0.0, 1.0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"}
        ]
    });
    std::fs::write(&gltf, scene.to_string()).unwrap();
    h.state_mut().set_scene(DemoScene::Gltf(gltf));
    h.run_steps(2);
    assert!(
        h.state().log.iter().any(|l| l.message.contains("'carpet'")
            && l.message.contains("nowhere.btf")
            && l.message.contains("fallback")),
        "{:?}",
        h.state().log
    );
    // A glTF file that is not one: a default cube, and why.
    let broken = tmp.path().join("broken.glb");
    std::fs::write(&broken, b"glTF\x02\0\0\0\xff\xff\xff\xff").unwrap();
    h.state_mut().set_scene(DemoScene::Gltf(broken));
    h.run_steps(2);
    assert!(
        h.state()
            .log
            .iter()
            .any(|l| l.message.contains("broken.glb") && l.message.contains("default cube")),
        "{:?}",
        h.state().log
    );
    // A package with a missing slice: the material is drawn magenta and the log says why.
    let btf = btf_core::synth::capture(
        &btf_core::synth::SynthSource::new(
            MaterialKind::Test,
            1,
            btf_core::LayoutSpec::Utia81,
            btf_core::LayoutSpec::Utia81,
            8,
            btf_core::Encoding::Srgb8,
        )
        .unwrap(),
        &(0..81).collect::<Vec<_>>(),
    )
    .unwrap();
    let pkg = btf_core::package::write_package(&btf, tmp.path().join("pkg"), false).unwrap();
    for l in 0..81 {
        std::fs::remove_file(pkg.join(format!("light_{l:03}.png"))).unwrap();
    }
    h.state_mut().set_scene(DemoScene::Plane);
    h.state_mut().set_material(MaterialChoice::Path(pkg));
    for _ in 0..50 {
        h.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(
        h.state().log.iter().any(|l| l.message.contains("light_0")),
        "{:?}",
        h.state().log
    );
    assert!(
        h.state().log.iter().any(|l| l.message.contains("magenta")),
        "{:?}",
        h.state().log
    );
    // A material folder that is not a material at all.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    h.state_mut().set_material(MaterialChoice::Path(empty));
    h.run_steps(2);
    assert!(
        h.state()
            .log
            .iter()
            .any(|l| l.message.contains("no images named by their angles")),
        "{:?}",
        h.state().log
    );
}

/// A factorised package and a DFMF file open like any material, both drawn from their factors:
/// every light is resident (the residency report says so), and moving the light needs no
/// streaming. Under the sky, factors the GPU's environment sum does not take are drawn in their
/// environment factors.
#[test]
fn factorised_packages_and_dfmf_files_open_and_render() {
    use btf_core::factor::{CompressOptions, FactorSpace, compress};
    use btf_core::layout::LayoutSpec;
    use btf_core::synth::{SynthSource, capture};
    let tmp = tempfile::tempdir().unwrap();
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        LayoutSpec::Utia81,
        LayoutSpec::Utia81,
        8,
        btf_core::Encoding::Srgb8,
    )
    .unwrap();
    let btf = capture(&source, &(0..81).collect::<Vec<u32>>()).unwrap();
    let options = CompressOptions {
        rank: 4,
        ..CompressOptions::default()
    };
    let f = compress(&btf, &options, &|| {}).unwrap();
    let package = tmp.path().join("fabric-k4");
    f.write(&package, false).unwrap();
    let linear = CompressOptions {
        space: Some(FactorSpace::Linear),
        ..options
    };
    // Local PCA: 4 clusters of texels, 4 terms each (format version 4).
    let clustered = tmp.path().join("fabric-lpca");
    compress(
        &btf,
        &CompressOptions {
            clusters: 4,
            ..options
        },
        &|| {},
    )
    .unwrap()
    .write(&clustered, false)
    .unwrap();
    // Quantised local PCA: 4 clusters of 4 terms in 8 bits, BC5 maps (format version 5).
    let quantised = tmp.path().join("fabric-q8");
    let q = btf_core::factor::QuantiseOptions {
        clusters: 4,
        rank: 4,
        map_format: btf_core::factor::MapFormat::Bc5,
        ..Default::default()
    };
    btf_core::factor::quantise(&btf, &q, &|| {})
        .unwrap()
        .write(&quantised, false)
        .unwrap();
    let dfmf = tmp.path().join("fabric.btf");
    btf_core::dfmf::Dfmf::from_factorised(&compress(&btf, &linear, &|| {}).unwrap())
        .unwrap()
        .write(&dfmf, false)
        .unwrap();
    let mut lib = library(tmp.path());
    // Factorised materials are drawn from their factors whatever the block format.
    let m = lib.get(
        &MaterialChoice::Path(package.clone()),
        Some(BlockFormat::Bc7),
    );
    assert!(matches!(m, Material::Factorised(_)), "{m:?}");
    let m = lib.get(&MaterialChoice::Path(dfmf.clone()), None);
    assert!(
        matches!(&m, Material::Factorised(f) if matches!(f.btf.terms(), btf_core::factor::Terms::PerChannel { .. })),
        "{m:?}"
    );
    for (path, light) in [
        (&package, (20.0, 10.0)),
        (&package, (60.0, 250.0)),
        (&clustered, (40.0, 120.0)),
        (&quantised, (50.0, 300.0)),
        (&dfmf, (30.0, 45.0)),
    ] {
        let mut settings = ViewerSettings {
            scene: DemoScene::Plane,
            material: MaterialChoice::Path(path.clone()),
            ..Default::default()
        };
        settings.lights[0].polar_deg = light.0;
        settings.lights[0].azimuth_deg = light.1;
        let out = tmp.path().join("shot.png");
        let problems = viewer::headless::screenshot(&settings, (64, 48), &out, &mut lib).unwrap();
        assert!(problems.is_empty(), "{}: {problems:?}", path.display());
        let img = image::open(&out).unwrap().to_rgb8();
        assert!(
            img.pixels().any(|p| p.0 != [0, 0, 0]),
            "{} rendered black",
            path.display()
        );
    }
    // Under the default sky, the factors the GPU's environment sum does not take (per-channel,
    // clustered, quantised) were drawn in their environment factors, one global basis the
    // screenshot waited for; a global basis is drawn as it is.
    for (path, form) in [
        (&dfmf, true),
        (&clustered, true),
        (&quantised, true),
        (&package, false),
    ] {
        let choice = MaterialChoice::Path(path.clone());
        assert_eq!(
            lib.has_environment_factors(&choice),
            form,
            "{}",
            path.display()
        );
        let material = lib.get(&choice, None);
        let drawn = lib.under_environment(&choice, material);
        assert!(
            matches!(&drawn, Material::Factorised(f)
                if render::environment_unsupported(&f.btf).is_none()),
            "{}: {drawn:?}",
            path.display()
        );
    }
    // The residency the viewer's stats show for a material (without an environment: the
    // material itself, not its environment factors).
    let residency_of = |path: std::path::PathBuf| {
        let mut settings = ViewerSettings {
            material: MaterialChoice::Path(path),
            ..Default::default()
        };
        settings.environment.choice = viewer::settings::EnvironmentChoice::None;
        let mut h = harness(ViewerApp::with_library(settings, library(tmp.path())));
        h.run_steps(2);
        h.state()
            .residency()
            .expect("the factorised material's residency")
    };
    let report = residency_of(package);
    assert_eq!(report.resident_lights.len(), 81);
    assert_eq!(report.pending, 0);
    assert_eq!(report.gpu_encoding.to_string(), "factorised, rank 4");
    // The stats name a clustered material's encoding and count its GPU bytes.
    let clustered_report = residency_of(clustered);
    assert_eq!(
        clustered_report.gpu_encoding.to_string(),
        "local PCA, 4 clusters of rank 4"
    );
    assert!(clustered_report.resident_bytes > report.resident_bytes);
    let quantised_report = residency_of(quantised);
    assert_eq!(
        quantised_report.gpu_encoding.to_string(),
        "4 clusters of rank 4, quantised (bc5 maps, ycc basis) in srgb"
    );
    assert_eq!(quantised_report.resident_lights.len(), 81);
}

/// The block format is part of the material: each format is a material of its own (its own GPU
/// layers), opened once, over the same slice source.
#[test]
fn image_materials_are_block_compressed_as_asked_and_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let mut lib = library(tmp.path());
    let fabric = MaterialChoice::Builtin(MaterialKind::Fabric);
    let btf = |m: Material| match m {
        Material::Btf(b) => b,
        other => panic!("{other:?}"),
    };
    let rgba = btf(lib.get(&fabric, None));
    let bc1 = btf(lib.get(&fabric, Some(BlockFormat::Bc1)));
    let bc7 = btf(lib.get(&fabric, Some(BlockFormat::Bc7)));
    assert_eq!(
        (rgba.block_format, bc1.block_format, bc7.block_format),
        (None, Some(BlockFormat::Bc1), Some(BlockFormat::Bc7))
    );
    assert!(std::sync::Arc::ptr_eq(&rgba.source, &bc1.source));
    assert_ne!(rgba.id(), bc1.id());
    assert_eq!(btf(lib.get(&fabric, Some(BlockFormat::Bc1))).id(), bc1.id());
    assert_eq!(btf(lib.get(&fabric, None)).id(), rgba.id());
}

/// Environments: an `.hdr` file lights the PBR scene and shows behind it; a corrupt one is named
/// in the problems and the sky stands in; under the sky an image BTF says (in the window's log
/// and its residency report) that it takes no environment light, and the window keeps drawing
/// progressive frames until the mean has settled.
#[test]
fn environments_light_the_scene_and_bad_ones_fall_back_to_the_sky() {
    use viewer::settings::{EnvironmentChoice, EnvironmentSettings};
    let tmp = tempfile::tempdir().unwrap();
    let mut lib = library(tmp.path());
    // A 16 x 8 map, bright above the horizon: through the image crate's Radiance encoder.
    let hdr = tmp.path().join("bright.hdr");
    let pixels: Vec<image::Rgb<f32>> = (0..16 * 8)
        .map(|i| image::Rgb(if i < 64 { [4.0, 3.0, 2.0] } else { [0.1; 3] }))
        .collect();
    image::codecs::hdr::HdrEncoder::new(std::fs::File::create(&hdr).unwrap())
        .encode(&pixels, 16, 8)
        .unwrap();
    let shot = |lib: &mut MaterialLibrary, choice: EnvironmentChoice, name: &str| {
        let settings = ViewerSettings {
            scene: DemoScene::Pbr,
            environment: EnvironmentSettings {
                choice,
                ..Default::default()
            },
            ..Default::default()
        };
        let out = tmp.path().join(name);
        let problems = viewer::headless::screenshot(&settings, (64, 48), &out, lib).unwrap();
        (problems, image::open(&out).unwrap().to_rgb8())
    };
    let (problems, dark) = shot(&mut lib, EnvironmentChoice::None, "none.png");
    assert!(problems.is_empty(), "{problems:?}");
    let (problems, lit) = shot(&mut lib, EnvironmentChoice::Path(hdr.clone()), "hdr.png");
    assert!(problems.is_empty(), "{problems:?}");
    let sum = |img: &image::RgbImage| img.pixels().map(|p| p.0[0] as u64).sum::<u64>();
    assert!(
        sum(&lit) > sum(&dark) * 3 / 2,
        "{} vs {}",
        sum(&lit),
        sum(&dark)
    );
    // The corner is background: the map's lower half, not black.
    assert_ne!(lit.get_pixel(0, 47).0, [0, 0, 0]);
    let corrupt = tmp.path().join("corrupt.hdr");
    std::fs::write(&corrupt, b"#?RADIANCE\nthis is not a picture\n").unwrap();
    let (problems, _) = shot(&mut lib, EnvironmentChoice::Path(corrupt), "corrupt.png");
    assert!(
        problems
            .iter()
            .any(|p| p.contains("corrupt.hdr") && p.contains("showing the sky")),
        "{problems:?}"
    );
    // In the window: an image BTF under the sky, progressive mode.
    let mut settings = ViewerSettings::default();
    settings.environment.choice = EnvironmentChoice::Sky;
    settings.environment.light.mode =
        btf_core::environment::EnvironmentMode::Progressive { per_frame: 8 };
    let mut h = harness(ViewerApp::with_library(
        settings.clone(),
        library(tmp.path()),
    ));
    // The first frame: the image BTF at once, unlit by the environment, and its factorisation
    // started in the background (the renderer's advice to factorise it is not repeated).
    h.run_steps(1);
    let logged = |h: &Harness<'_, ViewerApp>, text: &str| {
        h.state().log.iter().any(|l| l.message.contains(text))
    };
    assert!(
        logged(&h, "factorising 'fabric' for the environment")
            && !logged(&h, render::notes::UNLIT_BY_ENVIRONMENT),
        "{:?}",
        h.state().log
    );
    // Then the factors take the environment's light (the built-in is 16 x 16 here: seconds).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    while !logged(&h, "factorised for the environment") && std::time::Instant::now() < deadline {
        h.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(
        logged(&h, "factorised for the environment"),
        "{:?}",
        h.state().log
    );
    for _ in 0..10 {
        h.run_steps(1);
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let report = h.state().residency().expect("the factorised material");
    assert!(
        report.gpu_encoding.to_string().contains("factorised")
            && report
                .environment
                .as_ref()
                .is_some_and(|e| e.to_string().starts_with("lit by the environment")),
        "{report:?}"
    );
    assert!(
        h.state().progressive_frames() > 1,
        "progressive mode kept drawing"
    );
    // The inspector reads the factorised form: its lookup's weights, its reconstructed slice.
    let app = h.state_mut();
    let [w, hgt] = app.image_size();
    app.inspect(w / 2, hgt * 3 / 5);
    let inspection = app.inspection.clone().expect("the plane under the sky");
    let sum = |w: &[(u32, f32)]| w.iter().map(|(_, x)| x).sum::<f32>();
    assert!(
        (sum(&inspection.light_weights) - 1.0).abs() < 1e-4,
        "{inspection:?}"
    );
    // The next start reads the form from the built-in's cache; an unreadable one is made again.
    let waited = |settings: &ViewerSettings| {
        let mut h = harness(ViewerApp::with_library(
            settings.clone(),
            library(tmp.path()),
        ));
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
        // Until the factors arrive ("reading 'fabric' factorised ... from the cache" is only
        // the start).
        while !logged(&h, "lit by it from now on") && std::time::Instant::now() < deadline {
            h.run_steps(1);
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        h.state().log.clone()
    };
    let log = waited(&settings);
    let has =
        |log: &[viewer::panels::LogLine], text: &str| log.iter().any(|l| l.message.contains(text));
    assert!(
        has(
            &log,
            "reading 'fabric' factorised for the environment from the cache"
        ) && has(&log, "read from the cache in"),
        "{log:?}"
    );
    let kept: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .flatten()
        .map(|e| e.path().join("environment-factors-r16"))
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(kept.len(), 1, "{kept:?}");
    std::fs::write(kept[0].join("spatial.f16"), b"not factors").unwrap();
    let log = waited(&settings);
    assert!(
        has(&log, "the cached environment factors are unreadable")
            && has(&log, "made in")
            && !has(&log, "not kept"),
        "{log:?}"
    );
    assert!(btf_core::factor::FactorisedBtf::open(&kept[0]).is_ok());
}

/// A Bonn UBO2003-style zip archive opens as downloaded, from disk (the menu, `--material`) and
/// from bytes (the web page's URL or drop), streams its light slices and renders; a file of
/// another kind is refused by name.
#[test]
fn bonn_archives_open_from_disk_and_from_bytes_and_render() {
    use btf_core::bonn_archive::{ImageFormat, write_bonn_archive};
    use btf_core::layout::{LayoutSpec, UniformGrid};
    use btf_core::synth::SynthSource;
    let tmp = tempfile::tempdir().unwrap();
    let grid = LayoutSpec::Uniform(UniformGrid {
        azimuth_steps: 6,
        polar_steps: 3,
        max_polar_deg: 75.0,
    });
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        grid.clone(),
        grid,
        16,
        btf_core::Encoding::Srgb8,
    )
    .unwrap()
    .with_rays_per_pixel_side(1);
    let archive = tmp.path().join("UBO_FABRIC.zip");
    write_bonn_archive(&archive, &source, ImageFormat::Jpeg { quality: 90 }).unwrap();
    let mut lib = library(tmp.path());
    let m = lib.get(&MaterialChoice::Path(archive.clone()), None);
    assert!(matches!(m, Material::Btf(_)), "{m:?}");
    let settings = ViewerSettings {
        scene: DemoScene::Plane,
        material: MaterialChoice::Path(archive.clone()),
        ..Default::default()
    };
    let out = tmp.path().join("shot.png");
    let problems = viewer::headless::screenshot(&settings, (64, 48), &out, &mut lib).unwrap();
    assert!(problems.is_empty(), "{problems:?}");
    let from_disk = image::open(&out).unwrap().to_rgb8();
    assert!(
        from_disk.pixels().any(|p| p.0 != [0, 0, 0]),
        "rendered black"
    );
    let bytes = std::fs::read(&archive).unwrap();
    let choice = lib.insert_bytes("UBO_FABRIC.zip", &bytes).unwrap();
    assert!(matches!(lib.get(&choice, None), Material::Btf(_)));
    let memory = ViewerSettings {
        material: choice,
        ..settings
    };
    let problems = viewer::headless::screenshot(&memory, (64, 48), &out, &mut lib).unwrap();
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(image::open(&out).unwrap().to_rgb8(), from_disk);
    let refused = lib.insert_bytes("notes.txt", b"x").unwrap_err().to_string();
    assert!(refused.contains(".zip archive"), "{refused}");
}
