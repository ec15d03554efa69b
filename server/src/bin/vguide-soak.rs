//! Real-time soak: N realtime sessions (guided mode, an operator pushing) for T seconds on the
//! runtime's worker threads → missed-deadline fraction, lateness p50/p99/max, tick time, CPU.
//!
//! `cargo run --release -p vguide-server --bin vguide-soak -- --sessions 64 --seconds 20`
//! `--workers N` sets the worker threads (default: one per core); `--thread-per-session`
//! runs one OS thread per session instead, for comparison.

use anyhow::{Context, Result, bail};
use nalgebra::Vector6;
use std::sync::Arc;
use std::time::{Duration, Instant};
use vguide_server::control::{ActiveGuide, OperatorAction};
use vguide_server::robot::{RobotModel, UR5E_HOME_Q};
use vguide_server::rt::{Command, Runtime, SessionCore, SessionShared};
use vguide_shared::XSpline;
use vguide_shared::protocol::{Gains, GuideRef, Mode};

struct Args {
    sessions: usize,
    seconds: f64,
    workers: usize,
    thread_per_session: bool,
}

fn parse() -> Result<Args> {
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let mut a = Args {
        sessions: 64,
        seconds: 10.0,
        workers: cores,
        thread_per_session: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = |name: &str| it.next().with_context(|| format!("{name} needs a value"));
        match flag.as_str() {
            "--sessions" => a.sessions = value("--sessions")?.parse()?,
            "--seconds" => a.seconds = value("--seconds")?.parse()?,
            "--workers" => a.workers = value("--workers")?.parse()?,
            "--thread-per-session" => a.thread_per_session = true,
            other => bail!("unknown flag {other}"),
        }
    }
    if a.thread_per_session {
        a.workers = a.sessions;
    }
    Ok(a)
}

/// CPU time of this process (user + system), from /proc/self/stat (clock ticks of 10 ms).
fn cpu_time() -> Result<Duration> {
    let stat = std::fs::read_to_string("/proc/self/stat")?;
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .context("stat format")?
        .1
        .split_whitespace()
        .collect();
    let ticks: u64 = fields[11].parse::<u64>()? + fields[12].parse::<u64>()?;
    Ok(Duration::from_millis(ticks * 10))
}

/// The machine's floor: a thread doing nothing but sleeping to 1 kHz deadlines (the workers'
/// clock and timer slack), measured before the soak. On a virtual machine whose vCPUs the host
/// preempts, this alone misses deadlines; the soak's figures are to be read against it.
fn floor(seconds: f64) -> (u64, u64, f64) {
    use vguide_server::rt::{Clock, PERIOD_NS, RealClock};
    std::thread::spawn(move || {
        vguide_server::tune_current_thread();
        let mut clock = RealClock::default();
        let n = (seconds * 1000.0) as u64;
        let (mut missed, mut worst) = (0, 0u64);
        for k in 1..=n {
            clock.sleep_until_ns(k * PERIOD_NS);
            let late = clock.now_ns().saturating_sub(k * PERIOD_NS);
            worst = worst.max(late);
            if late > PERIOD_NS {
                missed += 1;
            }
        }
        (n, missed, worst as f64 / 1e3)
    })
    .join()
    .unwrap_or((0, 0, 0.0))
}

