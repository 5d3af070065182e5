//! Command-line options, shared by the window and the headless `--screenshot` mode.

use crate::error::ViewerError;
use crate::materials::MaterialChoice;
use crate::settings::{EnvironmentChoice, LightSettings, ViewerSettings};
use btf_core::bc::BlockFormat;
use btf_core::environment::EnvironmentMode;
use btf_core::sampler::{AngularMode, SpatialFilter};
use btf_core::synth::MaterialKind;
use btf_core::tonemap::ToneMap;
use clap::{Parser, ValueEnum};
use render::demo::DemoScene;
use std::path::PathBuf;

/// Scene names on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SceneName {
    /// GGX reference, no BTF.
    Pbr,
    /// The BTF on a square.
    Plane,
    /// The BTF on Spot and a torus.
    Object,
    /// The BTF on `--mesh`.
    Custom,
    /// The four built-in measured materials and two textured PBR objects.
    Showroom,
}

/// `--scene`: a name, or a glTF file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SceneArg {
    /// A built-in scene.
    Named(SceneName),
    /// A `.gltf` or `.glb` file.
    File(PathBuf),
}

fn parse_scene(s: &str) -> Result<SceneArg, ViewerError> {
    if let Ok(name) = SceneName::from_str(s, true) {
        return Ok(SceneArg::Named(name));
    }
    let path = PathBuf::from(s);
    let gltf = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"));
    if gltf {
        Ok(SceneArg::File(path))
    } else {
        Err(invalid(format!(
            "'{s}' is neither a scene (pbr, plane, object, custom, showroom) nor a .gltf or \
             .glb file"
        )))
    }
}

/// The BTF Visualizer. With no arguments it opens a window on the synthetic fabric.
#[derive(Parser, Debug)]
#[command(name = "viewer", version, about)]
pub struct Args {
    /// Scene: pbr, plane, object, custom (with --mesh), showroom, or the path of a glTF scene
    /// (.gltf with its files, or .glb), drawn with its own materials, lights and camera.
    #[arg(long, value_parser = parse_scene)]
    pub scene: Option<SceneArg>,
    /// Material: fabric, grass, test, leather, or the path of a package (images or factorised),
    /// a UTIA-style folder, a Bonn UBO2003 / ATRIUM `.zip` archive (or the folder it was
    /// unpacked to) or a DFMF `.btf` file.
    #[arg(long)]
    pub material: Option<String>,
    /// A mesh (.obj, .gltf, .glb) for the custom scene.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// A directional light from POLAR,AZIMUTH (degrees); repeat for more lights.
    #[arg(long, value_parser = parse_direction, allow_hyphen_values = true)]
    pub light: Vec<(f32, f32)>,
    /// Both angular axes: nearest or interpolated.
    #[arg(long)]
    pub mode: Option<AngularMode>,
    /// View axis (overrides --mode).
    #[arg(long)]
    pub view_interp: Option<AngularMode>,
    /// Light axis (overrides --mode).
    #[arg(long)]
    pub light_interp: Option<AngularMode>,
    /// Spatial filter: nearest, bilinear or trilinear.
    #[arg(long)]
    pub spatial: Option<SpatialFilter>,
    /// The lookup maps' tap threshold τ in [0, 0.24]: 0 is exact; above it, taps lighter than τ
    /// drop out (fewer texture fetches, a measured error: docs/tradeoff).
    #[arg(long, value_parser = parse_tap_threshold)]
    pub tap_threshold: Option<f32>,
    /// The thesis's simple view vector.
    #[arg(long)]
    pub simple_view_vector: bool,
    /// Tone map: none, hejl (the thesis's filmic) or aces.
    #[arg(long)]
    pub tone_map: Option<ToneMap>,
    /// Exposure.
    #[arg(long)]
    pub exposure: Option<f32>,
    /// 4x MSAA.
    #[arg(long)]
    pub msaa: bool,
    /// Block-compress image materials' slices on the GPU: bc1 or bc7 (8-bit), bc6h (HDR).
    /// Encoded as they load (built-ins: once, into their cache); RGBA, with a warning, where the
    /// device or material cannot. Without it, materials are drawn as stored (a package from
    /// `atlas-cli compress --method bc1` in its own format).
    #[arg(long)]
    pub block_format: Option<BlockFormat>,
    /// Image size of the built-in materials, pixels (default 128 here, 64 in the web page, where
    /// they are generated on one thread).
    #[arg(long, value_parser = clap::value_parser!(u32).range(8..=512))]
    pub builtin_size: Option<u32>,
    /// Environment lighting the scene and drawn behind it: none, sky (the built-in one, the
    /// default) or the path of an equirectangular .hdr or .exr file. Materials the renderer
    /// cannot light by it (image BTFs, factors its sum does not take) are drawn at once and lit
    /// once factorised in the background (a built-in's factors are kept in its cache).
    #[arg(long)]
    pub environment: Option<EnvironmentChoice>,
    /// Turns the environment about the vertical, degrees.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_finite)]
    pub environment_rotation: Option<f32>,
    /// The environment's radiance multiplier.
    #[arg(long, value_parser = parse_finite)]
    pub environment_intensity: Option<f32>,
    /// Progressive mode: this many of the BTF's light directions per pixel per frame,
    /// accumulated while nothing changes (without it or --exact, fitted mode: the
    /// environment's sun as a light and a quadratic for the rest; docs/environment.md).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub progressive: Option<u32>,
    /// Exact mode: every one of the BTF's light directions every frame (each costs about a
    /// punctual light).
    #[arg(long, conflicts_with = "progressive")]
    pub exact: bool,
    /// Draw the environment's light but not the environment (a black background).
    #[arg(long)]
    pub no_background: bool,
    /// Image size WIDTHxHEIGHT (headless) or window size.
    #[arg(long, value_parser = parse_size, default_value = "1280x720")]
    pub size: (u32, u32),
    /// Render headless to this PNG and exit.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Write every built-in's environment factors at the web page's size (64, or --builtin-size)
    /// into this directory, laid out as the viewer's cache keeps them (factors already there
    /// are kept), and exit: the factors the web page fetches (`scripts/web.sh build` ships them).
    #[arg(long, conflicts_with = "screenshot")]
    pub write_web_factors: Option<PathBuf>,
    /// Window: render every frame (for FPS measurements).
    #[arg(long)]
    pub continuous: bool,
    /// Window: quit after this many seconds and print the frame statistics.
    #[arg(long)]
    pub quit_after: Option<f64>,
    /// Window: render continuously, time this many frames once the slices are loaded, print
    /// the frame rate (a line with `fps`) and quit.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Window: before quitting (--quit-after), save a screenshot of the whole window here.
    #[arg(long)]
    pub window_screenshot: Option<PathBuf>,
    /// Window: inspect this pixel (X,Y of the image) once the slices are loaded.
    #[arg(long, value_parser = parse_pixel)]
    pub inspect: Option<(u32, u32)>,
}

