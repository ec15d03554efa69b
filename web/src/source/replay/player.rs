//! Plays a decoded [`Recording`] as a [`DataSource`]: the hello, then the state frames and
//! events at the viewer's clock × the speed; seeks, steps and pauses (docs/recordings.md,
//! "Replay").

use super::decode::Recording;
use super::{ReplayControl, SPEEDS, Timeline, TimelineMark};
use crate::model::PLOT_WINDOW_S;
use crate::source::{DataSource, SourceEvent};
use std::sync::Arc;
use vguide_shared::protocol::{ClientMessage, ServerMessage};

/// A jump over more frames than this is played as a seek (the frames between are not sent).
const MAX_FRAMES_PER_POLL: usize = 250;
/// The most viewer time one poll plays, s.
const MAX_POLL_GAP_S: f64 = 0.25;
/// Frames sent after a seek to fill the plots' window (every n-th of that window).
const PLOT_FRAMES_AFTER_SEEK: usize = 300;

/// A recording being played.
pub struct Player {
    rec: Recording,
    id: String,
    marks: Arc<[TimelineMark]>,
    playing: bool,
    speed: f64,
    position_s: f64,
    /// The viewer's clock at the last poll, s.
    last_now_s: Option<f64>,
    /// The frame shown (its index).
    cursor: usize,
    /// The next mark to send.
    next_mark: usize,
    /// The guide version last sent: (id, version).
    shown_guide: Option<(i64, u32)>,
    opened: bool,
    pending: Vec<SourceEvent>,
    /// Download and decoding time, ms, and the file's size.
    load_ms: f64,
    bytes: usize,
}

impl Player {
    /// Plays `rec` (recording `id`, `bytes` long, loaded in `load_ms`), paused at its start.
    pub fn new(rec: Recording, id: &str, bytes: usize, load_ms: f64) -> Self {
        let marks = rec
            .marks
            .iter()
            .map(|m| TimelineMark {
                t_s: m.t_s,
                kind: m.kind.clone(),
                label: m.label.clone(),
            })
            .collect();
        Self {
            rec,
            id: id.into(),
            marks,
            playing: false,
            speed: 1.0,
            position_s: 0.0,
            last_now_s: None,
            cursor: 0,
            next_mark: 0,
            shown_guide: None,
            opened: false,
            pending: Vec::new(),
            load_ms,
            bytes,
        }
    }

    fn state_message(&self, i: usize) -> SourceEvent {
        SourceEvent::Message(ServerMessage::State {
            state: self.rec.frames[i].state.clone(),
            // No server clock in a replay: the frame reads as 0 ms old.
            server_time_ms: f64::MAX,
        })
    }

    /// Sends the guide version of `t_s` if it is not the one shown.
    fn sync_guide(&mut self, t_s: f64, out: &mut Vec<SourceEvent>) {
        let guide = self.rec.guide_at(t_s).cloned();
        let key = guide.as_ref().map(|g| (g.id, g.version));
        if key != self.shown_guide {
            self.shown_guide = key;
            out.push(SourceEvent::Message(ServerMessage::GuideChanged { guide }));
        }
    }

    /// Shows the frame at `t_s` as if the session had been there: plots refilled with the
    /// window before it, the guide version of that moment.
    fn jump(&mut self, t_s: f64, out: &mut Vec<SourceEvent>) {
        self.position_s = t_s.clamp(0.0, self.rec.duration_s());
        self.cursor = self.rec.frame_at(self.position_s);
        let t_frame = self.rec.frames[self.cursor].t_s;
        out.push(SourceEvent::Rewound);
        self.sync_guide(t_frame, out);
        let first = self.rec.frame_at(t_frame - PLOT_WINDOW_S);
        let stride = (self.cursor - first) / PLOT_FRAMES_AFTER_SEEK + 1;
        let mut i = first + (self.cursor - first) % stride;
        while i <= self.cursor {
            out.push(self.state_message(i));
            i += stride;
        }
        // Events at the frame's own time came after it (`Recording::guide_at`).
        self.next_mark = self.rec.marks.partition_point(|m| m.t_s < t_frame);
    }

