//! The `fork` task done by the trainee (docs/trainee.md "The fork", docs/blending.md "The
//! fork"): a pick from one place to one of two bins. The two paths share a start and part
//! ways, each turning the tool (±0.3 rad about world y) before its bin. The trainee, with the
//! person's imperfections (bias, wander, tremor; `person.rs`), demonstrates branch A, branch B
//! and branch A again into an empty library — two new guides and a merge — then runs to each
//! bin under `probabilistic` blending of the whole library, and to each bin with the one guide
//! a session had before sets (A, the first demonstration), for comparison.

use super::driver::{Hands, Target};
use super::*;
use vguide_shared::protocol::{
    BlendMode, ClockKind, ClusterOutcome, CreateSession, FinishReply, FinishRequest, Library,
    LibraryRequest, SetGuidesRequest,
};

/// Where the branches part, y, m.
pub const FORK_Y: f64 = 0.12;
/// Where the bins are, y, m.
pub const END_Y: f64 = 0.28;
/// Key points per demonstration.
const KEY_POINTS: usize = 8;
/// Hand updates of a run to a bin (20 ticks each): 4 s from the start to the bin, then 1 s.
const RUN_UPDATES: usize = 200;
const RUN_HOLD_UPDATES: usize = 50;

/// Branch `side` (−1: A, +1: B) at u ∈ [0, 1]: position and tool orientation. Straight along
/// +y from (0.45, 0.05, 0.30) to the fork, then smoothly 9 cm sideways to the bin at y 0.28,
/// the tool turning by 0.3 rad on the way.
pub fn branch(side: f64, u: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let y = 0.05 + (END_Y - 0.05) * u;
    let v = ((y - FORK_Y) / (END_Y - FORK_Y)).clamp(0.0, 1.0);
    let smooth = v * v * (3.0 - 2.0 * v);
    let p = Vector3::new(0.45 + side * 0.09 * smooth, y, 0.30);
    let down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let turn = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, side * 0.3 * smooth, 0.0));
    (p, turn * down)
}

/// The fork's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForkConfig {
    /// σ of the blend, m.
    pub sigma_m: f64,
    /// The library's merge threshold, m.
    pub merge_threshold_m: f64,
}

impl Default for ForkConfig {
    fn default() -> Self {
        Self {
            sigma_m: 0.005,
            merge_threshold_m: 0.015,
        }
    }
}

/// One run to a bin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinRun {
    /// Distance past the fork (y) at which the intended guide's weight first exceeded 0.9,
    /// m (None: it never did, or one guide).
    pub past_fork_m: Option<f64>,
    /// RMS distance of the tool to the intended branch, m.
    pub d_rmse_m: f64,
    /// RMS angle of the tool to the intended branch's orientation there, rad.
    pub delta_rmse_rad: f64,
    /// Largest change of the guide force between two ticks, N.
    pub peak_step_n: f64,
    /// Operator effort ∫|F_h| dt, N·s.
    pub effort_n_s: f64,
    /// The tool at the end to the end of the guide taught for this bin, m.
    pub end_error_m: f64,
}

/// What the trainee's fork produced.
#[derive(Clone, Debug, PartialEq)]
pub struct ForkOutcome {
    /// How the three demonstrations (A, B, A again) were clustered.
    pub clusters: [ClusterOutcome; 3],
    /// The guides of branches A and B.
    pub guides: [i64; 2],
    /// The version of A after the third demonstration.
    pub version_a: u32,
    /// To bin A and to bin B following the library.
    pub library: [BinRun; 2],
    /// To bin A and to bin B with guide A only.
    pub one_guide: [BinRun; 2],
}

/// Runs the fork on a fresh manual-clock session and an empty library (both deleted at the
/// end), through the public API only.
pub async fn run_fork(api: &Api, cfg: &TraineeConfig, fork: ForkConfig) -> Result<ForkOutcome> {
    cfg.validate()?;
    let r = api
        .post(
            "/api/v1/libraries",
            None,
            &body(&LibraryRequest {
                name: format!("pick to a bin, seed {}", cfg.seed),
                guides: Vec::new(),
                merge_threshold_m: fork.merge_threshold_m,
            })?,
        )
        .await?;
    ensure!(r.status == StatusCode::CREATED, "library: {}", r.json);
    let library = serde_json::from_value::<Library>(r.json)?.id;
    let session = api
        .create_session(&body(&CreateSession {
            clock: Some(ClockKind::Manual),
            ..CreateSession::default()
        })?)
        .await?;
    let result = fork_on(api, &session, library, cfg, fork).await;
    let _ = api.delete(&session.path(""), Some(&session.token)).await;
    let _ = api
        .delete(&format!("/api/v1/libraries/{library}"), None)
        .await;
    result
}