fn parse_pixel(s: &str) -> Result<(u32, u32), ViewerError> {
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| invalid(format!("expected X,Y, got '{s}'")))?;
    let n = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| invalid(format!("'{v}' is not a pixel coordinate")))
    };
    Ok((n(x)?, n(y)?))
}

fn parse_direction(s: &str) -> Result<(f32, f32), ViewerError> {
    let (p, a) = s
        .split_once(',')
        .ok_or_else(|| invalid(format!("expected POLAR,AZIMUTH, got '{s}'")))?;
    let num = |x: &str| {
        x.trim()
            .parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| invalid(format!("'{x}' is not a finite number")))
    };
    Ok((num(p)?, num(a)?))
}

fn parse_finite(s: &str) -> Result<f32, ViewerError> {
    s.trim()
        .parse::<f32>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| invalid(format!("'{s}' is not a finite number")))
}

fn parse_tap_threshold(s: &str) -> Result<f32, ViewerError> {
    let max = btf_core::angular_map::MAX_TAP_THRESHOLD;
    s.parse::<f32>()
        .ok()
        .filter(|t| (0.0..=max).contains(t))
        .ok_or_else(|| invalid(format!("'{s}' is not a tap threshold in 0..={max}")))
}

fn parse_size(s: &str) -> Result<(u32, u32), ViewerError> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| invalid(format!("expected WIDTHxHEIGHT, got '{s}'")))?;
    let n = |x: &str| {
        x.parse::<u32>()
            .ok()
            .filter(|v| (16..=8192).contains(v))
            .ok_or_else(|| invalid(format!("'{x}' is not a size in 16..=8192")))
    };
    Ok((n(w)?, n(h)?))
}

/// A value the viewer does not take, and why.
fn invalid(why: String) -> ViewerError {
    ViewerError::InvalidValue(why)
}

