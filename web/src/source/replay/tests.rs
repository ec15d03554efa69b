//! The replay against recordings written the way the server writes them (the `mcap`
//! crate's writer, zstd chunks from the C zstd): decoding, a cut-short file, and the player's
//! clock, seeks and steps.

use super::*;
use crate::model::fixtures;
use crate::source::{DataSource, SourceEvent};
use serde_json::json;
use std::collections::BTreeMap;
use std::io::Cursor;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{Mode, RobotDescription, ServerMessage};

const T0_NS: u64 = 1_700_000_000_000_000_000;
/// 100 Hz for 3 s; guide v2 at 1.5 s; guided mode at 2 s.
const FRAMES: u64 = 301;

fn hello() -> ServerMessage {
    ServerMessage::Hello {
        protocol_version: 1,
        session: "s1".into(),
        can_control: false,
        rate_hz: 100.0,
        robot: RobotDescription {
            name: "r".into(),
            dof: 6,
            joint_names: Vec::new(),
            shapes: Vec::new(),
            tcp_in_last_link: KeyPoint {
                position: [0.0; 3],
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
            meshes_url: None,
        },
        guide: Some(fixtures::version(1, 0.0)),
        scenario: None,
    }
}

/// A recording of [`FRAMES`] frames, chunked every 50 (as the server flushes every second).
fn recording() -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let mut ch = BTreeMap::new();
    for topic in ["/tf", "/state", "/events"] {
        let sid = w.add_schema(topic, "jsonschema", b"{}").unwrap();
        ch.insert(
            topic,
            w.add_channel(sid, topic, "json", &BTreeMap::new()).unwrap(),
        );
    }
    let mut seq = 0;
    let mut put = |w: &mut mcap::Writer<_>, topic: &str, ns: u64, v: serde_json::Value| {
        let header = mcap::records::MessageHeader {
            channel_id: ch[topic],
            sequence: seq,
            log_time: ns,
            publish_time: ns,
        };
        seq += 1;
        w.write_to_known_channel(&header, &serde_json::to_vec(&v).unwrap())
            .unwrap();
    };
    put(
        &mut w,
        "/events",
        T0_NS,
        json!({"type": "recording_started", "recording": "r1",
        "hello": hello(), "tick": 0, "time_s": 0.0}),
    );
    for i in 0..FRAMES {
        let ns = T0_NS + i * 10_000_000;
        if i == 150 {
            let g = ServerMessage::GuideChanged {
                guide: Some(fixtures::version(2, 0.05)),
            };
            put(&mut w, "/events", ns, serde_json::to_value(g).unwrap());
        }
        if i == 200 {
            let m = ServerMessage::ModeChanged { mode: Mode::Guided };
            put(&mut w, "/events", ns, serde_json::to_value(m).unwrap());
        }
        let mut st = fixtures::state([0.4 + 0.001 * i as f64, 0.1, 0.3]);
        st.tick = 1000 + 10 * i;
        st.time_s = i as f64 * 0.01;
        put(&mut w, "/tf", ns, json!({"transforms": []}));
        put(&mut w, "/state", ns, serde_json::to_value(&st).unwrap());
        if i % 50 == 49 {
            w.flush().unwrap();
        }
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

/// The time of frame `i`, s.
fn t(i: u64) -> f64 {
    i as f64 * 0.01
}

fn states(events: &[SourceEvent]) -> Vec<u64> {
    events
        .iter()
        .filter_map(|e| match e {
            SourceEvent::Message(ServerMessage::State { state, .. }) => Some(state.tick),
            _ => None,
        })
        .collect()
}

fn guides(events: &[SourceEvent]) -> Vec<Option<u32>> {
    events
        .iter()
        .filter_map(|e| match e {
            SourceEvent::Message(ServerMessage::GuideChanged { guide }) => {
                Some(guide.as_ref().map(|g| g.version))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn a_recording_decodes_to_its_frames_events_and_guide_versions() {
    let bytes = recording();
    let rec = decode(&bytes).unwrap();
    assert_eq!(rec.frames.len() as u64, FRAMES);
    assert!(!rec.truncated);
    assert_eq!(rec.hello, hello());
    assert!((rec.duration_s() - t(FRAMES - 1)).abs() < 1e-9);
    for (i, f) in rec.frames.iter().enumerate() {
        assert!((f.t_s - t(i as u64)).abs() < 1e-9);
        assert_eq!(f.state.tick, 1000 + 10 * i as u64);
        // serde_json parses floats to within an ulp (no `float_roundtrip`).
        assert!((f.state.tool.position[0] - (0.4 + 0.001 * i as f64)).abs() < 1e-12);
    }
    let kinds: Vec<&str> = rec.marks.iter().map(|m| m.kind.as_str()).collect();
    assert_eq!(
        kinds,
        ["recording_started", "guide_changed", "mode_changed"]
    );
    assert_eq!(rec.marks[1].label, "guide 1 v2");
    assert_eq!(rec.marks[2].label, "mode guided");
    // The event is logged at frame 150's time: it came after that frame.
    assert_eq!(rec.guide_at(t(150)).map(|g| g.version), Some(1));
    assert_eq!(rec.guide_at(t(151)).map(|g| g.version), Some(2));
    assert_eq!(rec.frame_at(t(123) + 0.004), 123);
}

#[test]
fn a_file_cut_short_replays_up_to_its_last_complete_chunk() {
    let bytes = recording();
    // Half the file: the chunks before the cut, no summary, no footer.
    let rec = decode(&bytes[..bytes.len() / 2]).unwrap();
    assert!(rec.truncated);
    let n = rec.frames.len() as u64;
    assert!(n > 0 && n < FRAMES && n.is_multiple_of(50), "{n} frames");
    assert!(
        rec.frames
            .iter()
            .enumerate()
            .all(|(i, f)| f.state.tick == 1000 + 10 * i as u64)
    );
    assert!(matches!(
        decode(b"not an mcap file"),
        Err(DecodeError::Mcap(_))
    ));
}

#[test]
fn the_player_opens_paused_at_the_start_then_plays_at_its_speed() {
    let mut p = Player::new(decode(&recording()).unwrap(), "r1", 0, 0.0);
    let first = p.poll(10.0);
    assert_eq!(first[0], SourceEvent::Opened);
    assert_eq!(first[1], SourceEvent::Message(hello()));
    assert_eq!(states(&first), [1000]);
    assert!(p.poll(11.0).is_empty(), "paused: nothing moves");
    p.control(ReplayControl::Speed(2.0));
    p.control(ReplayControl::Play);
    // The clock starts at the first poll after play (not at the last poll while paused).
    assert!(states(&p.poll(30.0)).is_empty());
    // 0.5 s of viewer time at 2× is 1 s of recording: frames 1..=100, in order, at most
    // 0.25 s of viewer time per poll.
    let mut ev = p.poll(30.25);
    ev.extend(p.poll(30.5));
    assert_eq!(
        states(&ev),
        (1..=100).map(|i| 1000 + 10 * i).collect::<Vec<_>>()
    );
    let tl = p.timeline().unwrap();
    assert!((tl.position_s - 1.0).abs() < 1e-9 && tl.frame == 100 && tl.playing);
    // Across the guide change (1.5 s) and the mode change (2 s): the events arrive between
    // the frames they happened between.
    let mut ev = p.poll(30.75);
    ev.extend(p.poll(31.0));
    assert_eq!(guides(&ev), [Some(2)]);
    let gi = ev
        .iter()
        .position(|e| matches!(e, SourceEvent::Message(ServerMessage::GuideChanged { .. })))
        .unwrap();
    let before: Vec<u64> = states(&ev[..gi]);
    assert_eq!(before.last(), Some(&(1000 + 10 * 150)));
    // To the end, where it stops.
    for k in 1..=20 {
        p.poll(31.0 + 0.25 * k as f64);
    }
    let tl = p.timeline().unwrap();
    assert!(!tl.playing && tl.frame as u64 == FRAMES - 1);
    // Speeds are clamped to 0.25 ‥ 4×.
    p.control(ReplayControl::Speed(100.0));
    assert_eq!(p.timeline().unwrap().speed, 4.0);
    p.control(ReplayControl::Speed(f64::NAN));
    assert_eq!(p.timeline().unwrap().speed, 1.0);
}

#[test]
fn seeking_shows_that_moment_with_its_guide_version_and_refilled_plots() {
    let mut p = Player::new(decode(&recording()).unwrap(), "r1", 0, 0.0);
    p.poll(0.0);
    p.control(ReplayControl::Seek(2.5));
    let ev = p.poll(0.0);
    assert_eq!(ev[0], SourceEvent::Rewound);
    assert_eq!(guides(&ev), [Some(2)]);
    let st = states(&ev);
    // The plots' window before 2.5 s (all of it: the recording is shorter), ending at 2.5 s.
    assert_eq!(st.first(), Some(&1000));
    assert_eq!(st.last(), Some(&(1000 + 10 * 250)));
    // Back before the guide change: version 1 again.
    p.control(ReplayControl::Seek(0.5));
    let ev = p.poll(0.0);
    assert_eq!(guides(&ev), [Some(1)]);
    assert_eq!(states(&ev).last(), Some(&(1000 + 10 * 50)));
    // Out of range and non-finite seeks.
    p.control(ReplayControl::Seek(99.0));
    assert_eq!(p.timeline().unwrap().frame as u64, FRAMES - 1);
    p.control(ReplayControl::Seek(f64::NAN));
    assert_eq!(p.timeline().unwrap().frame as u64, FRAMES - 1);
}

#[test]
fn steps_move_one_frame_and_pause() {
    let mut p = Player::new(decode(&recording()).unwrap(), "r1", 0, 0.0);
    p.poll(0.0);
    p.control(ReplayControl::Seek(1.0));
    p.control(ReplayControl::Play);
    p.control(ReplayControl::Step(1));
    let ev = p.poll(5.0);
    assert_eq!(states(&ev).last(), Some(&(1000 + 10 * 101)));
    let tl = p.timeline().unwrap();
    assert!(!tl.playing && tl.frame == 101);
    p.control(ReplayControl::Step(-1));
    p.control(ReplayControl::Step(-1));
    let ev = p.poll(6.0);
    assert_eq!(states(&ev).last(), Some(&(1000 + 10 * 99)));
    p.control(ReplayControl::Step(-1000));
    assert_eq!(p.timeline().unwrap().frame, 0);
}
