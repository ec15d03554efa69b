//! A person teaches the contour in the browser (issue 11, Deliver 3): headless Chromium, real
//! mouse, wheel and keyboard events only, aimed the way a person aims — at what the page
//! shows (the reference path drawn over the board, the tool, its rotation rings, the named
//! controls of `vguideStatus.controls`) and corrected by what the readout says (the TCP's
//! distance and height to the path, its orientation against the rule).
//!
//! - phase 1 (`free`): the tool is brought down onto the path's height in the front view with
//!   shift (vertical drag), then, in the top view, moved with ctrl (horizontal drag) onto the
//!   path and recorded with the space bar, point after point, while the hand holds it;
//! - phase 2 (`guided_translation`): at every key point the tool is oriented with the rotation
//!   rings (one sweep per ring, aimed by the rule's orientation the readout shows) and recorded;
//! - a soft refinement: continuous sampling started with its control, a portion of the path
//!   redrawn with ctrl held, letting go stops the sampling, finish;
//!
//! then the guide is measured against the contour reference by the server:
//! d_RMSE ≤ 10 mm, δ_RMSE ≤ 5°, at most 60 key points. A screenshot of each phase goes to
//! `docs/img/contour-*.png` (shown in the README). Needs the bundle of `cargo xtask build-web`.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::Duration;
use vguide_tests::cdp::{Browser, Page};
use vguide_tests::{TestServer, arr, viewer_server};

const CTRL: u32 = 2;
const SHIFT: u32 = 8;
const W: u32 = 1280;
const H: u32 = 800;
/// Largest PNG kept in `docs/img/`, bytes.
const SHOT_MAX_BYTES: usize = 300 * 1024;

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

async fn status(page: &Page) -> anyhow::Result<Value> {
    page.eval("window.vguideStatus || null").await
}

fn pt(v: &Value) -> (f64, f64) {
    let a = arr::<2>(v);
    (a[0], a[1])
}

fn num(st: &Value, key: &str) -> f64 {
    st[key].as_f64().unwrap_or(f64::NAN)
}

/// Waits for `n` more rendered frames (each shows what the page knew then).
async fn frames(page: &Page, n: u64) -> anyhow::Result<Value> {
    let f0 = num(&status(page).await?, "render_frames") as u64;
    page.wait_for(
        &format!("vguideStatus.render_frames >= {}", f0 + n),
        Duration::from_secs(20),
    )
    .await?;
    status(page).await
}

/// Moves the held pointer from `from` to `to` in small steps with `mods` held.
async fn glide(page: &Page, from: (f64, f64), to: (f64, f64), mods: u32) -> anyhow::Result<()> {
    let d = (to.0 - from.0).hypot(to.1 - from.1);
    let steps = ((d / 12.0).ceil() as usize).clamp(1, 40);
    for k in 1..=steps {
        let u = k as f64 / steps as f64;
        let (x, y) = (from.0 + (to.0 - from.0) * u, from.1 + (to.1 - from.1) * u);
        page.mouse_with("mouseMoved", x, y, true, mods).await?;
        tokio::time::sleep(Duration::from_millis(40)).await;
    }
    Ok(())
}

/// Saves a screenshot into `docs/img/` (and checks it stays small).
async fn save_shot(page: &Page, name: &str) -> anyhow::Result<()> {
    let png = page.screenshot().await?;
    let dir = workspace().join("docs/img");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join(format!("{name}.png")), &png)?;
    eprintln!(
        "CONTOUR screenshot docs/img/{name}.png: {} KB",
        png.len() / 1024
    );
    assert!(
        png.len() < SHOT_MAX_BYTES,
        "{name}.png is {} KB",
        png.len() / 1024
    );
    Ok(())
}

/// The tool is held (the pointer down on it); moves the pointer until the tool is on
/// `target` on screen, as a person corrects by eye: up to `tries` corrections.
async fn servo_tool(
    page: &Page,
    at: &mut (f64, f64),
    target: (f64, f64),
    mods: u32,
    tries: usize,
) -> anyhow::Result<f64> {
    let mut err = f64::INFINITY;
    for _ in 0..tries {
        let st = frames(page, 2).await?;
        let tool = pt(&st["tool_px"]);
        let (ex, ey) = (target.0 - tool.0, target.1 - tool.1);
        err = ex.hypot(ey);
        if err < 0.7 {
            break;
        }
        let to = (at.0 + ex, at.1 + ey);
        glide(page, *at, to, mods).await?;
        *at = to;
        // The arm follows the hand's spring: let it settle.
        tokio::time::sleep(Duration::from_millis(700)).await;
    }
    Ok(err)
}

