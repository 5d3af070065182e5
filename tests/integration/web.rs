//! The web viewer in headless Chromium (`scripts/web.sh build`, served on localhost, driven over
//! the DevTools protocol). Each page must show its first complete frame with nothing logged as an
//! error in its console, and look like the native renderer's image of the same scene, size and
//! settings: mean FLIP at most [`MEAN_FLIP_LIMIT`]. Both images and the FLIP map are written to
//! `target/web-test/`. The page's default look is the built-in sky, the built-in material lit by
//! it through the environment factors the site ships; the native side reads the same factors.

use crate::common;

use clap::Parser;
use common::browser::{Browser, build_site, serve};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::Duration;
use viewer::cli::Args;
use viewer::materials::MaterialLibrary;
use viewer::web::{FIRST_FRAME_SIGNAL, INSPECT_SIGNAL, WEB_BUILTIN_SIZE, WEB_FACTORS_DIR};

/// The page's viewport and the native image, pixels.
const SIZE: (u32, u32) = (640, 360);

/// Mean FLIP above which the browser's image fails. Where it comes from: both images come from
/// the same WGSL on different rasterisers (SwiftShader against lavapipe), so only rounding and
/// edge coverage differ (0.005 measured), while the same scene under another light measures 0.16
/// (checked in the WebGPU test).
const MEAN_FLIP_LIMIT: f32 = 0.05;

/// Generous: CI machines are slower than this one (the measured figure is `cargo bench --bench
/// web`'s, not this bound).
const FIRST_FRAME_TIMEOUT: Duration = Duration::from_secs(240);

/// The site, built once for every test of this file.
fn site() -> PathBuf {
    static SITE: OnceLock<PathBuf> = OnceLock::new();
    SITE.get_or_init(build_site).clone()
}

/// What the page logs once a built-in's environment factors from the site light it.
const LIT_BY_THE_SITE_FORM: &str = "factorised for the environment (rank 16, fetched from the site";

/// The page at `query` against the native renderer given the same options; the page's image and
/// console. One browser at a time: two software rasterisers at once on two cores would only
/// slow each other down.
fn compare(
    name: &str,
    query: &str,
    shows: &str,
    native_options: &[&str],
    roots: Vec<PathBuf>,
) -> (image::RgbImage, String) {
    static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let port = serve(roots);
    let mut browser = Browser::launch(SIZE.0, SIZE.1);
    browser.open(&format!("http://127.0.0.1:{port}/?bare&{query}"));
    let line = browser.wait_for_console(FIRST_FRAME_SIGNAL, FIRST_FRAME_TIMEOUT);
    println!("{name}: {line}");
    assert!(
        line.contains(shows),
        "{name}: expected {shows} on screen: {line}"
    );
    let web = browser.screenshot();
    // Errors logged just after the frame count too.
    browser.idle(Duration::from_secs(1));
    assert!(
        browser.errors().is_empty(),
        "{name}: the page logged errors:\n{}",
        browser.transcript()
    );

    let native = native_image(name, native_options);
    assert_eq!(
        web.dimensions(),
        native.dimensions(),
        "{name}: screenshot size"
    );

    let (mean, map) = common::mean_flip(&native, &web);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/web-test");
    std::fs::create_dir_all(&dir).unwrap();
    web.save(dir.join(format!("{name}-web.png"))).unwrap();
    native.save(dir.join(format!("{name}-native.png"))).unwrap();
    map.save(dir.join(format!("{name}-flip.png"))).unwrap();
    println!("{name}: mean FLIP against native {mean:.4} (limit {MEAN_FLIP_LIMIT})");
    assert!(
        mean <= MEAN_FLIP_LIMIT,
        "{name}: mean FLIP {mean:.4} > {MEAN_FLIP_LIMIT}; images in {}",
        dir.display()
    );
    // Two blank images would match too: the material must cover part of the picture.
    let lit = web.pixels().filter(|p| p.0.iter().any(|&c| c > 24)).count();
    let share = lit as f64 / (SIZE.0 * SIZE.1) as f64;
    assert!(
        share > 0.1,
        "{name}: only {:.1} % of the page is lit",
        share * 100.0
    );
    (web, browser.transcript())
}

