//! The viewer's state, independent of egui: what the server said, the guide evaluated locally
//! with `vguide-shared` (the same math as the server), edit previews, the fading ghost of the
//! previous version, plots, undo/redo. The app feeds it (`app::AppState`); the panels and the
//! 3D view draw it and return actions.

mod guide_set;
mod guide_view;
mod plots;
pub mod readout;
mod robot_meshes;

pub use guide_set::{GuideSetView, MEMBER_COLORS, SetMember, position_at};
pub use guide_view::GuideView;
pub use plots::{PLOT_WINDOW_S, Plots};
pub use readout::ReferenceReadout;
pub use robot_meshes::RobotMeshSet;

use crate::history::History;
use crate::source::replay::Timeline;
use std::collections::VecDeque;
use std::sync::Arc;
use vguide_shared::protocol::{
    GuideVersion, RecordingState, RobotDescription, Scenario, ServerMessage, SessionInfo,
    SessionState, VersionSummary,
};
use vguide_shared::{GuideSpec, KeyPoint};

/// How long the previous version stays as a fading ghost, s.
pub const GHOST_FADE_S: f64 = 4.0;
/// Status messages kept for the footer.
const MESSAGES_KEPT: usize = 8;
/// How long an alert stays up, s (viewer clock); it can be dismissed earlier.
pub const ALERT_S: f64 = 12.0;

/// How serious an alert is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlertLevel {
    /// Something happened that the user should know (an edit re-applied on a newer version).
    Info,
    /// Something the user asked for did not happen (a refused edit or record).
    Error,
}

/// A message shown where the user is looking (a banner over the 3D view), not only in the
/// footer's small print.
#[derive(Clone, Debug, PartialEq)]
pub struct Alert {
    pub level: AlertLevel,
    pub text: String,
    /// When it was raised, s (viewer clock).
    pub since_s: f64,
}

/// Everything the viewer knows.
#[derive(Debug, Default)]
pub struct Model {
    pub session_id: Option<String>,
    pub token: Option<String>,
    pub can_control: bool,
    pub connected: bool,
    pub frames: u64,
    pub state: Option<SessionState>,
    pub robot: Option<RobotDescription>,
    /// The robot's visual meshes (docs/robots.md "Meshes"), once fetched from
    /// `robot.meshes_url` and decoded; cleared when the session or that URL changes. While
    /// they are here, the robot's `fallback` shapes are not drawn.
    pub robot_meshes: Option<Arc<RobotMeshSet>>,
    pub guide: Option<GuideView>,
    /// The session's guide set, when it follows several guides (docs/blending.md); `guide`
    /// is then the member being edited.
    pub set: GuideSetView,
    /// Previous version and when it was replaced (s, viewer clock).
    pub ghost: Option<(GuideView, f64)>,
    /// Local preview during a gizmo drag.
    pub preview: Option<GuideView>,
    pub versions: Vec<VersionSummary>,
    pub scenario: Option<Scenario>,
    /// The session's scenario as announced by the server (fetched into `scenario`).
    pub scenario_name: Option<String>,
    /// The server's sessions (`GET /api/v1/sessions`), for the session picker.
    pub sessions: Vec<SessionInfo>,
    pub plots: Plots,
    pub selected: Option<usize>,
    pub messages: VecDeque<String>,
    /// Wall-clock latency of the last state frame (server serialization → here), ms.
    pub frame_latency_ms: f64,
    /// Undo / redo of the shown guide.
    pub history: History,
    /// The banner over the 3D view.
    pub alert: Option<Alert>,
    /// The server answered that the session does not exist (404): it was removed, or not
    /// restored after a restart. The viewer stops reconnecting and offers a new session.
    pub session_gone: bool,
    /// While disconnected, the server itself does not answer.
    pub server_unreachable: bool,
    /// Session time at which the continuous sampling in progress started, s.
    pub sampling_since_s: Option<f64>,
    /// The MCAP session recording that ended last (its id), for the download link.
    pub last_session_recording: Option<String>,
    /// Replaying a recording (`/?recording=ID`): its timeline. The session is read-only.
    pub replay: Option<Timeline>,
}

