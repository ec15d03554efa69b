//! The external-plant bridge (docs/bridge.md) against a real server: a Rust client drives a
//! lockstep session (one tick per state; the commanded torque is Pinocchio's gravity; a
//! measured tool wrench is the operator's push), the
//! Python reference client runs its example loop, and every fault the bridge must survive:
//! wrong token, wrong length, wrong version, NaN, duplicates, reordering, a stranger, a
//! client that stops (hold, fault event, recovery) and a flood from a stranger port.

use serde_json::{Value, json};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vguide_shared::bridge::client::BridgeClient;
use vguide_shared::bridge::{MAX_STATE_BYTES, State, parse_token};
use vguide_tests::{SessionHandle, TestServer};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// An external session and its bridge endpoint (`IP:PORT`) and token.
async fn external(
    srv: &TestServer,
    body: Value,
) -> anyhow::Result<(SessionHandle, String, String)> {
    let r = srv.api().post("/api/v1/sessions", None, &body).await?;
    anyhow::ensure!(r.status.as_u16() == 201, "{}", r.json);
    assert_eq!(r.json["state"]["plant"], "external");
    let b = &r.json["bridge"];
    let endpoint = b["endpoint"].as_str().unwrap_or_default();
    let addr = endpoint
        .strip_prefix("udp://")
        .expect("udp:// endpoint")
        .to_string();
    let s = SessionHandle {
        api: srv.api(),
        id: r.json["id"].as_str().unwrap_or_default().into(),
        token: r.json["operator_token"].as_str().unwrap_or_default().into(),
    };
    Ok((s, addr, b["token"].as_str().unwrap_or_default().into()))
}

