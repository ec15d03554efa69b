//! The trainee's report: mean ± SD and the table of outcomes against the paper's figures.

use super::*;

/// Mean and sample standard deviation.
pub fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n;
    let var = if values.len() > 1 {
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// The paper-style tables (mean ± sd over the outcomes of each mode, the paper's figures, then
/// one row per run), markdown.
pub fn table(outcomes: &[Outcome]) -> String {
    let mut s = String::new();
    let seeds: Vec<u64> = {
        let mut v: Vec<u64> = outcomes.iter().map(|o| o.seed).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    s.push_str(&format!(
        "Virtual trainee, contour task, {} seed(s) ({}); mean ± sd over seeds.\n\n",
        seeds.len(),
        seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s.push_str(
        "| mode | programming time (s) | δ_RMSE (°) | d_RMSE (cm) | d_max (cm) | key points |\n",
    );
    s.push_str("|---|---|---|---|---|---|\n");
    for mode in Mode::ALL {
        let runs: Vec<&Outcome> = outcomes.iter().filter(|o| o.mode == mode).collect();
        if runs.is_empty() {
            continue;
        }
        let col = |f: &dyn Fn(&Metrics) -> f64, digits: usize| {
            let (m, sd) = mean_sd(&runs.iter().map(|o| f(&o.metrics)).collect::<Vec<_>>());
            format!("{m:.digits$} ± {sd:.digits$}")
        };
        s.push_str(&format!(
            "| {} (trainee) | {} | {} | {} | {} | {} |\n",
            mode.label(),
            col(&|m| m.programming_time_s, 0),
            col(&|m| m.delta_rmse_rad.to_degrees(), 2),
            col(&|m| m.d_rmse_m * 100.0, 2),
            col(&|m| m.d_max_m * 100.0, 2),
            col(&|m| m.key_points as f64, 1),
        ));
    }
    for (mode, (t, delta, d)) in [
        (Mode::OneShot, PAPER_ONE_SHOT),
        (Mode::Iterative, PAPER_ITERATIVE),
    ] {
        s.push_str(&format!(
            "| {} (paper, 17 people) | {t:.0} | {delta:.2} | {d:.2} | — | — |\n",
            mode.label()
        ));
    }
    s.push_str(
        "\nProgramming time: simulated session time from the first record to the last finish \
         (Iterative: phase 1 → refinement, changes between phases included). d_RMSE, d_max: \
         guide every 0.5 mm to the reference path; δ_RMSE: tool angle against 45°.\n",
    );
    s.push_str("\nPer run (Iterative: the metrics after phase 1 → phase 2 → refinement):\n\n");
    s.push_str("| seed | mode | time (s) | δ_RMSE (°) | d_RMSE (cm) | d_max (cm) | key points | phases δ_RMSE (°) / d_RMSE (cm) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|\n");
    let mut sorted: Vec<&Outcome> = outcomes.iter().collect();
    sorted.sort_by_key(|o| (o.seed, o.mode == Mode::Iterative));
    for o in sorted {
        let m = &o.metrics;
        let phases = o
            .phases
            .iter()
            .map(|p| {
                format!(
                    "{:.2} / {:.2}",
                    p.metrics.delta_rmse_rad.to_degrees(),
                    p.metrics.d_rmse_m * 100.0
                )
            })
            .collect::<Vec<_>>()
            .join(" → ");
        s.push_str(&format!(
            "| {} | {} | {:.0} | {:.2} | {:.2} | {:.2} | {} | {} |\n",
            o.seed,
            o.mode.label(),
            m.programming_time_s,
            m.delta_rmse_rad.to_degrees(),
            m.d_rmse_m * 100.0,
            m.d_max_m * 100.0,
            m.key_points,
            phases
        ));
    }
    s
}
