//! [`AppState`] with a recording REST transport and a scripted data source.

use super::AppState;
use crate::action::Action;
use crate::api::recorder::Recorder;
use crate::api::{ApiClient, Call, Reply};
use crate::history::EditOrigin;
use crate::model::{AlertLevel, Model, fixtures};
use crate::source::SourceEvent;
use crate::source::scripted::Scripted;
use crate::timing::FrameTiming;
use vguide_shared::protocol::{Change, ClientMessage, GuideVersion, ServerMessage};

fn app(model: Model) -> (AppState, Recorder, Scripted) {
    let rec = Recorder::default();
    let api = ApiClient::new(Box::new(rec.clone()), Some("tok".into()));
    let mut state = AppState::new(model, api);
    let src = Scripted::default();
    state.set_source(Box::new(src.clone()));
    rec.take();
    (state, rec, src)
}

fn reply(call: Call, status: u16, body: &str) -> Reply {
    Reply {
        call,
        status,
        body: Ok(body.as_bytes().to_vec()),
    }
}

/// Version `version` of guide 1 made by `change`.
fn version(version: u32, change: Change) -> GuideVersion {
    GuideVersion {
        change,
        ..fixtures::version(version, 0.001 * version as f64)
    }
}

fn edit_reply(from: u32, origin: EditOrigin, v: GuideVersion) -> Reply {
    Reply {
        call: Call::GuideEdit { from, origin },
        status: 201,
        body: Ok(serde_json::to_vec(&v).unwrap()),
    }
}

const STALE: &str =
    r#"{"error":{"code":"stale_version","message":"base_version is not the latest"}}"#;

#[test]
fn without_a_session_the_sessions_are_listed_and_a_source_is_wanted_once_one_is_picked() {
    let rec = Recorder::default();
    let mut state = AppState::new(
        Model::default(),
        ApiClient::new(Box::new(rec.clone()), None),
    );
    assert_eq!(rec.take(), ["Get /api/v1/sessions"]);
    assert!(state.wants_source().is_none());
    state.apply(Action::WatchSession("ab".into()));
    assert_eq!(state.wants_source(), Some(("ab", None)));
    state.apply(Action::CreateSession {
        guide_id: None,
        scenario: None,
    });
    assert_eq!(
        rec.take(),
        [
            r#"Post /api/v1/sessions {"guide_id":null,"version":null,"clock":"realtime","gains":null,"mode":null,"scenario":null,"robot":null}"#
        ]
    );
}

#[test]
fn source_events_count_connections_and_a_hello_fetches_versions_and_the_scenario() {
    let (mut state, rec, src) = app(Model::default());
    let hello: ServerMessage = serde_json::from_value(serde_json::json!({
        "type": "hello", "protocol_version": 1, "session": "s1", "can_control": true,
        "rate_hz": 60.0, "robot": {"name": "r", "joint_names": [], "shapes": [],
            "tcp_in_last_link": {"position": [0, 0, 0], "orientation": [1, 0, 0, 0]}},
        "guide": fixtures::version(1, 0.0), "scenario": "contour"
    }))
    .unwrap();
    src.events.borrow_mut().extend([
        SourceEvent::Opened,
        SourceEvent::Message(hello),
        SourceEvent::Closed("gone".into()),
    ]);
    state.update(0.0, 1000.0);
    assert_eq!(state.connections_opened, 1);
    assert!(!state.model.connected && state.model.can_control);
    assert_eq!(state.model.guide_version(), Some(1));
    assert_eq!(state.guide_changed_unix_ms, 1000.0);
    // Disconnected: the session is looked up at once.
    assert_eq!(
        rec.take(),
        [
            "Get /api/v1/guides/1/versions",
            "Get /api/v1/scenarios/contour",
            "Get /api/v1/sessions/s1"
        ]
    );
    let msgs: Vec<_> = state.model.messages.iter().cloned().collect();
    assert_eq!(msgs, ["connected", "connection lost (gone); reconnecting"]);
    let st = state.status(&FrameTiming::default(), 5.0);
    assert_eq!((st.connections_opened, st.guide_version), (1, Some(1)));
    assert_eq!((st.drag, st.frame_cost_ms, st.edits_sent), ("none", 5.0, 0));
}