/// Presses on the tool with `mods` held and waits for the hand drag; returns where the
/// pointer is. The press is a little off the tool's centre, away from the key points (the
/// tool is picked a little farther out than a key point, and one may sit under the tool).
async fn grab_tool(page: &Page, mods: u32) -> anyhow::Result<(f64, f64)> {
    let st = frames(page, 1).await?;
    let tool = pt(&st["tool_px"]);
    let kps: Vec<(f64, f64)> = st["key_points_px"]
        .as_array()
        .map(|a| a.iter().map(pt).collect())
        .unwrap_or_default();
    let at = if kps.is_empty() {
        tool
    } else {
        (0..16)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 16.0;
                (tool.0 + 15.0 * a.cos(), tool.1 + 15.0 * a.sin())
            })
            .max_by(|a, b| {
                let clear = |p: &(f64, f64)| {
                    kps.iter()
                        .map(|k| (k.0 - p.0).hypot(k.1 - p.1))
                        .fold(f64::INFINITY, f64::min)
                };
                clear(a).total_cmp(&clear(b))
            })
            .unwrap_or(tool)
    };
    page.mouse_with("mouseMoved", at.0, at.1, false, mods)
        .await?;
    tokio::time::sleep(Duration::from_millis(150)).await;
    page.mouse_with("mousePressed", at.0, at.1, true, mods)
        .await?;
    page.wait_for("vguideStatus.drag === 'hand'", Duration::from_secs(10))
        .await?;
    Ok(at)
}

/// Screen angle of `p` about `c`, rad (counter-clockwise, y up).
fn screen_angle(c: (f64, f64), p: (f64, f64)) -> f64 {
    (-(p.1 - c.1)).atan2(p.0 - c.0)
}

/// Turns ring `ring` (0 x, 1 y, 2 z of the tool) by `angle_deg`: press on its grab point,
/// sweep around the tool until the readout of the drag says the angle, and, with `record`,
/// hold still, press space (record) and let go.
async fn turn_ring(page: &Page, ring: usize, angle_deg: f64, record: bool) -> anyhow::Result<()> {
    let st = frames(page, 1).await?;
    let grab = pt(&st["rings_px"][ring]);
    let c = pt(&st["rings_center_px"]);
    let r = (grab.0 - c.0).hypot(grab.1 - c.1);
    let a0 = screen_angle(c, grab);
    let at = |a: f64| (c.0 + r * a.cos(), c.1 - r * a.sin());
    page.mouse("mouseMoved", grab.0, grab.1, false).await?;
    tokio::time::sleep(Duration::from_millis(120)).await;
    page.mouse("mousePressed", grab.0, grab.1, true).await?;
    page.wait_for("vguideStatus.drag === 'rotate'", Duration::from_secs(10))
        .await?;
    if angle_deg.abs() > 0.2 {
        // A first small sweep shows which way the ring turns.
        let probe = 8f64.to_radians();
        page.mouse("mouseMoved", at(a0 + probe).0, at(a0 + probe).1, true)
            .await?;
        let st = page
            .wait_for(
                "vguideStatus.rotating_deg !== null && Math.abs(vguideStatus.rotating_deg) > 1 && vguideStatus",
                Duration::from_secs(10),
            )
            .await?;
        let sign = num(&st, "rotating_deg").signum();
        let target = a0 + sign * angle_deg.to_radians();
        let mut a = a0 + probe;
        let step = 10f64.to_radians() * (target - a).signum();
        while (target - a).abs() > step.abs() {
            a += step;
            page.mouse("mouseMoved", at(a).0, at(a).1, true).await?;
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        page.mouse("mouseMoved", at(target).0, at(target).1, true)
            .await?;
        // Mouse events land on whole pixels: within a degree or so.
        page.wait_for(
            &format!("Math.abs(vguideStatus.rotating_deg - ({angle_deg})) < 2.5"),
            Duration::from_secs(10),
        )
        .await?;
        let (x, y) = at(target);
        finish_hold(page, x, y, record).await
    } else {
        finish_hold(page, grab.0, grab.1, record).await
    }
}

/// The pointer is held at (x, y): lets the arm settle, records with space if asked, lets go.
async fn finish_hold(page: &Page, x: f64, y: f64, record: bool) -> anyhow::Result<()> {
    tokio::time::sleep(Duration::from_millis(900)).await;
    if record {
        let n = num(&status(page).await?, "recorded");
        page.key(" ", "Space", 32, 0).await?;
        page.wait_for(
            &format!("vguideStatus.recorded > {n}"),
            Duration::from_secs(10),
        )
        .await?;
    }
    page.mouse("mouseReleased", x, y, false).await?;
    page.wait_for("vguideStatus.drag === 'none'", Duration::from_secs(10))
        .await?;
    Ok(())
}

fn quat(v: &Value) -> UnitQuaternion<f64> {
    let a = arr::<4>(v);
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(a[0], a[1], a[2], a[3]))
}

