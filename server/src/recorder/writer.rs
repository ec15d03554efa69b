//! A session recording's writer thread (docs/recordings.md): drains the real-time tap every
//! 20 ms and the session's events, writes them as MCAP (zstd chunks, closed every second so a
//! killed server leaves a file readable up to the last second), and stops on request, at the
//! duration or disk limits, or when the session ends. All file I/O is here, on its own OS
//! thread; the 1 kHz loop only pushes into the tap.

use super::channels::{self, CHANNELS};
use super::store::{RecordingFiles, write_sidecar};
use crate::rt::{Command, RecordTap, Snapshot};
use crate::session::Session;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::broadcast::error::TryRecvError;
use tokio::sync::{broadcast, watch};
use vguide_shared::protocol::{
    GuideRef, GuideVersion, ServerMessage, SessionRecordingInfo, SessionRecordingStatus,
    SessionRecordingStop,
};

/// How often the writer drains the tap.
const DRAIN_PERIOD: Duration = Duration::from_millis(20);
/// How often the current chunk is closed and the file flushed.
const FLUSH_PERIOD: Duration = Duration::from_secs(1);

/// What a running recording shares with the REST side.
pub struct Live {
    /// The listing entry, kept current by the writer (size, duration, messages).
    pub info: Mutex<SessionRecordingInfo>,
    /// Set by `stop`: the writer finishes at its next drain.
    pub stop: AtomicBool,
    /// The final entry, once the file is closed.
    pub done: watch::Receiver<Option<SessionRecordingInfo>>,
}

/// Everything the thread needs.
pub struct Job {
    pub session: Arc<Session>,
    pub tap: Arc<RecordTap>,
    pub guide: Option<Arc<GuideVersion>>,
    pub files: RecordingFiles,
    pub max_duration_s: f64,
    /// Bytes the other recordings take, and the budget for all of them.
    pub others_bytes: u64,
    pub budget_bytes: u64,
    /// Unix ns of session time `t0_s`.
    pub start_unix_ns: u64,
    pub t0_s: f64,
    /// The session's snapshot when the recording started (events are changes from it).
    pub start: Snapshot,
}

/// Starts the writer thread for `job`; `live` is what the REST side sees of it.
pub fn spawn(
    job: Job,
    events: broadcast::Receiver<ServerMessage>,
    info: SessionRecordingInfo,
) -> std::io::Result<Arc<Live>> {
    let (done_tx, done) = watch::channel(None);
    let live = Arc::new(Live {
        info: Mutex::new(info),
        stop: AtomicBool::new(false),
        done,
    });
    let l = live.clone();
    let name = format!("vguide-rec-{}", &job.files.id[..8.min(job.files.id.len())]);
    std::thread::Builder::new().name(name).spawn(move || {
        let (session, tap) = (job.session.clone(), job.tap.clone());
        let final_info = run(job, events, &l);
        session.set_session_recording(None);
        let _ = done_tx.send(Some(final_info));
        // The last reference to the tap is dropped here, once the core has let go of it, so
        // the real-time thread never frees the queue. A manual-clock session lets go at its
        // next step; one that is not stepped again is waited for 10 s.
        let t = Instant::now();
        while tap.attached()
            && !session.shared.is_stopped()
            && t.elapsed() < Duration::from_secs(10)
        {
            std::thread::sleep(Duration::from_millis(5));
        }
    })?;
    Ok(live)
}

/// One open MCAP file with its channels.
struct Out {
    w: mcap::Writer<BufWriter<std::fs::File>>,
    channel: BTreeMap<&'static str, u16>,
    sequence: u32,
}