/// The viewer's scene for the command-line `options`, with the web page's built-in size, as the
/// window settles on it (environment factors waited for). The built-ins' cache starts as a copy
/// of the site's environment factors, so a built-in under an environment is lit by the factors the
/// page fetches; it lives as long as the returned directory.
fn native_scene(name: &str, options: &[&str]) -> (render::Scene, tempfile::TempDir) {
    let cache = tempfile::tempdir().unwrap();
    copy_tree(&site().join(WEB_FACTORS_DIR), cache.path());
    let size = WEB_BUILTIN_SIZE.to_string();
    let mut argv = vec!["viewer", "--builtin-size", &size];
    argv.extend_from_slice(options);
    let settings = Args::parse_from(argv).settings();
    let mut library = MaterialLibrary::with_builtin_size(cache.path().into(), WEB_BUILTIN_SIZE);
    let (mut scene, mut problems) = settings.scene(&mut library);
    while library.factors_pending(&settings.material) {
        std::thread::sleep(Duration::from_millis(20));
        (scene, problems) = settings.scene(&mut library);
    }
    assert!(problems.is_empty(), "{name}: native scene: {problems:?}");
    // Factors the native side made itself would not test the site's.
    for (_, note) in library.take_notes() {
        assert!(!note.contains("factorising"), "{name}: {note}");
    }
    (scene, cache)
}

/// Copies the files under `from` into `to`, folders included.
fn copy_tree(from: &Path, to: &Path) {
    for entry in std::fs::read_dir(from).unwrap_or_else(|e| panic!("{}: {e}", from.display())) {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            std::fs::create_dir_all(&target).unwrap();
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// The native renderer's image of [`native_scene`], on a headless device.
fn native_image(name: &str, options: &[&str]) -> image::RgbImage {
    let (scene, _cache) = native_scene(name, options);
    let mut renderer = common::renderer();
    let native = renderer.render_to_image(&scene, SIZE.0, SIZE.1).unwrap();
    image::DynamicImage::ImageRgba8(native).to_rgb8()
}

#[test]
fn the_default_scene_on_webgpu_matches_the_native_renderer() {
    let (web, console) = compare(
        "default-webgpu",
        "backend=webgpu",
        "plane · fabric, 640x360,  (BrowserWebGpu",
        &[],
        vec![site()],
    );
    assert!(console.contains(LIT_BY_THE_SITE_FORM), "{console}");
    // The limit tells a wrong picture: the same scene under another light fails it.
    let other_light = native_image("other light", &["--light", "60,200"]);
    let (mean, _) = common::mean_flip(&other_light, &web);
    println!("default-webgpu against another light: mean FLIP {mean:.4}");
    assert!(mean > MEAN_FLIP_LIMIT, "another light measures {mean:.4}");
}

#[test]
fn the_default_scene_on_webgl2_matches_the_native_renderer() {
    let (_, console) = compare(
        "default-webgl2",
        "backend=webgl",
        "(Gl, ",
        &[],
        vec![site()],
    );
    assert!(console.contains(LIT_BY_THE_SITE_FORM), "{console}");
}

/// A Bonn file's own factors are per-channel, which the GPU's environment sum does not take (and
/// the page cannot factorise again): it is compared without an environment.
#[test]
fn a_btf_file_from_a_url_matches_the_native_renderer() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dfmf");
    let file = fixtures.join("rgb_f16.btf");
    assert!(file.is_file(), "{} is missing", file.display());
    compare(
        "btf-url",
        "backend=webgpu&environment=none&material=rgb_f16.btf",
        "plane · rgb_f16.btf",
        &[
            "--environment",
            "none",
            "--material",
            file.to_str().unwrap(),
        ],
        vec![site(), fixtures],
    );
}

/// A factorised package fetched file by file (the site's own environment factors of the fabric) is
/// lit by the sky as it is.
#[test]
fn a_factorised_package_from_a_url_matches_the_native_renderer() {
    let forms = site().join(WEB_FACTORS_DIR);
    let fabric = std::fs::read_dir(&forms)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .find(|name| name.starts_with("fabric-"))
        .unwrap_or_else(|| panic!("no fabric factors in {}", forms.display()));
    let package = format!("{WEB_FACTORS_DIR}/{fabric}/environment-factors-r16");
    let (_, console) = compare(
        "factorised-url",
        &format!("backend=webgpu&material={package}/"),
        "plane · environment-factors-r16",
        &["--material", site().join(&package).to_str().unwrap()],
        vec![site()],
    );
    // (The built-in fabric, drawn while the package downloads, is unlit until its factors come.)
    let unlit = format!(
        "'environment-factors-r16' {}",
        render::notes::UNLIT_BY_ENVIRONMENT
    );
    assert!(!console.contains(&unlit), "{console}");
}

#[test]
fn an_image_package_from_a_url_matches_the_native_renderer() {
    use btf_core::synth::{MaterialKind, SynthSource};
    let served = tempfile::tempdir().unwrap();
    let layout = MaterialKind::Fabric.default_layout();
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        layout.clone(),
        layout,
        16,
        btf_core::Encoding::Srgb8,
    )
    .unwrap()
    .with_rays_per_pixel_side(1);
    let lights: Vec<u32> = (0..81).collect();
    let package = served.path().join("fabric16");
    btf_core::package::write_from_source(&source, &lights, &package, false, &|| {}).unwrap();
    // Without an environment: the page cannot factorise an image package for one.
    compare(
        "package-url",
        "backend=webgpu&environment=none&material=fabric16/",
        "plane · fabric16",
        &[
            "--environment",
            "none",
            "--material",
            package.to_str().unwrap(),
        ],
        vec![site(), served.path().into()],
    );
}

