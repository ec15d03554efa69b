//! A Franka Panda (example-robot-data, 7 joints, COLLADA visuals) in the viewer, in headless
//! Chromium: the viewer fetches the robot's meshes and draws them (docs/robots.md
//! "Meshes"), which looks different from the skeleton it falls back to (`?meshes=off`) in
//! the robot's screen box; an operator teaches it a guide by dragging its tool, follows it
//! and edits a key point with the gizmo. The same on a UR10 (6 joints, bigger than the
//! built-in UR5e). Screenshots: `target/browser-{panda,ur10}-{meshes,taught,edited}.png`,
//! `target/browser-panda-skeleton.png`.

use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::Duration;
use vguide_tests::cdp::{Browser, Page};
use vguide_tests::{TestServer, robot_data_dir};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// RGB(A) pixels of a PNG, its width and the channel count.
fn pixels(png_bytes: &[u8]) -> anyhow::Result<(Vec<u8>, usize, usize)> {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder.read_info()?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader.next_frame(&mut buf)?;
    let channels = info.color_type.samples();
    buf.truncate((info.width * info.height) as usize * channels);
    Ok((buf, info.width as usize, channels))
}

async fn status(page: &Page) -> anyhow::Result<Value> {
    page.eval("window.vguideStatus || null").await
}

/// Waits until the viewer is connected and draws the robot's meshes (at least
/// `min_triangles`), then one more second; the viewer's status then. The page's console is
/// printed if it never does.
async fn wait_for_meshes(page: &Page, min_triangles: usize) -> anyhow::Result<Value> {
    let st = page
        .wait_for(
            &format!(
                "window.vguideStatus && vguideStatus.connected && vguideStatus.frames > 10 \
                 && vguideStatus.robot_mesh_triangles > {min_triangles}"
            ),
            Duration::from_secs(90),
        )
        .await;
    if st.is_err() {
        eprintln!("console: {}", page.console());
    }
    st?;
    tokio::time::sleep(Duration::from_secs(1)).await;
    status(page).await
}

/// The robot's base, link origins and tool on screen (`vguideStatus.robot_px`), CSS px.
fn robot_px(st: &Value) -> Vec<[f64; 2]> {
    st["robot_px"]
        .as_array()
        .map(|a| a.iter().map(vguide_tests::arr::<2>).collect())
        .unwrap_or_default()
}

/// A test server with the viewer bundle and, besides the built-in UR5e, one
/// example-robot-data robot `NAME=PATH` (`path_in_package` inside the unpacked package), on
/// a fresh database.
async fn robot_server(
    robot: Option<(&str, &str)>,
) -> anyhow::Result<(TestServer, tempfile::TempDir)> {
    let dist = workspace().join("web/dist");
    assert!(
        dist.join("index.html").is_file(),
        "the viewer bundle is missing: run `cargo xtask build-web` (cargo xtask test does)"
    );
    let dir = tempfile::tempdir()?;
    let mut cfg = vguide_server::config::Config::for_tests(dir.path().join("b.db"));
    cfg.web_dir = dist;
    if let Some((name, path_in_package)) = robot {
        let urdf = robot_data_dir().join(path_in_package);
        cfg.robots = vec![
            format!("{name}={}", urdf.display())
                .parse()
                .map_err(anyhow::Error::msg)?,
        ];
    }
    Ok((TestServer::spawn_with(cfg).await?, dir))
}