impl Out {
    fn open(path: &std::path::Path) -> Result<Self, String> {
        let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut w = mcap::WriteOptions::new()
            .library(concat!("vguide ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(4 << 20))
            .create(BufWriter::new(file))
            .map_err(|e| e.to_string())?;
        let mut channel = BTreeMap::new();
        for (topic, schema_name) in CHANNELS {
            let schema = channels::schema(schema_name).unwrap_or(json!({}));
            let data = serde_json::to_vec(&schema).map_err(|e| e.to_string())?;
            let sid = w
                .add_schema(schema_name, "jsonschema", &data)
                .map_err(|e| e.to_string())?;
            let cid = w
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(|e| e.to_string())?;
            channel.insert(topic, cid);
        }
        Ok(Self {
            w,
            channel,
            sequence: 0,
        })
    }

    fn write(&mut self, topic: &str, log_time_ns: u64, msg: &Value) -> Result<(), String> {
        let data = serde_json::to_vec(msg).map_err(|e| e.to_string())?;
        let header = mcap::records::MessageHeader {
            channel_id: self.channel[topic],
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.w
            .write_to_known_channel(&header, &data)
            .map_err(|e| e.to_string())
    }
}

/// The writer's running state.
struct Run<'a> {
    job: &'a Job,
    out: Out,
    names: Vec<String>,
    dof: usize,
    last_ns: u64,
    last_tick: u64,
    last_time_s: f64,
    messages: u64,
    guides: Vec<GuideRef>,
    /// What the snapshot events are derived from (as the WebSocket does): the last mode and
    /// the faults seen.
    mode: Option<vguide_shared::protocol::Mode>,
    faults_seen: u64,
}

impl Run<'_> {
    fn ns(&self, time_s: f64) -> u64 {
        let dt = ((time_s - self.job.t0_s).max(0.0) * 1e9).round() as u64;
        self.job.start_unix_ns.saturating_add(dt)
    }

    fn snapshot(&mut self, snap: &Snapshot) -> Result<(), String> {
        let ns = self.ns(snap.time_s);
        let state = self.job.session.state(snap);
        self.out
            .write("/tf", ns, &channels::frame_transforms(ns, snap, self.dof))?;
        let state_json = serde_json::to_value(&state).map_err(|e| e.to_string())?;
        self.out.write("/state", ns, &state_json)?;
        self.out.write(
            "/joint_states",
            ns,
            &channels::joint_state(ns, &self.names, &state),
        )?;
        if let Some(g) = snap.guide
            && self.guides.last() != Some(&g)
        {
            self.guides.push(g);
        }
        (self.last_ns, self.last_tick, self.last_time_s) = (ns, snap.tick, snap.time_s);
        self.messages += 1;
        if self.mode.replace(snap.mode).is_some_and(|m| m != snap.mode) {
            self.event(
                serde_json::to_value(ServerMessage::ModeChanged { mode: snap.mode })
                    .map_err(|e| e.to_string())?,
            )?;
        }
        if snap.fault_count > self.faults_seen {
            let new = (snap.fault_count - self.faults_seen) as usize;
            for fault in snap.fault_list().into_iter().rev().take(new).rev() {
                let e = serde_json::to_value(ServerMessage::Fault { fault })
                    .map_err(|e| e.to_string())?;
                self.event(e)?;
            }
            self.faults_seen = snap.fault_count;
        }
        Ok(())
    }

    fn event(&mut self, body: Value) -> Result<(), String> {
        let e = channels::event(self.last_tick, self.last_time_s, body);
        self.out.write("/events", self.last_ns, &e)
    }

    fn server_event(&mut self, msg: &ServerMessage) -> Result<(), String> {
        if let ServerMessage::GuideChanged { guide } = msg {
            let scene = channels::guide_scene(self.last_ns, guide.as_ref());
            self.out.write("/guide", self.last_ns, &scene)?;
        }
        let body = serde_json::to_value(msg).map_err(|e| e.to_string())?;
        self.event(body)
    }
}

/// The thread's body: returns the final listing entry (also written beside the file).
fn run(job: Job, events: broadcast::Receiver<ServerMessage>, live: &Live) -> SessionRecordingInfo {
    let mut info = live.info.lock().unwrap_or_else(|p| p.into_inner()).clone();
    let (reason, error) = match write_all(&job, events, live) {
        Ok(reason) => (reason, None),
        Err(e) => {
            tracing::error!(recording = %job.files.id, error = %e, "session recording failed");
            (SessionRecordingStop::WriteFailed, Some(e))
        }
    };
    // The core lets go of the tap (a no-op if the session is gone).
    let _ = job.session.send(Command::StopRecording);
    {
        let cur = live.info.lock().unwrap_or_else(|p| p.into_inner());
        info.duration_s = cur.duration_s;
        info.messages = cur.messages;
        info.guide_versions = cur.guide_versions.clone();
    }
    info.size_bytes = std::fs::metadata(&job.files.mcap).map_or(0, |m| m.len());
    info.dropped = job.tap.dropped();
    info.status = SessionRecordingStatus::Complete;
    info.stop_reason = Some(reason);
    info.error = error;
    if let Err(e) = write_sidecar(&job.files.sidecar, &info) {
        tracing::error!(recording = %job.files.id, error = %e, "could not write the recording's listing");
    }
    *live.info.lock().unwrap_or_else(|p| p.into_inner()) = info.clone();
    info
}

fn write_all(
    job: &Job,
    mut events: broadcast::Receiver<ServerMessage>,
    live: &Live,
) -> Result<SessionRecordingStop, String> {
    let dof = job.session.robot.model.dof();
    let mut run = Run {
        job,
        out: Out::open(&job.files.mcap)?,
        names: job
            .session
            .robot
            .model
            .joints
            .iter()
            .map(|j| j.name.clone())
            .collect(),
        dof,
        last_ns: job.start_unix_ns,
        last_tick: 0,
        last_time_s: job.t0_s,
        messages: 0,
        guides: Vec::new(),
        mode: Some(job.start.mode),
        faults_seen: job.start.fault_count,
    };
    // What a viewer is told when it connects (`hello`, never with control): a replay sets
    // its scene up from it (docs/recordings.md, "Replay").
    let hello = ServerMessage::Hello {
        protocol_version: vguide_shared::protocol::PROTOCOL_VERSION,
        session: job.session.id.clone(),
        can_control: false,
        rate_hz: live.info.lock().unwrap_or_else(|p| p.into_inner()).rate_hz,
        robot: job.session.robot.description.clone(),
        guide: job.guide.as_deref().cloned(),
        scenario: job.session.scenario.as_ref().map(|sc| sc.name.clone()),
    };
    run.event(json!({ "type": "recording_started", "recording": job.files.id, "hello": hello }))?;
    let scene = channels::guide_scene(job.start_unix_ns, job.guide.as_deref());
    run.out.write("/guide", job.start_unix_ns, &scene)?;
    let mut buf: Vec<Snapshot> = Vec::with_capacity(crate::rt::TAP_QUEUE);
    let mut last_flush = Instant::now();
    let reason = loop {
        std::thread::sleep(DRAIN_PERIOD);
        let session_gone = job.session.shared.stop_requested() || job.session.shared.is_stopped();
        drain(&mut run, &mut buf, &mut events)?;
        let duration_s = run.last_time_s - job.t0_s;
        let size = std::fs::metadata(&job.files.mcap).map_or(0, |m| m.len());
        {
            let mut i = live.info.lock().unwrap_or_else(|p| p.into_inner());
            i.duration_s = duration_s;
            i.messages = run.messages;
            i.size_bytes = size;
            i.dropped = job.tap.dropped();
            i.guide_versions = run.guides.clone();
        }
        if last_flush.elapsed() >= FLUSH_PERIOD {
            run.out.w.flush().map_err(|e| e.to_string())?;
            last_flush = Instant::now();
        }
        if live.stop.load(Ordering::Acquire) {
            break SessionRecordingStop::Requested;
        }
        if session_gone {
            break SessionRecordingStop::SessionEnded;
        }
        if duration_s >= job.max_duration_s {
            break SessionRecordingStop::MaxDuration;
        }
        if job.others_bytes + size >= job.budget_bytes {
            break SessionRecordingStop::Budget;
        }
    };
    // Everything the core queued before the stop (later snapshots are not this recording's).
    drain(&mut run, &mut buf, &mut events)?;
    {
        let mut i = live.info.lock().unwrap_or_else(|p| p.into_inner());
        i.duration_s = run.last_time_s - job.t0_s;
        i.messages = run.messages;
        i.guide_versions = run.guides.clone();
    }
    run.event(
        json!({ "type": "recording_stopped", "recording": job.files.id,
                      "reason": reason, "dropped": job.tap.dropped() }),
    )?;
    run.out.w.finish().map_err(|e| e.to_string())?;
    Ok(reason)
}

/// Writes the queued snapshots, then the events that arrived meanwhile.
fn drain(
    run: &mut Run<'_>,
    buf: &mut Vec<Snapshot>,
    events: &mut broadcast::Receiver<ServerMessage>,
) -> Result<(), String> {
    buf.clear();
    run.job.tap.drain(buf);
    for snap in buf.iter() {
        run.snapshot(snap)?;
    }
    loop {
        match events.try_recv() {
            Ok(ServerMessage::State { .. }) => {}
            Ok(msg) => run.server_event(&msg)?,
            Err(TryRecvError::Lagged(n)) => {
                run.event(json!({ "type": "events_lost", "count": n }))?;
            }
            Err(TryRecvError::Empty | TryRecvError::Closed) => return Ok(()),
        }
    }
}
