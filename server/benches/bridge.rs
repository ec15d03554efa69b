//! The external-plant bridge on loopback (docs/bridge.md), in-process server side and the
//! std-only Rust client: round trip (state sent → its command received) p50/p99/max in
//! lockstep and in realtime, lockstep exchanges per second, the realtime loop's missed
//! deadlines, alone and under a flood of 100 000 stranger datagrams per second; and, with
//! `VGUIDE_MUJOCO_PYTHON` set, lockstep ticks per second with MuJoCo as the plant
//! (`tests/bridge/mujoco_plant.py`). Prints one `BRIDGE` line per case; not criterion (it
//! reports medians only, these need tails).
//!
//! `VGUIDE_MUJOCO_PYTHON=target/venv-mujoco/bin/python cargo bench -p vguide-server --bench bridge`

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use vguide_server::bridge::{Bridge, BridgeClock, BridgeConfig};
use vguide_server::robot::{RobotModel, UR5E_HOME_Q};
use vguide_server::rt::{SessionCore, SessionShared};
use vguide_shared::bridge::client::BridgeClient;
use vguide_shared::bridge::{MAX_STATE_BYTES, State};
use vguide_shared::protocol::{BridgeCommandKind, Gains};

const TOKEN_HEX: &str = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";

fn bridge(clock: BridgeClock) -> (Bridge, Arc<SessionShared>) {
    let shared = SessionShared::new();
    let core = Box::new(SessionCore::new_external(
        Arc::new(RobotModel::ur5e()),
        Gains::default(),
        UR5E_HOME_Q,
        shared.clone(),
        BridgeCommandKind::JointTorque,
    ));
    let b = Bridge::spawn(
        core,
        BridgeConfig {
            bind_ip: std::net::Ipv4Addr::LOCALHOST.into(),
            clock,
            command: BridgeCommandKind::JointTorque,
            timeout_ms: 20,
            token: vguide_shared::bridge::parse_token(TOKEN_HEX).expect("hex"),
        },
    )
    .expect("bridge socket");
    (b, shared)
}

fn percentile(sorted_us: &[f64], p: f64) -> f64 {
    sorted_us[((sorted_us.len() - 1) as f64 * p).round() as usize]
}

/// Sends ~100 000 wrong-token states per second to `addr` until `stop`.
fn flood(addr: std::net::SocketAddr, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let sock = UdpSocket::bind("127.0.0.1:0").expect("flood socket");
        let mut st = State::new(1, 0, &UR5E_HOME_Q[..6], &[0.0; 6]);
        st.token = Some([1; 32]);
        let mut buf = [0u8; MAX_STATE_BYTES];
        let n = st.encode(&mut buf);
        let t0 = Instant::now();
        let mut sent = 0u64;
        while !stop.load(Ordering::Relaxed) {
            for _ in 0..100 {
                sent += u64::from(sock.send_to(&buf[..n], addr).is_ok());
            }
            if let Some(wait) = Duration::from_micros(sent * 10).checked_sub(t0.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        sent
    })
}

/// `n` exchanges, one every `period` (none: back to back); the sorted round trips, µs.
fn exchanges(c: &mut BridgeClient, n: usize, period: Option<Duration>) -> (Vec<f64>, usize, f64) {
    let q = &UR5E_HOME_Q[..6];
    let mut rtt_us = Vec::with_capacity(n);
    let mut timeouts = 0;
    let t0 = Instant::now();
    for k in 0..n {
        let t = Instant::now();
        match c.exchange(q, &[0.0; 6], None, Duration::from_millis(20)) {
            Ok(_) => rtt_us.push(t.elapsed().as_secs_f64() * 1e6),
            Err(_) => timeouts += 1,
        }
        if let Some(p) = period
            && let Some(wait) = (p * (k as u32 + 1)).checked_sub(t0.elapsed())
        {
            std::thread::sleep(wait);
        }
    }
    let per_s = n as f64 / t0.elapsed().as_secs_f64();
    rtt_us.sort_by(f64::total_cmp);
    (rtt_us, timeouts, per_s)
}

