//! The trainee at work: its hands on a session over the public REST API, the phases of
//! One Shot and Iterative teaching, and [`run`].

use super::*;
use vguide_shared::protocol::{
    self, ClockKind, CreateSession, FinishRequest, RecordRequest, RecordingKind,
};

/// Hand target: position and (optional) orientation.
pub(super) type Target = (Vector3<f64>, Option<UnitQuaternion<f64>>);

/// The trainee's hands on a session: sets the hand pose, steps the clock, tracks time.
pub(super) struct Hands<'a> {
    pub(super) s: &'a SessionHandle,
    pub(super) period_ticks: u64,
    pub(super) time_s: f64,
    pub(super) hand: Target,
    /// The session as its last answer showed it.
    pub(super) state: SessionState,
}

impl<'a> Hands<'a> {
    pub(super) async fn new(s: &'a SessionHandle, cfg: &TraineeConfig) -> Result<Self> {
        let state: SessionState = serde_json::from_value(s.state().await?)?;
        let hand = (
            Vector3::from(state.tool.position),
            Some(unit_quat(state.tool.orientation)),
        );
        Ok(Self {
            s,
            period_ticks: ((cfg.hand_period_s * 1000.0).round() as u64).max(2),
            time_s: state.time_s,
            hand,
            state,
        })
    }

    pub(super) fn tool(&self) -> Result<(Vector3<f64>, UnitQuaternion<f64>)> {
        let t = &self.state.tool;
        Ok((Vector3::from(t.position), unit_quat(t.orientation)))
    }

    /// Takes a session state the server answered.
    fn took(&mut self, state: Value) -> Result<()> {
        self.state = serde_json::from_value(state).context("a session state")?;
        self.time_s = self.state.time_s;
        Ok(())
    }

    /// One hand update held for one period (the operator call runs one tick, the step the rest).
    pub(super) async fn set(&mut self, target: Target) -> Result<()> {
        self.s
            .hand(target.0.into(), target.1.as_ref().map(wxyz))
            .await?;
        let st = self.s.step(self.period_ticks - 1).await?;
        self.took(st)?;
        self.hand = target;
        Ok(())
    }

    /// Moves the hand for `duration_s`: `f(τ, t)` gives the target at progress τ ∈ (0, 1] and
    /// session time t.
    pub(super) async fn drive(
        &mut self,
        duration_s: f64,
        mut f: impl FnMut(f64, f64) -> Target,
    ) -> Result<()> {
        let dt = self.period_ticks as f64 * 1e-3;
        let n = (duration_s / dt).round().max(1.0) as usize;
        for k in 1..=n {
            let target = f(k as f64 / n as f64, self.time_s + dt);
            self.set(target).await?;
        }
        Ok(())
    }

    /// Presses record (`req` for continuous sampling).
    pub(super) async fn record(&mut self, req: Option<RecordRequest>) -> Result<RecordingState> {
        let body = req.map(serde_json::to_value).transpose()?;
        let r = self.s.record(body.as_ref()).await?;
        Ok(serde_json::from_value(r)?)
    }

    /// Finishes the recording: the new version.
    pub(super) async fn finish(&mut self, req: Option<FinishRequest>) -> Result<GuideVersion> {
        let body = req.map(serde_json::to_value).transpose()?;
        let v = self.s.finish(body.as_ref()).await?;
        let st = self.s.state().await?;
        self.took(st)?;
        Ok(serde_json::from_value(v)?)
    }

    pub(super) async fn mode(&mut self, mode: &str) -> Result<()> {
        let st = self.s.mode(mode).await?;
        self.took(st)
    }
}

/// What the trainee does with the tool orientation while placing key points.
#[derive(Clone, Copy)]
pub(super) enum Orient {
    /// Follows the 45° rule with the person's orientation error at this scale.
    Rule(f64),
    /// Keeps the tool as it was handed over (not attending to orientation).
    Hold(UnitQuaternion<f64>),
}

/// The activity being performed, with the person and the pace.
pub(super) struct Trainee<'a> {
    pub(super) cfg: &'a TraineeConfig,
    pub(super) person: Person,
    pub(super) reference: Reference,
    pub(super) pace: Rng,
}