fn body<T: serde::Serialize>(t: &T) -> Result<Value> {
    Ok(serde_json::to_value(t)?)
}

async fn fork_on(
    api: &Api,
    s: &SessionHandle,
    library: i64,
    cfg: &TraineeConfig,
    fork: ForkConfig,
) -> Result<ForkOutcome> {
    let mut tr = Forker {
        cfg,
        person: Person::new(cfg.seed, cfg.imperfections),
        pace: Rng::stream(cfg.seed, STREAM_PACE),
    };
    let mut hands = Hands::new(s, cfg).await?;
    let a = tr.demonstrate(&mut hands, -1.0, library).await?;
    let b = tr.demonstrate(&mut hands, 1.0, library).await?;
    let a2 = tr.demonstrate(&mut hands, -1.0, library).await?;
    let (ida, idb) = (a.version.id, b.version.id);
    let mut ends = [Vector3::zeros(); 2];
    for (id, end) in [ida, idb].into_iter().zip(&mut ends) {
        let g: GuideVersion =
            serde_json::from_value(api.get(&format!("/api/v1/guides/{id}")).await?.json)?;
        *end = Vector3::from(g.key_points.last().context("a key point")?.position);
    }
    let r = api
        .put(
            &s.path("/guides"),
            Some(&s.token),
            &body(&SetGuidesRequest {
                guides: Vec::new(),
                library: Some(library),
                blend: BlendMode::Probabilistic,
                sigma_m: fork.sigma_m,
                ..SetGuidesRequest::default()
            })?,
        )
        .await?;
    ensure!(r.status == StatusCode::OK, "follow the library: {}", r.json);
    let state: SessionState = serde_json::from_value(r.json)?;
    let order: Vec<i64> = state
        .blend
        .as_ref()
        .context("a blend")?
        .guides
        .iter()
        .map(|g| g.id)
        .collect();
    let slot = |id| order.iter().position(|&g| g == id);
    let with_a = tr.run_to_bin(&mut hands, -1.0, slot(ida), ends[0]).await?;
    let with_b = tr.run_to_bin(&mut hands, 1.0, slot(idb), ends[1]).await?;
    s.attach(ida, None).await?;
    let one_a = tr.run_to_bin(&mut hands, -1.0, None, ends[0]).await?;
    let one_b = tr.run_to_bin(&mut hands, 1.0, None, ends[1]).await?;
    let cluster = |r: &FinishReply| r.cluster.clone().context("a clustering outcome");
    Ok(ForkOutcome {
        clusters: [cluster(&a)?, cluster(&b)?, cluster(&a2)?],
        guides: [ida, idb],
        version_a: a2.version.version,
        library: [with_a, with_b],
        one_guide: [one_a, one_b],
    })
}

/// The trainee at the fork: the person and the pace.
struct Forker<'a> {
    cfg: &'a TraineeConfig,
    person: Person,
    pace: Rng,
}

