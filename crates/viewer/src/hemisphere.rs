//! Hemisphere drawings: a plot of a layout's measured directions with the weights a lookup chose
//! (the picture that explains what the shader did), and a widget to drag a light direction.
//!
//! Projection: azimuthal equidistant from the zenith (radius proportional to the polar angle, the
//! horizon on the rim), azimuth counter-clockwise from the right, as seen from above.

use btf_core::{Layout, Spherical};
use egui::{Color32, Pos2, Rect, Sense, Stroke, Vec2};

fn project(rect: Rect, polar_deg: f32, azimuth_deg: f32) -> Pos2 {
    let r = rect.width().min(rect.height()) * 0.5 * (polar_deg / 90.0).clamp(0.0, 1.0);
    let a = azimuth_deg.to_radians();
    rect.center() + Vec2::new(r * a.cos(), -r * a.sin())
}

fn unproject(rect: Rect, p: Pos2) -> (f32, f32) {
    let d = p - rect.center();
    let radius = rect.width().min(rect.height()) * 0.5;
    let polar = (d.length() / radius * 90.0).clamp(0.0, 90.0);
    let azimuth = btf_core::direction::wrap_deg((-d.y).atan2(d.x).to_degrees());
    (polar, azimuth)
}

fn frame(painter: &egui::Painter, rect: Rect) {
    let c = rect.center();
    let r = rect.width().min(rect.height()) * 0.5;
    painter.circle_filled(c, r, Color32::from_gray(28));
    for ring in [30.0, 60.0] {
        painter.circle_stroke(c, r * ring / 90.0, Stroke::new(1.0, Color32::from_gray(60)));
    }
    painter.circle_stroke(c, r, Stroke::new(1.0, Color32::from_gray(110)));
}

/// Plots `layout` with the chosen `(index, weight)` pairs and the query direction.
pub fn plot_weights(
    ui: &mut egui::Ui,
    layout: &Layout,
    weights: &[(u32, f32)],
    query: Spherical,
    size: f32,
) {
    let (rect, _) = ui.allocate_exact_size(Vec2::splat(size), Sense::hover());
    let painter = ui.painter_at(rect);
    frame(&painter, rect);
    for d in layout.directions() {
        painter.circle_filled(
            project(rect, d.polar_deg(), d.azimuth_deg()),
            1.8,
            Color32::from_gray(150),
        );
    }
    for &(index, weight) in weights {
        let d = layout.directions()[index as usize];
        let p = project(rect, d.polar_deg(), d.azimuth_deg());
        painter.circle_filled(p, 2.5 + 7.0 * weight, Color32::from_rgb(255, 170, 0));
        // Labels for the main contributors only, so they stay readable.
        if weight >= 0.15 {
            painter.text(
                p + Vec2::new(7.0, -7.0),
                egui::Align2::LEFT_BOTTOM,
                format!("{index}"),
                egui::FontId::monospace(10.0),
                Color32::WHITE,
            );
        }
    }
    let q = project(rect, query.polar_deg().min(90.0), query.azimuth_deg());
    let s = Stroke::new(2.0, Color32::from_rgb(80, 200, 255));
    painter.line_segment([q - Vec2::splat(5.0), q + Vec2::splat(5.0)], s);
    painter.line_segment([q + Vec2::new(-5.0, 5.0), q + Vec2::new(5.0, -5.0)], s);
}

/// A hemisphere the user drags to set a direction. Returns true when it changed.
pub fn drag_direction(
    ui: &mut egui::Ui,
    polar_deg: &mut f32,
    azimuth_deg: &mut f32,
    size: f32,
) -> bool {
    let (rect, response) = ui.allocate_exact_size(Vec2::splat(size), Sense::click_and_drag());
    let painter = ui.painter_at(rect);
    frame(&painter, rect);
    let mut changed = false;
    if (response.dragged() || response.clicked())
        && let Some(p) = response.interact_pointer_pos()
    {
        (*polar_deg, *azimuth_deg) = unproject(rect, p);
        changed = true;
    }
    painter.circle_filled(
        project(rect, *polar_deg, *azimuth_deg),
        5.0,
        Color32::from_rgb(255, 220, 80),
    );
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_round_trips() {
        let rect = Rect::from_min_size(Pos2::ZERO, Vec2::splat(100.0));
        for (p, a) in [(0.0, 0.0), (45.0, 90.0), (89.0, 359.0), (30.0, 200.0)] {
            let (p2, a2) = unproject(rect, project(rect, p, a));
            assert!((p - p2).abs() < 1e-3, "{p} {p2}");
            if p > 0.0 {
                let d = (a - a2).abs();
                assert!(d < 1e-2 || (d - 360.0).abs() < 1e-2, "{a} {a2}");
            }
        }
    }
}