impl Trainee<'_> {
    pub(super) fn target(&self, u: f64, t: f64, position_scale: f64, orient: Orient) -> Target {
        let p = self.reference.position(u) + self.person.position_error(position_scale, u, t);
        let q = match orient {
            Orient::Rule(c) => {
                self.reference.orientation(u) * self.person.orientation_error(c, u, t)
            }
            Orient::Hold(q) => q,
        };
        (p, Some(q))
    }

    /// The key point plan: arc lengths every 2–3 cm from the start to the end of the path.
    pub(super) fn plan(&self) -> Vec<f64> {
        let mut rng = Rng::stream(self.cfg.seed, STREAM_PLAN);
        let len = self.reference.length_m();
        let mut out = vec![0.0];
        loop {
            let u = out[out.len() - 1] + rng.range(self.cfg.key_spacing_m);
            if u >= len - 0.5 * self.cfg.key_spacing_m[0] {
                out.push(len);
                return out;
            }
            out.push(u);
        }
    }

    pub(super) fn move_duration(&self, distance_m: f64, angle_rad: f64) -> f64 {
        (distance_m / self.cfg.hand_speed_m_per_s)
            .max(angle_rad / self.cfg.hand_rotation_rad_per_s)
            .max(0.6)
    }

    /// One Shot and phase 1: key points at the plan in `free`, then finish (a new guide).
    pub(super) async fn demonstrate(
        &mut self,
        hands: &mut Hands<'_>,
        position_scale: f64,
        orient: Orient,
        align_s: [f64; 2],
        name: &str,
    ) -> Result<(GuideVersion, f64)> {
        let plan = self.plan();
        let mut first_record_s = None;
        for (k, &u) in plan.iter().enumerate() {
            let start = hands.hand;
            let goal = self.target(u, hands.time_s, position_scale, orient);
            let angle = match (start.1, goal.1) {
                (Some(a), Some(b)) => a.angle_to(&b),
                _ => 0.0,
            };
            if k == 0 {
                // From where the tool was handed over (3 cm above the start) down to the edge.
                let d = self.move_duration((goal.0 - start.0).norm(), angle);
                let (p0, q0) = (start.0, start.1.unwrap_or(UnitQuaternion::identity()));
                hands
                    .drive(d, |tau, t| {
                        let g = self.target(u, t, position_scale, orient);
                        let m = min_jerk(tau);
                        let q = g.1.map(|gq| toward(&q0, &gq, m));
                        (p0 + (g.0 - p0) * m, q)
                    })
                    .await?;
            } else {
                let u0 = plan[k - 1];
                let d = self.move_duration(u - u0, angle);
                hands
                    .drive(d, |tau, t| {
                        self.target(u0 + (u - u0) * min_jerk(tau), t, position_scale, orient)
                    })
                    .await?;
            }
            let hold = self.pace.range(align_s) + self.pace.range(self.cfg.think_s);
            hands
                .drive(hold, |_, t| self.target(u, t, position_scale, orient))
                .await?;
            let r = hands.record(None).await?;
            if first_record_s.is_none() {
                first_record_s = r.started_at_s;
            }
        }
        let v = hands
            .finish(Some(FinishRequest {
                name: Some(name.to_string()),
                ..FinishRequest::default()
            }))
            .await?;
        Ok((v, first_record_s.context("no record time")?))
    }

    /// Phase 2: over every key point of `base` (from the last, where the tool is), teach the
    /// orientation in `guided_translation`, then finish.
    pub(super) async fn teach_orientations(
        &mut self,
        hands: &mut Hands<'_>,
        base: &GuideVersion,
    ) -> Result<GuideVersion> {
        hands.mode("guided_translation").await?;
        let c = self.cfg.focused_scale;
        let kps: Vec<(Vector3<f64>, f64)> = base
            .key_points
            .iter()
            .rev()
            .map(|kp| {
                let p = Vector3::from(kp.position);
                (p, self.reference.closest(&p).0)
            })
            .collect();
        let mut prev: Option<(Vector3<f64>, f64)> = None;
        for &(p, u) in &kps {
            let (p0, q0) = (hands.hand.0, hands.tool()?.1);
            let goal_q =
                self.reference.orientation(u) * self.person.orientation_error(c, u, hands.time_s);
            let orient_target =
                |t: f64| self.reference.orientation(u) * self.person.orientation_error(c, u, t);
            match prev {
                None => {
                    // Already at the last key point: turn the tool to the rule there.
                    let d = self.move_duration((p - p0).norm(), q0.angle_to(&goal_q));
                    hands
                        .drive(d, |tau, t| {
                            let m = min_jerk(tau);
                            (
                                p0 + (p - p0) * m + self.person.tremor(1.0, t),
                                Some(toward(&q0, &orient_target(t), m)),
                            )
                        })
                        .await?;
                }
                Some((pp, up)) => {
                    // Slide along the guide to the key point's handle.
                    let d = self.move_duration((up - u).abs(), q0.angle_to(&goal_q));
                    let (off0, off1) = (
                        pp - self.reference.position(up),
                        p - self.reference.position(u),
                    );
                    hands
                        .drive(d, |tau, t| {
                            let m = min_jerk(tau);
                            let along = self.reference.position(up + (u - up) * m);
                            (
                                along + off0 * (1.0 - m) + off1 * m + self.person.tremor(1.0, t),
                                Some(toward(&q0, &orient_target(t), m)),
                            )
                        })
                        .await?;
                }
            }
            let hold =
                self.pace.range(self.cfg.align_orientation_s) + self.pace.range(self.cfg.think_s);
            hands
                .drive(hold, |_, t| {
                    (p + self.person.tremor(1.0, t), Some(orient_target(t)))
                })
                .await?;
            hands.record(None).await?;
            prev = Some((p, u));
        }
        hands.finish(None).await
    }

    /// The window of the guide farthest from the reference: [u0, u1] along the reference.
    pub(super) async fn worst_window(&self, api: &Api, guide: &GuideVersion) -> Result<[f64; 2]> {
        let r = api
            .get(&format!(
                "/api/v1/guides/{}/samples?count=2000&version={}",
                guide.id, guide.version
            ))
            .await?;
        ensure!(
            r.status == StatusCode::OK,
            "samples: {} {}",
            r.status,
            r.json
        );
        let samples: GuideSamples = serde_json::from_value(r.json)?;
        let pts: Vec<(f64, f64)> = samples
            .samples
            .iter()
            .map(|smp| self.reference.closest(&Vector3::from(smp.position)))
            .collect();
        let len = self.reference.length_m();
        let w = self.cfg.refine_window_m.min(len);
        let mut best = ([0.0, w], f64::NEG_INFINITY);
        let steps = ((len - w) / 0.005).floor() as usize;
        for k in 0..=steps {
            let u0 = k as f64 * 0.005;
            let (sum, n) = pts
                .iter()
                .filter(|(u, _)| *u >= u0 && *u <= u0 + w)
                .fold((0.0, 0usize), |(s, n), (_, d)| (s + d * d, n + 1));
            if n > 0 && sum / n as f64 > best.1 {
                best = ([u0, u0 + w], sum / n as f64);
            }
        }
        Ok(best.0)
    }

    /// The local refinement of the window [u0, u1] (see the module docs): slide there along
    /// the guide in `soft`, hand the arm over to gravity compensation, record the portion by
    /// continuous sampling while tracing the reference, finish (Sec. 7.2). Returns the new
    /// version and the session time of the record press.
    pub(super) async fn refine(
        &mut self,
        hands: &mut Hands<'_>,
        [u0, u1]: [f64; 2],
    ) -> Result<(GuideVersion, f64)> {
        let c = self.cfg.careful_scale;
        let settle = self.pace.range(self.cfg.align_both_s);
        let target = |u: f64, t: f64| self.target(u, t, c, Orient::Rule(c));
        hands.mode("soft").await?;
        // The soft guide keeps the tool on the old guide on the way.
        let here = self.reference.closest(&hands.tool()?.0).0;
        let (p0, q0) = (hands.hand.0, hands.tool()?.1);
        let angle = target(u0, hands.time_s).1.map_or(0.0, |q| q0.angle_to(&q));
        let d = ((u0 - here).abs() / self.cfg.transit_speed_m_per_s)
            .max(angle / self.cfg.hand_rotation_rad_per_s)
            .max(0.6);
        hands
            .drive(d, |tau, t| {
                let m = min_jerk(tau);
                let (p, q) = target(here + (u0 - here) * m, t);
                (
                    p + (p0 - self.reference.position(here)) * (1.0 - m),
                    q.map(|q| toward(&q0, &q, m)),
                )
            })
            .await?;
        // Within d_max of the old guide the soft guide would pull the tool back onto it (up to
        // ≈ 29 N against a hand spring of 300 N/m), so a correction of a few millimetres is
        // recorded in gravity compensation, as a `portion` of the attached guide.
        hands.mode("free").await?;
        hands.drive(settle, |_, t| target(u0, t)).await?;
        let rec = hands
            .record(Some(RecordRequest {
                kind: Some(RecordingKind::Portion),
                sample_period_s: Some(self.cfg.sample_period_s),
            }))
            .await?;
        let d = (u1 - u0) / self.cfg.refine_speed_m_per_s;
        hands
            .drive(d, |tau, t| target(u0 + (u1 - u0) * min_jerk(tau), t))
            .await?;
        hands.drive(0.5, |_, t| target(u1, t)).await?;
        let v = hands.finish(None).await?;
        Ok((v, rec.started_at_s.context("no record time")?))
    }
}