/// Waits until the session state satisfies `ok`.
async fn wait_state(s: &SessionHandle, ok: impl Fn(&Value) -> bool) -> anyhow::Result<Value> {
    let t0 = Instant::now();
    loop {
        let st = s.state().await?;
        if ok(&st) {
            return Ok(st);
        }
        anyhow::ensure!(t0.elapsed() < Duration::from_secs(10), "timed out: {st}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// The kinds of a session state's faults, oldest first.
fn fault_kinds(st: &Value) -> Vec<String> {
    st["faults"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|f| f["kind"].as_str().map(String::from))
        .collect()
}

#[derive(serde::Deserialize)]
struct Sample {
    q: Vec<f64>,
    gravity_torque: Vec<f64>,
}

#[derive(serde::Deserialize)]
struct Fixture {
    samples: Vec<Sample>,
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lockstep_session_ticks_once_per_state_and_commands_gravity() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let (s, addr, token) = external(
        &srv,
        json!({ "plant": "external", "clock": "lockstep", "mode": "free" }),
    )
    .await?;
    let fx: Fixture = serde_json::from_str(&std::fs::read_to_string(
        workspace().join("server/tests/fixtures/pinocchio_ur5e.json"),
    )?)?;
    let tick0 = s.state().await?["tick"].as_u64().unwrap_or(0);
    let last = fx.samples[19].q.clone();
    let handle = tokio::task::spawn_blocking(move || -> anyhow::Result<(f64, u64)> {
        let mut c = BridgeClient::connect(addr.as_str(), &token)?;
        let mut worst = 0.0f64;
        let mut last_tick = 0;
        for (k, smp) in fx.samples.iter().take(20).enumerate() {
            // Each state is answered by the tick it ran, in order.
            let cmd = c.exchange(&smp.q, &[0.0; 6], None, Duration::from_secs(2))?;
            assert_eq!(cmd.seq_echo, k as u64 + 1);
            assert!(!cmd.hold() && !cmd.is_wrench());
            assert!(cmd.tick > last_tick);
            last_tick = cmd.tick;
            // At rest, released, free: τ = g(q), Pinocchio's.
            for (a, b) in cmd.tau[..6].iter().zip(&smp.gravity_torque) {
                worst = worst.max((a - b).abs());
            }
        }
        // A force/torque sensor's reading: the operator's push in the state.
        let smp = &fx.samples[19];
        let cmd = c.exchange(
            &smp.q,
            &[0.0; 6],
            Some([5.0, -2.0, 1.0, 0.1, 0.2, 0.3]),
            Duration::from_secs(2),
        )?;
        last_tick = cmd.tick;
        Ok((worst, last_tick))
    });
    let (worst, last_tick) = handle.await??;
    eprintln!("BRIDGE lockstep: τ vs Pinocchio's g(q) worst {worst:.2e} N·m over 20 states");
    assert!(worst < 1e-6, "τ differs from g(q) by {worst} N·m");
    // The server counts a command once `send_to` returned, which can be after the client
    // has read it: wait for the count to catch up (it must reach 21, not pass it).
    let t0 = Instant::now();
    let st = loop {
        let st = s.state().await?;
        if st["bridge"]["commands"].as_u64() >= Some(21) || t0.elapsed() > Duration::from_secs(2) {
            break st;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    };
    assert_eq!(st["tick"].as_u64(), Some(tick0 + 21), "one tick per state");
    assert_eq!(last_tick, tick0 + 21);
    assert_eq!(
        st["operator"]["wrench"],
        json!([5.0, -2.0, 1.0, 0.1, 0.2, 0.3])
    );
    let b = &st["bridge"];
    assert_eq!(
        (b["accepted"].as_u64(), b["commands"].as_u64()),
        (Some(21), Some(21))
    );
    assert_eq!(b["lost"], 0);
    assert!(
        b["client"]
            .as_str()
            .is_some_and(|c| c.starts_with("127.0.0.1:"))
    );
    // The state is the one the plant sent.
    let q: Vec<f64> = serde_json::from_value(st["q"].clone())?;
    assert_eq!(q, last);
    // The simulated arm's operations are refused.
    let r = srv
        .api()
        .post(&s.path("/reset"), Some(&s.token), &json!({}))
        .await?;
    assert_eq!(
        (r.status.as_u16(), r.code()),
        (409, "external_plant"),
        "{}",
        r.json
    );
    let r = srv
        .api()
        .post(&s.path("/step"), Some(&s.token), &json!({ "ticks": 1 }))
        .await?;
    assert_eq!(r.status.as_u16(), 409);
    srv.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_creations_name_their_field() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    for (body, field) in [
        (json!({ "plant": "external", "clock": "manual" }), "clock"),
        (json!({ "clock": "lockstep" }), "clock"),
        (json!({ "command": "wrench" }), "command"),
        (json!({ "bridge_timeout_ms": 50 }), "bridge_timeout_ms"),
        (
            json!({ "plant": "external", "bridge_timeout_ms": 0 }),
            "bridge_timeout_ms",
        ),
        (json!({ "plant": "martian" }), "plant"),
    ] {
        let r = srv.api().post("/api/v1/sessions", None, &body).await?;
        assert_eq!(r.status.as_u16(), 422, "{body}: {}", r.json);
        assert_eq!(r.field(), field, "{body}: {}", r.json);
    }
    srv.stop().await?;
    Ok(())
}

/// Sends raw datagrams from `sock` to `addr`.
fn send(sock: &UdpSocket, addr: &str, bytes: &[u8]) {
    sock.send_to(bytes, addr).expect("send");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_datagrams_are_counted_and_a_silent_client_gets_hold_then_recovers()
-> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let (s, addr, token_hex) = external(
        &srv,
        json!({ "plant": "external", "clock": "lockstep", "bridge_timeout_ms": 50 }),
    )
    .await?;
    let token = parse_token(&token_hex).expect("64 hex digits");
    let q = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0];
    let a = addr.clone();
    tokio::task::spawn_blocking(move || -> anyhow::Result<()> {
        let sock = UdpSocket::bind("127.0.0.1:0")?;
        sock.set_read_timeout(Some(Duration::from_millis(300)))?;
        let mut buf = [0u8; MAX_STATE_BYTES];
        let mut inp = [0u8; 512];
        let mut state = |seq: u64, token: Option<[u8; 32]>| {
            let mut st = State::new(seq, 0, &q, &[0.0; 6]);
            st.token = token;
            let n = st.encode(&mut buf);
            buf[..n].to_vec()
        };
        // A wrong token, then no token at all from a stranger: rejected, no answer.
        send(&sock, &a, &state(1, Some([7; 32])));
        send(&sock, &a, &state(1, None));
        assert!(sock.recv(&mut inp).is_err(), "a stranger got a command");
        // The right token: accepted and answered.
        send(&sock, &a, &state(1, Some(token)));
        sock.recv(&mut inp)?;
        // A wrong length, a wrong version, NaN inside, a duplicate, an older seq.
        let good = state(2, None);
        send(&sock, &a, &good[..good.len() - 3]);
        let mut v2 = good.clone();
        v2[4] = 2;
        send(&sock, &a, &v2);
        let mut nan = good.clone();
        nan[24..32].copy_from_slice(&f64::NAN.to_le_bytes());
        send(&sock, &a, &nan);
        send(&sock, &a, &state(1, None));
        // The next valid one is 5: 2..4 count as lost.
        send(&sock, &a, &state(5, None));
        sock.recv(&mut inp)?;
        send(&sock, &a, &state(4, None));
        Ok(())
    })
    .await??;
    let st = wait_state(&s, |st| st["bridge"]["reordered"] == 1).await?;
    let b = &st["bridge"];
    eprintln!("BRIDGE counters after the bad datagrams: {b}");
    assert_eq!(b["rejected"], 2);
    assert_eq!(b["malformed"], 2, "wrong length and NaN");
    assert_eq!(b["wrong_version"], 1);
    assert_eq!(b["duplicated"], 1);
    assert_eq!(b["lost"], 3);
    assert_eq!(b["accepted"], 2);
    assert_eq!(b["last_seq"], 5);
    // The client has stopped: after 50 ms the session holds, with a fault event.
    let st = wait_state(&s, |st| st["bridge"]["hold"] == true).await?;
    assert_eq!(st["bridge"]["timeouts"], 1);
    let kinds = fault_kinds(&st);
    assert!(kinds.iter().any(|k| k == "bridge_timeout"), "{kinds:?}");
    // States resume (a restarted client on a new port, with its token): the hold ends.
    let a = addr.clone();
    let cmd = tokio::task::spawn_blocking(move || {
        let mut c = BridgeClient::connect(a.as_str(), &token_hex)?;
        c.exchange(&q, &[0.0; 6], None, Duration::from_secs(2))
    })
    .await??;
    assert!(!cmd.hold());
    let st = wait_state(&s, |st| st["bridge"]["hold"] == false).await?;
    let kinds = fault_kinds(&st);
    assert_eq!(
        kinds.last().map(String::as_str),
        Some("bridge_resumed"),
        "{kinds:?}"
    );
    srv.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_realtime_session_keeps_its_client_through_a_stranger_flood() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let (s, addr, token) = external(
        &srv,
        json!({ "plant": "external", "clock": "realtime", "command": "wrench" }),
    )
    .await?;
    let a = addr.clone();
    let flood = std::thread::spawn(move || -> std::io::Result<u64> {
        // ~100 000 datagrams per second for 2 s from another port, with a wrong token.
        let sock = UdpSocket::bind("127.0.0.1:0")?;
        let mut st = State::new(1, 0, &[0.0; 6], &[0.0; 6]);
        st.token = Some([1; 32]);
        let mut buf = [0u8; MAX_STATE_BYTES];
        let n = st.encode(&mut buf);
        let t0 = Instant::now();
        let mut sent = 0u64;
        while t0.elapsed() < Duration::from_secs(2) {
            for _ in 0..100 {
                if sock.send_to(&buf[..n], a.as_str()).is_ok() {
                    sent += 1;
                }
            }
            let due = Duration::from_micros(sent * 10);
            if let Some(wait) = due.checked_sub(t0.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        Ok(sent)
    });
    let client =
        tokio::task::spawn_blocking(move || -> anyhow::Result<(usize, usize, Vec<f64>)> {
            let mut c = BridgeClient::connect(addr.as_str(), &token)?;
            let (mut ok, mut timeouts, mut rtt_us) = (0, 0, Vec::new());
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_millis(2500) {
                let t = Instant::now();
                match c.exchange(
                    &[0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
                    &[0.0; 6],
                    None,
                    Duration::from_millis(20),
                ) {
                    Ok(cmd) => {
                        assert!(cmd.is_wrench());
                        ok += 1;
                        rtt_us.push(t.elapsed().as_secs_f64() * 1e6);
                    }
                    Err(_) => timeouts += 1,
                }
                std::thread::sleep(Duration::from_micros(500));
            }
            Ok((ok, timeouts, rtt_us))
        });
    let sent = flood.join().expect("flood thread")?;
    let (ok, timeouts, mut rtt) = client.await??;
    rtt.sort_by(f64::total_cmp);
    let st = s.state().await?;
    let b = &st["bridge"];
    let stats = &st["stats"];
    eprintln!(
        "BRIDGE flood: {sent} stranger datagrams in 2 s, {} rejected; client {ok} commands, \
         {timeouts} timeouts, realtime round trip p50 {:.0} µs p99 {:.0} µs; missed deadlines \
         {} of {} ticks",
        b["rejected"],
        rtt[rtt.len() / 2],
        rtt[rtt.len() * 99 / 100],
        stats["missed_deadlines"],
        stats["ticks"]
    );
    assert!(sent > 100_000, "the flood sent only {sent}");
    assert!(b["rejected"].as_u64().unwrap_or(0) > sent / 2, "{b}");
    // Debug build, flood, client and server on CI's 2 cores: the loop must keep serving its
    // client (release-build deadline figures under a flood are in the README).
    assert!(ok > 200, "the client got {ok} commands through the flood");
    assert!(timeouts * 4 < ok, "{timeouts} timeouts vs {ok} commands");
    assert!(b["client"].as_str().is_some());
    srv.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_python_reference_client_runs_its_example_loop() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let (s, addr, token) =
        external(&srv, json!({ "plant": "external", "clock": "lockstep" })).await?;
    let out = tokio::process::Command::new("python3")
        .arg(workspace().join("tests/bridge/example_loop.py"))
        .args(["--endpoint", &format!("udp://{addr}"), "--token", &token])
        .args(["--joints", "6", "--steps", "300"])
        .args(["--q0", "0", "-1.57", "1.57", "-1.57", "-1.57", "0"])
        .output()
        .await?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_str(stdout.lines().last().unwrap_or("{}"))?;
    eprintln!("BRIDGE python example loop: {report}");
    assert_eq!(report["steps"], 300);
    assert_eq!(report["commands"], 300);
    let st = s.state().await?;
    assert_eq!(st["bridge"]["accepted"], 300);
    srv.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_that_comes_back_elsewhere_is_not_sprung_back() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let (s, addr, token) = external(
        &srv,
        json!({ "plant": "external", "clock": "lockstep", "command": "wrench",
                "mode": "free", "bridge_timeout_ms": 50 }),
    )
    .await?;
    let q0 = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0];
    let mut q1 = q0;
    q1[0] += 0.15;
    // Where the tool is at q1 and at q0 (the state shows the pose of the last state sent).
    let (a, t) = (addr.clone(), token.clone());
    let mut c =
        tokio::task::spawn_blocking(move || BridgeClient::connect(a.as_str(), &t)).await??;
    let mut poses = Vec::new();
    for q in [q1, q0] {
        c = tokio::task::spawn_blocking(move || {
            c.exchange(&q, &[0.0; 6], None, Duration::from_secs(2))
                .map(|_| c)
        })
        .await??;
        poses.push(s.state().await?["tool"].clone());
    }
    // A guide from the tool at q0 to the tool at q1; followed in `guided`.
    let mid: Vec<f64> = (0..3)
        .map(|k| {
            0.5 * (poses[0]["position"][k].as_f64().unwrap_or(0.0)
                + poses[1]["position"][k].as_f64().unwrap_or(0.0))
        })
        .collect();
    let kps = json!([
        poses[1],
        { "position": mid, "orientation": poses[1]["orientation"] },
        poses[0],
    ]);
    let g = srv.api().create_guide("q0 to q1", &kps).await?;
    s.attach(g["id"].as_i64().unwrap_or(0), None).await?;
    s.mode("guided").await?;
    // The robot at q0 under the guide, then silent: hold.
    let c = tokio::task::spawn_blocking(move || -> anyhow::Result<f64> {
        let mut worst = 0.0f64;
        for _ in 0..50 {
            let cmd = c.exchange(&q0, &[0.0; 6], None, Duration::from_secs(2))?;
            worst = worst.max(cmd.wrench[..3].iter().map(|f| f * f).sum::<f64>().sqrt());
        }
        Ok(worst)
    })
    .await??;
    assert!(c < 5.0, "on the guide at q0 the guide pushes {c} N");
    let st = wait_state(&s, |st| st["bridge"]["hold"] == true).await?;
    assert_eq!(st["mode"], "guided");
    // It comes back (a restarted driver) at q1, on the guide 7 cm further along: the guide
    // takes it where it is rather than springing it back to where its mechanism was.
    let forces = tokio::task::spawn_blocking(move || -> anyhow::Result<Vec<f64>> {
        let mut c = BridgeClient::connect(addr.as_str(), &token)?;
        let mut out = Vec::new();
        for _ in 0..20 {
            let cmd = c.exchange(&q1, &[0.0; 6], None, Duration::from_secs(2))?;
            assert!(!cmd.hold());
            out.push(cmd.wrench[..3].iter().map(|f| f * f).sum::<f64>().sqrt());
        }
        Ok(out)
    })
    .await??;
    let worst = forces.iter().copied().fold(0.0, f64::max);
    eprintln!("BRIDGE back at q1 after a hold: guide force ≤ {worst:.3} N over 20 ticks");
    assert!(
        worst < 5.0,
        "the guide sprang the tool back with {worst} N: {forces:?}"
    );
    srv.stop().await?;
    Ok(())
}
