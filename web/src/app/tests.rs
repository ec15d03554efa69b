//! [`AppState`] with a recording REST transport and a scripted data source.

use super::AppState;
use crate::action::Action;
use crate::api::recorder::Recorder;
use crate::api::{ApiClient, Call, Reply};
use crate::history::EditOrigin;
use crate::model::{Model, fixtures};
use crate::source::SourceEvent;
use crate::source::scripted::Scripted;
use crate::timing::FrameTiming;
use vguide_shared::protocol::{ClientMessage, ServerMessage};

fn app(model: Model) -> (AppState, Recorder, Scripted) {
    let rec = Recorder::default();
    let api = ApiClient::new(Box::new(rec.clone()), Some("tok".into()));
    let mut state = AppState::new(model, api);
    let src = Scripted::default();
    state.set_source(Box::new(src.clone()));
    rec.take();
    (state, rec, src)
}

fn edit_reply(from: u32, origin: EditOrigin, version: u32) -> Reply {
    Reply {
        call: Call::GuideEdit { from, origin },
        status: 201,
        body: Ok(serde_json::to_vec(&fixtures::version(version, 0.001 * version as f64)).unwrap()),
    }
}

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
    state.apply(Action::CreateSession);
    assert_eq!(
        rec.take(),
        [
            r#"Post /api/v1/sessions {"guide_id":null,"version":null,"clock":"realtime","gains":null,"mode":null,"scenario":null}"#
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
    assert_eq!(
        rec.take(),
        [
            "Get /api/v1/guides/1/versions",
            "Get /api/v1/scenarios/contour"
        ]
    );
    let msgs: Vec<_> = state.model.messages.iter().cloned().collect();
    assert_eq!(msgs, ["connected", "connection lost (gone); reconnecting"]);
    let st = state.status(&FrameTiming::default(), 5.0);
    assert_eq!((st.connections_opened, st.guide_version), (1, Some(1)));
    assert_eq!((st.drag, st.frame_cost_ms, st.edits_sent), ("none", 5.0, 0));
}

#[test]
fn edits_undo_and_redo_revert_with_their_origin_and_a_refused_edit_drops_the_preview() {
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
    rec.replies
        .borrow_mut()
        .push(edit_reply(1, EditOrigin::User, 2));
    state.update(1.0, 0.0);
    assert_eq!(state.model.guide_version(), Some(2));
    assert!(state.model.preview.is_none());
    assert_eq!(rec.take(), ["Get /api/v1/guides/1/versions"]);

    state.apply(Action::Undo);
    assert_eq!(
        rec.take(),
        [r#"Post /api/v1/guides/1/revert?base_version=2 {"version":1}"#]
    );
    rec.replies
        .borrow_mut()
        .push(edit_reply(2, EditOrigin::Undo, 3));
    state.update(2.0, 0.0);
    rec.take();
    assert_eq!(state.model.history.redo_target(), Some(2));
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
    rec.replies.borrow_mut().push(Reply {
        call: Call::GuideEdit {
            from: 3,
            origin: EditOrigin::User,
        },
        status: 409,
        body: Ok(br#"{"error":{"code":"stale_version","message":"stale"}}"#.to_vec()),
    });
    state.update(3.0, 0.0);
    assert!(state.model.preview.is_none());
    assert_eq!(state.model.messages.back().unwrap(), "edit (409): stale");

    state.apply(Action::Send(ClientMessage::Release));
    state.apply(Action::DeleteKeyPoint { index: 0 });
    assert_eq!(*src.sent.borrow(), [ClientMessage::Release]);
    assert_eq!(state.model.selected, None);
    assert_eq!(
        rec.take()[0],
        "Delete /api/v1/guides/1/key_points/0?base_version=3"
    );
}