/// The server's Sec. 8.3 metrics of a guide version.
pub async fn metrics(api: &Api, id: i64, version: u32) -> Result<GuideMetrics> {
    let r = api
        .get(&format!(
            "/api/v1/guides/{id}/metrics?scenario={SCENARIO}&version={version}"
        ))
        .await?;
    ensure!(
        r.status == StatusCode::OK,
        "metrics: {} {}",
        r.status,
        r.json
    );
    Ok(serde_json::from_value(r.json)?)
}

pub(super) async fn phase(api: &Api, name: &'static str, v: &GuideVersion) -> Result<Phase> {
    let m = metrics(api, v.id, v.version).await?;
    Ok(Phase {
        name,
        version: v.version,
        metrics: Metrics::from_server(&m, v.programming_time_s.unwrap_or(f64::NAN)),
    })
}

/// Runs one trainee in one mode on a fresh manual-clock `contour` session (deleted at the
/// end), through the public API only.
pub async fn run(api: &Api, mode: Mode, cfg: &TraineeConfig) -> Result<Outcome> {
    cfg.validate()?;
    let r = api.get(&format!("/api/v1/scenarios/{SCENARIO}")).await?;
    ensure!(
        r.status == StatusCode::OK,
        "scenario: {} {}",
        r.status,
        r.json
    );
    let scenario: Scenario = serde_json::from_value(r.json)?;
    let session = api
        .create_session(&serde_json::to_value(CreateSession {
            scenario: Some(SCENARIO.into()),
            clock: Some(ClockKind::Manual),
            mode: Some(protocol::Mode::Free),
            ..CreateSession::default()
        })?)
        .await?;
    let result = program(api, &session, &scenario, mode, cfg).await;
    let _ = api.delete(&session.path(""), Some(&session.token)).await;
    result
}