#[test]
fn edits_undo_and_redo_revert_and_a_refused_edit_drops_the_preview() {
    let (mut state, rec, src) = app(fixtures::operator());
    let mut kp = fixtures::version(1, 0.0).key_points[2];
    kp.position[2] += 0.01;
    state.apply(Action::PreviewKeyPoint {
        index: 2,
        key_point: kp,
    });
    assert!(state.model.preview.is_some());
    state.apply(Action::MoveKeyPoint {
        index: 2,
        key_point: kp,
    });
    assert!(rec.take()[0].starts_with("Put /api/v1/guides/1/key_points/2?base_version=1 "));
    let moved = version(2, Change::KeyPointMoved { index: 2 });
    rec.replies
        .borrow_mut()
        .push(edit_reply(1, EditOrigin::User, moved));
    state.update(1.0, 0.0);
    assert_eq!(state.model.guide_version(), Some(2));
    assert!(state.model.preview.is_none());
    assert_eq!(rec.take(), ["Get /api/v1/guides/1/versions"]);

    state.apply(Action::Undo);
    assert_eq!(
        rec.take(),
        [r#"Post /api/v1/guides/1/revert?base_version=2 {"version":1}"#]
    );
    // The WebSocket's event for the undo arrives before the REST answer.
    let undone = version(3, Change::Reverted { to_version: 1 });
    src.events
        .borrow_mut()
        .push(SourceEvent::Message(ServerMessage::GuideChanged {
            guide: Some(undone.clone()),
        }));
    rec.replies
        .borrow_mut()
        .push(edit_reply(2, EditOrigin::Undo, undone));
    state.update(2.0, 0.0);
    rec.take();
    assert_eq!(state.model.history.redo_target(), Some(2));
    assert_eq!(state.model.history.undo_target(), None);
    state.apply(Action::Redo);
    assert_eq!(
        rec.take()[0],
        r#"Post /api/v1/guides/1/revert?base_version=3 {"version":2}"#
    );
    assert_eq!(state.edits_sent, 3);

    state.apply(Action::PreviewKeyPoint {
        index: 1,
        key_point: kp,
    });
    rec.replies.borrow_mut().push(reply(
        Call::GuideEdit {
            from: 3,
            origin: EditOrigin::User,
        },
        422,
        r#"{"error":{"code":"invalid_field","message":"too close"}}"#,
    ));
    state.update(3.0, 0.0);
    assert!(state.model.preview.is_none());
    assert_eq!(
        state.model.alert.as_ref().unwrap().text,
        "edit refused (422): too close"
    );

    state.apply(Action::Send(ClientMessage::Release));
    state.apply(Action::DeleteKeyPoint { index: 0 });
    assert_eq!(*src.sent.borrow(), [ClientMessage::Release]);
    assert_eq!(state.model.selected, None);
    assert_eq!(
        rec.take()[0],
        "Delete /api/v1/guides/1/key_points/0?base_version=3"
    );
}

/// The new user: "v18 reverted to v15" after v16 = revert to v2 and v17 = a refinement; and
/// an undo refused by the server lost its version.
#[test]
fn undo_goes_back_over_teaching_finishes_and_a_refused_undo_keeps_its_target() {
    let (mut state, rec, src) = app(fixtures::operator());
    state.apply(Action::RevertTo { version: 1 });
    rec.take();
    rec.replies.borrow_mut().push(edit_reply(
        1,
        EditOrigin::User,
        version(2, Change::Reverted { to_version: 1 }),
    ));
    state.update(1.0, 0.0);
    // A refinement finished in this session arrives over the WebSocket.
    let refined = version(
        3,
        Change::Refined {
            first_replaced: 1,
            last_replaced: 2,
            portion_points: 20,
            alpha_1: 3.0,
            alpha_2: 3.0,
        },
    );
    src.events
        .borrow_mut()
        .push(SourceEvent::Message(ServerMessage::GuideChanged {
            guide: Some(refined),
        }));
    state.update(2.0, 0.0);
    rec.take();
    state.apply(Action::Undo);
    assert_eq!(
        rec.take(),
        [r#"Post /api/v1/guides/1/revert?base_version=3 {"version":2}"#]
    );
    // Refused (say, someone edited meanwhile): the target stays, and it is said.
    rec.replies.borrow_mut().push(reply(
        Call::GuideEdit {
            from: 3,
            origin: EditOrigin::Undo,
        },
        409,
        STALE,
    ));
    state.update(3.0, 0.0);
    assert_eq!(state.model.history.undo_target(), Some(2));
    assert!(!state.model.history.busy());
    assert!(
        state
            .model
            .alert
            .as_ref()
            .unwrap()
            .text
            .starts_with("undo refused (409)")
    );
    state.apply(Action::Undo);
    assert_eq!(
        rec.take(),
        [r#"Post /api/v1/guides/1/revert?base_version=3 {"version":2}"#]
    );
}

/// A 409 on a table edit: the latest version is fetched; the edit is re-applied on it when
/// the other edit changed another key point, and not applied (the user is told) when it
/// changed the same one.
#[test]
fn a_stale_edit_is_reapplied_on_the_latest_version_or_the_conflict_is_explained() {
    let (mut state, rec, _src) = app(fixtures::operator());
    let mut kp = fixtures::version(1, 0.0).key_points[2];
    kp.position[2] = 0.12;
    state.apply(Action::MoveKeyPoint {
        index: 2,
        key_point: kp,
    });
    rec.take();
    let conflict = |from| {
        reply(
            Call::GuideEdit {
                from,
                origin: EditOrigin::User,
            },
            409,
            STALE,
        )
    };
    rec.replies.borrow_mut().push(conflict(1));
    state.update(1.0, 0.0);
    assert_eq!(rec.take(), ["Get /api/v1/guides/1"]);
    // Someone else moved key point 0 (v2): ours is re-applied on v2.
    let mut other = version(2, Change::KeyPointMoved { index: 0 });
    other.key_points = fixtures::version(1, 0.0).key_points;
    other.key_points[0].position[1] = 0.05;
    rec.replies.borrow_mut().push(reply(
        Call::LatestGuide,
        200,
        &serde_json::to_string(&other).unwrap(),
    ));
    state.update(2.0, 0.0);
    let sent = rec.take();
    assert!(
        sent[0].starts_with("Put /api/v1/guides/1/key_points/2?base_version=2 "),
        "{sent:?}"
    );
    let alert = state.model.alert.clone().unwrap();
    assert_eq!(alert.level, AlertLevel::Info);
    assert!(
        alert
            .text
            .starts_with("v1 had been replaced by v2 (moved kp 0)"),
        "{}",
        alert.text
    );
    // Stale again, and this time key point 2 itself was moved (v3).
    rec.replies.borrow_mut().push(conflict(2));
    state.update(3.0, 0.0);
    rec.take();
    let mut same = version(3, Change::KeyPointMoved { index: 2 });
    same.key_points = other.key_points.clone();
    same.key_points[2].position[2] = 0.2;
    rec.replies.borrow_mut().push(reply(
        Call::LatestGuide,
        200,
        &serde_json::to_string(&same).unwrap(),
    ));
    state.update(4.0, 0.0);
    assert_eq!(rec.take(), ["Get /api/v1/guides/1/versions"]);
    let alert = state.model.alert.clone().unwrap();
    assert_eq!(alert.level, AlertLevel::Error);
    assert!(alert.text.contains("changed key point 2"), "{}", alert.text);
    assert_eq!(state.model.guide_version(), Some(3));
}

/// The new user restarted the server: REST said 404 for the session, the page said
/// "reconnecting…" forever with every button enabled.
#[test]
fn a_gone_session_stops_reconnecting_and_a_new_one_on_its_guide_goes_in_the_url() {
    let mut m = fixtures::operator();
    m.scenario_name = Some("contour".into());
    let (mut state, rec, src) = app(m);
    src.events
        .borrow_mut()
        .push(SourceEvent::Closed("closed".into()));
    state.update(10.0, 0.0);
    assert!(!state.model.controls_enabled());
    assert_eq!(rec.take(), ["Get /api/v1/sessions/s"]);
    // The server is down: it is asked again later.
    rec.replies.borrow_mut().push(Reply {
        call: Call::SessionCheck,
        status: 0,
        body: Err("connection refused".into()),
    });
    state.update(11.0, 0.0);
    assert!(state.model.server_unreachable && !state.model.session_gone);
    assert!(rec.take().is_empty());
    state.update(12.1, 0.0);
    assert_eq!(rec.take(), ["Get /api/v1/sessions/s"]);
    rec.replies.borrow_mut().push(reply(
        Call::SessionCheck,
        404,
        r#"{"error":{"code":"not_found","message":"no session s"}}"#,
    ));
    state.update(12.5, 0.0);
    assert!(state.model.session_gone);
    assert!(
        state.wants_source().is_none(),
        "no reconnecting to a gone session"
    );
    let st = state.status(&FrameTiming::default(), 0.0);
    assert!(st.session_gone && !st.controls_enabled);
    state.update(20.0, 0.0);
    assert!(rec.take().is_empty());
    // A new session on the same guide: its id and token go in the URL.
    state.apply(Action::CreateSession {
        guide_id: Some(1),
        scenario: Some("contour".into()),
    });
    assert_eq!(
        rec.take(),
        [
            r#"Post /api/v1/sessions {"guide_id":1,"version":null,"clock":"realtime","gains":null,"mode":null,"scenario":"contour","robot":null}"#
        ]
    );
    let created = serde_json::json!({
        "id": "new1", "operator_token": "tok2",
        "state": serde_json::to_value(fixtures::state([0.5, 0.1, 0.2])).unwrap()
    });
    rec.replies
        .borrow_mut()
        .push(reply(Call::CreateSession, 201, &created.to_string()));
    state.update(21.0, 0.0);
    assert_eq!(state.url_query.as_deref(), Some("?session=new1&token=tok2"));
    assert!(!state.model.session_gone);
    assert_eq!(state.wants_source(), Some(("new1", Some("tok2"))));
}

#[test]
fn space_records_only_when_recording_is_possible() {
    let (mut state, _rec, src) = app(fixtures::operator());
    state.record_key();
    assert_eq!(
        *src.sent.borrow(),
        [ClientMessage::Record { request: None }]
    );
    state.model.state.as_mut().unwrap().mode = vguide_shared::protocol::Mode::Guided;
    state.record_key();
    state.model.state.as_mut().unwrap().mode = vguide_shared::protocol::Mode::Free;
    state.model.connected = false;
    state.record_key();
    assert_eq!(src.sent.borrow().len(), 1);
}

/// A hello of session `session` on a robot whose meshes are at `meshes_url`.
fn hello_with_meshes(session: &str, meshes_url: Option<&str>) -> SourceEvent {
    SourceEvent::Message(
        serde_json::from_value(serde_json::json!({
            "type": "hello", "protocol_version": 1, "session": session, "can_control": false,
            "rate_hz": 60.0, "robot": {"name": "panda", "dof": 7, "joint_names": [],
                "shapes": [], "meshes_url": meshes_url,
                "tcp_in_last_link": {"position": [0, 0, 0], "orientation": [1, 0, 0, 0]}},
            "guide": null, "scenario": null
        }))
        .unwrap(),
    )
}

fn meshes_reply(fetch: u32, triangles: usize) -> Reply {
    use vguide_shared::robot_mesh::{MeshPart, RobotMeshes};
    let part = MeshPart {
        link: 1,
        rgba: [0.9, 0.9, 0.9, 1.0],
        positions: vec![[0.0; 3], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]],
        triangles: vec![[0, 1, 2]; triangles],
    };
    Reply {
        call: Call::RobotMeshes { fetch },
        status: 200,
        body: Ok(RobotMeshes { parts: vec![part] }.encode()),
    }
}

#[test]
fn the_robots_meshes_are_fetched_once_per_session_and_url_and_decoded_into_the_model() {
    let url = "/api/v1/robots/panda/meshes";
    let (mut state, rec, src) = app(Model::default());
    // No meshes_url: nothing asked.
    src.events
        .borrow_mut()
        .extend([SourceEvent::Opened, hello_with_meshes("s1", None)]);
    state.update(0.0, 0.0);
    assert!(rec.take().is_empty());
    src.events
        .borrow_mut()
        .push(hello_with_meshes("s1", Some(url)));
    state.update(0.1, 0.0);
    assert_eq!(rec.take(), [format!("Get {url}")]);
    // A reconnect's hello while the answer is on its way asks nothing more.
    src.events
        .borrow_mut()
        .push(hello_with_meshes("s1", Some(url)));
    state.update(0.2, 0.0);
    assert!(rec.take().is_empty());
    rec.replies.borrow_mut().push(meshes_reply(1, 2));
    state.update(0.3, 0.0);
    let loaded = state.model.robot_meshes.clone().expect("meshes loaded");
    assert_eq!((loaded.url.as_str(), loaded.triangles()), (url, 2));
    let st = state.status(&FrameTiming::default(), 0.0);
    assert_eq!(st.robot_mesh_triangles, Some(2));
    // Reconnected to the same session: kept, not fetched again.
    src.events
        .borrow_mut()
        .push(hello_with_meshes("s1", Some(url)));
    state.update(0.4, 0.0);
    assert!(rec.take().is_empty());
    assert_eq!(
        state.model.robot_meshes.as_ref().map(|m| m.generation),
        Some(loaded.generation)
    );
    // Another session: cleared and fetched again (request 2); the late answer to an older
    // request is dropped.
    src.events
        .borrow_mut()
        .push(hello_with_meshes("s2", Some(url)));
    state.update(0.5, 0.0);
    assert!(state.model.robot_meshes.is_none());
    assert_eq!(rec.take(), [format!("Get {url}")]);
    rec.replies.borrow_mut().push(meshes_reply(1, 5));
    state.update(0.6, 0.0);
    assert!(state.model.robot_meshes.is_none());
    rec.replies.borrow_mut().push(meshes_reply(2, 3));
    state.update(0.7, 0.0);
    let again = state.model.robot_meshes.clone().unwrap();
    assert_eq!(again.triangles(), 3);
    assert_ne!(again.generation, loaded.generation);
    // The same session on a robot without meshes: cleared.
    src.events.borrow_mut().push(hello_with_meshes("s2", None));
    state.update(0.8, 0.0);
    assert!(state.model.robot_meshes.is_none());
    assert!(
        state
            .status(&FrameTiming::default(), 0.0)
            .robot_mesh_triangles
            .is_none()
    );
}

#[test]
fn a_mesh_set_that_fails_to_load_or_decode_is_an_alert_and_is_not_asked_again() {
    let url = "/api/v1/robots/panda/meshes";
    let (mut state, rec, src) = app(Model::default());
    src.events
        .borrow_mut()
        .extend([SourceEvent::Opened, hello_with_meshes("s1", Some(url))]);
    state.update(0.0, 0.0);
    assert_eq!(rec.take().len(), 1);
    rec.replies
        .borrow_mut()
        .push(reply(Call::RobotMeshes { fetch: 1 }, 200, "not a mesh"));
    state.update(0.1, 0.0);
    assert!(state.model.robot_meshes.is_none());
    let alert = state.model.alert.clone().unwrap();
    assert_eq!(alert.level, AlertLevel::Error);
    assert_eq!(
        alert.text,
        "the robot's meshes did not load (200: unreadable meshes (not a vguide mesh set (magic bytes))); it is drawn as its skeleton"
    );
    src.events
        .borrow_mut()
        .push(hello_with_meshes("s1", Some(url)));
    state.update(0.2, 0.0);
    assert!(rec.take().is_empty());
    // A new session asks again; a server error is said the same way.
    src.events
        .borrow_mut()
        .push(hello_with_meshes("s2", Some(url)));
    state.update(0.3, 0.0);
    assert_eq!(rec.take().len(), 1);
    state.model.alert = None;
    rec.replies.borrow_mut().push(reply(
        Call::RobotMeshes { fetch: 2 },
        500,
        r#"{"error":{"code":"internal","message":"meshes unavailable"}}"#,
    ));
    state.update(0.4, 0.0);
    assert!(
        state
            .model
            .alert
            .unwrap()
            .text
            .contains("(500: meshes unavailable)")
    );
}
