//! The replay of a recording on the page's server: `GET /api/v1/recordings/{id}` downloaded
//! once, then played by a [`Player`].

use super::{Player, ReplayControl, Timeline, decode};
use crate::source::{DataSource, SourceEvent};
use eframe::egui;
use std::sync::{Arc, Mutex};
use vguide_shared::protocol::ClientMessage;

/// The answer, and when it arrived (`performance.now()`, ms).
type Download = Arc<Mutex<Option<(Result<Vec<u8>, String>, f64)>>>;

enum Stage {
    Loading(Download),
    Playing(Box<Player>),
    Failed(String),
}

/// A recording being downloaded, then played.
pub struct ReplaySource {
    id: String,
    stage: Stage,
    /// `performance.now()` when the download started, ms.
    started_ms: f64,
}

impl ReplaySource {
    /// Starts downloading recording `id` from the server at `origin`.
    pub fn new(origin: &str, id: &str, ctx: egui::Context) -> Self {
        let slot: Download = Arc::new(Mutex::new(None));
        let s = Arc::clone(&slot);
        let req = ehttp::Request::get(format!("{origin}/api/v1/recordings/{id}"));
        ehttp::fetch(req, move |r| {
            let got = match r {
                Ok(resp) if resp.status == 200 => Ok(resp.bytes),
                Ok(resp) => Err(format!(
                    "the server answered {} {}: {}",
                    resp.status,
                    resp.status_text,
                    String::from_utf8_lossy(&resp.bytes)
                )),
                Err(e) => Err(e),
            };
            let arrived_ms = crate::platform::now_ms();
            *s.lock().unwrap_or_else(|p| p.into_inner()) = Some((got, arrived_ms));
            ctx.request_repaint();
        });
        Self {
            id: id.into(),
            stage: Stage::Loading(slot),
            started_ms: crate::platform::now_ms(),
        }
    }

    /// Decodes the download once it is here.
    fn check_download(&mut self) -> Option<SourceEvent> {
        let Stage::Loading(slot) = &self.stage else {
            return None;
        };
        let (got, arrived_ms) = slot.lock().unwrap_or_else(|p| p.into_inner()).take()?;
        let t_decode = crate::platform::now_ms();
        let decoded = got.and_then(|bytes| {
            decode(&bytes)
                .map(|rec| (rec, bytes.len()))
                .map_err(|e| format!("cannot replay recording {}: {e}", self.id))
        });
        match decoded {
            Ok((rec, bytes)) => {
                let decode_ms = crate::platform::now_ms() - t_decode;
                // The download, then the decoding (not the wait for the frame between them).
                let load_ms = arrived_ms - self.started_ms + decode_ms;
                log::info!(
                    "recording {}: {bytes} bytes, {} frames, downloaded in {:.0} ms, decoded in {decode_ms:.0} ms",
                    self.id,
                    rec.frames.len(),
                    arrived_ms - self.started_ms
                );
                self.stage = Stage::Playing(Box::new(Player::new(rec, &self.id, bytes, load_ms)));
                None
            }
            Err(e) => {
                self.stage = Stage::Failed(e.clone());
                Some(SourceEvent::Closed(e))
            }
        }
    }
}

impl DataSource for ReplaySource {
    fn poll(&mut self, now_s: f64) -> Vec<SourceEvent> {
        let failed = self.check_download();
        match &mut self.stage {
            Stage::Playing(p) => p.poll(now_s),
            _ => failed.into_iter().collect(),
        }
    }

    fn send(&mut self, _msg: &ClientMessage) {}

    fn event_arrived_unix_ms(&self) -> f64 {
        0.0
    }

    fn timeline(&self) -> Option<Timeline> {
        match &self.stage {
            Stage::Loading(_) => Some(Timeline::loading(&self.id, None)),
            Stage::Playing(p) => p.timeline(),
            Stage::Failed(e) => Some(Timeline::loading(&self.id, Some(e.clone()))),
        }
    }

    fn control(&mut self, c: ReplayControl) {
        if let Stage::Playing(p) = &mut self.stage {
            p.control(c);
        }
    }
}
