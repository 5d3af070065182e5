//! A small file browser window (no system dialog library needed): lists a directory, navigates,
//! and picks a file (meshes) or a directory (materials). A path can also be typed.

use std::path::{Path, PathBuf};

/// What the dialog picks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pick {
    /// A mesh file (.obj, .gltf, .glb).
    Mesh,
    /// A material directory (package or UTIA-style images).
    Material,
    /// An environment (.hdr, .exr).
    Environment,
}

/// An open dialog.
pub struct FileDialog {
    /// What it picks.
    pub pick: Pick,
    dir: PathBuf,
    typed: String,
    error: Option<String>,
}

fn is_mesh(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("obj" | "gltf" | "glb")
    )
}

impl FileDialog {
    /// Opens in the current directory.
    pub fn new(pick: Pick) -> FileDialog {
        let dir = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        FileDialog {
            pick,
            typed: dir.display().to_string(),
            dir,
            error: None,
        }
    }

    /// Shows the window. Returns `Some(Some(path))` when picked, `Some(None)` when cancelled.
    pub fn show(&mut self, ctx: &egui::Context) -> Option<Option<PathBuf>> {
        let mut result = None;
        let title = match self.pick {
            Pick::Mesh => "Open a glTF scene (.gltf, .glb) or a mesh (.obj)",
            Pick::Material => {
                "Open material (package, factorised package or UTIA-style image folder)"
            }
            Pick::Environment => "Open environment (equirectangular .hdr, .exr)",
        };
        egui::Window::new(title)
            .collapsible(false)
            .default_size([460.0, 380.0])
            .show(ctx, |ui| {
                ui.horizontal(|ui| {
                    ui.label("Path");
                    ui.text_edit_singleline(&mut self.typed);
                });
                let entries = std::fs::read_dir(&self.dir).map(|rd| {
                    let mut v: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
                    v.sort();
                    v
                });
                egui::ScrollArea::vertical()
                    .max_height(260.0)
                    .show(ui, |ui| {
                        if let Some(parent) = self.dir.parent()
                            && ui.button("..").clicked()
                        {
                            self.dir = parent.to_path_buf();
                            self.typed = self.dir.display().to_string();
                        }
                        match &entries {
                            Ok(list) => {
                                for p in list {
                                    let name = p
                                        .file_name()
                                        .map(|n| n.to_string_lossy().into_owned())
                                        .unwrap_or_default();
                                    if p.is_dir() {
                                        if ui.button(format!("[{name}]")).clicked() {
                                            self.dir = p.clone();
                                            self.typed = p.display().to_string();
                                        }
                                    } else if ((self.pick == Pick::Mesh && is_mesh(p))
                                        || (self.pick == Pick::Environment
                                            && btf_core::environment::is_environment_file(p)))
                                        && ui.button(name).clicked()
                                    {
                                        self.typed = p.display().to_string();
                                    }
                                }
                            }
                            Err(e) => {
                                ui.colored_label(
                                    egui::Color32::LIGHT_RED,
                                    format!("{}: {e}", self.dir.display()),
                                );
                            }
                        }
                    });
                if let Some(e) = &self.error {
                    ui.colored_label(egui::Color32::LIGHT_RED, e);
                }
                ui.horizontal(|ui| {
                    if ui.button("Open").clicked() {
                        let path = PathBuf::from(self.typed.trim());
                        let ok = match self.pick {
                            Pick::Mesh | Pick::Environment => path.is_file(),
                            Pick::Material => path.is_dir(),
                        };
                        if ok {
                            result = Some(Some(path));
                        } else {
                            self.error = Some(format!(
                                "{} is not a {}",
                                path.display(),
                                if self.pick == Pick::Material {
                                    "directory"
                                } else {
                                    "file"
                                }
                            ));
                        }
                    }
                    if ui.button("Cancel").clicked() {
                        result = Some(None);
                    }
                });
            });
        result
    }
}