impl Forker<'_> {
    /// Where the person puts the tool for point u of branch `side` at time t: the branch with
    /// the person's position and orientation errors (both attended to at once, scale 1, as
    /// in One Shot); the wander depends on the arc length along the branch.
    fn target(&self, side: f64, u: f64, t: f64) -> Target {
        let (p, q) = branch(side, u);
        let arc_m = u * (END_Y - 0.05);
        let p = p + self.person.position_error(1.0, arc_m, t);
        (p, Some(q * self.person.orientation_error(1.0, arc_m, t)))
    }

    /// A demonstration of branch `side` in `free`: key points evenly along it, each after a
    /// minimum-jerk move, an alignment hold and a think; finished into `library`.
    async fn demonstrate(
        &mut self,
        hands: &mut Hands<'_>,
        side: f64,
        library: i64,
    ) -> Result<FinishReply> {
        hands.mode("free").await?;
        for k in 0..KEY_POINTS {
            let u = k as f64 / (KEY_POINTS - 1) as f64;
            let (p0, q0) = (
                hands.hand.0,
                hands.hand.1.unwrap_or(UnitQuaternion::identity()),
            );
            let goal = self.target(side, u, hands.time_s);
            let angle = goal.1.map_or(0.0, |g| q0.angle_to(&g));
            let d = ((goal.0 - p0).norm() / self.cfg.hand_speed_m_per_s)
                .max(angle / self.cfg.hand_rotation_rad_per_s)
                .max(0.6);
            hands
                .drive(d, |tau, t| {
                    let g = self.target(side, u, t);
                    let m = min_jerk(tau);
                    (p0 + (g.0 - p0) * m, g.1.map(|gq| toward(&q0, &gq, m)))
                })
                .await?;
            let hold = self.pace.range(self.cfg.align_both_s) + self.pace.range(self.cfg.think_s);
            hands.drive(hold, |_, t| self.target(side, u, t)).await?;
            hands.record(None).await?;
        }
        let req = FinishRequest {
            library: Some(library),
            ..FinishRequest::default()
        };
        let v = hands.s.finish(Some(&body(&req)?)).await?;
        Ok(serde_json::from_value(v)?)
    }

    /// From the start, in `guided`, the person's hand leads along branch `side` (with the
    /// same errors as when demonstrating: the person aims where they put the bin) to the bin
    /// over 4 s, tick by tick; `intended` is the intended guide's index in
    /// the state's `blend` (None: one guide); `end` the end of the guide taught for the bin.
    async fn run_to_bin(
        &mut self,
        hands: &mut Hands<'_>,
        side: f64,
        intended: Option<usize>,
        end: Vector3<f64>,
    ) -> Result<BinRun> {
        let s = hands.s;
        hands.mode("free").await?;
        let (p0, q0) = self.target(side, 0.0, hands.time_s);
        let q0 = q0.unwrap_or(UnitQuaternion::identity());
        let (from, qfrom) = hands.tool()?;
        hands
            .drive(1.0, |tau, _| {
                let m = min_jerk(tau);
                (from + (p0 - from) * m, Some(toward(&qfrom, &q0, m)))
            })
            .await?;
        hands.drive(1.0, |_, _| (p0, Some(q0))).await?;
        hands.mode("guided").await?;
        s.step(300).await?;
        let reference: Vec<_> = (0..=400).map(|k| branch(side, k as f64 / 400.0)).collect();
        let mut r = BinRun {
            past_fork_m: None,
            d_rmse_m: 0.0,
            delta_rmse_rad: 0.0,
            peak_step_n: 0.0,
            effort_n_s: 0.0,
            end_error_m: 0.0,
        };
        let (mut sum_d2, mut sum_a2, mut n) = (0.0, 0.0, 0usize);
        let mut last_f: Option<Vector3<f64>> = None;
        let mut time_s = hands.time_s;
        for k in 1..=RUN_UPDATES + RUN_HOLD_UPDATES {
            let u = (k as f64 / RUN_UPDATES as f64).min(1.0);
            let (p, q) = self.target(side, u, time_s);
            s.hand(p.into(), q.as_ref().map(wxyz)).await?;
            for _ in 0..20 {
                let st: SessionState = serde_json::from_value(s.step(1).await?)?;
                time_s = st.time_s;
                let f = Vector3::new(st.force[0], st.force[1], st.force[2]);
                if let Some(l) = last_f {
                    let step = (f - l).norm();
                    r.peak_step_n = r.peak_step_n.max(step);
                }
                last_f = Some(f);
                let fh = &st.operator.wrench;
                r.effort_n_s += Vector3::new(fh[0], fh[1], fh[2]).norm() * 1e-3;
                let tp = Vector3::from(st.tool.position);
                let tq = unit_quat(st.tool.orientation);
                let (i, d) = reference
                    .iter()
                    .enumerate()
                    .map(|(i, (rp, _))| (i, (rp - tp).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .context("a reference")?;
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
        s.release().await?;
        let st: SessionState = serde_json::from_value(s.state().await?)?;
        r.end_error_m = (Vector3::from(st.tool.position) - end).norm();
        r.d_rmse_m = (sum_d2 / n as f64).sqrt();
        r.delta_rmse_rad = (sum_a2 / n as f64).sqrt();
        hands.hand = (
            Vector3::from(st.tool.position),
            Some(unit_quat(st.tool.orientation)),
        );
        Ok(r)
    }
}

/// The fork's table (Markdown), as in the README and docs/blending.md.
pub fn fork_table(o: &ForkOutcome, fork: ForkConfig) -> String {
    let row = |name: &str, r: &BinRun| {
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
    format!(
        "σ = {} mm, merge threshold {} mm\n| run | w > 0.9 past the fork, mm | d_RMSE, mm | δ_RMSE, ° | peak force step, N/tick | effort ∫|F_h| dt, N·s | at the bin, mm |\n|---|---|---|---|---|---|---|\n{}\n{}\n{}\n{}",
        fork.sigma_m * 1e3,
        fork.merge_threshold_m * 1e3,
        row("library, to bin A", &o.library[0]),
        row("library, to bin B", &o.library[1]),
        row("guide A only, to bin A", &o.one_guide[0]),
        row("guide A only, to bin B", &o.one_guide[1]),
    )
}
