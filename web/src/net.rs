//! The viewer's connections: the session WebSocket (ewebsock, reconnecting) and REST calls
//! (ehttp) whose answers come back through a channel drained in `App::logic`.

use eframe::egui;
use ewebsock::{WsEvent, WsMessage, WsSender};
use serde_json::Value;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use vguide_shared::protocol::{ClientMessage, ServerMessage};

/// Seconds between reconnection attempts.
pub const RECONNECT_S: f64 = 1.0;

/// What a REST answer is for.
#[derive(Clone, Debug, PartialEq)]
pub enum Tag {
    /// A guide mutation: the answer is the new version. `from` is the version it replaced.
    GuideEdit {
        from: u32,
        undo: bool,
        redo: bool,
    },
    Versions,
    Scenario,
    Sessions,
    CreatedSession,
    /// Anything else: only errors are shown.
    Other(&'static str),
}

/// A REST answer.
pub struct Reply {
    pub tag: Tag,
    pub status: u16,
    pub body: Result<Value, String>,
}

/// What happened on the WebSocket.
#[allow(clippy::large_enum_variant)] // consumed immediately, never stored
pub enum WsUpdate {
    Opened,
    Message(ServerMessage),
    Closed(String),
}

pub struct Net {
    /// `http(s)://host:port` of the server (the page's origin).
    pub origin: String,
    ws: Option<(WsSender, mpsc::Receiver<WsEvent>)>,
    pub open: bool,
    next_attempt_s: f64,
    tx: mpsc::Sender<Reply>,
    rx: mpsc::Receiver<Reply>,
    ctx: egui::Context,
    /// When the last non-state WebSocket message arrived (Unix ms as f64 bits), for the
    /// latency breakdown in `vguideStatus`.
    event_arrived_unix_ms: Arc<AtomicU64>,
}

impl Net {
    pub fn new(origin: String, ctx: egui::Context) -> Self {
        let (tx, rx) = mpsc::channel();
        Self {
            origin,
            ws: None,
            open: false,
            next_attempt_s: 0.0,
            tx,
            rx,
            ctx,
            event_arrived_unix_ms: Arc::new(AtomicU64::new(0)),
        }
    }

    /// Keeps a connection to `session` open, retrying every [`RECONNECT_S`].
    pub fn ensure_connected(
        &mut self,
        session: &str,
        token: Option<&str>,
        rate_hz: f64,
        now_s: f64,
    ) {
        if self.ws.is_some() || now_s < self.next_attempt_s {
            return;
        }
        self.next_attempt_s = now_s + RECONNECT_S;
        let ws_origin = self.origin.replacen("http", "ws", 1);
        let mut url = format!("{ws_origin}/api/v1/sessions/{session}/ws?rate_hz={rate_hz}");
        if let Some(t) = token {
            url.push_str(&format!("&token={t}"));
        }
        // State frames are drawn at the app's own pace; everything else (a new guide version,
        // a mode change, a fault, the connection itself) repaints at once.
        let (tx, rx) = mpsc::channel::<WsEvent>();
        let ctx = self.ctx.clone();
        let arrived = Arc::clone(&self.event_arrived_unix_ms);
        let on_event = Box::new(move |ev: WsEvent| {
            let routine = matches!(&ev, WsEvent::Message(WsMessage::Text(t)) if t.starts_with(r#"{"type":"state""#));
            let _ = tx.send(ev);
            if !routine {
                arrived.store(js_sys::Date::now().to_bits(), Ordering::Relaxed);
                ctx.request_repaint();
            }
            ControlFlow::Continue(())
        });
        match ewebsock::ws_connect(url, Default::default(), on_event) {
            Ok(sender) => self.ws = Some((sender, rx)),
            Err(e) => log::warn!("WebSocket connect failed: {e}"),
        }
    }

    /// Drains WebSocket events.
    pub fn poll_ws(&mut self, now_s: f64) -> Vec<WsUpdate> {
        let mut out = Vec::new();
        let mut closed = None;
        if let Some((_, rx)) = &self.ws {
            while let Ok(ev) = rx.try_recv() {
                match ev {
                    WsEvent::Opened => out.push(WsUpdate::Opened),
                    WsEvent::Message(WsMessage::Text(t)) => {
                        match serde_json::from_str::<ServerMessage>(&t) {
                            Ok(m) => out.push(WsUpdate::Message(m)),
                            Err(e) => log::warn!("bad server message: {e}"),
                        }
                    }
                    WsEvent::Message(_) => {}
                    WsEvent::Error(e) => closed = Some(e),
                    WsEvent::Closed => closed = Some("closed".into()),
                }
            }
        }
        if let Some(why) = closed {
            self.ws = None;
            self.open = false;
            self.next_attempt_s = now_s + RECONNECT_S;
            out.push(WsUpdate::Closed(why));
        }
        for u in &out {
            if matches!(u, WsUpdate::Opened) {
                self.open = true;
            }
        }
        out
    }

    /// When the last non-state WebSocket message arrived, Unix ms (0 before the first).
    pub fn event_arrived_unix_ms(&self) -> f64 {
        f64::from_bits(self.event_arrived_unix_ms.load(Ordering::Relaxed))
    }

    /// Sends a client message if connected.
    pub fn send(&mut self, msg: &ClientMessage) {
        if let (Some((tx, _)), true) = (&mut self.ws, self.open)
            && let Ok(text) = serde_json::to_string(msg)
        {
            tx.send(WsMessage::Text(text));
        }
    }

    /// A REST call; the answer arrives in [`Self::poll_replies`].
    pub fn request(
        &self,
        method: ehttp::Method,
        path: &str,
        token: Option<&str>,
        body: Option<&Value>,
        tag: Tag,
    ) {
        let mut req = ehttp::Request::new(
            method,
            format!("{}{path}", self.origin),
            &[("Accept", "application/json")],
        );
        if let Some(b) = body {
            req.body = serde_json::to_vec(b).unwrap_or_default();
            req.headers.insert("Content-Type", "application/json");
        }
        if let Some(t) = token {
            req.headers.insert("Authorization", format!("Bearer {t}"));
        }
        let tx = self.tx.clone();
        let ctx = self.ctx.clone();
        ehttp::fetch(req, move |r| {
            let reply = match r {
                Ok(resp) => Reply {
                    tag,
                    status: resp.status,
                    body: if resp.bytes.is_empty() {
                        Ok(Value::Null)
                    } else {
                        serde_json::from_slice(&resp.bytes).map_err(|e| e.to_string())
                    },
                },
                Err(e) => Reply {
                    tag,
                    status: 0,
                    body: Err(e),
                },
            };
            let _ = tx.send(reply);
            ctx.request_repaint();
        });
    }

    pub fn poll_replies(&self) -> Vec<Reply> {
        self.rx.try_iter().collect()
    }
}
