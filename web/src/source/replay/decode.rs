//! A session recording (MCAP, docs/recordings.md) decoded for replay: the session's `hello`,
//! its state frames and its events on one time axis.
//!
//! The records are parsed by the `mcap` crate's sans-I/O reader, which hands over each chunk
//! whole (`emit_chunks`); zstd chunks are decompressed by `ruzstd` (pure Rust: the C codecs
//! do not build for wasm32) and the records inside are parsed by `mcap` again. A file cut
//! short (the server was killed while recording) replays up to its last complete chunk.

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::HashMap;
use std::io::Read;
use vguide_shared::protocol::{GuideVersion, ServerMessage, SessionState};

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    #[error("not an MCAP file, or damaged before its first chunk: {0}")]
    Mcap(String),
    #[error("chunk at byte {offset}: {reason}")]
    Chunk { offset: usize, reason: String },
    #[error("chunk compression {0:?} is not supported (zstd or none)")]
    Compression(String),
    #[error("the recording has no `recording_started` event with the session's description")]
    NoHello,
    #[error("the recording has no state frames")]
    NoFrames,
}

/// One state frame at `t_s` (s since the recording started).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub t_s: f64,
    pub state: SessionState,
}

/// One event on the timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct Mark {
    /// s since the recording started.
    pub t_s: f64,
    /// The event's `type` (`mode_changed`, `guide_changed`, `fault`, …).
    pub kind: String,
    /// A short label for the timeline's tooltip (`guide 3 v2`, `mode guided`).
    pub label: String,
    /// The event as the WebSocket sent it, if it is one the viewer applies.
    pub message: Option<ServerMessage>,
}

/// A decoded recording.
#[derive(Clone, Debug)]
pub struct Recording {
    /// The session as a viewer is told when it connects (`can_control` false).
    pub hello: ServerMessage,
    /// By time.
    pub frames: Vec<Frame>,
    /// By time.
    pub marks: Vec<Mark>,
    /// The file ended before its footer (the server stopped while recording).
    pub truncated: bool,
}

impl Recording {
    /// Seconds from the recording's start to its last frame.
    pub fn duration_s(&self) -> f64 {
        self.frames.last().map_or(0.0, |f| f.t_s)
    }

    /// The guide version followed in the frame at `t_s`: the hello's, then each
    /// `guide_changed` before it. An event is logged at the time of the last snapshot written
    /// before it, so an event at a frame's own time happened after that frame.
    pub fn guide_at(&self, t_s: f64) -> Option<&GuideVersion> {
        let mut guide = match &self.hello {
            ServerMessage::Hello { guide, .. } => guide.as_ref(),
            _ => None,
        };
        for m in self.marks.iter().take_while(|m| m.t_s < t_s) {
            if let Some(ServerMessage::GuideChanged { guide: g }) = &m.message {
                guide = g.as_ref();
            }
        }
        guide
    }

    /// Index of the last frame at or before `t_s` (0 before the first).
    pub fn frame_at(&self, t_s: f64) -> usize {
        self.frames
            .partition_point(|f| f.t_s <= t_s)
            .saturating_sub(1)
    }
}

/// Messages by topic, with their log times, ns.
#[derive(Default)]
struct Raw {
    channels: HashMap<u16, String>,
    state: Vec<(u64, Vec<u8>)>,
    events: Vec<(u64, Vec<u8>)>,
    truncated: bool,
}

impl Raw {
    /// Takes one record (of the file or of a chunk).
    fn record(&mut self, rec: Record<'_>, offset: usize) -> Result<(), DecodeError> {
        match rec {
            Record::Channel(c) => {
                self.channels.insert(c.id, c.topic);
            }
            Record::Message { header, data } => {
                match self.channels.get(&header.channel_id).map(String::as_str) {
                    Some("/state") => self.state.push((header.log_time, data.into_owned())),
                    Some("/events") => self.events.push((header.log_time, data.into_owned())),
                    _ => {}
                }
            }
            Record::Chunk { header, data } => {
                let inner = decompress(&header.compression, &data, header.uncompressed_size)
                    .map_err(|reason| match reason {
                        Unpack::Compression(c) => DecodeError::Compression(c),
                        Unpack::Failed(reason) => DecodeError::Chunk { offset, reason },
                    })?;
                self.chunk_records(&inner, offset)?;
            }
            _ => {}
        }
        Ok(())
    }

    /// The records inside a decompressed chunk: opcode (u8), length (u64 LE), body.
    fn chunk_records(&mut self, mut bytes: &[u8], offset: usize) -> Result<(), DecodeError> {
        let bad = |reason: String| DecodeError::Chunk { offset, reason };
        while !bytes.is_empty() {
            if bytes.len() < 9 {
                return Err(bad("a record's header is cut short".into()));
            }
            let opcode = bytes[0];
            let mut len = [0u8; 8];
            len.copy_from_slice(&bytes[1..9]);
            let len = usize::try_from(u64::from_le_bytes(len)).unwrap_or(usize::MAX);
            let body = bytes
                .get(9..9usize.saturating_add(len))
                .ok_or_else(|| bad("a record is cut short".into()))?;
            let rec = mcap::parse_record(opcode, body).map_err(|e| bad(e.to_string()))?;
            self.record(rec, offset)?;
            bytes = &bytes[9 + len..];
        }
        Ok(())
    }
}