impl Model {
    pub fn note(&mut self, msg: impl Into<String>) {
        self.messages.push_back(msg.into());
        while self.messages.len() > MESSAGES_KEPT {
            self.messages.pop_front();
        }
    }

    /// Raises the banner (and notes it in the footer's log).
    pub fn alert(&mut self, level: AlertLevel, text: impl Into<String>, now_s: f64) {
        let text = text.into();
        self.note(text.clone());
        self.alert = Some(Alert {
            level,
            text,
            since_s: now_s,
        });
    }

    /// The alert to show at `now_s` (none once it has been up for [`ALERT_S`]).
    pub fn shown_alert(&self, now_s: f64) -> Option<&Alert> {
        self.alert.as_ref().filter(|a| now_s - a.since_s < ALERT_S)
    }

    /// Whether the controls that change the session work now: an operator, connected, on a
    /// session that exists. Everything that sends is disabled otherwise.
    pub fn controls_enabled(&self) -> bool {
        self.can_control && self.connected && !self.session_gone
    }

    /// The TCP against the scenario's reference, when there is both.
    pub fn readout(&self) -> Option<ReferenceReadout> {
        readout::reference_readout(self.scenario.as_ref()?, &self.state.as_ref()?.tool)
    }

    /// The guide version the viewer shows (the server's, not a preview).
    pub fn guide_version(&self) -> Option<u32> {
        self.guide.as_ref().map(|g| g.version.version)
    }

    /// The guide drawn with its key points: the preview while editing, else the server's.
    pub fn shown_guide(&self) -> Option<&GuideView> {
        self.preview.as_ref().or(self.guide.as_ref())
    }

    /// The selected key point of the server's guide, with its index.
    pub fn selected_key_point(&self) -> Option<(usize, KeyPoint)> {
        let i = self.selected?;
        let kp = *self.guide.as_ref()?.version.key_points.get(i)?;
        Some((i, kp))
    }

    pub fn recording(&self) -> Option<&RecordingState> {
        self.state.as_ref().and_then(|s| s.recording.as_ref())
    }

    /// Replaces the shown guide; the old one becomes a fading ghost if it was another version
    /// of the same guide. Returns true if something changed.
    pub fn set_guide(&mut self, v: Option<GuideVersion>, now_s: f64) -> bool {
        let same = match (&self.guide, &v) {
            (Some(a), Some(b)) => a.version.id == b.id && a.version.version == b.version,
            (None, None) => true,
            _ => false,
        };
        if same {
            return false;
        }
        let old = self.guide.take();
        if let (Some(o), Some(n)) = (&old, &v)
            && o.version.id == n.id
        {
            if n.version > o.version.version {
                self.history.observe(o.version.version, n);
            }
            self.ghost = Some((o.clone(), now_s));
        } else {
            self.ghost = None;
            self.history.clear();
        }
        self.preview = None;
        self.guide = v.map(GuideView::new);
        if let Some(sel) = self.selected
            && self
                .guide
                .as_ref()
                .is_none_or(|g| sel >= g.version.key_points.len())
        {
            self.selected = None;
        }
        true
    }

    /// Edits member `id` of the set (its key points become the shown ones); returns true
    /// when the version list should be re-fetched.
    pub fn edit_member(&mut self, id: i64) -> bool {
        let Some(i) = self.set.index_of(id) else {
            return false;
        };
        if self.guide.as_ref().is_some_and(|g| g.version.id == id) {
            return false;
        }
        let v = self.set.members[i].view.version.clone();
        self.selected = None;
        // Another guide: no ghost, so the time does not matter.
        self.set_guide(Some(v), 0.0)
    }

    /// The server answered an edit of ours with `version`: it is shown (unless the
    /// WebSocket's event showed it first); the history sees it in [`Self::set_guide`].
    pub fn apply_edit(&mut self, version: GuideVersion, now_s: f64) {
        self.set_guide(Some(version), now_s);
    }

    /// Ghost opacity in [0, 1] at `now_s` (0 once faded).
    pub fn ghost_alpha(&self, now_s: f64) -> f32 {
        self.ghost.as_ref().map_or(0.0, |(_, t0)| {
            (1.0 - (now_s - t0) / GHOST_FADE_S).clamp(0.0, 1.0) as f32
        })
    }