pub(super) async fn program(
    api: &Api,
    session: &SessionHandle,
    scenario: &Scenario,
    mode: Mode,
    cfg: &TraineeConfig,
) -> Result<Outcome> {
    let mut tr = Trainee {
        cfg,
        person: Person::new(cfg.seed, cfg.imperfections),
        reference: Reference::new(&scenario.reference)?,
        pace: Rng::stream(cfg.seed, STREAM_PACE),
    };
    let mut hands = Hands::new(session, cfg).await?;
    let name = format!("contour {} seed {}", mode.as_str(), cfg.seed);
    let mut phases = Vec::new();
    let (last, total_s, window) = match mode {
        Mode::OneShot => {
            let (v, _) = tr
                .demonstrate(&mut hands, 1.0, Orient::Rule(1.0), cfg.align_both_s, &name)
                .await?;
            phases.push(phase(api, "one shot", &v).await?);
            let t = v.programming_time_s.context("no programming time")?;
            (v, t, None)
        }
        Mode::Iterative => {
            let start_q = hands.hand.1.context("start orientation")?;
            let (v1, t0) = tr
                .demonstrate(
                    &mut hands,
                    cfg.focused_scale,
                    Orient::Hold(start_q),
                    cfg.align_position_s,
                    &name,
                )
                .await?;
            phases.push(phase(api, "phase 1", &v1).await?);
            // Look at the guide, switch to phase 2.
            let pause = tr.pace.range(cfg.phase_change_s);
            let hold = hands.hand;
            hands.drive(pause, |_, _| hold).await?;
            let v2 = tr.teach_orientations(&mut hands, &v1).await?;
            phases.push(phase(api, "phase 2", &v2).await?);
            // Look at the guide, find its worst portion, refine it.
            let window = tr.worst_window(api, &v2).await?;
            let pause = tr.pace.range(cfg.phase_change_s);
            let hold = hands.hand;
            hands.drive(pause, |_, _| hold).await?;
            let (v3, t3) = tr.refine(&mut hands, window).await?;
            phases.push(phase(api, "refinement", &v3).await?);
            let end = t3 + v3.programming_time_s.context("no programming time")?;
            (v3, end - t0, Some(window))
        }
    };
    let m = metrics(api, last.id, last.version).await?;
    Ok(Outcome {
        mode,
        seed: cfg.seed,
        guide_id: last.id,
        version: last.version,
        metrics: Metrics::from_server(&m, total_s),
        phases,
        refined_window_m: window,
    })
}