enum Unpack {
    Compression(String),
    Failed(String),
}

/// A chunk's records, decompressed.
fn decompress(compression: &str, data: &[u8], size: u64) -> Result<Vec<u8>, Unpack> {
    match compression {
        "" => Ok(data.to_vec()),
        "zstd" => {
            let mut out = Vec::with_capacity(usize::try_from(size).unwrap_or(0).min(1 << 28));
            let mut src = data;
            // A chunk may hold several frames.
            while !src.is_empty() {
                let mut dec = ruzstd::decoding::StreamingDecoder::new(&mut src)
                    .map_err(|e| Unpack::Failed(e.to_string()))?;
                dec.read_to_end(&mut out)
                    .map_err(|e| Unpack::Failed(e.to_string()))?;
            }
            if out.len() as u64 != size {
                return Err(Unpack::Failed(format!(
                    "{} bytes decompressed, the chunk says {size}",
                    out.len()
                )));
            }
            Ok(out)
        }
        other => Err(Unpack::Compression(other.into())),
    }
}

/// Reads every record of `bytes`, stopping quietly at a cut-short end.
fn read_raw(bytes: &[u8]) -> Result<Raw, DecodeError> {
    let mut raw = Raw::default();
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_emit_chunks(true));
    let mut pos = 0usize;
    let mut footer = false;
    let mut records = 0usize;
    while let Some(ev) = reader.next_event() {
        match ev {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let n = n.min(bytes.len() - pos);
                if n == 0 {
                    break;
                }
                reader.insert(n).copy_from_slice(&bytes[pos..pos + n]);
                reader.notify_read(n);
                pos += n;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                let rec = mcap::parse_record(opcode, data)
                    .map_err(|e| DecodeError::Mcap(e.to_string()))?;
                footer |= matches!(rec, Record::Footer(_));
                records += 1;
                raw.record(rec, pos)?;
            }
            // Past the first records, damage is the end of a cut-short file.
            Err(e) if records == 0 => return Err(DecodeError::Mcap(e.to_string())),
            Err(_) => break,
        }
    }
    raw.truncated = !footer;
    Ok(raw)
}

/// A short label for an event.
fn label(kind: &str, msg: Option<&ServerMessage>) -> String {
    match msg {
        Some(ServerMessage::GuideChanged { guide: Some(g) }) => {
            format!("guide {} v{}", g.id, g.version)
        }
        Some(ServerMessage::GuideChanged { guide: None }) => "guide detached".into(),
        Some(ServerMessage::ModeChanged { mode }) => {
            format!("mode {}", format!("{mode:?}").to_lowercase())
        }
        Some(ServerMessage::Fault { fault }) => format!("fault: {:?}", fault.kind),
        _ => kind.replace('_', " "),
    }
}

/// Decodes a whole recording.
pub fn decode(bytes: &[u8]) -> Result<Recording, DecodeError> {
    let raw = read_raw(bytes)?;
    let t0 = raw
        .events
        .first()
        .map(|e| e.0)
        .into_iter()
        .chain(raw.state.first().map(|s| s.0))
        .min()
        .unwrap_or(0);
    let t = |ns: u64| ns.saturating_sub(t0) as f64 * 1e-9;
    let mut hello = None;
    let mut marks = Vec::new();
    for (ns, data) in &raw.events {
        let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) else {
            continue;
        };
        let kind = v["type"].as_str().unwrap_or("event").to_string();
        if kind == "recording_started"
            && let Ok(h) = serde_json::from_value::<ServerMessage>(v["hello"].clone())
        {
            hello = Some(h);
        }
        // The WebSocket events the viewer applies; the recording's own are marks only.
        let message = serde_json::from_value::<ServerMessage>(v)
            .ok()
            .filter(|m| !matches!(m, ServerMessage::Hello { .. } | ServerMessage::State { .. }));
        marks.push(Mark {
            t_s: t(*ns),
            label: label(&kind, message.as_ref()),
            kind,
            message,
        });
    }
    let hello = hello.ok_or(DecodeError::NoHello)?;
    let mut frames: Vec<Frame> = raw
        .state
        .iter()
        .filter_map(|(ns, data)| {
            let state = serde_json::from_slice::<SessionState>(data).ok()?;
            Some(Frame { t_s: t(*ns), state })
        })
        .collect();
    if frames.is_empty() {
        return Err(DecodeError::NoFrames);
    }
    frames.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    marks.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    Ok(Recording {
        hello,
        frames,
        marks,
        truncated: raw.truncated,
    })
}
