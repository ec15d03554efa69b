//! Replay of a session recording in the viewer (issue 17, items 4–7; docs/recordings.md
//! "Replay"), as a person uses it, with real input events in Chromium.
//!
//! A manual-clock session is led along its guide (which gets a new version halfway) while an
//! observer's live viewer watches it and the server records it at 100 Hz. Between steps the
//! session stands still, so the live viewer's picture of each of those moments is exact: the
//! tick, the tool pose, where the tool and the robot's links are drawn on screen. Then
//! `/?recording=ID` is opened on a new page (same size, camera untouched): the scrubber is
//! dragged near each moment and the frame buttons land on its tick, and the replay must draw
//! the tool where the live viewer drew it (≤ 1.5 px), the pose must be the REST state's, and
//! the guide version that of the moment. Play at 4× moves the clock at about 4× real time.
//! Printed: the first replayed frame's time (page load → drawn) and seek latencies (mouse
//! release → the sought frame drawn).

use serde_json::{Value, json};
use std::time::{Duration, Instant};
use vguide_tests::cdp::{Browser, Page};
use vguide_tests::{arr, save_screenshot, viewer_server};

const W: u32 = 1280;
const H: u32 = 800;

/// One still moment of the live session, as the REST state and the live viewer saw it.
struct Moment {
    tick: u64,
    tool_m: [f64; 3],
    guide_version: u32,
    tool_px: [f64; 2],
    robot_px: Vec<[f64; 2]>,
}

async fn status(page: &Page) -> anyhow::Result<Value> {
    page.eval("window.vguideStatus || null").await
}

fn points(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .map(|a| a.iter().map(arr::<2>).collect())
        .unwrap_or_default()
}

/// Waits until `page` has drawn two frames after showing `tick`; returns its status.
async fn drawn_at_tick(page: &Page, tick: u64) -> anyhow::Result<Value> {
    page.wait_for(
        &format!("window.vguideStatus && vguideStatus.tick === {tick}"),
        Duration::from_secs(20),
    )
    .await?;
    let rf = status(page).await?["render_frames"].as_f64().unwrap_or(0.0);
    page.wait_for(
        &format!(
            "vguideStatus.render_frames >= {} && vguideStatus.tick === {tick}",
            rf + 2.0
        ),
        Duration::from_secs(20),
    )
    .await?;
    status(page).await
}