/// What an operator does with a new robot in the viewer, with real input events: drags its
/// tool three times, recording a key point with space at the end of each drag; finishes;
/// follows the new guide; then drags key point 1's gizmo, which makes version 2 with that
/// key point moved. `name` is the session's robot; screenshots
/// `target/browser-LABEL-{taught,edited}.png`.
async fn teach_edit_and_follow(
    srv: &TestServer,
    s: &vguide_tests::SessionHandle,
    page: &Page,
    name: &str,
    label: &str,
) -> anyhow::Result<()> {
    // Teach the arm in the browser: drag the tool three times, recording a key point with
    // space at the end of each drag, finish, and follow the new guide.
    let p0 = vguide_tests::arr::<3>(&s.state().await?["tool"]["position"]);
    for _ in 0..3 {
        let tool = vguide_tests::arr::<2>(&status(page).await?["tool_px"]);
        let (x0, y0) = (tool[0], tool[1]);
        page.mouse("mouseMoved", x0, y0, false).await?;
        tokio::time::sleep(Duration::from_millis(200)).await;
        page.mouse("mousePressed", x0, y0, true).await?;
        for k in 1..=20 {
            let u = k as f64 / 20.0;
            page.mouse("mouseMoved", x0 + 50.0 * u, y0 + 10.0 * u, true)
                .await?;
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        tokio::time::sleep(Duration::from_millis(1200)).await;
        let n = status(page).await?["recorded"].as_f64().unwrap_or(0.0);
        page.key(" ", "Space", 32, 0).await?;
        page.wait_for(
            &format!("vguideStatus.recorded > {n}"),
            Duration::from_secs(20),
        )
        .await?;
        page.mouse("mouseReleased", x0 + 50.0, y0 + 10.0, false)
            .await?;
        page.wait_for("vguideStatus.drag === 'none'", Duration::from_secs(20))
            .await?;
    }
    let p1 = vguide_tests::arr::<3>(&s.state().await?["tool"]["position"]);
    let moved =
        ((p1[0] - p0[0]).powi(2) + (p1[1] - p0[1]).powi(2) + (p1[2] - p0[2]).powi(2)).sqrt();
    assert!(moved > 0.03, "dragging moved the arm's tool by {moved} m");
    page.click_control("finish").await?;
    page.wait_for("vguideStatus.guide_version === 1", Duration::from_secs(30))
        .await?;
    let st = s.state().await?;
    assert_eq!(st["robot"], name);
    let gid = st["guide"]["id"].as_i64().expect("a guide attached");
    let g = srv.api().get(&format!("/api/v1/guides/{gid}")).await?;
    let kps = g.json["key_points"].as_array().map_or(0, Vec::len);
    eprintln!(
        "BROWSER {name} taught: guide {gid} v1 with {kps} key points, tool moved {moved:.3} m"
    );
    assert!(kps >= 3, "{}", g.json);
    page.click_control("mode:guided").await?;
    tokio::time::timeout(Duration::from_secs(20), async {
        while s.state().await?["mode"] != "guided" {
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        anyhow::Ok(())
    })
    .await??;
    tokio::time::sleep(Duration::from_secs(2)).await;
    std::fs::write(
        workspace().join(format!("target/browser-{label}-taught.png")),
        page.screenshot().await?,
    )?;

    // Edit key point 1 with its gizmo (a drag of its centre, in the view plane).
    let kp = page.select_key_point(1).await?;
    tokio::time::sleep(Duration::from_millis(200)).await;
    page.drag(
        (kp[0], kp[1]),
        (kp[0] + 60.0, kp[1] - 40.0),
        20,
        Duration::from_millis(30),
    )
    .await?;
    page.wait_for("vguideStatus.guide_version === 2", Duration::from_secs(20))
        .await?;
    let v2 = srv.api().get(&format!("/api/v1/guides/{gid}")).await?.json;
    assert_eq!(
        v2["change"],
        json!({ "kind": "key_point_moved", "index": 1 }),
        "{name}"
    );
    let before = vguide_tests::arr::<3>(&g.json["key_points"][1]["position"]);
    let after = vguide_tests::arr::<3>(&v2["key_points"][1]["position"]);
    let edit = (0..3)
        .map(|k| (after[k] - before[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    eprintln!("BROWSER {name}: the gizmo drag moved key point 1 by {edit:.3} m");
    assert!(
        edit > 0.01,
        "{name}: the gizmo moved key point 1 by {edit} m"
    );
    // The session follows the new version.
    tokio::time::timeout(Duration::from_secs(10), async {
        while s.state().await?["guide"]["version"] != 2 {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        anyhow::Ok(())
    })
    .await??;
    std::fs::write(
        workspace().join(format!("target/browser-{label}-edited.png")),
        page.screenshot().await?,
    )?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_panda_is_drawn_with_its_meshes() -> anyhow::Result<()> {
    let (srv, _dir) =
        robot_server(Some(("panda", "robots/panda_description/urdf/panda.urdf"))).await?;
    let s = srv
        .api()
        .create_session(&json!({ "clock": "realtime", "robot": "panda" }))
        .await?;
    let browser = Browser::launch().await?;
    let base = format!("{}/?session={}&token={}", srv.base, s.id, s.token);

    // The skeleton first (`?meshes=off`), then the meshes: the same arm pose and camera.
    let page = browser
        .page(&format!("{base}&meshes=off"), 1280, 800)
        .await?;
    page.wait_for(
        "window.vguideStatus && vguideStatus.connected && vguideStatus.frames > 10",
        Duration::from_secs(90),
    )
    .await?;
    tokio::time::sleep(Duration::from_secs(1)).await;
    let st = status(&page).await?;
    assert_eq!(st["robot_mesh_triangles"], Value::Null);
    eprintln!(
        "BROWSER panda as skeleton: {} triangles drawn, frame cost {:.1} ms",
        st["triangles"],
        st["frame_cost_ms"].as_f64().unwrap_or(f64::NAN)
    );
    let skeleton = page.screenshot().await?;
    page.close().await?;
    let page = browser.page(&base, 1280, 800).await?;
    let st = wait_for_meshes(&page, 100_000).await?;
    eprintln!(
        "BROWSER panda: {} mesh triangles, {} triangles drawn, frame cost {:.1} ms",
        st["robot_mesh_triangles"],
        st["triangles"],
        st["frame_cost_ms"].as_f64().unwrap_or(f64::NAN)
    );
    let meshes = page.screenshot().await?;
    let robot_px = robot_px(&st);
    assert_eq!(
        robot_px.len(),
        9,
        "base, 7 links and the tool on screen: {robot_px:?}"
    );

    teach_edit_and_follow(&srv, &s, &page, "panda", "panda").await?;
    page.close().await?;

    let target = workspace().join("target");
    std::fs::create_dir_all(&target)?;
    std::fs::write(target.join("browser-panda-meshes.png"), &meshes)?;
    std::fs::write(target.join("browser-panda-skeleton.png"), &skeleton)?;

    // The robot's screen box: its base, link origins and tool, 60 px around.
    let (a, width, ch) = pixels(&meshes)?;
    let (b, _, _) = pixels(&skeleton)?;
    let height = a.len() / ch / width;
    let lo = |k: usize| robot_px.iter().map(|p| p[k]).fold(f64::MAX, f64::min) - 60.0;
    let hi = |k: usize| robot_px.iter().map(|p| p[k]).fold(f64::MIN, f64::max) + 60.0;
    let (x0, x1) = (lo(0).max(0.0) as usize, (hi(0) as usize).min(width - 1));
    let (y0, y1) = (lo(1).max(0.0) as usize, (hi(1) as usize).min(height - 1));
    // The background: the screenshot's most common colour.
    let mut counts = std::collections::HashMap::<[u8; 3], usize>::new();
    for px in a.chunks(ch) {
        *counts.entry([px[0], px[1], px[2]]).or_default() += 1;
    }
    let bg = counts
        .into_iter()
        .max_by_key(|(_, n)| *n)
        .map(|(c, _)| c)
        .unwrap_or([0; 3]);
    let background = |px: &[u8]| {
        px.iter()
            .zip(bg)
            .map(|(u, v)| (*u as i32 - v as i32).abs())
            .sum::<i32>()
            < 24
    };
    let (mut robot_mesh, mut robot_skel, mut differ, mut total) = (0, 0, 0, 0);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let i = (y * width + x) * ch;
            let (pa, pb) = (&a[i..i + 3], &b[i..i + 3]);
            total += 1;
            robot_mesh += usize::from(!background(pa));
            robot_skel += usize::from(!background(pb));
            let d: i32 = pa
                .iter()
                .zip(pb)
                .map(|(u, v)| (*u as i32 - *v as i32).abs())
                .sum();
            differ += usize::from(d > 40);
        }
    }
    eprintln!(
        "BROWSER panda box {}×{} px: {:.1} % drawn with meshes, {:.1} % as skeleton, {:.1} % differ",
        x1 - x0,
        y1 - y0,
        100.0 * robot_mesh as f64 / total as f64,
        100.0 * robot_skel as f64 / total as f64,
        100.0 * differ as f64 / total as f64
    );
    assert!(
        robot_mesh as f64 > 0.05 * total as f64,
        "too little drawn in the robot's box"
    );
    assert!(
        differ as f64 > 0.03 * total as f64,
        "the meshes look like the skeleton"
    );
    srv.stop().await?;
    Ok(())
}

/// A UR10 (example-robot-data, 6 joints, larger than the built-in UR5e) in the viewer: its
/// meshes load, the camera shows the whole arm, and the operator teaches, follows and edits
/// a guide on it as on the Panda.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_ur10_is_taught_and_edited_in_the_browser() -> anyhow::Result<()> {
    let (srv, _dir) =
        robot_server(Some(("ur10", "robots/ur_description/urdf/ur10_robot.urdf"))).await?;
    let s = srv
        .api()
        .create_session(&json!({ "clock": "realtime", "robot": "ur10" }))
        .await?;
    assert_eq!(s.state().await?["q"].as_array().map(Vec::len), Some(6));
    let browser = Browser::launch().await?;
    let page = browser
        .page(
            &format!("{}/?session={}&token={}", srv.base, s.id, s.token),
            1280,
            800,
        )
        .await?;
    let st = wait_for_meshes(&page, 1000).await?;
    let robot_px = robot_px(&st);
    eprintln!(
        "BROWSER ur10: {} mesh triangles, robot at {robot_px:.0?} px",
        st["robot_mesh_triangles"]
    );
    assert_eq!(
        robot_px.len(),
        8,
        "base, 6 links and the tool: {robot_px:?}"
    );
    assert!(
        robot_px
            .iter()
            .all(|p| (0.0..1280.0).contains(&p[0]) && (0.0..800.0).contains(&p[1])),
        "the whole UR10 is on screen: {robot_px:?}"
    );
    std::fs::write(
        workspace().join("target/browser-ur10-meshes.png"),
        page.screenshot().await?,
    )?;
    teach_edit_and_follow(&srv, &s, &page, "ur10", "ur10").await?;
    page.close().await?;
    srv.stop().await?;
    Ok(())
}

/// MuJoCo as the arm, over the external-plant bridge at 1 kHz (docs/bridge.md), with the
/// viewer watching: the person's drags in the browser move the MuJoCo arm (the plant applies
/// the virtual hand's wrench), teach it a guide, follow it and edit it; the session panel
/// shows the bridge. Screenshots `target/browser-mujoco-{taught,edited}.png`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mujoco_arm_over_the_bridge_is_taught_and_edited_in_the_browser() -> anyhow::Result<()> {
    use vguide_tests::mujoco::{MujocoPlant, Pace};
    let (srv, _dir) = robot_server(None).await?;
    let urdf = workspace().join("server/robots/ur5e.urdf");
    // SwiftShader and the debug server share two cores with the Python plant: a state can
    // come late, so the link may be silent up to 200 ms before the session holds.
    let m = MujocoPlant::start(
        &srv,
        json!({ "mode": "free", "bridge_timeout_ms": 200 }),
        "ur5e",
        &urdf,
        "tool0",
        Pace::Realtime,
    )
    .await?;
    let s = &m.session;
    let browser = Browser::launch().await?;
    let page = browser
        .page(
            &format!("{}/?session={}&token={}", srv.base, s.id, s.token),
            1280,
            800,
        )
        .await?;
    page.wait_for(
        "window.vguideStatus && vguideStatus.connected && vguideStatus.frames > 10",
        Duration::from_secs(90),
    )
    .await?;
    // The plant's first states can come well after the page (the Python plant imports MuJoCo
    // on the same two cores as the debug server and SwiftShader): wait for the link.
    let t0 = std::time::Instant::now();
    let st = loop {
        let st = s.state().await?;
        if st["bridge"]["accepted"].as_u64().unwrap_or(0) > 100
            || t0.elapsed() > Duration::from_secs(60)
        {
            break st;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    assert_eq!(st["plant"], "external");
    assert!(
        st["bridge"]["accepted"].as_u64().unwrap_or(0) > 100,
        "{}",
        st["bridge"]
    );
    teach_edit_and_follow(&srv, s, &page, "ur5e", "mujoco").await?;
    let st = s.state().await?;
    eprintln!(
        "BROWSER mujoco over the bridge: {} ticks, missed deadlines {}, bridge {}",
        st["stats"]["ticks"], st["stats"]["missed_deadlines"], st["bridge"]
    );
    page.close().await?;
    eprintln!("BROWSER mujoco plant: {}", m.finish().await?);
    srv.stop().await?;
    Ok(())
}
