//! The plots of the last seconds: guide force, deviation from the virtual mechanism, s_vm.
//! Each has a title with its unit and current value, a y range of at least a minimum span
//! (noise is not autoscaled into "signal"), labels with sane decimals, and the same y-axis
//! width and time window, so the three line up.

use crate::action::Action;
use crate::model::{PLOT_WINDOW_S, Plots};
use egui::Color32;
use egui_plot::{GridMark, Line, Plot, PlotBounds, PlotPoints};
use std::collections::VecDeque;

/// Height of one plot, points.
const PLOT_HEIGHT: f32 = 62.0;
/// Width of every plot's y axis, points (aligned plots).
const Y_AXIS_W: f32 = 34.0;

/// One plot: what it shows and how.
pub struct Series {
    pub title: &'static str,
    pub unit: &'static str,
    /// SI value → shown unit.
    pub scale: f64,
    /// Smallest y span shown, in the shown unit.
    pub min_span: f64,
    /// Whether the y range starts at 0 (magnitudes).
    pub from_zero: bool,
    pub color: Color32,
}

pub const SERIES: [Series; 3] = [
    Series {
        title: "guide force |F|",
        unit: "N",
        scale: 1.0,
        min_span: 10.0,
        from_zero: true,
        color: Color32::from_rgb(220, 80, 60),
    },
    Series {
        title: "deviation tool – VM",
        unit: "mm",
        scale: 1e3,
        min_span: 5.0,
        from_zero: true,
        color: Color32::from_rgb(60, 120, 220),
    },
    Series {
        title: "s_vm, position on the guide",
        unit: "cm",
        scale: 100.0,
        min_span: 5.0,
        from_zero: false,
        color: Color32::from_rgb(60, 170, 90),
    },
];

/// The y range of `values` (already scaled): at least `min_span`, from 0 for magnitudes,
/// centred on the data otherwise, with a small margin.
pub fn y_range(values: &[f64], s: &Series) -> (f64, f64) {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return if s.from_zero {
            (0.0, s.min_span)
        } else {
            (-s.min_span / 2.0, s.min_span / 2.0)
        };
    }
    if s.from_zero {
        let top = (hi.max(0.0) * 1.1).max(s.min_span);
        (lo.min(0.0), top)
    } else {
        let span = ((hi - lo) * 1.1).max(s.min_span);
        let mid = (hi + lo) / 2.0;
        (mid - span / 2.0, mid + span / 2.0)
    }
}

/// A y label with as many decimals as the step between grid lines needs (never
/// `0.0000000002`: values within a step's thousandth of zero are 0).
pub fn y_label(value: f64, step: f64) -> String {
    let step = step.abs().max(1e-12);
    let v = if value.abs() < step * 1e-3 {
        0.0
    } else {
        value
    };
    let decimals = (-step.log10().floor()).clamp(0.0, 4.0) as usize;
    format!("{v:.decimals$}")
}

/// The title line: name, unit and current value.
pub fn title(s: &Series, current: Option<f64>) -> String {
    match current {
        Some(v) => format!("{} ({}): {:.1} {}", s.title, s.unit, v, s.unit),
        None => format!("{} ({}): —", s.title, s.unit),
    }
}

/// Draws only (no actions yet; a replay timeline will seek from here).
pub fn show(ui: &mut egui::Ui, plots: &Plots) -> Vec<Action> {
    let t_end = plots.time_s.back().copied().unwrap_or(PLOT_WINDOW_S);
    let data = [&plots.force_n, &plots.deviation_m, &plots.s_vm_m];
    for (s, ys) in SERIES.iter().zip(data) {
        let pts = points(&plots.time_s, ys, s.scale);
        let values: Vec<f64> = pts.iter().map(|p| p[1]).collect();
        let current = values.last().copied();
        ui.small(title(s, current));
        let (lo, hi) = y_range(&values, s);
        Plot::new(s.title)
            .height(PLOT_HEIGHT)
            .show_axes([false, true])
            .y_axis_min_width(Y_AXIS_W)
            .y_axis_formatter(|m: GridMark, _| y_label(m.value, m.step_size))
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .allow_double_click_reset(false)
            .show(ui, |pu| {
                pu.set_plot_bounds(PlotBounds::from_min_max(
                    [t_end - PLOT_WINDOW_S, lo],
                    [t_end, hi],
                ));
                pu.line(Line::new(s.title, PlotPoints::from(pts)).color(s.color));
            });
    }
    Vec::new()
}

/// `(t, y · scale)` for the finite samples.
fn points(time_s: &VecDeque<f64>, ys: &VecDeque<f64>, scale: f64) -> Vec<[f64; 2]> {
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
        assert_eq!(points(&t, &y, 100.0).len(), 2);
        let p = Plots {
            time_s: t.clone(),
            force_n: [1.0, 2.0, 3.5].into(),
            deviation_m: [0.0; 3].into(),
            s_vm_m: y,
        };
        let mut h = Harness::new();
        assert!(h.run(|ui| show(ui, &p)).is_empty());
        let texts = h.texts();
        for want in [
            "guide force |F| (N): 3.5 N",
            "deviation tool – VM (mm): 0.0 mm",
            "s_vm, position on the guide (cm): 2.0 cm",
        ] {
            assert!(texts.iter().any(|t| t == want), "{want} not in {texts:?}");
        }
        // No absurd labels: every number drawn has at most 4 decimals.
        for t in &texts {
            if let Some((_, frac)) = t.split_once('.')
                && t.parse::<f64>().is_ok()
            {
                assert!(frac.len() <= 4, "label {t}");
            }
        }
    }

    /// The new user's plots: noise autoscaled into "signal", labels like `0.0000000002`.
    #[test]
    fn noise_keeps_the_minimum_span_and_labels_have_sane_decimals() {
        let noise = [2e-10, 1e-10, 3e-10];
        assert_eq!(y_range(&noise, &SERIES[0]), (0.0, 10.0));
        assert_eq!(y_range(&[], &SERIES[1]), (0.0, 5.0));
        let (lo, hi) = y_range(&[42.0, 42.0001], &SERIES[2]);
        assert!((hi - lo - 5.0).abs() < 1e-9 && lo < 42.0 && hi > 42.0001);
        let (_, hi) = y_range(&[0.0, 150.0], &SERIES[0]);
        assert!((hi - 165.0).abs() < 1e-9);
        assert_eq!(y_label(2e-10, 2.0), "0");
        assert_eq!(y_label(2.5, 0.5), "2.5");
        assert_eq!(y_label(100.0, 50.0), "100");
        assert_eq!(y_label(0.02, 0.01), "0.02");
    }
}
