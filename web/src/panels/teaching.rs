//! The teaching panel: its buttons first, in fixed slots (record, the one start/stop control
//! of continuous sampling, finish, cancel, release), then the phase, the recording in
//! progress, the programming time and the scenario metrics on lines that are always there,
//! so nothing moves under the pointer when a recording starts or metrics arrive.

use super::controls::mark;
use crate::action::Action;
use crate::model::Model;
use vguide_shared::protocol::{
    ClientMessage, ClusterDecision, FinishRequest, GuideMetrics, Mode, RecordRequest,
};

/// Period of continuous sampling, s.
pub const SAMPLE_PERIOD_S: f64 = 0.02;
/// Width of the sampling control (its text changes while sampling), points.
const SAMPLE_BUTTON_W: f32 = 196.0;
const BUTTON_H: f32 = 20.0;

pub fn show(ui: &mut egui::Ui, model: &Model) -> Vec<Action> {
    let mut actions = Vec::new();
    let mut send = |m| actions.push(Action::Send(m));
    let enabled = model.controls_enabled();
    let recording = model.recording();
    let sampling = recording.is_some_and(|r| r.sampling);
    let mode = model.state.as_ref().map(|s| s.mode);
    let can_record = enabled && mode.is_some_and(|m| m != Mode::Guided);
    let can_sample = enabled && matches!(mode, Some(Mode::Free | Mode::Soft));
    ui.horizontal(|ui| {
        let record = egui::Button::new("● record");
        let r = ui.add_enabled(can_record && !sampling, record);
        if mark(
            ui,
            "record",
            r.on_hover_text("record the tool pose (key: space)"),
        )
        .clicked()
        {
            send(ClientMessage::Record { request: None });
        }
        let (text, hover) = if sampling {
            (
                format!("■ {}", model.recording_line()),
                "stop sampling (letting go of the tool stops it too)",
            )
        } else {
            (
                "● start sampling".to_string(),
                "record the tool pose every 20 ms while you move it; letting go stops",
            )
        };
        let b = egui::Button::new(text).truncate();
        let r = ui.add_enabled_ui(can_sample || sampling, |ui| {
            ui.add_sized([SAMPLE_BUTTON_W, BUTTON_H], b)
        });
        let r = mark(ui, "sample", r.inner.on_hover_text(hover));
        if r.clicked() {
            send(if sampling {
                ClientMessage::StopSampling
            } else {
                ClientMessage::Record {
                    request: Some(RecordRequest {
                        kind: None,
                        sample_period_s: Some(SAMPLE_PERIOD_S),
                    }),
                }
            });
        }
    });
    ui.horizontal(|ui| {
        let has = enabled && recording.is_some();
        let r = ui.add_enabled(has, egui::Button::new("✔ finish"));
        let r = match model.set.library {
            Some(id) => r.on_hover_text(format!(
                "cluster the demonstration into library {id}: it refines the nearest guide \
                 or becomes a new one"
            )),
            None => r,
        };
        if mark(ui, "finish", r).clicked() {
            // In a set attached from a library, the demonstration is clustered into it.
            let request = model.set.library.map(|id| FinishRequest {
                library: Some(id),
                ..FinishRequest::default()
            });
            send(ClientMessage::Finish { request });
        }
        let r = ui.add_enabled(has, egui::Button::new("✖ cancel"));
        if mark(ui, "cancel", r).clicked() {
            send(ClientMessage::Cancel);
        }
        let r = ui.add_enabled(enabled, egui::Button::new("release tool"));
        if mark(ui, "release", r).clicked() {
            send(ClientMessage::Release);
        }
    });
    line(ui, model.phase());
    line(ui, &model.recording_line());
    let time = match model.programming_time_s() {
        Some(t) => format!("programming time {t:.1} s"),
        None => "programming time —".into(),
    };
    line(ui, &time);
    let why = model
        .set
        .last_cluster
        .as_ref()
        .map(|(_, c)| c.reason.as_str());
    let r = ui.add(egui::Label::new(library_line(model)).truncate());
    if let Some(why) = why {
        r.on_hover_text(why);
    }
    let [a, b] = metrics_lines(model.state.as_ref().and_then(|s| s.metrics).as_ref());
    line(ui, &a);
    line(ui, &b);
    actions
}

