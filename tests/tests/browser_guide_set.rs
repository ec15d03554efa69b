//! A session following two guides in the viewer (docs/blending.md), as a person uses it, with
//! real input events in Chromium: two guides share a start and part ways; the operator drags
//! the tool towards one branch's end and the weights hand over to that branch; both guides
//! and both virtual mechanisms are on screen, the "Guides followed" panel shows the weights;
//! "edit" on the other guide shows its key points, and a gizmo drag on one of them makes a
//! new version that the session's set takes in. The set is a library's: a demonstration
//! dragged in the viewer away from both branches and finished is clustered into the library
//! as a new guide, which the set and the viewer take in, the decision on screen.

use serde_json::{Value, json};
use std::time::Duration;
use vguide_tests::cdp::{Browser, Page};
use vguide_tests::{arr, save_screenshot, viewer_server};

const W: u32 = 1280;
const H: u32 = 800;
const DOWN: [f64; 4] = [0.0, 1.0, 0.0, 0.0];
const FORK_Y: f64 = 0.12;
/// CDP's modifier bit for ctrl.
const CTRL: u32 = 2;

/// A branch: along +y from (0.45, 0.05) to the fork, then smoothly towards `x_end` at y 0.28.
fn branch(x_end: f64, u: f64) -> [f64; 3] {
    let y = 0.05 + 0.23 * u;
    let x = if y <= FORK_Y {
        0.45
    } else {
        let v = (y - FORK_Y) / (0.28 - FORK_Y);
        0.45 + (x_end - 0.45) * v * v * (3.0 - 2.0 * v)
    };
    [x, y, 0.30]
}

fn key_points(x_end: f64) -> Value {
    json!(
        (0..=8)
            .map(|k| json!({ "position": branch(x_end, k as f64 / 8.0), "orientation": DOWN }))
            .collect::<Vec<_>>()
    )
}

async fn status(page: &Page) -> anyhow::Result<Value> {
    page.eval("window.vguideStatus || null").await
}

fn on_view(p: &Value, view: &[f64; 4]) -> bool {
    let [x, y] = arr::<2>(p);
    x >= view[0] && y >= view[1] && x <= view[0] + view[2] && y <= view[1] + view[3]
}

fn key_points_px(st: &Value) -> Vec<[f64; 2]> {
    st["key_points_px"]
        .as_array()
        .unwrap()
        .iter()
        .map(arr::<2>)
        .collect()
}

/// Where to press to grab the tool: 15 px beside it, as far as can be from the key points
/// shown (a press on one selects it); and that point's offset from the tool.
fn grab_point(st: &Value) -> ([f64; 2], [f64; 2]) {
    let tool = arr::<2>(&st["tool_px"]);
    let kps = key_points_px(st);
    let clear = |p: &[f64; 2]| {
        kps.iter()
            .map(|k| (k[0] - p[0]).hypot(k[1] - p[1]))
            .fold(f64::INFINITY, f64::min)
    };
    let at = (0..8)
        .map(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4;
            [tool[0] + 15.0 * a.cos(), tool[1] + 15.0 * a.sin()]
        })
        .max_by(|p, q| clear(p).total_cmp(&clear(q)))
        .unwrap();
    (at, [at[0] - tool[0], at[1] - tool[1]])
}

