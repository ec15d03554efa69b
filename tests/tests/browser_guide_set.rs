//! A session following two guides in the viewer (docs/blending.md), as a person uses it, with
//! real input events in Chromium: two guides share a start and part ways; the operator drags
//! the tool towards one branch's end and the weights hand over to that branch; both guides
//! and both virtual mechanisms are on screen, the "Guides followed" panel shows the weights;
//! "edit" on the other guide shows its key points, and a gizmo drag on one of them makes a
//! new version that the session's set takes in.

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
    let r = api
        .put(
            &s.path("/guides"),
            Some(&s.token),
            &json!({ "guides": [{ "id": ida }, { "id": idb }], "blend": "probabilistic", "sigma_m": 0.01 }),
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
         && vguideStatus.set_ids.length === 2 && vguideStatus.set_followed !== null",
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
    let tool = arr::<2>(&st["tool_px"]);
    let kps: Vec<[f64; 2]> = st["key_points_px"]
        .as_array()
        .unwrap()
        .iter()
        .map(arr::<2>)
        .collect();
    let at = (0..8)
        .map(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4;
            [tool[0] + 15.0 * a.cos(), tool[1] + 15.0 * a.sin()]
        })
        .max_by(|p, q| {
            let clear = |p: &[f64; 2]| {
                kps.iter()
                    .map(|k| (k[0] - p[0]).hypot(k[1] - p[1]))
                    .fold(f64::INFINITY, f64::min)
            };
            clear(p).total_cmp(&clear(q))
        })
        .unwrap();
    let off = [at[0] - tool[0], at[1] - tool[1]];
    page.mouse_with("mouseMoved", at[0], at[1], false, CTRL)
        .await?;
    tokio::time::sleep(Duration::from_millis(150)).await;
    page.mouse_with("mousePressed", at[0], at[1], true, CTRL)
        .await?;
    page.wait_for("vguideStatus.drag === 'hand'", Duration::from_secs(10))
        .await?;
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
    page.close().await?;
    drop(browser);
    srv.stop().await?;
    Ok(())
}