fn main() -> Result<()> {
    let args = parse()?;
    let (n, floor_missed, floor_max) = floor(3.0);
    println!(
        "floor: a bare 1 kHz sleep loop missed {floor_missed} of {n} deadlines ({:.3} %), max lateness {floor_max:.0} µs",
        100.0 * floor_missed as f64 / n as f64
    );
    let model = Arc::new(RobotModel::ur5e());
    let guide = Arc::new(ActiveGuide {
        guide: GuideRef { id: 1, version: 1 },
        spline: XSpline::new(&vguide_server::scenario::home_arc_guide(
            &model,
            &UR5E_HOME_Q,
        ))?,
    });
    let per_worker = args.sessions.div_ceil(args.workers);
    let runtime = Runtime::start(args.workers, per_worker)?;
    let mut shared = Vec::new();
    for _ in 0..args.sessions {
        let s = SessionShared::new();
        let core = SessionCore::new(model.clone(), Gains::default(), UR5E_HOME_Q, s.clone());
        s.send(Command::SetGuide(Some(guide.clone())))
            .ok()
            .context("queue")?;
        s.send(Command::SetMode(Mode::Guided))
            .ok()
            .context("queue")?;
        runtime.add(Box::new(core)).ok().context("runtime full")?;
        shared.push(s);
    }
    // Warm up, then measure from a clean baseline.
    std::thread::sleep(Duration::from_millis(500));
    let base: Vec<_> = shared.iter().map(|s| s.snapshot().stats).collect();
    let cpu0 = cpu_time()?;
    let t0 = Instant::now();
    let mut k = 0u64;
    while t0.elapsed().as_secs_f64() < args.seconds {
        // Every 100 ms each operator changes its push (a person moving the tool).
        for (i, s) in shared.iter().enumerate() {
            let phase = (k as f64 * 0.1 + i as f64).sin();
            let w = Vector6::new(10.0 * phase, 5.0 * (1.0 - phase), 0.0, 0.0, 0.0, 0.0);
            let _ = s.send(Command::SetOperator(OperatorAction::Wrench(w)));
        }
        k += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    let wall = t0.elapsed();
    let cpu = cpu_time()? - cpu0;
    let snaps: Vec<_> = shared.iter().map(|s| s.snapshot()).collect();
    let mut ticks = 0u64;
    let mut missed = 0u64;
    let mut lat_p50 = Vec::new();
    let (mut lat_p99, mut lat_max, mut tick_p99) = (0.0f64, 0.0f64, 0.0f64);
    let mut tick_p50 = Vec::new();
    let mut faults = 0;
    for (s, b) in snaps.iter().zip(&base) {
        ticks += s.stats.ticks - b.ticks;
        missed += s.stats.missed_deadlines - b.missed_deadlines;
        lat_p50.push(s.stats.lateness_us.p50);
        lat_p99 = lat_p99.max(s.stats.lateness_us.p99);
        lat_max = lat_max.max(s.stats.lateness_us.max);
        tick_p50.push(s.stats.tick_us.p50);
        tick_p99 = tick_p99.max(s.stats.tick_us.p99);
        faults += s.fault_count;
    }
    lat_p50.sort_by(f64::total_cmp);
    tick_p50.sort_by(f64::total_cmp);
    let expected = args.sessions as f64 * wall.as_secs_f64() * 1000.0;
    println!(
        "soak: {} sessions on {} {} for {:.1} s",
        args.sessions,
        args.workers,
        if args.thread_per_session {
            "threads (one per session)"
        } else {
            "worker threads"
        },
        wall.as_secs_f64()
    );
    println!(
        "  ticks {ticks} ({:.2} % of 1 kHz real time), missed deadlines {missed} ({:.4} %)",
        100.0 * ticks as f64 / expected,
        100.0 * missed as f64 / ticks.max(1) as f64
    );
    println!(
        "  lateness µs: median session p50 {:.1}, worst session p99 {:.1}, max {:.1}",
        lat_p50[lat_p50.len() / 2],
        lat_p99,
        lat_max
    );
    println!(
        "  tick µs: median session p50 {:.2}, worst session p99 {:.2}",
        tick_p50[tick_p50.len() / 2],
        tick_p99
    );
    println!(
        "  CPU {:.2} s over {:.2} s wall = {:.0} % of one core; faults {faults}",
        cpu.as_secs_f64(),
        wall.as_secs_f64(),
        100.0 * cpu.as_secs_f64() / wall.as_secs_f64()
    );
    drop(runtime);
    Ok(())
}
