//! The strip above the 3D view: the view buttons (top, front, side, reset) and the live
//! readout of the TCP (its coordinates, and in a scenario its distance to the reference path,
//! how much of that is height, its tilt and how far its orientation is from the rule). The
//! screen has no depth: these numbers are what a person aims with.

use super::View3d;
use crate::camera::ViewPreset;
use crate::model::Model;
use crate::panels::controls;
use nalgebra::Vector3;

/// Height of the strip, points (two rows; fixed so the view does not move).
pub const HEIGHT: f32 = 40.0;

/// The work area the view buttons look at: the scenario's board (at the reference's height),
/// else the guide's centre, else the tool, else the default target.
pub fn work_area(model: &Model, default: Vector3<f64>) -> Vector3<f64> {
    if let Some(s) = &model.scenario {
        let z = s
            .reference
            .first()
            .map_or(s.board.center[2], |r| r.position[2]);
        return Vector3::new(s.board.center[0], s.board.center[1], z);
    }
    if let Some(g) = &model.guide
        && !g.samples.is_empty()
    {
        let sum = g.samples.iter().fold(Vector3::zeros(), |a, s| a + s.0);
        return sum / g.samples.len() as f64;
    }
    model.state.as_ref().map_or(default, |s| s.tool.p())
}

/// The TCP's coordinates, mm.
pub fn tcp_line(model: &Model) -> String {
    match &model.state {
        Some(st) => {
            let p = st.tool.position.map(|v| v * 1e3);
            format!("TCP  x {:6.1}  y {:6.1}  z {:6.1} mm", p[0], p[1], p[2])
        }
        None => "TCP  —".into(),
    }
}

/// The TCP against the scenario's reference path.
pub fn reference_line(model: &Model) -> String {
    match model.readout() {
        Some(r) => format!(
            "path {:5.1} mm away (height {:+5.1} mm) · tilt {:4.1}° · {:4.1}° off the ideal orientation",
            r.distance_m * 1e3,
            r.dz_m * 1e3,
            r.tilt_rad.to_degrees(),
            r.rule_error_rad.to_degrees()
        ),
        None if model.scenario_name.is_some() => "path: loading the scenario…".into(),
        None => "no scenario: no reference path to measure against".into(),
    }
}

impl View3d {
    /// Draws the strip; the view buttons move the camera.
    pub fn toolbar(&mut self, ui: &mut egui::Ui, model: &Model) {
        ui.horizontal(|ui| {
            ui.label("view:");
            for v in ViewPreset::ALL {
                let r = ui.button(v.name());
                let r = controls::mark(ui, format!("view:{}", v.name()), r);
                if r.clicked() {
                    let work = work_area(model, crate::camera::OrbitCamera::default().target);
                    self.camera.preset(v, work);
                }
            }
            ui.separator();
            ui.monospace(tcp_line(model));
        });
        ui.horizontal(|ui| {
            ui.add(
                egui::Label::new(egui::RichText::new(reference_line(model)).monospace()).truncate(),
            );
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;

    #[test]
    fn the_readout_shows_the_tcp_and_its_distance_to_the_path_and_view_buttons_move_the_camera() {
        let mut m = fixtures::operator();
        m.scenario = Some(fixtures::scenario());
        let mut v = View3d::default();
        let mut h = Harness::new();
        h.run(|ui| {
            v.toolbar(ui, &m);
            Vec::new()
        });
        let texts = h.texts();
        assert!(
            texts
                .iter()
                .any(|t| t == "TCP  x  450.0  y  100.0  z  300.0 mm"),
            "{texts:?}"
        );
        // The tool is 180 mm above the reference line at z = 120 mm.
        assert!(
            texts
                .iter()
                .any(|t| t.starts_with("path 180.0 mm away (height +180.0 mm)")),
            "{texts:?}"
        );
        h.click("top", |ui| {
            v.toolbar(ui, &m);
            Vec::new()
        });
        assert!(v.camera.pitch_rad > 1.5);
        assert_eq!(v.camera.target, Vector3::new(0.45, 0.1, 0.12));
        m.scenario = None;
        assert!(reference_line(&m).starts_with("no scenario"));
    }
}