/// The ring sweeps that take orientation `from` to `to`: the rotation in the tool's frame
/// as z, then y, then x about the tool's axes as they are after each sweep (intrinsic
/// z–y–x, which is what three ring drags in that order do).
fn ring_sweeps(from: &UnitQuaternion<f64>, to: &UnitQuaternion<f64>) -> [(usize, f64); 3] {
    let rel: Rotation3<f64> = (from.inverse() * to).to_rotation_matrix();
    // nalgebra: rel = Rz(yaw)·Ry(pitch)·Rx(roll).
    let (roll, pitch, yaw) = rel.euler_angles();
    [
        (2, yaw.to_degrees()),
        (1, pitch.to_degrees()),
        (0, roll.to_degrees()),
    ]
}

async fn metrics(api: &vguide_tests::Api, gid: i64, version: u64) -> anyhow::Result<Value> {
    let r = api
        .get(&format!(
            "/api/v1/guides/{gid}/metrics?scenario=contour&version={version}"
        ))
        .await?;
    assert!(r.status.is_success(), "metrics: {} {}", r.status, r.json);
    Ok(r.json)
}

fn line(m: &Value) -> String {
    format!(
        "d_RMSE {:.2} mm, δ_RMSE {:.2}°, d_max {:.2} mm, {} key points",
        num(m, "d_rmse_m") * 1e3,
        num(m, "delta_rmse_rad").to_degrees(),
        num(m, "d_max_m") * 1e3,
        m["key_points"]
    )
}