    /// Sends the frames (and the events between them) up to `position_s`.
    fn advance(&mut self, out: &mut Vec<SourceEvent>) {
        let target = self.rec.frame_at(self.position_s);
        if target < self.cursor || target - self.cursor > MAX_FRAMES_PER_POLL {
            return self.jump(self.position_s, out);
        }
        for i in self.cursor + 1..=target {
            let t = self.rec.frames[i].t_s;
            while let Some(m) = self.rec.marks.get(self.next_mark).filter(|m| m.t_s < t) {
                if let Some(msg) = &m.message {
                    if let ServerMessage::GuideChanged { guide } = msg {
                        self.shown_guide = guide.as_ref().map(|g| (g.id, g.version));
                    }
                    out.push(SourceEvent::Message(msg.clone()));
                }
                self.next_mark += 1;
            }
            out.push(self.state_message(i));
        }
        self.cursor = target;
    }
}

impl DataSource for Player {
    fn poll(&mut self, now_s: f64) -> Vec<SourceEvent> {
        let mut out = std::mem::take(&mut self.pending);
        if !self.opened {
            self.opened = true;
            out.push(SourceEvent::Opened);
            out.push(SourceEvent::Message(self.rec.hello.clone()));
            self.shown_guide = match &self.rec.hello {
                ServerMessage::Hello { guide, .. } => guide.as_ref().map(|g| (g.id, g.version)),
                _ => None,
            };
            self.jump(0.0, &mut out);
        }
        // A page in the background is not polled: what it missed is not played at once.
        let dt_s = self
            .last_now_s
            .map_or(0.0, |t| (now_s - t).clamp(0.0, MAX_POLL_GAP_S));
        self.last_now_s = Some(now_s);
        if self.playing {
            let end = self.rec.duration_s();
            self.position_s = (self.position_s + dt_s * self.speed).min(end);
            if self.position_s >= end {
                self.playing = false;
            }
            self.advance(&mut out);
        }
        out
    }

    /// A replay has no session to send to.
    fn send(&mut self, _msg: &ClientMessage) {}

    fn event_arrived_unix_ms(&self) -> f64 {
        0.0
    }

    fn timeline(&self) -> Option<Timeline> {
        Some(Timeline {
            recording: self.id.clone(),
            error: None,
            loaded: true,
            position_s: self.position_s,
            duration_s: self.rec.duration_s(),
            playing: self.playing,
            speed: self.speed,
            frame: self.cursor,
            frames: self.rec.frames.len(),
            marks: Arc::clone(&self.marks),
            truncated: self.rec.truncated,
            load_ms: self.load_ms,
            bytes: self.bytes,
        })
    }

    fn control(&mut self, c: ReplayControl) {
        let mut out = std::mem::take(&mut self.pending);
        match c {
            ReplayControl::Play => {
                if self.position_s >= self.rec.duration_s() {
                    self.jump(0.0, &mut out);
                }
                // The clock starts at the next poll: a paused viewer repaints seldom, and the
                // time since its last frame is not played.
                self.last_now_s = None;
                self.playing = true;
            }
            ReplayControl::Pause => self.playing = false,
            ReplayControl::Speed(s) => {
                self.speed = if s.is_finite() {
                    s.clamp(SPEEDS[0], SPEEDS[SPEEDS.len() - 1])
                } else {
                    1.0
                };
            }
            ReplayControl::Seek(t_s) if t_s.is_finite() => self.jump(t_s, &mut out),
            ReplayControl::Seek(_) => {}
            ReplayControl::Step(n) => {
                self.playing = false;
                let last = self.rec.frames.len() - 1;
                let i = (self.cursor as i64 + n).clamp(0, last as i64) as usize;
                self.position_s = self.rec.frames[i].t_s;
                if n == 1 {
                    self.advance(&mut out);
                } else {
                    self.jump(self.position_s, &mut out);
                }
            }
        }
        self.pending = out;
    }
}