/// One line that never wraps (the full text on hover).
fn line(ui: &mut egui::Ui, text: &str) {
    ui.add(egui::Label::new(text).truncate());
}

/// The library the set came from and how the last demonstration was clustered into it
/// (empty without a library).
pub fn library_line(model: &Model) -> String {
    let Some(id) = model.set.library else {
        return String::new();
    };
    match &model.set.last_cluster {
        Some((g, c)) => {
            let (what, cmp) = match c.decision {
                ClusterDecision::Merged => (format!("#{} refined → v{}", g.id, g.version), "≤"),
                ClusterDecision::NewGuide => (format!("new guide #{}", g.id), ">"),
            };
            let nearest = c.distances.first().map_or(String::new(), |d| {
                format!(
                    " · #{} at {:.1} {cmp} {:.1} mm",
                    d.id,
                    d.distance_m * 1e3,
                    c.merge_threshold_m * 1e3
                )
            });
            format!("library {id}: {what}{nearest}")
        }
        None => format!("library {id}: finish clusters the demonstration"),
    }
}

/// The scenario metrics on two lines (placeholders without them).
pub fn metrics_lines(m: Option<&GuideMetrics>) -> [String; 2] {
    match m {
        Some(m) => [
            format!(
                "contour: d_RMSE {:.2} mm · δ_RMSE {:.2}° · d_max {:.2} mm",
                m.d_rmse_m * 1e3,
                m.delta_rmse_rad.to_degrees(),
                m.d_max_m * 1e3
            ),
            format!(
                "{} key points · programmed in {}",
                m.key_points,
                m.programming_time_s
                    .map_or("—".into(), |t| format!("{t:.1} s"))
            ),
        ],
        None => [
            "metrics: — (no guide against a scenario yet)".into(),
            String::new(),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::controls;
    use crate::panels::testing::Harness;
    use vguide_shared::KeyPoint;
    use vguide_shared::protocol::{RecordingKind, RecordingState};

    fn recording(kind: RecordingKind, n: usize, sampling: bool) -> RecordingState {
        RecordingState {
            kind,
            points: vec![
                KeyPoint {
                    position: [0.5, 0.1, 0.12],
                    orientation: [0.0, 1.0, 0.0, 0.0],
                };
                n
            ],
            s: Vec::new(),
            started_at_s: Some(0.0),
            sample_period_s: sampling.then_some(SAMPLE_PERIOD_S),
            sampling,
        }
    }

    #[test]
    fn record_sends_a_record_and_finish_needs_a_recording() {
        let m = fixtures::operator();
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        assert_eq!(
            h.click("● record", |ui| show(ui, &m)),
            [Action::Send(ClientMessage::Record { request: None })]
        );
        assert!(h.click("✔ finish", |ui| show(ui, &m)).is_empty());
        let a = h.click("● start sampling", |ui| show(ui, &m));
        let [Action::Send(ClientMessage::Record { request: Some(r) })] = a.as_slice() else {
            panic!("{a:?}");
        };
        assert_eq!(r.sample_period_s, Some(SAMPLE_PERIOD_S));
    }

    /// In a set attached from a library, finish clusters into it; the answer shows.
    #[test]
    fn finish_in_a_library_set_clusters_into_the_library_and_says_how() {
        use vguide_shared::protocol::{ClusterOutcome, GuideDistance, GuideRef};
        let mut m = fixtures::operator();
        m.state.as_mut().unwrap().recording = Some(recording(RecordingKind::KeyPoints, 3, false));
        m.set.library = Some(7);
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        let a = h.click("✔ finish", |ui| show(ui, &m));
        let [Action::Send(ClientMessage::Finish { request: Some(r) })] = a.as_slice() else {
            panic!("{a:?}");
        };
        assert_eq!(r.library, Some(7));
        assert_eq!(
            library_line(&m),
            "library 7: finish clusters the demonstration"
        );
        m.set.last_cluster = Some((
            GuideRef { id: 3, version: 1 },
            ClusterOutcome {
                library: 7,
                decision: ClusterDecision::NewGuide,
                merge_threshold_m: 0.02,
                distances: vec![GuideDistance {
                    id: 2,
                    version: 1,
                    distance_m: 0.041,
                }],
                reason: "the nearest guide, 2, is 41.0 mm from the demonstration".into(),
            },
        ));
        h.run(|ui| show(ui, &m));
        let line = "library 7: new guide #3 · #2 at 41.0 > 20.0 mm";
        assert!(h.texts().iter().any(|t| t == line), "{:?}", h.texts());
        // Without a library, finish sends no request.
        m.set.library = None;
        let a = h.click("✔ finish", |ui| show(ui, &m));
        assert_eq!(a, [Action::Send(ClientMessage::Finish { request: None })]);
    }

    /// The new user: `continuous` + `record` took one sample, a separate `start sampling`
    /// had no state and no stop. Now one control starts, shows and stops sampling.
    #[test]
    fn one_control_starts_sampling_shows_its_progress_and_stops_it() {
        let mut m = fixtures::operator();
        m.state.as_mut().unwrap().mode = Mode::Soft;
        m.state.as_mut().unwrap().recording = Some(recording(RecordingKind::Portion, 57, true));
        m.state.as_mut().unwrap().time_s = 3.2;
        m.sampling_since_s = Some(0.0);
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        let label = "■ sampling: 57 samples, 3.2 s";
        assert!(h.texts().iter().any(|t| t == label), "{:?}", h.texts());
        assert_eq!(
            h.click(label, |ui| show(ui, &m)),
            [Action::Send(ClientMessage::StopSampling)]
        );
        // While sampling, record is off (the samples are the recording).
        assert!(h.click("● record", |ui| show(ui, &m)).is_empty());
        // Stopped: the samples stay, the control offers to start again.
        let mut stopped = recording(RecordingKind::Portion, 57, false);
        stopped.sample_period_s = Some(SAMPLE_PERIOD_S);
        m.state.as_mut().unwrap().recording = Some(stopped);
        h.run(|ui| show(ui, &m));
        let texts = h.texts();
        assert!(texts.iter().any(|t| t == "● start sampling"));
        assert!(
            texts
                .iter()
                .any(|t| t == "57 samples in the new portion (sampling stopped)"),
            "{texts:?}"
        );
    }

    /// The new user: the panel showed the enum name `KeyPoints:`.
    #[test]
    fn the_recording_is_described_in_words() {
        let mut m = fixtures::operator();
        m.state.as_mut().unwrap().recording = Some(recording(RecordingKind::KeyPoints, 1, false));
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        let texts = h.texts();
        assert!(
            texts.iter().any(|t| t == "1 key point recorded"),
            "{texts:?}"
        );
        assert!(texts.iter().all(|t| !t.contains("KeyPoints")));
        m.state.as_mut().unwrap().recording = Some(recording(RecordingKind::Orientation, 3, false));
        assert_eq!(m.recording_line(), "3 orientations taught");
    }

    /// The new user: after the first record the record button moved down 36 px.
    #[test]
    fn the_buttons_stay_where_they_are_when_a_recording_and_metrics_appear() {
        let mut m = fixtures::operator();
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        let before = controls::take(h.ctx());
        m.state.as_mut().unwrap().recording = Some(recording(RecordingKind::KeyPoints, 3, false));
        m.state.as_mut().unwrap().metrics = Some(GuideMetrics {
            d_rmse_m: 0.08665,
            delta_rmse_rad: 0.9,
            d_max_m: 0.13,
            programming_time_s: Some(113.1),
            key_points: 6,
        });
        controls::take(h.ctx());
        h.run(|ui| show(ui, &m));
        let after = controls::take(h.ctx());
        assert_eq!(before, after);
        assert!(before.0.contains_key("record") && before.0.contains_key("finish"));
    }

    #[test]
    fn observers_and_a_lost_connection_disable_the_buttons() {
        let mut m = fixtures::operator();
        m.connected = false;
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        assert!(h.click("● record", |ui| show(ui, &m)).is_empty());
        m.connected = true;
        m.can_control = false;
        assert!(h.click("● record", |ui| show(ui, &m)).is_empty());
    }
}