// About 6 minutes on 2 cores (software-rendered frames, 11 key points placed and oriented by
// hand); part of `cargo xtask test`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_person_teaches_the_contour_in_the_browser() -> anyhow::Result<()> {
    let (srv, _dir) = viewer_server().await?;
    let api = srv.api();
    let s = api
        .create_session(&json!({ "clock": "realtime", "scenario": "contour", "mode": "free" }))
        .await?;
    let browser = Browser::launch().await?;
    let url = format!("{}/?session={}&token={}", srv.base, s.id, s.token);
    let page = browser.page(&url, W, H).await?;
    // The page has the keyboard focus as a person's window would (the space bar records).
    page.call(
        "Emulation.setFocusEmulationEnabled",
        json!({ "enabled": true }),
    )
    .await?;
    page.wait_for(
        "window.vguideStatus && vguideStatus.connected && vguideStatus.frames > 10 && vguideStatus.reference_px.length > 50 && vguideStatus.controls_enabled",
        Duration::from_secs(90),
    )
    .await?;

    // Where the controls are before anything is recorded (issue 11 item 6: they must not
    // move under the pointer).
    let fixed = [
        "record",
        "sample",
        "finish",
        "mode:free",
        "mode:soft",
        "view:top",
    ];
    let mut before = Vec::new();
    for name in fixed {
        page.control(name).await?;
        before.push(status(&page).await?["controls"][name].clone());
    }
    let view_before = status(&page).await?["view_rect"].clone();

    // ---- Phase 1: key points in `free`.
    // Down to the path's height, from the front (shift: the hand moves on the vertical).
    page.click_control("view:front").await?;
    let st = frames(&page, 3).await?;
    let dz0 = num(&st, "reference_dz_mm");
    eprintln!("CONTOUR start: {dz0:.1} mm above the path");
    let mut at = pt(&st["tool_px"]);
    page.mouse_with("mouseMoved", at.0, at.1, false, SHIFT)
        .await?;
    tokio::time::sleep(Duration::from_millis(150)).await;
    page.mouse_with("mousePressed", at.0, at.1, true, SHIFT)
        .await?;
    page.wait_for("vguideStatus.drag === 'hand'", Duration::from_secs(10))
        .await?;
    // Screen scale from the tool's size on screen: move 20 px, see how far the TCP went.
    let z0 = arr::<3>(&st["tcp_mm"])[2];
    let probe = (at.0, at.1 + 20.0);
    glide(&page, at, probe, SHIFT).await?;
    at = probe;
    tokio::time::sleep(Duration::from_millis(1200)).await;
    let z1 = arr::<3>(&status(&page).await?["tcp_mm"])[2];
    let mm_per_px = ((z0 - z1) / 20.0).max(0.2);
    for _ in 0..6 {
        let dz = num(&status(&page).await?, "reference_dz_mm");
        if dz.abs() < 0.4 {
            break;
        }
        let to = (at.0, at.1 + dz / mm_per_px);
        glide(&page, at, to, SHIFT).await?;
        at = to;
        tokio::time::sleep(Duration::from_millis(1200)).await;
    }
    let st = status(&page).await?;
    assert_eq!(st["hand_constraint"], "vertical");
    eprintln!(
        "CONTOUR height: {:.2} mm off the path's height",
        num(&st, "reference_dz_mm")
    );
    tokio::time::sleep(Duration::from_millis(1500)).await;
    page.mouse_with("mouseReleased", at.0, at.1, false, SHIFT)
        .await?;

    // From above, zoomed onto the board (the wheel), ctrl: the hand stays at this height.
    page.click_control("view:top").await?;
    let view = arr::<4>(&status(&page).await?["view_rect"]);
    let centre = (view[0] + view[2] / 2.0, view[1] + view[3] / 2.0);
    for _ in 0..3 {
        page.wheel(centre.0, centre.1, -100.0).await?;
        tokio::time::sleep(Duration::from_millis(150)).await;
    }
    let st = frames(&page, 3).await?;
    let refs: Vec<(f64, f64)> = st["reference_px"]
        .as_array()
        .map(|a| a.iter().map(pt).collect())
        .unwrap_or_default();
    let inside = |p: &(f64, f64)| {
        p.0 > view[0] && p.0 < view[0] + view[2] && p.1 > view[1] && p.1 < view[1] + view[3]
    };
    assert!(
        refs.len() > 90 && refs.iter().all(inside),
        "the path is not all in view: {} points, view {view:?}",
        refs.len()
    );
    eprintln!(
        "CONTOUR after release: {:.2} mm off the path's height",
        num(&st, "reference_dz_mm")
    );
    // Every 10th reference sample (50 mm of path) and the last one: 11 key points, about as
    // many as a person places on a 0.5 m contour.
    let mut targets: Vec<usize> = (0..refs.len()).step_by(10).collect();
    // (the end replaces a last target closer than half a spacing to it).
    let end = refs.len() - 1;
    match targets.last_mut() {
        Some(last) if end - *last < 5 => *last = end,
        _ => targets.push(end),
    }
    at = grab_tool(&page, CTRL).await?;
    assert_eq!(status(&page).await?["hand_constraint"], "horizontal");
    for (k, &i) in targets.iter().enumerate() {
        let err_px = servo_tool(&page, &mut at, refs[i], CTRL, 4).await?;
        let st = status(&page).await?;
        eprintln!(
            "CONTOUR phase 1 point {k} (reference {i}): {err_px:.1} px, path {:.2} mm away, height {:+.2} mm",
            num(&st, "reference_distance_mm"),
            num(&st, "reference_dz_mm")
        );
        let n = num(&st, "recorded");
        page.key(" ", "Space", 32, CTRL).await?;
        page.wait_for(
            &format!("vguideStatus.recorded > {n}"),
            Duration::from_secs(10),
        )
        .await?;
        if k == 2 {
            assert!(
                st["recording_line"]
                    .as_str()
                    .is_some_and(|l| l.ends_with("key points recorded")),
                "{}",
                st["recording_line"]
            );
        }
    }
    save_shot(&page, "contour-phase1").await?;
    let st = status(&page).await?;
    for (name, was) in fixed.iter().zip(&before) {
        assert_eq!(&st["controls"][name], was, "{name} moved after recording");
    }
    assert_eq!(st["view_rect"], view_before, "the side panel changed width");
    page.mouse_with("mouseReleased", at.0, at.1, false, CTRL)
        .await?;
    page.wait_for("vguideStatus.drag === 'none'", Duration::from_secs(10))
        .await?;
    page.click_control("finish").await?;
    page.wait_for(
        "vguideStatus.guide_version !== null && vguideStatus.recorded === 0",
        Duration::from_secs(20),
    )
    .await?;
    let state = s.state().await?;
    let gid = state["guide"]["id"]
        .as_i64()
        .expect("a guide after phase 1");
    let g1 = api.get(&format!("/api/v1/guides/{gid}")).await?.json;
    let m1 = metrics(&api, gid, g1["version"].as_u64().unwrap_or(1)).await?;
    eprintln!("CONTOUR phase 1: {}", line(&m1));
    let kps = g1["key_points"].as_array().map_or(0, Vec::len);
    assert!(kps >= 5, "phase 1 recorded {kps} key points");

    // ---- Phase 2: orientations with the rotation rings in `guided_translation`.
    page.click_control("mode:guided_translation").await?;
    page.wait_for(
        "vguideStatus.recording_line === 'nothing recorded yet'",
        Duration::from_secs(10),
    )
    .await?;
    tokio::time::sleep(Duration::from_millis(800)).await;
    // From the last key point (where the tool is) back to the first.
    for i in (0..kps).rev() {
        let st = frames(&page, 1).await?;
        let kp = pt(&st["key_points_px"][i]);
        let tool = pt(&st["tool_px"]);
        if (kp.0 - tool.0).hypot(kp.1 - tool.1) > 1.5 {
            // Slide the tool along the guide to the key point.
            let mut at = grab_tool(&page, 0).await?;
            let to = (at.0 + kp.0 - tool.0, at.1 + kp.1 - tool.1);
            glide(&page, at, to, 0).await?;
            at = to;
            servo_tool(&page, &mut at, kp, 0, 2).await?;
            finish_hold(&page, at.0, at.1, false).await?;
        }
        for round in 0..2 {
            let st = frames(&page, 2).await?;
            let err = num(&st, "rule_error_deg");
            // A second round only to fix what the first left (the wrist is free between
            // the sweeps, and the sweeps are computed from where they start).
            if err < if round == 0 { 1.5 } else { 3.0 } {
                break;
            }
            let sweeps = ring_sweeps(&quat(&st["tool_q"]), &quat(&st["rule_q"]));
            eprintln!(
                "CONTOUR phase 2 key point {i} round {round}: {err:.1}° off the rule, sweeps {sweeps:.1?}"
            );
            for (ring, deg) in sweeps {
                if deg.abs() > 0.3 {
                    turn_ring(&page, ring, deg, false).await?;
                }
            }
        }
        // Hold the ring without turning it and record.
        let st = frames(&page, 2).await?;
        eprintln!(
            "CONTOUR phase 2 key point {i}: tilt {:.1}°, {:.1}° off the rule",
            num(&st, "tilt_deg"),
            num(&st, "rule_error_deg")
        );
        turn_ring(&page, 0, 0.0, true).await?;
    }
    save_shot(&page, "contour-phase2").await?;
    page.click_control("finish").await?;
    let v1 = g1["version"].as_u64().unwrap_or(1);
    page.wait_for(
        &format!("vguideStatus.guide_version > {v1} && vguideStatus.recorded === 0"),
        Duration::from_secs(20),
    )
    .await?;
    let g2 = api.get(&format!("/api/v1/guides/{gid}")).await?.json;
    let m2 = metrics(&api, gid, g2["version"].as_u64().unwrap_or(0)).await?;
    eprintln!("CONTOUR phase 2: {} (change {})", line(&m2), g2["change"]);

    // ---- Refinement in `soft`: one portion sampled continuously.
    page.click_control("mode:soft").await?;
    tokio::time::sleep(Duration::from_millis(800)).await;
    // The tool is at the first key point: redraw the first 10 cm of the path.
    page.click_control("sample").await?;
    page.wait_for("vguideStatus.sampling === true", Duration::from_secs(10))
        .await?;
    let st = frames(&page, 2).await?;
    let refs: Vec<(f64, f64)> = st["reference_px"]
        .as_array()
        .map(|a| a.iter().map(pt).collect())
        .unwrap_or_default();
    let tool = pt(&st["tool_px"]);
    let mut at = grab_tool(&page, CTRL).await?;
    let off = (at.0 - tool.0, at.1 - tool.1);
    for &p in refs.iter().take(21).skip(1) {
        let to = (p.0 + off.0, p.1 + off.1);
        glide(&page, at, to, CTRL).await?;
        at = to;
        tokio::time::sleep(Duration::from_millis(120)).await;
    }
    tokio::time::sleep(Duration::from_millis(800)).await;
    let st = status(&page).await?;
    let line_sampling = st["recording_line"].as_str().unwrap_or("").to_string();
    eprintln!("CONTOUR refinement: {line_sampling}");
    assert!(
        line_sampling.starts_with("sampling: ") && line_sampling.ends_with(" s"),
        "{line_sampling}"
    );
    save_shot(&page, "contour-refinement").await?;
    page.mouse_with("mouseReleased", at.0, at.1, false, CTRL)
        .await?;
    // Letting go stops the sampling.
    page.wait_for("vguideStatus.sampling === false", Duration::from_secs(10))
        .await?;
    page.click_control("finish").await?;
    let v2 = g2["version"].as_u64().unwrap_or(0);
    page.wait_for(
        &format!("vguideStatus.guide_version > {v2}"),
        Duration::from_secs(20),
    )
    .await?;
    let g3 = api.get(&format!("/api/v1/guides/{gid}")).await?.json;
    let m3 = metrics(&api, gid, g3["version"].as_u64().unwrap_or(0)).await?;
    eprintln!("CONTOUR refined: {} (change {})", line(&m3), g3["change"]);
    tokio::time::sleep(Duration::from_millis(500)).await;
    save_shot(&page, "contour-result").await?;
    let st = status(&page).await?;
    for (name, was) in fixed.iter().zip(&before) {
        assert_eq!(&st["controls"][name], was, "{name} moved");
    }
    assert_eq!(st["view_rect"], view_before, "the side panel changed width");

    let d_rmse_mm = num(&m3, "d_rmse_m") * 1e3;
    let delta_rmse_deg = num(&m3, "delta_rmse_rad").to_degrees();
    let key_points = m3["key_points"].as_u64().unwrap_or(u64::MAX);
    assert!(d_rmse_mm <= 10.0, "d_RMSE {d_rmse_mm:.2} mm");
    assert!(delta_rmse_deg <= 5.0, "δ_RMSE {delta_rmse_deg:.2}°");
    assert!(key_points <= 60, "{key_points} key points");
    let errors: Vec<String> = page
        .console()
        .lines()
        .filter(|l| l.contains("exception"))
        .map(String::from)
        .collect();
    assert!(errors.is_empty(), "page exceptions: {errors:?}");
    Ok(())
}