/// In `free`, three key points recorded with space: where the tool is (B's end), then
/// dragged twice by 4 cm away from A's end (on screen, scaled from the key points shown);
/// "finish" clusters the demonstration into the set's library: far from both guides, a new
/// guide, which joins the library, the session's set and the viewer, the decision shown.
async fn demonstrate_and_cluster(
    page: &Page,
    s: &vguide_tests::SessionHandle,
    lib: i64,
    [ida, idb]: [i64; 2],
) -> anyhow::Result<()> {
    page.click_control("mode:free").await?;
    tokio::time::sleep(Duration::from_millis(800)).await;
    let st = status(page).await?;
    // A's key points are shown; its first three lie on the shared straight part, 2/8 of
    // 0.23 m apart in y: the screen's scale (top view) around the fork.
    let kps = key_points_px(&st);
    let px_per_m = (kps[2][0] - kps[0][0]).hypot(kps[2][1] - kps[0][1]) / (0.23 * 2.0 / 8.0);
    let tool0 = arr::<2>(&st["tool_px"]);
    let tool_m0 = arr::<3>(&s.state().await?["tool"]["position"]);
    // The screen direction of world +x: from A's end (x 0.36) towards B's (x 0.54) is +x.
    let a_end = arr::<2>(&st["set_end_px"][0]);
    let b_end = arr::<2>(&st["set_end_px"][1]);
    let len = (b_end[0] - a_end[0]).hypot(b_end[1] - a_end[1]);
    let dir = [(b_end[0] - a_end[0]) / len, (b_end[1] - a_end[1]) / len];
    let step_px = 0.04 * px_per_m;
    for k in 0..3 {
        if k > 0 {
            let st = status(page).await?;
            let (at, _) = grab_point(&st);
            grab_with_ctrl(page, at).await?;
            let to = [at[0] + dir[0] * step_px, at[1] + dir[1] * step_px];
            for j in 1..=20 {
                let u = j as f64 / 20.0;
                let (x, y) = (at[0] + (to[0] - at[0]) * u, at[1] + (to[1] - at[1]) * u);
                page.mouse_with("mouseMoved", x, y, true, CTRL).await?;
                tokio::time::sleep(Duration::from_millis(40)).await;
            }
            tokio::time::sleep(Duration::from_millis(1200)).await;
            record(page).await?;
            page.mouse_with("mouseReleased", to[0], to[1], false, CTRL)
                .await?;
            page.wait_for("vguideStatus.drag === 'none'", Duration::from_secs(20))
                .await?;
        } else {
            record(page).await?;
        }
    }
    let tool_m = arr::<3>(&s.state().await?["tool"]["position"]);
    let moved = (tool_m[0] - tool_m0[0]).hypot(tool_m[1] - tool_m0[1]);
    assert!(moved > 0.05, "two drags moved the tool {moved} m");
    let tool1 = arr::<2>(&status(page).await?["tool_px"]);
    eprintln!(
        "BROWSER GUIDE SET: demonstration dragged {:.0} px ({:.0} mm) from {tool0:?}",
        (tool1[0] - tool0[0]).hypot(tool1[1] - tool0[1]),
        moved * 1e3
    );
    page.click_control("finish").await?;
    page.wait_for(
        "vguideStatus.cluster_decision !== null && vguideStatus.set_ids.length === 3",
        Duration::from_secs(30),
    )
    .await?;
    let st = status(page).await?;
    assert_eq!(
        st["cluster_decision"], "new_guide",
        "{}",
        st["cluster_reason"]
    );
    let new_id = st["cluster_guide"].as_f64().unwrap() as i64;
    let l = page_api_library(s, lib).await?;
    assert_eq!(l, [ida, idb, new_id], "the library took the new guide");
    let set: Vec<i64> = s.state().await?["blend"]["guides"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["id"].as_i64().unwrap())
        .collect();
    assert_eq!(set, [ida, idb, new_id], "the session's set took it");
    let reason = st["cluster_reason"].as_str().unwrap().to_string();
    assert!(reason.contains("new guide"), "{reason}");
    save_screenshot("guide-set-clustered", &page.screenshot().await?);
    eprintln!("BROWSER GUIDE SET: clustered in the viewer: {reason}");
    Ok(())
}

/// Presses at `at` with ctrl held (the hand moves in the horizontal plane of the grabbed
/// point) and waits for the viewer to drag the hand.
async fn grab_with_ctrl(page: &Page, at: [f64; 2]) -> anyhow::Result<()> {
    page.mouse_with("mouseMoved", at[0], at[1], false, CTRL)
        .await?;
    tokio::time::sleep(Duration::from_millis(150)).await;
    page.mouse_with("mousePressed", at[0], at[1], true, CTRL)
        .await?;
    page.wait_for("vguideStatus.drag === 'hand'", Duration::from_secs(10))
        .await?;
    Ok(())
}

