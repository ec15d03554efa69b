//! The `fork` task (docs/blending.md "The fork"): a pick from one place to one of two bins.
//! Two paths share a start and part ways, each turning the tool (±0.3 rad about world y)
//! before its bin. On the simulated arm (manual clock, stepped tick by tick), a scripted
//! operator demonstrates branch A, branch B and branch A again into an empty library — two new
//! guides and a merge — then runs to each bin under `probabilistic` blending of the library,
//! and, for comparison, to each bin with the one guide a session had before sets (A, the first
//! demonstration). Printed: the table of docs/blending.md and the README.

use nalgebra::{UnitQuaternion, Vector3};
use serde_json::{Value, json};
use vguide_shared::protocol::{ClusterDecision, FinishReply, SessionState};
use vguide_tests::{SessionHandle, TestServer};

const FORK_Y: f64 = 0.12;
const END_Y: f64 = 0.28;
/// σ of the blend, m.
const SIGMA_M: f64 = 0.005;

/// Branch `side` (−1: A, +1: B) at u ∈ [0, 1]: position and tool orientation.
fn branch(side: f64, u: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let y = 0.05 + (END_Y - 0.05) * u;
    let v = ((y - FORK_Y) / (END_Y - FORK_Y)).clamp(0.0, 1.0);
    let smooth = v * v * (3.0 - 2.0 * v);
    let p = Vector3::new(0.45 + side * 0.09 * smooth, y, 0.30);
    let down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let turn = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, side * 0.3 * smooth, 0.0));
    (p, turn * down)
}

fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

async fn typed(v: Value) -> anyhow::Result<SessionState> {
    Ok(serde_json::from_value(v)?)
}

/// Leads the tool with the hand to `(p, q)` over `secs` from where it is, stepping 20 ticks per
/// hand update, then `settle_ticks` more.
async fn carry(
    s: &SessionHandle,
    p: Vector3<f64>,
    q: UnitQuaternion<f64>,
    secs: f64,
    settle_ticks: u64,
) -> anyhow::Result<()> {
    let st = typed(s.state().await?).await?;
    let p0 = Vector3::from(st.tool.position);
    let o = st.tool.orientation;
    let q0 = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o[0], o[1], o[2], o[3]));
    let n = (secs / 0.02).ceil() as usize;
    for k in 1..=n {
        let u = k as f64 / n as f64;
        s.hand((p0 + (p - p0) * u).into(), Some(wxyz(&q0.slerp(&q, u))))
            .await?;
        s.step(20).await?;
    }
    s.step(settle_ticks).await?;
    Ok(())
}

/// A demonstration of branch `side` in `free`: 8 key points, each `offset_m` beside the
/// branch (x), recorded once the arm settled; finished into `library`.
async fn demonstrate(
    s: &SessionHandle,
    side: f64,
    offset_m: f64,
    library: i64,
) -> anyhow::Result<FinishReply> {
    s.mode("free").await?;
    for k in 0..8 {
        let (p, q) = branch(side, k as f64 / 7.0);
        carry(s, p + Vector3::new(offset_m, 0.0, 0.0), q, 0.5, 600).await?;
        s.record(None).await?;
    }
    let v = s.finish(Some(&json!({ "library": library }))).await?;
    Ok(serde_json::from_value(v)?)
}

/// One run to a bin.
struct Run {
    /// Distance past the fork (y) at which the intended guide's weight first exceeded 0.9, m.
    past_fork_m: Option<f64>,
    d_rmse_m: f64,
    delta_rmse_rad: f64,
    /// Largest change of the guide force between two ticks, N.
    peak_step_n: f64,
    /// ∫|F_h| dt, N·s.
    effort_n_s: f64,
    /// The tool at the end, distance to the bin, m.
    end_error_m: f64,
}