impl Args {
    /// The settings these options describe (defaults for what is not given).
    pub fn settings(&self) -> ViewerSettings {
        use SceneArg::Named;
        let scene = match (&self.scene, &self.mesh) {
            (Some(SceneArg::File(path)), _) => DemoScene::Gltf(path.clone()),
            (Some(Named(SceneName::Showroom)), _) => DemoScene::Showroom,
            (Some(Named(SceneName::Pbr)), _) => DemoScene::Pbr,
            (Some(Named(SceneName::Object)), _) => DemoScene::Object,
            (Some(Named(SceneName::Custom)) | None, Some(mesh)) => DemoScene::Custom(mesh.clone()),
            (Some(Named(SceneName::Custom)), None) => {
                DemoScene::Custom(PathBuf::from("(no --mesh given)"))
            }
            (Some(Named(SceneName::Plane)) | None, _) => DemoScene::Plane,
        };
        let mut s = ViewerSettings {
            block_format: self.block_format,
            ..Default::default()
        };
        s.open_scene(scene);
        if let Some(m) = &self.material {
            s.material = match m.parse::<MaterialKind>() {
                Ok(kind) => MaterialChoice::Builtin(kind),
                Err(_) => MaterialChoice::Path(PathBuf::from(m)),
            };
        }
        if !self.light.is_empty() {
            s.lights = self
                .light
                .iter()
                .map(|&(polar_deg, azimuth_deg)| LightSettings {
                    polar_deg,
                    azimuth_deg,
                    ..Default::default()
                })
                .collect();
        }
        let o = &mut s.options;
        let sampling = &mut o.sampling;
        if let Some(m) = self.mode {
            sampling.view = m;
            sampling.light = m;
        }
        sampling.view = self.view_interp.unwrap_or(sampling.view);
        sampling.light = self.light_interp.unwrap_or(sampling.light);
        sampling.spatial = self.spatial.unwrap_or(sampling.spatial);
        o.tap_threshold = self.tap_threshold.unwrap_or(o.tap_threshold);
        o.simple_view_vector = self.simple_view_vector;
        o.tone_map = self.tone_map.unwrap_or(o.tone_map);
        o.exposure = self.exposure.unwrap_or(o.exposure);
        o.msaa_samples = if self.msaa { 4 } else { 1 };
        let e = &mut s.environment;
        if let Some(choice) = &self.environment {
            e.choice = choice.clone();
        }
        e.light.rotation_deg = self.environment_rotation.unwrap_or(e.light.rotation_deg);
        e.light.intensity = self
            .environment_intensity
            .unwrap_or(e.light.intensity)
            .max(0.0);
        if let Some(per_frame) = self.progressive {
            e.light.mode = EnvironmentMode::Progressive { per_frame };
        }
        if self.exact {
            e.light.mode = EnvironmentMode::Exact;
        }
        e.background = !self.no_background;
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_and_tap_threshold_parse_and_bad_values_are_refused() {
        let a =
            Args::try_parse_from(["viewer", "--frames", "100", "--tap-threshold", "0.2"]).unwrap();
        assert_eq!(a.frames, Some(100));
        assert_eq!(a.settings().options.tap_threshold, 0.2);
        let err = Args::try_parse_from(["viewer", "--tap-threshold", "0.5"]).unwrap_err();
        assert!(err.to_string().contains("tap threshold"), "{err}");
        assert_eq!(
            Args::try_parse_from(["viewer"]).unwrap().settings().options,
            ViewerSettings::default().options
        );
        let a = Args::try_parse_from([
            "viewer",
            "--environment",
            "sky",
            "--environment-rotation",
            "-30",
            "--progressive",
            "8",
        ])
        .unwrap()
        .settings();
        assert_eq!(a.environment.choice, EnvironmentChoice::Sky);
        assert_eq!(a.environment.light.rotation_deg, -30.0);
        assert_eq!(
            a.environment.light.mode,
            EnvironmentMode::Progressive { per_frame: 8 }
        );
        // The default look: the built-in sky, fitted mode; `--environment none` turns it off.
        let plain = Args::try_parse_from(["viewer"]).unwrap().settings();
        assert_eq!(plain.environment.choice, EnvironmentChoice::Sky);
        assert_eq!(plain.environment.light.mode, EnvironmentMode::Fitted);
        let none = Args::try_parse_from(["viewer", "--environment", "none"]).unwrap();
        assert_eq!(none.settings().environment.choice, EnvironmentChoice::None);
        let exact = Args::try_parse_from(["viewer", "--exact"])
            .unwrap()
            .settings();
        assert_eq!(exact.environment.light.mode, EnvironmentMode::Exact);
        assert!(Args::try_parse_from(["viewer", "--exact", "--progressive", "2"]).is_err());
        let err = Args::try_parse_from(["viewer", "--environment-intensity", "inf"]).unwrap_err();
        assert!(err.to_string().contains("finite"), "{err}");
    }
}
