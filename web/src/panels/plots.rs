//! The plots of the last seconds: guide force, deviation from the virtual mechanism, s_vm.

use crate::action::Action;
use crate::model::Plots;
use egui::Color32;
use egui_plot::{Line, Plot, PlotPoints};
use std::collections::VecDeque;

/// Height of one plot, points.
const PLOT_HEIGHT: f32 = 70.0;

/// Draws only (no actions yet; a replay timeline will seek from here).
pub fn show(ui: &mut egui::Ui, plots: &Plots) -> Vec<Action> {
    let series = [
        ("|F| N", &plots.force_n, 1.0, Color32::from_rgb(220, 80, 60)),
        (
            "deviation mm",
            &plots.deviation_m,
            1e3,
            Color32::from_rgb(60, 120, 220),
        ),
        (
            "s_vm cm",
            &plots.s_vm_m,
            100.0,
            Color32::from_rgb(60, 170, 90),
        ),
    ];
    for (name, ys, scale, color) in series {
        let points = points(&plots.time_s, ys, scale);
        Plot::new(name)
            .height(PLOT_HEIGHT)
            .show_axes([false, true])
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .show(ui, |pu| pu.line(Line::new(name, points).color(color)));
    }
    Vec::new()
}

/// `(t, y · scale)` for the finite samples.
fn points(time_s: &VecDeque<f64>, ys: &VecDeque<f64>, scale: f64) -> PlotPoints<'static> {
    time_s
        .iter()
        .zip(ys)
        .filter(|(_, y)| y.is_finite())
        .map(|(t, y)| [*t, y * scale])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panels::testing::Harness;

    #[test]
    fn plots_skip_missing_samples_and_draw_headless() {
        let t: VecDeque<f64> = [0.0, 0.1, 0.2].into();
        let y: VecDeque<f64> = [0.01, f64::NAN, 0.02].into();
        assert_eq!(points(&t, &y, 100.0).points().len(), 2);
        let p = Plots {
            time_s: t,
            s_vm_m: y,
            ..Default::default()
        };
        assert!(Harness::new().run(|ui| show(ui, &p)).is_empty());
    }
}