/// Records a key point with space and waits for it.
async fn record(page: &Page) -> anyhow::Result<()> {
    let n = status(page).await?["recorded"].as_f64().unwrap_or(0.0);
    page.key(" ", "Space", 32, 0).await?;
    page.wait_for(
        &format!("vguideStatus.recorded > {n}"),
        Duration::from_secs(20),
    )
    .await?;
    Ok(())
}

/// The library's guides, over REST.
async fn page_api_library(s: &vguide_tests::SessionHandle, lib: i64) -> anyhow::Result<Vec<i64>> {
    let l = s.api.get(&format!("/api/v1/libraries/{lib}")).await?.json;
    Ok(l["guides"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_operator_picks_a_branch_in_the_viewer() -> anyhow::Result<()> {
    let (srv, _dir) = viewer_server().await?;
    let api = srv.api();
    let a = api.create_guide("branch A", &key_points(0.36)).await?;
    let b = api.create_guide("branch B", &key_points(0.54)).await?;
    let (ida, idb) = (a["id"].as_i64().unwrap(), b["id"].as_i64().unwrap());
    let s = api
        .create_session(&json!({ "clock": "realtime", "mode": "free" }))
        .await?;
    // The tool at the shared start, then the set in `guided`.
    s.hand(branch(0.54, 0.0), Some(DOWN)).await?;
    tokio::time::sleep(Duration::from_secs(2)).await;
    s.release().await?;
    let lib = api
        .post(
            "/api/v1/libraries",
            None,
            &json!({ "name": "bins", "guides": [ida, idb], "merge_threshold_m": 0.02 }),
        )
        .await?
        .json["id"]
        .as_i64()
        .unwrap();
    let r = api
        .put(
            &s.path("/guides"),
            Some(&s.token),
            &json!({ "library": lib, "blend": "probabilistic", "sigma_m": 0.01 }),
        )
        .await?;
    assert_eq!(r.status, 200, "{}", r.json);
    s.mode("guided").await?;

    let browser = Browser::launch().await?;
    let page = browser
        .page(
            &format!(
                "{}/?session={}&token={}&meshes=off",
                srv.base, s.id, s.token
            ),
            W,
            H,
        )
        .await?;
    page.wait_for(
        "window.vguideStatus && vguideStatus.connected && vguideStatus.frames > 5 \
         && vguideStatus.set_ids.length === 2 && vguideStatus.set_followed !== null \
         && vguideStatus.library !== null",
        Duration::from_secs(60),
    )
    .await?;
    // The fork lies in a horizontal plane: look from above.
    page.click_control("view:top").await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let st = status(&page).await?;
    let ids: Vec<i64> = st["set_ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() as i64)
        .collect();
    assert_eq!(ids, [ida, idb]);
    assert_eq!(st["library"].as_f64(), Some(lib as f64));
    assert_eq!(st["edited_guide"].as_f64(), Some(ida as f64));
    let w0: Vec<f64> = st["set_weights"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!((w0[0] - 0.5).abs() < 0.1, "on the shared start: {w0:?}");
    save_screenshot("guide-set-start", &page.screenshot().await?);

    // "edit" on B shows B's key points: the operator follows them on screen. Press next to
    // the tool (clear of the key points, which start where the tool is) with ctrl held (the
    // hand moves in the horizontal plane of the grabbed point), then glide through B's key
    // points, shifted by the grab's offset, over ~3 s; hold 1.5 s.
    page.click_control(&format!("set:edit:{idb}")).await?;
    page.wait_for(
        &format!("vguideStatus.edited_guide === {idb} && vguideStatus.key_points_px.length === 9"),
        Duration::from_secs(10),
    )
    .await?;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let st = status(&page).await?;
    let kps = key_points_px(&st);
    let (at, off) = grab_point(&st);
    grab_with_ctrl(&page, at).await?;
    let mut from = at;
    for (i, kp) in kps.iter().enumerate().skip(1) {
        if i == 7 {
            save_screenshot("guide-set-past-the-fork", &page.screenshot().await?);
        }
        let to = [kp[0] + off[0], kp[1] + off[1]];
        for k in 1..=10 {
            let u = k as f64 / 10.0;
            let (x, y) = (
                from[0] + (to[0] - from[0]) * u,
                from[1] + (to[1] - from[1]) * u,
            );
            page.mouse_with("mouseMoved", x, y, true, CTRL).await?;
            tokio::time::sleep(Duration::from_millis(40)).await;
        }
        from = to;
    }
    for _ in 0..15 {
        page.mouse_with("mouseMoved", from[0], from[1], true, CTRL)
            .await?;
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let held = s.state().await?;
    assert!(
        held["operator"]["hand_pose"].is_object(),
        "no hand: {}",
        held["operator"]
    );
    let shot = page.screenshot().await?;
    save_screenshot("guide-set-branch-b", &shot);
    let seen = status(&page).await?;
    page.mouse_with("mouseReleased", from[0], from[1], false, CTRL)
        .await?;

    // The server followed B; the viewer shows it.
    let bl = &held["blend"];
    assert_eq!(bl["followed"], 1, "{bl}");
    assert!(bl["guides"][1]["weight"].as_f64().unwrap() > 0.9, "{bl}");
    let tool_m = arr::<3>(&held["tool"]["position"]);
    assert!(
        tool_m[0] > 0.47 && tool_m[1] > 0.2,
        "the tool went down B: {tool_m:?}"
    );
    assert_eq!(seen["set_followed"].as_f64(), Some(1.0));
    assert!(
        seen["set_weights"][1].as_f64().unwrap() > 0.9,
        "{}",
        seen["set_weights"]
    );
    // Both guides' VMs are on screen, A's where its guide is, apart from B's.
    let view: [f64; 4] = arr(&seen["view_rect"]);
    let vms = seen["set_vm_px"].as_array().unwrap();
    assert!(vms.iter().all(|p| on_view(p, &view)), "{vms:?} in {view:?}");
    let (va, vb) = (arr::<2>(&vms[0]), arr::<2>(&vms[1]));
    let apart = ((va[0] - vb[0]).powi(2) + (va[1] - vb[1]).powi(2)).sqrt();
    assert!(apart > 20.0, "the two VMs {apart} px apart");
    eprintln!(
        "BROWSER GUIDE SET: weights {} after the drag, VMs {apart:.0} px apart, tool at {:?}",
        seen["set_weights"], tool_m
    );

    // The weights panel: "edit" on A shows A's key points; a gizmo drag on its last one makes
    // version 2, which the session's set takes in.
    page.click_control(&format!("set:edit:{ida}")).await?;
    page.wait_for(
        &format!("vguideStatus.edited_guide === {ida}"),
        Duration::from_secs(10),
    )
    .await?;
    let kp = page.select_key_point(8).await?;
    tokio::time::sleep(Duration::from_millis(200)).await;
    page.drag(
        (kp[0], kp[1]),
        (kp[0] - 60.0, kp[1] + 40.0),
        20,
        Duration::from_millis(30),
    )
    .await?;
    page.wait_for("vguideStatus.guide_version === 2", Duration::from_secs(10))
        .await?;
    let v2 = api.get(&format!("/api/v1/guides/{ida}")).await?.json;
    assert_eq!(v2["version"], 2);
    assert_eq!(
        v2["change"],
        json!({ "kind": "key_point_moved", "index": 8 })
    );
    let mut swapped = false;
    for _ in 0..50 {
        let st = s.state().await?;
        if st["blend"]["guides"][0]["version"] == 2 {
            swapped = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(swapped, "the set did not take A's version 2");
    save_screenshot("guide-set-edited-a", &page.screenshot().await?);
    demonstrate_and_cluster(&page, &s, lib, [ida, idb]).await?;
    page.close().await?;
    drop(browser);
    srv.stop().await?;
    Ok(())
}