/// From the start, in `guided`, the hand leads along branch `side` to its bin over 4 s, tick
/// by tick; `intended` is the intended guide's index in the state's `blend` (None: one guide).
async fn run_to_bin(s: &SessionHandle, side: f64, intended: Option<usize>) -> anyhow::Result<Run> {
    s.mode("free").await?;
    let (p0, q0) = branch(side, 0.0);
    carry(s, p0, q0, 1.0, 1000).await?;
    s.mode("guided").await?;
    s.step(300).await?;
    let reference: Vec<(Vector3<f64>, UnitQuaternion<f64>)> =
        (0..=400).map(|k| branch(side, k as f64 / 400.0)).collect();
    let mut r = Run {
        past_fork_m: None,
        d_rmse_m: 0.0,
        delta_rmse_rad: 0.0,
        peak_step_n: 0.0,
        effort_n_s: 0.0,
        end_error_m: 0.0,
    };
    let (mut sum_d2, mut sum_a2, mut n) = (0.0, 0.0, 0usize);
    let mut last_f: Option<Vector3<f64>> = None;
    let hand_updates = 200;
    for k in 1..=hand_updates + 50 {
        let (p, q) = branch(side, (k as f64 / hand_updates as f64).min(1.0));
        s.hand(p.into(), Some(wxyz(&q))).await?;
        for _ in 0..20 {
            let st = typed(s.step(1).await?).await?;
            let f = Vector3::new(st.force[0], st.force[1], st.force[2]);
            if let Some(l) = last_f {
                let step = (f - l).norm();
                if step > r.peak_step_n && std::env::var("FORK_DEBUG").is_ok() {
                    eprintln!(
                        "step {step:.2} N at y {:.4}: {:?}",
                        st.tool.position[1], st.blend
                    );
                }
                r.peak_step_n = r.peak_step_n.max(step);
            }
            last_f = Some(f);
            let fh = &st.operator.wrench;
            r.effort_n_s += Vector3::new(fh[0], fh[1], fh[2]).norm() * 1e-3;
            let tp = Vector3::from(st.tool.position);
            let o = st.tool.orientation;
            let tq =
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o[0], o[1], o[2], o[3]));
            let (i, d) = reference
                .iter()
                .enumerate()
                .map(|(i, (rp, _))| (i, (rp - tp).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            sum_d2 += d * d;
            sum_a2 += reference[i].1.angle_to(&tq).powi(2);
            n += 1;
            if let (Some(j), Some(b)) = (intended, &st.blend)
                && r.past_fork_m.is_none()
                && b.guides[j].weight > 0.9
                && tp.y > FORK_Y
            {
                r.past_fork_m = Some(tp.y - FORK_Y);
            }
        }
    }
    let st = typed(s.state().await?).await?;
    r.end_error_m = (Vector3::from(st.tool.position) - branch(side, 1.0).0).norm();
    r.d_rmse_m = (sum_d2 / n as f64).sqrt();
    r.delta_rmse_rad = (sum_a2 / n as f64).sqrt();
    s.release().await?;
    Ok(r)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fork_two_bins_learned_into_a_library_and_followed() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let r = api
        .post(
            "/api/v1/libraries",
            None,
            &json!({ "name": "pick to a bin", "merge_threshold_m": 0.015 }),
        )
        .await?;
    assert_eq!(r.status, 201, "{}", r.json);
    let lib = r.json["id"].as_i64().unwrap();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;

    // Learning: A, B, then A again 4 mm off.
    let first = demonstrate(&s, -1.0, 0.002, lib).await?;
    let second = demonstrate(&s, 1.0, -0.002, lib).await?;
    let third = demonstrate(&s, -1.0, 0.004, lib).await?;
    let decisions: Vec<_> = [&first, &second, &third]
        .iter()
        .map(|r| r.cluster.as_ref().unwrap().decision)
        .collect();
    assert_eq!(
        decisions,
        [
            ClusterDecision::NewGuide,
            ClusterDecision::NewGuide,
            ClusterDecision::Merged
        ],
        "{:?}",
        [&first, &second, &third].map(|r| r.cluster.as_ref().unwrap().reason.clone())
    );
    let (ida, idb) = (first.version.id, second.version.id);
    assert_eq!((third.version.id, third.version.version), (ida, 2));
    let c3 = third.cluster.as_ref().unwrap();
    eprintln!(
        "FORK learning: {} / {} / {}",
        first.cluster.as_ref().unwrap().reason,
        second.cluster.as_ref().unwrap().reason,
        c3.reason
    );

    // Use: the library blended.
    let r = api
        .put(
            &s.path("/guides"),
            Some(&s.token),
            &json!({ "guides": [{ "id": ida }, { "id": idb }], "blend": "probabilistic", "sigma_m": SIGMA_M }),
        )
        .await?;
    assert_eq!(r.status, 200, "{}", r.json);
    let with_a = run_to_bin(&s, -1.0, Some(0)).await?;
    let with_b = run_to_bin(&s, 1.0, Some(1)).await?;
    // Before sets: one guide (A, the first demonstration) for both bins.
    s.attach(ida, None).await?;
    let one_a = run_to_bin(&s, -1.0, None).await?;
    let one_b = run_to_bin(&s, 1.0, None).await?;

    let row = |name: &str, r: &Run| {
        format!(
            "| {name} | {} | {:.1} | {:.2} | {:.2} | {:.1} | {:.1} |",
            r.past_fork_m
                .map_or("—".to_string(), |m| format!("{:.1}", m * 1e3)),
            r.d_rmse_m * 1e3,
            r.delta_rmse_rad.to_degrees(),
            r.peak_step_n,
            r.effort_n_s,
            r.end_error_m * 1e3
        )
    };
    eprintln!(
        "FORK table (σ = {} mm):\n| run | w > 0.9 past the fork, mm | d_RMSE, mm | δ_RMSE, ° | peak force step, N/tick | effort ∫|F_h| dt, N·s | at the bin, mm |\n|---|---|---|---|---|---|---|\n{}\n{}\n{}\n{}",
        SIGMA_M * 1e3,
        row("library, to bin A", &with_a),
        row("library, to bin B", &with_b),
        row("guide A only, to bin A", &one_a),
        row("guide A only, to bin B", &one_b),
    );
    for (name, r) in [("A", &with_a), ("B", &with_b)] {
        let past = r.past_fork_m.expect("the intended guide took over");
        // Issue 16's goal: within 3 cm of the fork.
        assert!(
            past <= 0.03,
            "bin {name}: the intended guide took over {past} m past the fork"
        );
        assert!(
            r.end_error_m < 0.01,
            "bin {name}: {} m from the bin",
            r.end_error_m
        );
        assert!(
            r.peak_step_n <= 2.0,
            "bin {name}: force step {} N",
            r.peak_step_n
        );
    }
    // With guide A alone the operator cannot reach bin B.
    assert!(one_b.end_error_m > 0.05, "{}", one_b.end_error_m);
    srv.stop().await?;
    Ok(())
}