    /// Applies a server message; returns true when the guide's version list should be
    /// re-fetched.
    pub fn apply(&mut self, msg: ServerMessage, now_s: f64, now_unix_ms: f64) -> bool {
        match msg {
            ServerMessage::Hello {
                session,
                can_control,
                robot,
                guide,
                scenario,
                ..
            } => {
                if scenario.is_none() {
                    self.scenario = None;
                }
                self.scenario_name = scenario;
                let same_session = self.session_id.as_deref() == Some(session.as_str());
                let same_meshes = self
                    .robot_meshes
                    .as_ref()
                    .is_some_and(|m| robot.meshes_url.as_deref() == Some(m.url.as_str()));
                if !(same_session && same_meshes) {
                    self.robot_meshes = None;
                }
                self.session_id = Some(session);
                self.can_control = can_control;
                self.robot = Some(robot);
                // A set, if the session has one, follows in `guide_set_changed`.
                self.set.clear();
                self.set_guide(guide, now_s);
                true
            }
            ServerMessage::State {
                state,
                server_time_ms,
            } => {
                self.frames += 1;
                self.frame_latency_ms = (now_unix_ms - server_time_ms).max(0.0);
                self.plots.push(&state);
                self.set.observe(&state);
                let sampling = state.recording.as_ref().is_some_and(|r| r.sampling);
                self.sampling_since_s = match (sampling, self.sampling_since_s) {
                    (true, None) => Some(state.time_s),
                    (true, t) => t,
                    (false, _) => None,
                };
                // A session recording that was running and is not any more: offer its file.
                if let Some(prev) = self
                    .state
                    .as_ref()
                    .and_then(|s| s.session_recording.as_ref())
                    && state
                        .session_recording
                        .as_ref()
                        .is_none_or(|r| r.id != prev.id)
                {
                    self.last_session_recording = Some(prev.id.clone());
                }
                self.state = Some(state);
                false
            }
            ServerMessage::GuideChanged { guide } => {
                // The server sends it when a single guide replaces the set.
                self.set.clear();
                self.set_guide(guide, now_s)
            }
            ServerMessage::GuideSetChanged {
                guides,
                params,
                library,
            } => {
                // The member being edited stays edited (at its newest version).
                let edited = self.guide.as_ref().map(|g| g.version.id);
                let pick = guides
                    .iter()
                    .find(|v| Some(v.id) == edited)
                    .or(guides.first())
                    .cloned();
                self.set.replace(guides, params, library);
                self.set_guide(pick, now_s)
            }
            ServerMessage::Clustered { guide, cluster } => {
                self.note(format!(
                    "library {}: guide {} v{}: {}",
                    cluster.library, guide.id, guide.version, cluster.reason
                ));
                self.set.last_cluster = Some((guide, cluster));
                false
            }
            ServerMessage::RecordingChanged { recording } => {
                if let Some(st) = &mut self.state {
                    st.recording = recording;
                }
                false
            }
            ServerMessage::ModeChanged { mode } => {
                self.note(format!("mode: {}", mode.as_str()));
                false
            }
            ServerMessage::Fault { fault } => {
                self.note(format!("fault at tick {}: {:?}", fault.tick, fault.kind));
                false
            }
            ServerMessage::Error { code, message } => {
                // A refused record, finish or mode change: said where the user looks.
                self.alert(AlertLevel::Error, format!("{message} ({code})"), now_s);
                false
            }
        }
    }

    /// The spec with key point `i` replaced (for a preview).
    pub fn edited_spec(&self, i: usize, kp: KeyPoint) -> Option<GuideSpec> {
        let g = self.guide.as_ref()?;
        let mut spec = g.version.spec();
        *spec.key_points.get_mut(i)? = kp;
        Some(spec)
    }

    /// Shows the guide with key point `i` replaced by `kp` as the preview.
    pub fn preview_key_point(&mut self, i: usize, kp: KeyPoint) {
        if let (Some(spec), Some(g)) = (self.edited_spec(i, kp), &self.guide) {
            self.preview = Some(GuideView::preview(&g.version, &spec));
        }
    }

