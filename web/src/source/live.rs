//! The live session: its WebSocket (ewebsock), reconnecting every [`RECONNECT_S`] while down.
//! Before each connection the source asks the page's server where the session runs
//! (`GET /api/v1/sessions/{id}/info`): with several servers on one store the session may run
//! on another instance, or move to one after its instance died (docs/cluster.md). An answer
//! forwarded from another instance (it carries `x-vguide-instance`) gives that instance's
//! `ws_url`; otherwise the page's own server runs the session, and the source connects to the
//! page's origin — the address the browser reached, which behind a proxy or a tunnel is not the
//! server's advertised URL.

use super::{DataSource, SourceEvent};
use eframe::egui;
use ewebsock::{WsEvent, WsMessage, WsSender};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use vguide_shared::protocol::{ClientMessage, ServerMessage, SessionInfo, decode_binary};

/// Where the next connection goes.
enum Resolve {
    /// Not asked yet for the next connection.
    Idle,
    /// `GET …/info` in flight.
    Pending,
    /// The WebSocket URL (without the query) to connect to.
    Done(String),
}

/// Seconds between reconnection attempts.
pub const RECONNECT_S: f64 = 1.0;

/// The WebSocket of one session.
pub struct LiveSource {
    /// `?rate_hz=…[&token=…]`, appended to the session's WebSocket URL.
    query: String,
    /// `ws(s)://<page's server>/api/v1/sessions/{id}/ws`: where to go without an answer.
    fallback_url: String,
    /// `http(s)://<page's server>/api/v1/sessions/{id}/info`.
    info_url: String,
    resolve: Arc<Mutex<Resolve>>,
    ws: Option<(WsSender, mpsc::Receiver<WsEvent>)>,
    open: bool,
    next_attempt_s: f64,
    ctx: egui::Context,
    /// When the last non-state message arrived (Unix ms as f64 bits), for the latency
    /// breakdown in `vguideStatus`.
    event_arrived_unix_ms: Arc<AtomicU64>,
}

impl LiveSource {
    /// The session `session` of the server at `origin` (`http(s)://host:port`), with the
    /// operator token if any, state frames at `rate_hz`.
    pub fn new(
        origin: &str,
        session: &str,
        token: Option<&str>,
        rate_hz: f64,
        ctx: egui::Context,
    ) -> Self {
        let ws_origin = origin.replacen("http", "ws", 1);
        // State frames as MessagePack (docs/architecture.md §6): less to parse per frame.
        let mut query = format!("?rate_hz={rate_hz}&encoding=binary");
        if let Some(t) = token {
            query.push_str(&format!("&token={t}"));
        }
        Self {
            query,
            fallback_url: format!("{ws_origin}/api/v1/sessions/{session}/ws"),
            info_url: format!("{origin}/api/v1/sessions/{session}/info"),
            resolve: Arc::new(Mutex::new(Resolve::Idle)),
            ws: None,
            open: false,
            next_attempt_s: 0.0,
            ctx,
            event_arrived_unix_ms: Arc::new(AtomicU64::new(0)),
        }
    }

    /// Asks where the session runs; the answer (or the fallback) lands in `resolve`.
    fn ask_where(&self) {
        let slot = Arc::clone(&self.resolve);
        let fallback = self.fallback_url.clone();
        let ctx = self.ctx.clone();
        let req = ehttp::Request::get(&self.info_url);
        ehttp::fetch(req, move |r| {
            let ws_url = r
                .ok()
                .filter(|resp| {
                    resp.status == 200 && resp.headers.get("x-vguide-instance").is_some()
                })
                .and_then(|resp| serde_json::from_slice::<SessionInfo>(&resp.bytes).ok())
                .map(|info| info.ws_url)
                .filter(|u| u.starts_with("ws://") || u.starts_with("wss://"))
                .unwrap_or(fallback);
            *slot.lock().unwrap_or_else(|p| p.into_inner()) = Resolve::Done(ws_url);
            ctx.request_repaint();
        });
    }

    /// Opens the connection unless it is open or the last attempt was too recent (asking
    /// first where the session runs).
    fn ensure_connected(&mut self, now_s: f64) {
        if self.ws.is_some() || now_s < self.next_attempt_s {
            return;
        }
        let url = {
            let mut r = self.resolve.lock().unwrap_or_else(|p| p.into_inner());
            match std::mem::replace(&mut *r, Resolve::Pending) {
                Resolve::Idle => None,
                Resolve::Pending => return,
                Resolve::Done(base) => {
                    *r = Resolve::Idle;
                    Some(format!("{base}{}", self.query))
                }
            }
        };
        let Some(url) = url else {
            self.ask_where();
            return;
        };
        self.next_attempt_s = now_s + RECONNECT_S;
        // State frames are drawn at the app's own pace; everything else (a new guide version,
        // a mode change, a fault, the connection itself) repaints at once.
        let (tx, rx) = mpsc::channel::<WsEvent>();
        let ctx = self.ctx.clone();
        let arrived = Arc::clone(&self.event_arrived_unix_ms);
        let on_event = Box::new(move |ev: WsEvent| {
            // Binary frames are state frames (`?encoding=binary`).
            let routine = matches!(&ev, WsEvent::Message(WsMessage::Binary(_)))
                || matches!(&ev, WsEvent::Message(WsMessage::Text(t)) if t.starts_with(r#"{"type":"state""#));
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

    /// Drains the WebSocket's events.
    fn drain(&mut self, now_s: f64) -> Vec<SourceEvent> {
        let mut out = Vec::new();
        let mut closed = None;
        if let Some((_, rx)) = &self.ws {
            while let Ok(ev) = rx.try_recv() {
                match ev {
                    WsEvent::Opened => {
                        self.open = true;
                        out.push(SourceEvent::Opened);
                    }
                    WsEvent::Message(WsMessage::Text(t)) => {
                        match serde_json::from_str::<ServerMessage>(&t) {
                            Ok(m) => out.push(SourceEvent::Message(m)),
                            Err(e) => log::warn!("bad server message: {e}"),
                        }
                    }
                    WsEvent::Message(WsMessage::Binary(b)) => match decode_binary(&b) {
                        Ok(m) => out.push(SourceEvent::Message(m)),
                        Err(e) => log::warn!("bad server message: {e}"),
                    },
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
            out.push(SourceEvent::Closed(why));
        }
        out
    }
}

impl DataSource for LiveSource {
    fn poll(&mut self, now_s: f64) -> Vec<SourceEvent> {
        self.ensure_connected(now_s);
        self.drain(now_s)
    }

    fn send(&mut self, msg: &ClientMessage) {
        if let (Some((tx, _)), true) = (&mut self.ws, self.open)
            && let Ok(text) = serde_json::to_string(msg)
        {
            tx.send(WsMessage::Text(text));
        }
    }

    fn event_arrived_unix_ms(&self) -> f64 {
        f64::from_bits(self.event_arrived_unix_ms.load(Ordering::Relaxed))
    }
}