fn report(case: &str, rtt_us: &[f64], timeouts: usize, per_s: f64, shared: &SessionShared) {
    let t = shared.timing_counters();
    println!(
        "BRIDGE {case}: round trip p50 {:.1} µs, p99 {:.1} µs, max {:.0} µs; {per_s:.0} \
         exchanges/s; {timeouts} timeouts; ticks {}, missed deadlines {} ({:.3} %)",
        percentile(rtt_us, 0.5),
        percentile(rtt_us, 0.99),
        rtt_us.last().copied().unwrap_or(f64::NAN),
        t.ticks,
        t.missed,
        100.0 * t.missed as f64 / t.ticks.max(1) as f64
    );
}

/// Lockstep with MuJoCo stepping as fast as the bridge answers, `steps` steps.
fn mujoco_lockstep(python: &str, steps: usize) {
    let (b, shared) = bridge(BridgeClock::Lockstep);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let robot = vguide_server::robot::catalogue::Robots::builtin()
        .default_robot()
        .info(true);
    let robot_json =
        std::env::temp_dir().join(format!("vguide-bench-robot-{}.json", std::process::id()));
    std::fs::write(&robot_json, serde_json::to_vec(&robot).expect("json")).expect("robot json");
    let out = std::process::Command::new(python)
        .arg(root.join("tests/bridge/mujoco_plant.py"))
        .args([
            "--endpoint",
            &format!("udp://{}", b.endpoint),
            "--token",
            TOKEN_HEX,
        ])
        .arg("--robot-json")
        .arg(&robot_json)
        .arg("--urdf")
        .arg(root.join("server/robots/ur5e.urdf"))
        .args(["--max-steps", &steps.to_string()])
        .output()
        .expect("mujoco_plant.py");
    let _ = std::fs::remove_file(&robot_json);
    let report: serde_json::Value = serde_json::from_slice(
        out.stdout
            .rsplit(|&c| c == b'\n')
            .find(|l| !l.is_empty())
            .unwrap_or(b"{}"),
    )
    .unwrap_or_default();
    let t = shared.timing_counters();
    println!(
        "BRIDGE lockstep with MuJoCo (Python, {} steps): {:.0} ticks/s; server tick mean {:.1} µs",
        report["steps"],
        report["steps_per_s"].as_f64().unwrap_or(f64::NAN),
        t.sum_ns as f64 / t.ticks.max(1) as f64 / 1e3
    );
    shared.request_stop();
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` passes nothing: run briefly.
    let quick = !std::env::args().any(|a| a == "--bench");
    let scale = if quick { 20 } else { 1 };

    let (b, shared) = bridge(BridgeClock::Lockstep);
    let mut c = BridgeClient::connect(b.endpoint, TOKEN_HEX).expect("client");
    exchanges(&mut c, 2000 / scale, None);
    let (rtt, timeouts, per_s) = exchanges(&mut c, 100_000 / scale, None);
    report("lockstep, back to back", &rtt, timeouts, per_s, &shared);
    shared.request_stop();

    for flooded in [false, true] {
        let (b, shared) = bridge(BridgeClock::Realtime);
        let mut c = BridgeClient::connect(b.endpoint, TOKEN_HEX).expect("client");
        let stop = Arc::new(AtomicBool::new(false));
        let f = flooded.then(|| flood(b.endpoint, stop.clone()));
        let (rtt, timeouts, per_s) =
            exchanges(&mut c, 10_000 / scale, Some(Duration::from_millis(1)));
        stop.store(true, Ordering::Relaxed);
        let case = match f.map(|h| h.join().unwrap_or(0)) {
            Some(sent) => format!("realtime at 1 kHz, {sent} stranger datagrams meanwhile"),
            None => "realtime at 1 kHz".into(),
        };
        report(&case, &rtt, timeouts, per_s, &shared);
        println!("BRIDGE   counters: {:?}", b.status());
        shared.request_stop();
    }
    match std::env::var("VGUIDE_MUJOCO_PYTHON") {
        Ok(python) => mujoco_lockstep(&python, 50_000 / scale),
        Err(_) => println!("BRIDGE (set VGUIDE_MUJOCO_PYTHON to time lockstep with MuJoCo)"),
    }
}