    /// Programming time shown while recording: session time since the first record, s.
    pub fn programming_time_s(&self) -> Option<f64> {
        let st = self.state.as_ref()?;
        let t0 = st.recording.as_ref()?.started_at_s?;
        Some(st.time_s - t0)
    }

    /// What the workflow is doing, for the teaching panel.
    pub fn phase(&self) -> &'static str {
        use vguide_shared::protocol::{Mode, RecordingKind};
        let Some(st) = &self.state else { return "—" };
        match (st.recording.as_ref().map(|r| r.kind), st.mode) {
            (Some(RecordingKind::KeyPoints), _) => "phase 1: recording key points",
            (Some(RecordingKind::Orientation), _) => "phase 2: teaching orientations",
            (Some(RecordingKind::Portion), _) => "refinement: recording a new portion",
            (None, Mode::Free) => "phase 1 / One Shot: move the tool, press record",
            (None, Mode::GuidedTranslation) => "phase 2: orient the tool, press record",
            (None, Mode::Soft) => "refinement: pull the tool where the guide is wrong",
            (None, Mode::Guided) => "guided: the guide holds the tool",
        }
    }

    /// The recording in progress in words: what was recorded, and the sampling state
    /// (`sampling: N samples, t s` while it runs).
    pub fn recording_line(&self) -> String {
        use vguide_shared::protocol::RecordingKind;
        let Some(r) = self.recording() else {
            return "nothing recorded yet".into();
        };
        let n = r.points.len();
        if r.sampling {
            let t = match (self.sampling_since_s, &self.state) {
                (Some(t0), Some(st)) => (st.time_s - t0).max(0.0),
                _ => 0.0,
            };
            return format!("sampling: {n} samples, {t:.1} s");
        }
        let plural = |one: &str, many: &str| if n == 1 { one } else { many }.to_string();
        match r.kind {
            RecordingKind::KeyPoints => {
                format!("{n} {} recorded", plural("key point", "key points"))
            }
            RecordingKind::Orientation => {
                format!("{n} {} taught", plural("orientation", "orientations"))
            }
            RecordingKind::Portion if r.sample_period_s.is_some() => format!(
                "{n} {} in the new portion (sampling stopped)",
                plural("sample", "samples")
            ),
            RecordingKind::Portion => {
                format!("{n} {} in the new portion", plural("pose", "poses"))
            }
        }
    }
}

