//! What the user does to the viewer: the menu bar and the keyboard.

use super::ViewerApp;
#[cfg(not(target_arch = "wasm32"))]
use crate::file_dialog::{FileDialog, Pick};
use crate::materials::MaterialChoice;
use crate::settings::EnvironmentChoice;
use btf_core::synth::MaterialKind;
use render::demo::DemoScene;

impl ViewerApp {
    pub(super) fn menus(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            // A browser has no file system to browse: materials are dropped on the page.
            #[cfg(not(target_arch = "wasm32"))]
            ui.menu_button("File", |ui| {
                if ui.button("Open scene or mesh...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Mesh));
                }
                if ui.button("Open material...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Material));
                }
                if ui.button("Close").clicked() {
                    self.quit = true;
                }
            });
            ui.menu_button("Scenes", |ui| {
                for (label, scene) in [
                    ("Default PBR", DemoScene::Pbr),
                    ("Plane", DemoScene::Plane),
                    ("Object", DemoScene::Object),
                    ("Showroom", DemoScene::Showroom),
                ] {
                    if ui.button(label).clicked() {
                        self.set_scene(scene);
                    }
                }
                #[cfg(not(target_arch = "wasm32"))]
                if ui.button("Custom...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Mesh));
                }
            });
            ui.menu_button("Materials", |ui| {
                for kind in MaterialKind::ALL {
                    if ui.button(kind.to_string()).clicked() {
                        self.set_material(MaterialChoice::Builtin(kind));
                    }
                }
                #[cfg(not(target_arch = "wasm32"))]
                if ui.button("Open material...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Material));
                }
                #[cfg(target_arch = "wasm32")]
                ui.label("Drop a Bonn .btf file or .zip archive on the page to open it");
            });
            ui.menu_button("Environment", |ui| {
                for (label, choice) in [
                    ("None", EnvironmentChoice::None),
                    ("Sky (built in)", EnvironmentChoice::Sky),
                ] {
                    if ui.button(label).clicked() {
                        self.set_environment(choice);
                    }
                }
                #[cfg(not(target_arch = "wasm32"))]
                if ui.button("Open .hdr / .exr...").clicked() {
                    self.dialog = Some(FileDialog::new(Pick::Environment));
                }
                #[cfg(target_arch = "wasm32")]
                ui.label("Drop an .hdr or .exr file on the page to light the scene by it");
            });
            ui.menu_button("View", |ui| {
                let p = &mut self.panels;
                ui.checkbox(&mut p.controls, "Light & sampling");
                ui.checkbox(&mut p.stats, "Stats");
                ui.checkbox(&mut p.residency, "Residency");
                ui.checkbox(&mut p.inspector, "Inspector");
                ui.checkbox(&mut p.log, "Log");
            });
            ui.separator();
            ui.label(format!(
                "{} · {} · environment {}",
                self.settings.scene.name(),
                self.settings.material.label(),
                self.settings.environment.choice.label()
            ));
        });
    }

    pub(super) fn keyboard(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (esc, a, d, w, s) = ctx.input(|i| {
            (
                i.key_pressed(egui::Key::Escape),
                i.key_down(egui::Key::A),
                i.key_down(egui::Key::D),
                i.key_down(egui::Key::W),
                i.key_down(egui::Key::S),
            )
        });
        if esc {
            self.quit = true;
        }
        let step = 6.0;
        let (dx, dy) = (
            (d as i32 - a as i32) as f32 * step,
            (w as i32 - s as i32) as f32 * step,
        );
        if dx != 0.0 || dy != 0.0 {
            self.settings.leave_scene_camera(&self.shown_camera);
            self.settings.camera.orbit(dx, dy);
            self.dirty = true;
            ctx.request_repaint();
        }
        let dropped: Vec<egui::DroppedFileHandle> = ctx.input(|i| i.raw.dropped_files.clone());
        #[cfg(not(target_arch = "wasm32"))]
        for file in dropped {
            self.open_path(file.path().to_path_buf());
        }
        // A browser hands over a dropped file's name and, later, its bytes, never a path.
        #[cfg(target_arch = "wasm32")]
        self.dropped.extend(dropped);
    }
}
