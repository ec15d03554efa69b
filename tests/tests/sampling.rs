//! Continuous sampling as a person uses it: one start/stop control whose state is visible,
//! letting go stops it, and the key points it makes have a sane density (issue: teaching in
//! the browser, item 5).

use serde_json::json;
use vguide_tests::{TestServer, arr, distance_to_polyline};

#[tokio::test]
async fn release_stops_sampling_and_samples_are_decimated() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let st = s.state().await?;
    let start = arr::<3>(&st["tool"]["position"]);
    // The viewer's hand holds the orientation the tool had at the press (a translation drag
    // does not turn the wrist). Bring the tool under the hand, then sample every 20 ms.
    let grasp = Some(arr::<4>(&st["tool"]["orientation"]));
    s.hand(start, grasp).await?;
    s.step(500).await?;
    let rec = s.record(Some(&json!({ "sample_period_s": 0.02 }))).await?;
    assert_eq!(rec["sampling"], true);
    // Drag 20 cm along y over 4 s.
    let line: Vec<[f64; 3]> = (0..=200)
        .map(|k| [start[0], start[1] + 0.2 * k as f64 / 200.0, start[2]])
        .collect();
    for p in line.iter().step_by(2) {
        s.hand(*p, grasp).await?;
        s.step(40).await?;
    }
    s.step(300).await?;
    let st = s.state().await?;
    let n_before = st["recording"]["points"].as_array().unwrap().len();
    assert!(n_before > 50, "{n_before} samples");
    assert_eq!(st["recording"]["sampling"], true);
    // Letting go stops sampling: the arm settling afterwards is not recorded.
    let st = s.release().await?;
    assert_eq!(st["recording"]["sampling"], false, "{}", st["recording"]);
    s.step(1000).await?;
    let st = s.state().await?;
    let n_after = st["recording"]["points"].as_array().unwrap().len();
    assert!(
        n_after <= n_before + 2,
        "sampling went on after release: {n_before} → {n_after}"
    );
    // Stopping again is a clear 409; recording again with a period resumes.
    let r = api
        .post(&s.path("/record/stop"), Some(&s.token), &json!({}))
        .await?;
    assert_eq!(r.status, 409);
    assert_eq!(r.code(), "not_sampling");
    let rec = s.record(Some(&json!({ "sample_period_s": 0.02 }))).await?;
    assert_eq!(rec["sampling"], true);
    let r = api
        .post(&s.path("/record/stop"), Some(&s.token), &json!({}))
        .await?;
    assert_eq!(r.status, 200);
    assert_eq!(r.json["sampling"], false);
    // Finish: the samples become a handful of key points on the dragged line.
    let v = s.finish(Some(&json!({ "name": "sampled line" }))).await?;
    let kps = v["key_points"].as_array().unwrap();
    assert!(
        (2..=10).contains(&kps.len()),
        "{} key points from {n_after} samples",
        kps.len()
    );
    for kp in kps {
        let d = distance_to_polyline(arr::<3>(&kp["position"]), &line);
        assert!(d < 0.004, "key point {d} m off the dragged line");
    }
    Ok(())
}