/// Issue 11 item 9: the scenario's description and the README give the same path length.
#[tokio::test]
async fn the_readme_and_the_scenario_agree_on_the_contour_length() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let sc = srv.api().get("/api/v1/scenarios/contour").await?.json;
    let desc = sc["description"].as_str().unwrap_or_default().to_string();
    let mm = |text: &str, after: &str| -> Option<u32> {
        let i = text.find(after)?;
        let digits: String = text[..i]
            .chars()
            .rev()
            .take_while(|c| c.is_ascii_digit())
            .collect();
        digits.chars().rev().collect::<String>().parse().ok()
    };
    let described = mm(&desc, " mm path").expect("a length in the description");
    let readme = std::fs::read_to_string(workspace().join("README.md"))?;
    let documented = mm(&readme, " mm long").expect("a length in the README");
    // The reference itself (5 mm samples).
    let refs: Vec<Vector3<f64>> = sc["reference"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|r| Vector3::from(arr::<3>(&r["position"])))
                .collect()
        })
        .unwrap_or_default();
    let length_mm: f64 = refs.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>() * 1e3;
    assert_eq!(described, documented, "{desc}");
    assert!(
        (length_mm - f64::from(described)).abs() < 1.0,
        "the reference is {length_mm:.1} mm long, the description says {described} mm"
    );
    Ok(())
}
