//! The guide set of the session (docs/blending.md): each guide with its colour, weight and
//! distance, which one is being edited, the energy tank, and the weights over time.

use super::controls::mark;
use crate::action::Action;
use crate::model::{MEMBER_COLORS, Model, PLOT_WINDOW_S};
use egui::Color32;
use egui_plot::{Legend, Line, Plot, PlotBounds, PlotPoints};

/// Height of the weights plot, points.
const PLOT_HEIGHT: f32 = 70.0;

/// A member's colour in egui.
pub fn member_color(i: usize) -> Color32 {
    let c = MEMBER_COLORS[i % MEMBER_COLORS.len()];
    Color32::from_rgb(
        (c[0] * 255.0) as u8,
        (c[1] * 255.0) as u8,
        (c[2] * 255.0) as u8,
    )
}

/// The rows, the tank and the plot; "edit" on a row makes that guide the edited one.
pub fn show(ui: &mut egui::Ui, model: &Model) -> Vec<Action> {
    let mut actions = Vec::new();
    let set = &model.set;
    let blend = model.state.as_ref().and_then(|s| s.blend.as_ref());
    if let Some(p) = &set.params {
        ui.small(format!(
            "blend: {} (σ {:.0} mm, hysteresis {:.0} mm)",
            match p.blend {
                vguide_shared::protocol::BlendMode::Single => "single",
                vguide_shared::protocol::BlendMode::Probabilistic => "probabilistic",
                vguide_shared::protocol::BlendMode::Nearest => "nearest",
            },
            p.sigma_m * 1e3,
            p.hysteresis_m * 1e3
        ));
    }
    if let Some(id) = set.library {
        ui.small(format!(
            "from library {id}: finish clusters demonstrations into it"
        ));
    }
    let edited = model.guide.as_ref().map(|g| g.version.id);
    for (i, m) in set.members.iter().enumerate() {
        let v = &m.view.version;
        let status = blend.and_then(|b| b.guides.iter().find(|g| g.id == v.id));
        let followed =
            blend.is_some_and(|b| b.guides.get(b.followed).is_some_and(|g| g.id == v.id));
        ui.horizontal(|ui| {
            let (rect, _) = ui.allocate_exact_size(egui::vec2(10.0, 10.0), egui::Sense::hover());
            ui.painter().rect_filled(rect, 2.0, member_color(i));
            let name = format!("#{} {} v{}", v.id, v.name, v.version);
            if followed {
                ui.strong(name);
            } else {
                ui.label(name);
            }
            let w = status.map_or(0.0, |g| g.weight);
            ui.add(
                egui::ProgressBar::new(w as f32)
                    .desired_width(60.0)
                    .text(format!("{w:.2}")),
            );
            if let Some(g) = status {
                ui.small(format!("{:.1} mm", g.distance_m * 1e3));
            }
            if edited == Some(v.id) {
                ui.small("editing");
            } else {
                let r = ui
                    .add_enabled(model.replay.is_none(), egui::Button::new("edit").small())
                    .on_hover_text("show and edit this guide's key points");
                if mark(ui, format!("set:edit:{}", v.id), r).clicked() {
                    actions.push(Action::EditMember { id: v.id });
                }
            }
        });
    }
    if let Some(b) = blend {
        ui.small(format!(
            "energy tank: {:.3} J of {:.2} J",
            b.tank_j, b.params.tank_max_j
        ));
    }
    let t_end = model.state.as_ref().map_or(PLOT_WINDOW_S, |s| s.time_s);
    Plot::new("guide weights")
        .height(PLOT_HEIGHT)
        .legend(Legend::default())
        .show_axes([false, true])
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .allow_boxed_zoom(false)
        .allow_double_click_reset(false)
        .show(ui, |pu| {
            pu.set_plot_bounds(PlotBounds::from_min_max(
                [t_end - PLOT_WINDOW_S, -0.05],
                [t_end, 1.05],
            ));
            for (i, m) in set.members.iter().enumerate() {
                let pts: Vec<[f64; 2]> = m.weights.iter().copied().collect();
                let name = format!("#{}", m.view.version.id);
                pu.line(Line::new(name, PlotPoints::from(pts)).color(member_color(i)));
            }
        });
    actions
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;
    use vguide_shared::protocol::{BlendMode, BlendParams, BlendState, GuideWeight};

    #[test]
    fn rows_show_weights_and_edit_picks_another_member() {
        let mut model = Model::default();
        let a = fixtures::version(1, 0.0);
        let mut b = fixtures::version(1, 0.05);
        b.id = 2;
        let params = BlendParams {
            blend: BlendMode::Probabilistic,
            ..Default::default()
        };
        model.set.replace(vec![a.clone(), b], params, None);
        model.guide = Some(crate::model::GuideView::new(a));
        let mut st = fixtures::state([0.45, 0.0, 0.3]);
        st.blend = Some(BlendState {
            params,
            guides: vec![
                GuideWeight {
                    id: 1,
                    version: 1,
                    s: 0.05,
                    weight: 0.75,
                    distance_m: 0.004,
                },
                GuideWeight {
                    id: 2,
                    version: 1,
                    s: 0.05,
                    weight: 0.25,
                    distance_m: 0.05,
                },
            ],
            followed: 0,
            tank_j: 0.125,
        });
        model.set.observe(&st);
        model.state = Some(st);
        let mut h = Harness::new();
        h.run(|ui| show(ui, &model));
        let texts = h.texts();
        for want in [
            "0.75",
            "0.25",
            "4.0 mm",
            "editing",
            "energy tank: 0.125 J of 0.50 J",
        ] {
            assert!(texts.iter().any(|t| t == want), "{want} not in {texts:?}");
        }
        let actions = h.click("edit", |ui| show(ui, &model));
        assert_eq!(actions, vec![Action::EditMember { id: 2 }]);
    }
}