/// Versions, states and models for the viewer's unit tests.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::Model;
    use vguide_shared::KeyPoint;
    use vguide_shared::protocol::{
        Change, ClockKind, GuideSource, GuideVersion, Mode, OperatorState, SessionState,
    };

    /// Version `v` of guide 1: four key points along x at height 0.3 m, offset `y`.
    pub fn version(v: u32, y: f64) -> GuideVersion {
        let kps = (0..4)
            .map(|i| KeyPoint {
                position: [0.4 + 0.05 * i as f64, y, 0.3],
                orientation: [0.0, 1.0, 0.0, 0.0],
            })
            .collect();
        GuideVersion {
            id: 1,
            name: "g".into(),
            version: v,
            key_points: kps,
            lever_arm_m: 0.1,
            parameterization: Default::default(),
            s_max: 0.15,
            created_at: String::new(),
            change: Change::Created {
                source: GuideSource::Api,
            },
            programming_time_s: None,
        }
    }

    /// A state frame with the tool at `tool_m` (world, m).
    pub fn state(tool_m: [f64; 3]) -> SessionState {
        let pose = KeyPoint {
            position: tool_m,
            orientation: [0.0, 1.0, 0.0, 0.0],
        };
        SessionState {
            id: "s".into(),
            mode: Mode::Free,
            clock: ClockKind::Realtime,
            guide: None,
            tick: 1,
            time_s: 0.001,
            robot: "ur5e".into(),
            q: vec![0.0; 6],
            dq: vec![0.0; 6],
            tool: pose,
            tool_twist: [0.0; 6],
            vm: None,
            force: [0.0; 6],
            beta: 0.0,
            approaching: false,
            operator: OperatorState {
                wrench: [0.0; 6],
                hand_pose: None,
            },
            stats: Default::default(),
            faults: Vec::new(),
            fault_count: 0,
            links: Vec::new(),
            recording: None,
            metrics: None,
            plant: Default::default(),
            bridge: None,
            session_recording: None,
            blend: None,
        }
    }

    /// A straight reference along x at z = 0.12 m (the rule pointing the tool straight
    /// down) over a 37 × 37 cm board whose top is at z = 0.10 m.
    pub fn scenario() -> vguide_shared::protocol::Scenario {
        use vguide_shared::protocol::{Board, ReferenceSample, Scenario};
        let reference = (0..=10)
            .map(|i| ReferenceSample {
                position: [0.4 + 0.01 * i as f64, 0.1, 0.12],
                tangent: [1.0, 0.0, 0.0],
                orientation: [0.0, 1.0, 0.0, 0.0],
            })
            .collect();
        Scenario {
            name: "line".into(),
            description: String::new(),
            reference,
            board: Board {
                center: [0.45, 0.1, 0.09],
                size_m: [0.37, 0.37, 0.02],
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
            start_q: vec![0.0; 6],
            robots: vec!["ur5e".into()],
        }
    }

    /// An operator's model: version 1 shown, the tool at (0.45, 0.1, 0.3) m.
    pub fn operator() -> Model {
        let mut m = Model {
            session_id: Some("s".into()),
            can_control: true,
            connected: true,
            ..Default::default()
        };
        m.set_guide(Some(version(1, 0.0)), 0.0);
        m.state = Some(state([0.45, 0.1, 0.3]));
        m
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::version;
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn a_new_version_leaves_a_fading_ghost() {
        let mut m = Model::default();
        assert!(m.set_guide(Some(version(1, 0.0)), 0.0));
        assert!(m.ghost.is_none());
        assert!(!m.set_guide(Some(version(1, 0.0)), 1.0));
        assert!(m.set_guide(Some(version(2, 0.01)), 2.0));
        assert_eq!(m.guide_version(), Some(2));
        assert_eq!(m.ghost.as_ref().unwrap().0.version.version, 1);
        assert!((m.ghost_alpha(2.0 + GHOST_FADE_S / 2.0) - 0.5).abs() < 1e-6);
        assert_eq!(m.ghost_alpha(2.0 + GHOST_FADE_S * 2.0), 0.0);
        let g = m.guide.as_ref().unwrap();
        assert!(g.samples.len() >= 64);
        assert!((g.samples[0].0 - Vector3::new(0.4, 0.01, 0.3)).norm() < 1e-12);
    }

    #[test]
    fn previews_are_evaluated_locally_and_report_invalid_edits() {
        let mut m = Model::default();
        m.set_guide(Some(version(1, 0.0)), 0.0);
        let mut kp = m.guide.as_ref().unwrap().version.key_points[1];
        kp.position[2] += 0.05;
        m.preview_key_point(1, kp);
        let p = m.preview.as_ref().unwrap();
        assert!(p.error.is_none());
        assert!(p.samples.iter().any(|(x, _)| x.z > 0.34));
        assert_eq!(m.shown_guide().unwrap().version.key_points[1], kp);
        // Dragging key point 1 onto key point 0 is invalid, and says so.
        let kp0 = m.guide.as_ref().unwrap().version.key_points[0];
        m.preview_key_point(1, kp0);
        assert!(m.preview.as_ref().unwrap().error.is_some());
    }

    #[test]
    fn an_edit_reply_keeps_the_history_and_another_guide_clears_it() {
        let mut m = Model::default();
        m.set_guide(Some(version(1, 0.0)), 0.0);
        m.selected = Some(3);
        m.apply_edit(version(2, 0.01), 1.0);
        assert_eq!(m.guide_version(), Some(2));
        assert_eq!(m.history.undo_target(), Some(1));
        assert_eq!(m.selected, Some(3));
        // The WebSocket's guide-changed event for the same version changes nothing.
        assert!(!m.apply(
            ServerMessage::GuideChanged {
                guide: Some(version(2, 0.01))
            },
            1.1,
            0.0
        ));
        assert_eq!(m.history.undo_target(), Some(1));
        let mut other = version(1, 0.0);
        other.id = 2;
        m.set_guide(Some(other), 2.0);
        assert_eq!(m.history, History::default());
        assert!(m.ghost.is_none());
    }
}
