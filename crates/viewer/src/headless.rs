//! `viewer ... --screenshot out.png`: render one frame without a window and exit. Problems (a
//! mesh or material that failed and was replaced by its fallback) are printed and make the exit
//! code 1; warnings (a material drawn in a fallback form, or taking no light from the
//! environment) are printed and do not; the image is still written (atomically, with btf-core's
//! `atomic::write_file`). Under an environment a material's environment factors (its
//! factorisation, when the renderer cannot light it as it is) is waited for, so the picture is
//! the one the window settles on.

use crate::materials::MaterialLibrary;
use crate::settings::ViewerSettings;
use anyhow::Context;
use std::path::Path;

/// Renders `settings` at `size` to `out`. Returns the problems met.
///
/// # Errors
///
/// "cannot render headless" when no headless device can be made, "render failed" when the
/// frame cannot be rendered or read back, and the errors of [`write_png`] for `out`.
pub fn screenshot(
    settings: &ViewerSettings,
    size: (u32, u32),
    out: &Path,
    library: &mut MaterialLibrary,
) -> anyhow::Result<Vec<String>> {
    let mut renderer = render::Renderer::headless().context("cannot render headless")?;
    let (mut scene, mut problems) = settings.scene(library);
    while library.factors_pending(&settings.material) {
        std::thread::sleep(std::time::Duration::from_millis(50));
        (scene, problems) = settings.scene(library);
    }
    for (level, message) in library.take_notes() {
        eprintln!("{level}: {message}");
    }
    let image = renderer
        .render_to_image(&scene, size.0, size.1)
        .context("render failed")?;
    for entry in renderer.take_log() {
        let text = crate::app::log_text(&entry.note);
        if entry.level == log::Level::Error {
            problems.push(text);
        } else {
            eprintln!("{}: {text}", entry.level);
        }
    }
    write_png(out, &image)?;
    Ok(problems)
}

/// Writes `image` to `path` as PNG, atomically (no half-written file on failure).
///
/// # Errors
///
/// "cannot write the screenshot", with the I/O or PNG encoding error as its cause, when the
/// file cannot be created, encoded or moved into place.
pub fn write_png(path: &Path, image: &image::RgbaImage) -> anyhow::Result<()> {
    btf_core::atomic::write_file(path, |file| {
        image
            .write_to(file, image::ImageFormat::Png)
            .map_err(std::io::Error::other)
    })
    .context("cannot write the screenshot")
}