/// A quantised package (format version 5, BC5 maps) fetched file by file matches the native
/// renderer on both backends (without an environment: the page cannot make its environment
/// factors).
#[test]
fn a_quantised_package_from_a_url_matches_the_native_renderer() {
    use btf_core::factor::{MapFormat, QuantiseOptions, quantise};
    use btf_core::synth::{MaterialKind, SynthSource, capture};
    let served = tempfile::tempdir().unwrap();
    let layout = MaterialKind::Fabric.default_layout();
    let source = SynthSource::new(
        MaterialKind::Fabric,
        1,
        layout.clone(),
        layout,
        16,
        btf_core::Encoding::Srgb8,
    )
    .unwrap()
    .with_rays_per_pixel_side(1);
    let btf = capture(&source, &(0..81).collect::<Vec<u32>>()).unwrap();
    let options = QuantiseOptions {
        clusters: 8,
        rank: 4,
        map_format: MapFormat::Bc5,
        ..QuantiseOptions::default()
    };
    let package = served.path().join("fabric-q8");
    quantise(&btf, &options, &|| {})
        .unwrap()
        .write(&package, false)
        .unwrap();
    for backend in ["webgpu", "webgl"] {
        compare(
            &format!("quantised-url-{backend}"),
            &format!("backend={backend}&environment=none&material=fabric-q8/"),
            "plane · fabric-q8",
            &[
                "--environment",
                "none",
                "--material",
                package.to_str().unwrap(),
            ],
            vec![site(), served.path().into()],
        );
    }
}

#[test]
fn bad_page_options_are_shown_in_the_page_and_the_console() {
    let port = serve(vec![site()]);
    let mut browser = Browser::launch(SIZE.0, SIZE.1);
    browser.open(&format!("http://127.0.0.1:{port}/?scene=nosuch"));
    let error = browser.wait_for_error("the page's options", Duration::from_secs(120));
    assert!(error.contains("nosuch"), "{error}");
    let status = browser.evaluate("document.getElementById('status').textContent");
    let status = status.as_str().unwrap_or_default();
    assert!(
        status.contains("the page's options") && status.contains("nosuch"),
        "the page says: {status}"
    );
}

#[test]
fn the_pixel_inspector_in_chromium_reads_what_the_native_one_reads() {
    let (x, y) = (320, 250);
    let port = serve(vec![site()]);
    let mut browser = Browser::launch(SIZE.0, SIZE.1);
    browser.open(&format!(
        "http://127.0.0.1:{port}/?bare&backend=webgpu&inspect={x},{y}"
    ));
    let line = browser.wait_for_console(INSPECT_SIGNAL, FIRST_FRAME_TIMEOUT);
    println!("{line}");
    let numbers = |after: &str| -> Vec<f32> {
        let rest = &line[line.find(after).expect(after) + after.len()..];
        rest.split([' ', ','])
            .filter(|w| !w.is_empty())
            .take(3)
            .map(|w| w.parse().unwrap_or(f32::NAN))
            .collect()
    };
    let web_radiance = numbers("radiance ");
    let web_light = numbers("light ");

    let (scene, _cache) = native_scene("native inspection", &[]);
    let mut renderer = common::renderer();
    renderer.render_to_image(&scene, SIZE.0, SIZE.1).unwrap();
    let native = renderer
        .inspect_pixel(&scene, SIZE.0, SIZE.1, x, y)
        .unwrap()
        .expect("the plane covers the pixel");
    let light = btf_core::Dir::new(native.light_in_tangent).spherical();
    println!("native: radiance {:?}, light {light:?}", native.radiance);
    // The same pass on two rasterisers over a material generated on each side (wasm's maths
    // library against the native one): the radiance agrees within 2 % (1.1 % measured), the
    // directions within a twentieth of a degree.
    for (w, n) in web_radiance.iter().zip(native.radiance.to_array()) {
        assert!(
            (w - n).abs() <= 0.02 * n.abs() + 1e-3,
            "radiance {web_radiance:?} vs {:?}",
            native.radiance
        );
    }
    let web_view = numbers("view ");
    let view = btf_core::Dir::new(native.view_in_tangent).spherical();
    for (w, n) in [
        (web_light[0], light.polar_deg()),
        (web_light[1], light.azimuth_deg()),
        (web_view[0], view.polar_deg()),
        (web_view[1], view.azimuth_deg()),
    ] {
        assert!(
            (w - n).abs() < 0.05,
            "light {web_light:?} view {web_view:?} vs {light:?} {view:?}"
        );
    }
    assert!(browser.errors().is_empty(), "{}", browser.transcript());
}