/// The scrubber's rectangle, CSS px.
async fn scrubber(page: &Page) -> anyhow::Result<[f64; 4]> {
    page.control("replay:scrubber").await?;
    let v = page
        .eval("vguideStatus.controls['replay:scrubber']")
        .await?;
    Ok(arr::<4>(&v))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recording_replays_and_scrubs_in_the_viewer() -> anyhow::Result<()> {
    let (srv, _dir) = viewer_server().await?;
    let api = srv.api();
    let kps = json!([
        { "position": [0.35, -0.15, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0] },
        { "position": [0.40, 0.0, 0.40], "orientation": [0.0, 1.0, 0.0, 0.0] },
        { "position": [0.35, 0.15, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0] }
    ]);
    let guide = api.create_guide("line", &kps).await?;
    let gid = guide["id"].as_i64().unwrap();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    s.attach(gid, None).await?;
    let tool0: [f64; 3] = arr(&s.state().await?["tool"]["position"]);

    let browser = Browser::launch().await?;
    let live = browser
        .page(&format!("{}/?session={}&meshes=off", srv.base, s.id), W, H)
        .await?;
    live.wait_for(
        "window.vguideStatus && vguideStatus.connected && vguideStatus.frames > 2",
        Duration::from_secs(60),
    )
    .await?;
    let r = api
        .post(
            &s.path("/recordings"),
            Some(&s.token),
            &json!({ "rate_hz": 100 }),
        )
        .await?;
    assert_eq!(r.status, 201, "{}", r.json);
    let rec_id = r.json["id"].as_str().unwrap().to_string();

    // The script: in `guided`, the hand pulls along the guide; each step ends on a tick that
    // is a multiple of 10 (a recorded one) and is then looked at by the live viewer.
    s.mode("guided").await?;
    let mut moments = Vec::new();
    let mut version = 1;
    let live_view: [f64; 4] = arr(&status(&live).await?["view_rect"]);
    for k in 0..10 {
        let y = -0.1 + 0.2 * k as f64 / 9.0;
        s.hand([tool0[0], y, tool0[2]], None).await?;
        let tick = s.state().await?["tick"].as_u64().unwrap();
        let end = (tick + 200).div_ceil(10) * 10;
        let st = s.step(end - tick).await?;
        let tick = st["tick"].as_u64().unwrap();
        let seen = drawn_at_tick(&live, tick).await?;
        assert_eq!(seen["guide_version"], version);
        moments.push(Moment {
            tick,
            tool_m: arr(&st["tool"]["position"]),
            guide_version: version,
            tool_px: arr(&seen["tool_px"]),
            robot_px: points(&seen["robot_px"]),
        });
        if k == 4 {
            let r = api
                .put(
                    &format!("/api/v1/guides/{gid}/key_points/1"),
                    None,
                    &json!({ "position": [0.42, 0.0, 0.38], "orientation": [0.0, 1.0, 0.0, 0.0] }),
                )
                .await?;
            assert_eq!(r.status, 201, "{}", r.json);
            version = 2;
            live.wait_for("vguideStatus.guide_version === 2", Duration::from_secs(20))
                .await?;
        }
    }
    let r = api
        .post(&s.path("/recordings/stop"), Some(&s.token), &json!({}))
        .await?;
    assert_eq!(r.status, 200, "{}", r.json);
    let messages = r.json["messages"].as_u64().unwrap();
    live.close().await?;

    // The replay: no session needed (the session is left alone; nothing is sent to it).
    let t_open = Instant::now();
    let page = browser
        .page(
            &format!("{}/?recording={rec_id}&meshes=off", srv.base),
            W,
            H,
        )
        .await?;
    page.wait_for(
        "window.vguideStatus && vguideStatus.replay_loaded && vguideStatus.frames > 0 \
         && vguideStatus.render_frames > 1",
        Duration::from_secs(60),
    )
    .await?;
    let first_frame_ms = t_open.elapsed().as_secs_f64() * 1e3;
    let st = status(&page).await?;
    eprintln!(
        "replay: {messages} frames, {} marks; first frame drawn {first_frame_ms:.0} ms after \
         the page was opened (download + decode {:.0} ms)",
        st["replay_marks"], st["replay_load_ms"]
    );
    assert_eq!(st["replay_frames"].as_u64(), Some(messages), "{st}");
    assert_eq!(st["replay_playing"], false);
    assert_eq!(st["can_control"], false);
    assert_eq!(st["controls_enabled"], false);
    assert_eq!(
        st["guide_version"], 1,
        "the replay starts on the version of its start"
    );
    // recording_started, mode_changed, guide_changed, recording_stopped.
    assert!(st["replay_marks"].as_u64().unwrap() >= 4, "{st}");

    // The timeline takes height from the 3D view: the page grows by as much, so that the
    // replay's view is the live one's and the pictures compare pixel for pixel.
    scrubber(&page).await?;
    let view: [f64; 4] = arr(&status(&page).await?["view_rect"]);
    let grow = (live_view[3] - view[3]).round();
    eprintln!("live view {live_view:?}, replay view {view:?}: the page grows by {grow} px");
    page.call(
        "Emulation.setDeviceMetricsOverride",
        json!({ "width": W, "height": H as f64 + grow, "deviceScaleFactor": 1, "mobile": false }),
    )
    .await?;
    page.wait_for(
        &format!(
            "Math.abs(vguideStatus.view_rect[3] - {}) < 0.5 && Math.abs(vguideStatus.view_rect[1] - {}) < 0.5",
            live_view[3], live_view[1]
        ),
        Duration::from_secs(20),
    )
    .await?;

    // Each moment: drag the scrubber near it, then the frame buttons to its tick.
    let first_tick = st["tick"].as_u64().unwrap();
    let duration_s = st["replay_duration_s"].as_f64().unwrap();
    let sc = scrubber(&page).await?;
    let x_of = |tick: u64| {
        let t = (tick - first_tick) as f64 / 1e3;
        sc[0] + sc[2] * (t / duration_s).clamp(0.0, 1.0)
    };
    let y = sc[1] + sc[3] / 2.0;
    let mut seek_ms = Vec::new();
    let mut x_prev = x_of(first_tick);
    let mut order: Vec<usize> = (0..moments.len()).collect();
    // Back and forth: late, early, then the rest.
    order.swap(0, moments.len() - 1);
    for &i in &order {
        let m = &moments[i];
        let x = x_of(m.tick);
        let rf = status(&page).await?["render_frames"]
            .as_f64()
            .unwrap_or(0.0);
        page.drag((x_prev, y), (x, y), 6, Duration::from_millis(40))
            .await?;
        let released = Instant::now();
        let near = page
            .wait_for(
                &format!(
                    "vguideStatus.render_frames > {rf} && Math.abs(vguideStatus.tick - {}) <= 20 \
                     && vguideStatus.tick",
                    m.tick
                ),
                Duration::from_secs(20),
            )
            .await?;
        seek_ms.push(released.elapsed().as_secs_f64() * 1e3);
        x_prev = x;
        // The frames are 10 ticks apart: step to the moment's.
        let mut tick = near.as_u64().unwrap();
        for _ in 0..10 {
            if tick == m.tick {
                break;
            }
            let b = if tick < m.tick {
                "replay:step_forward"
            } else {
                "replay:step_back"
            };
            page.click_control(b).await?;
            tick = page
                .wait_for(
                    &format!("vguideStatus.tick !== {tick} && vguideStatus.tick"),
                    Duration::from_secs(20),
                )
                .await?
                .as_u64()
                .unwrap();
        }
        let seen = drawn_at_tick(&page, m.tick).await?;
        let tcp: [f64; 3] = arr(&seen["tcp_mm"]);
        for a in 0..3 {
            assert!(
                (tcp[a] - m.tool_m[a] * 1e3).abs() < 1e-6,
                "tick {}: replayed tool {tcp:?} mm, REST {:?} m",
                m.tick,
                m.tool_m
            );
        }
        assert_eq!(seen["guide_version"], m.guide_version, "tick {}", m.tick);
        let px: [f64; 2] = arr(&seen["tool_px"]);
        let d = ((px[0] - m.tool_px[0]).powi(2) + (px[1] - m.tool_px[1]).powi(2)).sqrt();
        assert!(
            d <= 1.5,
            "tick {}: the replay draws the tool at {px:?}, the live viewer drew it at {:?}",
            m.tick,
            m.tool_px
        );
        let links = points(&seen["robot_px"]);
        assert_eq!(links.len(), m.robot_px.len());
        for (a, b) in links.iter().zip(&m.robot_px) {
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            assert!(d <= 1.5, "tick {}: link drawn at {a:?}, live {b:?}", m.tick);
        }
        if i == 6 {
            save_screenshot("replay", &page.screenshot().await?);
        }
    }
    seek_ms.sort_by(f64::total_cmp);
    eprintln!(
        "seek (mouse release → sought frame drawn), {} seeks: median {:.0} ms, max {:.0} ms",
        seek_ms.len(),
        seek_ms[seek_ms.len() / 2],
        seek_ms[seek_ms.len() - 1]
    );

    // Play at 4× from the start: the replay's clock runs at about 4× the page's.
    page.drag((x_prev, y), (sc[0] + 1.0, y), 4, Duration::from_millis(40))
        .await?;
    page.click_control("replay:speed:4").await?;
    page.wait_for("vguideStatus.replay_speed === 4", Duration::from_secs(10))
        .await?;
    let p0 = status(&page).await?["replay_position_s"].as_f64().unwrap();
    // The clock runs from the click's release, a moment after this (an upper bound).
    let t0 = Instant::now();
    page.click_control("replay:play").await?;
    page.wait_for("vguideStatus.replay_playing", Duration::from_secs(10))
        .await?;
    tokio::time::sleep(Duration::from_millis(400)).await;
    let p1 = status(&page).await?["replay_position_s"].as_f64().unwrap();
    let wall_s = t0.elapsed().as_secs_f64();
    eprintln!("4×: {:.2} s of recording in {wall_s:.2} s", p1 - p0);
    assert!(
        p1 - p0 > 2.0 * 0.4 && p1 - p0 <= 4.0 * wall_s + 0.1,
        "played {:.2} s in {wall_s:.2} s at 4×",
        p1 - p0
    );
    // It stops at the end, on the last frame.
    let st = page
        .wait_for(
            "!vguideStatus.replay_playing && vguideStatus.replay_frame === vguideStatus.replay_frames - 1 \
             && vguideStatus",
            Duration::from_secs(30),
        )
        .await?;
    assert_eq!(st["guide_version"], 2);
    assert_eq!(st["tick"], moments.last().unwrap().tick);
    save_screenshot("replay-end", &page.screenshot().await?);
    // The session was not touched by its replay.
    assert_eq!(
        s.state().await?["tick"].as_u64(),
        Some(moments.last().unwrap().tick)
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unknown_recording_says_so_in_the_viewer() -> anyhow::Result<()> {
    let (srv, _dir) = viewer_server().await?;
    let browser = Browser::launch().await?;
    let page = browser
        .page(&format!("{}/?recording=nope&meshes=off", srv.base), W, H)
        .await?;
    let err = page
        .wait_for(
            "window.vguideStatus && vguideStatus.replay_error",
            Duration::from_secs(60),
        )
        .await?;
    let err = err.as_str().unwrap_or_default().to_string();
    assert!(err.contains("404"), "{err}");
    save_screenshot("replay-missing", &page.screenshot().await?);
    Ok(())
}

/// A minute of session time at 100 Hz (6000 frames, the arm moving): how long the replay
/// takes to load and to seek. Printed, not asserted (numbers belong in the README); asserted:
/// every frame is there and each seek lands where it was aimed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_minute_of_recording_loads_and_seeks() -> anyhow::Result<()> {
    let (srv, _dir) = viewer_server().await?;
    let api = srv.api();
    let kps = json!([
        { "position": [0.35, -0.15, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0] },
        { "position": [0.40, 0.0, 0.40], "orientation": [0.0, 1.0, 0.0, 0.0] },
        { "position": [0.35, 0.15, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0] }
    ]);
    let guide = api.create_guide("line", &kps).await?;
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    s.attach(guide["id"].as_i64().unwrap(), None).await?;
    s.mode("guided").await?;
    let tool0: [f64; 3] = arr(&s.state().await?["tool"]["position"]);
    let r = api
        .post(
            &s.path("/recordings"),
            Some(&s.token),
            &json!({ "rate_hz": 100 }),
        )
        .await?;
    assert_eq!(r.status, 201, "{}", r.json);
    let rec_id = r.json["id"].as_str().unwrap().to_string();
    // 60 s in steps of 1 s (100 snapshots each, well inside the writer's queue).
    for k in 0..60 {
        let y = 0.1 * (k as f64 * 0.3).sin();
        s.hand([tool0[0], y, tool0[2]], None).await?;
        s.step(1000).await?;
        tokio::time::sleep(Duration::from_millis(30)).await;
    }
    let r = api
        .post(&s.path("/recordings/stop"), Some(&s.token), &json!({}))
        .await?;
    let messages = r.json["messages"].as_u64().unwrap();
    let size = r.json["size_bytes"].as_u64().unwrap();
    assert_eq!(r.json["dropped"], 0, "{}", r.json);

    let browser = Browser::launch().await?;
    let t_open = Instant::now();
    let page = browser
        .page(
            &format!("{}/?recording={rec_id}&meshes=off", srv.base),
            W,
            H,
        )
        .await?;
    page.wait_for(
        "window.vguideStatus && vguideStatus.replay_loaded && vguideStatus.render_frames > 1",
        Duration::from_secs(120),
    )
    .await?;
    let first_frame_ms = t_open.elapsed().as_secs_f64() * 1e3;
    let st = status(&page).await?;
    assert_eq!(st["replay_frames"].as_u64(), Some(messages));
    let sc = scrubber(&page).await?;
    let duration_s = st["replay_duration_s"].as_f64().unwrap();
    let y = sc[1] + sc[3] / 2.0;
    let mut seek_ms = Vec::new();
    for f in [0.9, 0.1, 0.5, 0.75, 0.25, 0.6] {
        let x = sc[0] + sc[2] * f;
        let rf = status(&page).await?["render_frames"]
            .as_f64()
            .unwrap_or(0.0);
        page.mouse("mouseMoved", x, y, false).await?;
        page.mouse("mousePressed", x, y, true).await?;
        page.mouse("mouseReleased", x, y, false).await?;
        let released = Instant::now();
        let pos = page
            .wait_for(
                &format!(
                    "vguideStatus.render_frames > {rf} && Math.abs(vguideStatus.replay_position_s - {}) < 0.2 \
                     && vguideStatus.replay_position_s",
                    f * duration_s
                ),
                Duration::from_secs(20),
            )
            .await?;
        seek_ms.push(released.elapsed().as_secs_f64() * 1e3);
        assert!((pos.as_f64().unwrap() - f * duration_s).abs() < 0.2);
    }
    seek_ms.sort_by(f64::total_cmp);
    eprintln!(
        "one minute at 100 Hz: {messages} frames, {:.2} MB; first frame drawn {first_frame_ms:.0} ms \
         after the page was opened (download + decode {:.0} ms); seek (click → frame drawn) \
         median {:.0} ms, max {:.0} ms over {} seeks",
        size as f64 / 1e6,
        st["replay_load_ms"].as_f64().unwrap_or(f64::NAN),
        seek_ms[seek_ms.len() / 2],
        seek_ms[seek_ms.len() - 1],
        seek_ms.len()
    );
    save_screenshot("replay-minute", &page.screenshot().await?);
    Ok(())
}
