//! `GET /api/v1/sessions/{id}/ws`: state frames at the client's rate (1 ‥ 250 Hz, default 60)
//! and events (guide, recording, mode, fault) server → client; operator hand, record,
//! finish, cancel, mode client → server (operator token: `?token=` or an `auth` message).
//!
//! A slow client gets the latest frame: the writer awaits the socket, and while it waits its
//! interval skips ticks, so frames are dropped rather than queued. The real-time loop never
//! waits on a client; it only publishes snapshots.

use super::AppState;
use super::error::ApiError;
use super::extract::{ApiPath, ApiQuery};
use crate::rt::Command;
use crate::session::{Access, GuideSetState, Session, operator_action};
use axum::extract::State;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use futures_util::{SinkExt, StreamExt};
use serde::Deserialize;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};
use vguide_shared::protocol::{
    ClientMessage, FrameEncoding, OperatorInput, PROTOCOL_VERSION, ServerMessage,
};

pub fn routes() -> axum::Router<AppState> {
    axum::Router::new().route("/sessions/{id}/ws", get(upgrade))
}

/// Query of the upgrade request.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct WsQuery {
    /// The operator token (observers omit it).
    pub token: Option<String>,
    /// Frame rate, 1 ‥ 250 Hz (default 60).
    #[param(minimum = 1, maximum = 250)]
    pub rate_hz: Option<f64>,
    /// `json` (default): every message a JSON text frame. `binary`: `state` messages as
    /// MessagePack binary frames (maps with the JSON's field names; quaternions [w, x, y, z]),
    /// the rest JSON (docs/architecture.md §6).
    pub encoding: Option<FrameEncoding>,
}

const MAX_MESSAGE_BYTES: usize = 64 * 1024;

/// The frame rate a client may ask for (`?rate_hz=`, a `rate` message): 1 ‥ 250 Hz.
pub fn check_rate(rate: f64) -> Result<f64, ApiError> {
    if rate.is_finite() && (1.0..=250.0).contains(&rate) {
        Ok(rate)
    } else {
        Err(ApiError::field(
            "rate_hz",
            format!("must be within 1 ‥ 250 Hz, got {rate}"),
        ))
    }
}

/// Browsers send `Origin`; it must be the server's own (`http(s)://<Host>`), a live cluster
/// instance's public URL, or configured.
fn check_origin(state: &AppState, headers: &HeaderMap) -> Result<(), ApiError> {
    let Some(origin) = headers.get(header::ORIGIN).and_then(|v| v.to_str().ok()) else {
        return Ok(()); // not a browser
    };
    let host = headers
        .get(header::HOST)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let own = [format!("http://{host}"), format!("https://{host}")];
    let allowed = state
        .config
        .allowed_origins
        .iter()
        .any(|o| o == "*" || o == origin);
    // A viewer served by another live instance of the cluster (docs/cluster.md).
    if own.iter().any(|o| o == origin) || allowed || state.cluster.is_cluster_origin(origin) {
        Ok(())
    } else {
        Err(ApiError::new(
            StatusCode::FORBIDDEN,
            "origin_not_allowed",
            format!(
                "WebSocket origin `{origin}` is not this server's; start the server with --allowed-origin to allow it"
            ),
        ))
    }
}

/// Upgrade to the session's WebSocket.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/ws", tag = "sessions", params(("id" = String, Path), WsQuery),
    responses((status = 101, description = "WebSocket (JSON text frames, see ServerMessage / ClientMessage)"),
              (status = 401, body = super::error::ErrorBody, description = "`unauthorized`: a wrong `token`"),
              (status = 403, body = super::error::ErrorBody, description = "`forbidden`: an Origin this server does not serve"),
              (status = 404, body = super::error::ErrorBody),
              (status = 421, body = super::error::ErrorBody, description = "`session_elsewhere` (details.ws_url: the owner's) or `host_not_allowed`"),
              (status = 422, body = super::error::ErrorBody, description = "`rate_hz` out of range"),
              (status = 426, body = super::error::ErrorBody, description = "`not_a_websocket`: no `Upgrade: websocket` (the answer says `Upgrade: websocket`)")))]
pub async fn upgrade(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(q): ApiQuery<WsQuery>,
    headers: HeaderMap,
    fd: Option<axum::Extension<crate::net::ClientFd>>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let s = state.sessions.get(&id)?;
    check_origin(&state, &headers)?;
    let rate = check_rate(q.rate_hz.unwrap_or(60.0))?;
    let access = s.access(q.token.as_deref());
    if q.token.is_some() && access != Access::Operator {
        s.authorize(q.token.as_deref())?;
    }

    let asked = headers
        .get(header::UPGRADE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.eq_ignore_ascii_case("websocket"));
    let ws = match ws {
        Ok(ws) => ws,
        // No upgrade asked for: 426 with `Upgrade: websocket` (RFC 9110 §15.5.22).
        Err(e) if !asked => {
            let mut r = ApiError::new(
                StatusCode::UPGRADE_REQUIRED,
                "not_a_websocket",
                e.body_text(),
            )
            .into_response();
            r.headers_mut().insert(
                header::UPGRADE,
                header::HeaderValue::from_static("websocket"),
            );
            return Ok(r);
        }
        // A broken handshake keeps axum's status (400, 405).
        Err(e) => return Err(ApiError::new(e.status(), "not_a_websocket", e.body_text())),
    };
    Ok(ws
        .max_message_size(MAX_MESSAGE_BYTES)
        // A frame's header that announces more is refused at once (1009), not buffered.
        .max_frame_size(MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| {
            let encoding = q.encoding.unwrap_or_default();
            run(state, s, socket, rate, encoding, access, fd.map(|f| f.0))
        }))
}

/// What the reader hands the writer: a message, or the close frame that ends the connection.
enum Reply {
    Message(Box<ServerMessage>),
    Close { code: u16, reason: String },
}

/// RFC 6455 §7.4.1 close codes.
/// The session ended here (deleted, expired, taken over by another instance, or the server
/// is stopping): the viewer reconnects where the session now runs, if anywhere.
const CLOSE_GOING_AWAY: u16 = 1001;
const CLOSE_PROTOCOL_ERROR: u16 = 1002;
const CLOSE_INVALID_PAYLOAD: u16 = 1007;
const CLOSE_POLICY_VIOLATION: u16 = 1008;
const CLOSE_MESSAGE_TOO_BIG: u16 = 1009;

/// The close code for a frame the WebSocket layer refused (issue 12 finding 12: malformed
/// frames were dropped without one): a text frame that is not UTF-8 → 1007, a message over
/// [`MAX_MESSAGE_BYTES`] → 1009, any other protocol violation (unmasked, reserved bits, bad
/// opcode) → 1002. `None` when the connection itself failed (nothing to tell).
fn close_code(e: &axum::Error) -> Option<(u16, String)> {
    let ws = std::error::Error::source(e)?.downcast_ref::<tungstenite::Error>()?;
    let code = match ws {
        tungstenite::Error::Utf8(_) => CLOSE_INVALID_PAYLOAD,
        tungstenite::Error::Capacity(_) => CLOSE_MESSAGE_TOO_BIG,
        tungstenite::Error::Protocol(_) => CLOSE_PROTOCOL_ERROR,
        _ => return None,
    };
    // A close reason is at most 123 bytes.
    let mut reason = ws.to_string();
    while reason.len() > 123 {
        reason.pop();
    }
    Some((code, reason))
}

fn text(msg: &ServerMessage) -> Message {
    Message::Text(Utf8Bytes::from(
        serde_json::to_string(msg).unwrap_or_default(),
    ))
}

/// A state frame is written only while at most this many bytes wait unsent in the socket:
/// none, so a frame is queued only behind what the peer's receive window holds — latest
/// value, never a backlog (docs/architecture.md §13). With 4 KiB (two frames) a slow reader's
/// frames were 390 ms old, with 0 at most 200 ms (`tests/tests/ws.rs`).
const MAX_UNSENT_BYTES: usize = 0;

async fn run(
    state: AppState,
    s: Arc<Session>,
    socket: WebSocket,
    rate: f64,
    encoding: FrameEncoding,
    access: Access,
    fd: Option<crate::net::ClientFd>,
) {
    state.metrics.ws_clients.fetch_add(1, Ordering::Relaxed);
    // Without the socket (a test router) or its options, frames are written ungated.
    let fd = fd.filter(|&fd| match crate::net::tune_websocket(fd) {
        Ok(()) => true,
        Err(e) => {
            tracing::warn!(error = %e, "cannot tune this WebSocket's socket; its frames are not gated");
            false
        }
    });
    let (mut sink, mut stream) = socket.split();
    let (rate_tx, mut rate_rx) = watch::channel(rate);
    let (reply_tx, mut reply_rx) = mpsc::channel::<Reply>(32);
    let mut events = s.events.subscribe();
    let (guide, set) = {
        let teach = s.teach.lock().await;
        let set = teach.set.as_ref().map(GuideSetState::message);
        (teach.guide.as_ref().map(|g| (*g.version).clone()), set)
    };
    let hello = ServerMessage::Hello {
        protocol_version: PROTOCOL_VERSION,
        session: s.id.clone(),
        can_control: access == Access::Operator,
        rate_hz: rate,
        robot: s.robot.description.clone(),
        guide,
        scenario: s.scenario.as_ref().map(|sc| sc.name.clone()),
    };
    // Writer: frames at the client's rate, events, replies.
    let writer_state = state.clone();
    let ws_session = s.clone();
    let writer = tokio::spawn(async move {
        // Writes are coalesced (docs/architecture.md §6 "Frame encodings"): messages ready
        // together are fed to the socket's write buffer and flushed once.
        if sink.feed(text(&hello)).await.is_err() {
            return;
        }
        // A session with a guide set: the set follows the hello (docs/blending.md "State").
        if let Some(set) = &set
            && sink.feed(text(set)).await.is_err()
        {
            return;
        }
        let mut pending = true;
        let period = |r: f64| Duration::from_secs_f64(1.0 / r);
        let mut interval = tokio::time::interval(period(rate));
        interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut last_tick = u64::MAX;
        let mut last_sent = Instant::now();
        let mut last_mode = ws_session.snapshot().mode;
        let mut faults_seen = ws_session.snapshot().fault_count;
        loop {
            if pending {
                if sink.flush().await.is_err() {
                    break;
                }
                pending = false;
            }
            tokio::select! {
                _ = interval.tick() => {
                    if ws_session.shared.stop_requested() {
                        let reason = Utf8Bytes::from("the session ended on this server");
                        let _ = sink.send(Message::Close(Some(CloseFrame { code: CLOSE_GOING_AWAY, reason }))).await;
                        break;
                    }
                    let snap = ws_session.snapshot();
                    if snap.sampling {
                        // Continuous samples into the recording, so viewers see it grow.
                        ws_session.absorb_samples().await;
                    }
                    if snap.mode != last_mode {
                        last_mode = snap.mode;
                        pending = true;
                        if sink.feed(text(&ServerMessage::ModeChanged { mode: snap.mode })).await.is_err() { break; }
                    }
                    if snap.fault_count > faults_seen {
                        let new = (snap.fault_count - faults_seen) as usize;
                        for f in snap.fault_list().into_iter().rev().take(new).rev() {
                            pending = true;
                            if sink.feed(text(&ServerMessage::Fault { fault: f })).await.is_err() { break; }
                        }
                        faults_seen = snap.fault_count;
                    }
                    // Unchanged state (a paused manual session) is re-sent once a second.
                    if snap.tick == last_tick && last_sent.elapsed() < Duration::from_secs(1) {
                        continue;
                    }
                    // A slow reader: skip this frame (counted at the next one sent, below).
                    if fd.and_then(crate::net::unsent_bytes).is_some_and(|n| n > MAX_UNSENT_BYTES) {
                        continue;
                    }
                    let expected = (last_sent.elapsed().as_secs_f64() * *rate_rx.borrow()).floor() as u64;
                    if last_tick != u64::MAX && expected > 1 {
                        writer_state.metrics.ws_frames_skipped.fetch_add(expected - 1, Ordering::Relaxed);
                    }
                    // The session's shared bytes: no copy per viewer.
                    let frame = ws_session.state_frame(encoding);
                    let msg = match encoding {
                        FrameEncoding::Json => match Utf8Bytes::try_from(frame) {
                            Ok(t) => Message::Text(t),
                            Err(_) => continue,
                        },
                        FrameEncoding::Binary => Message::Binary(frame),
                    };
                    pending = true;
                    if sink.feed(msg).await.is_err() { break; }
                    writer_state.metrics.ws_frames_sent.fetch_add(1, Ordering::Relaxed);
                    last_tick = snap.tick;
                    last_sent = Instant::now();
                }
                ev = events.recv() => match ev {
                    Ok(msg) => {
                        // This event and every other one already queued, in one write.
                        pending = true;
                        if sink.feed(text(&msg)).await.is_err() { break; }
                        let mut failed = false;
                        loop {
                            match events.try_recv() {
                                Ok(m) => if sink.feed(text(&m)).await.is_err() { failed = true; break; },
                                Err(tokio::sync::broadcast::error::TryRecvError::Lagged(_)) => continue,
                                Err(_) => break,
                            }
                        }
                        if failed { break; }
                    }
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => continue,
                    Err(_) => break,
                },
                reply = reply_rx.recv() => match reply {
                    Some(Reply::Close { code, reason }) => {
                        let _ = sink.send(Message::Close(Some(CloseFrame { code, reason: Utf8Bytes::from(reason) }))).await;
                        break;
                    }
                    Some(Reply::Message(msg)) => {
                        pending = true;
                        if sink.feed(text(&msg)).await.is_err() { break; }
                    }
                    None => break,
                },
                changed = rate_rx.changed() => {
                    if changed.is_err() { break; }
                    let r = *rate_rx.borrow();
                    interval = tokio::time::interval(period(r));
                    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
                }
            }
        }
    });
    // Reader: client messages, rate-limited.
    let mut access = access;
    let limit = f64::from(state.config.ws_max_messages_per_s.max(1));
    let mut tokens = limit;
    let mut refill = Instant::now();
    let mut over = 0u32;
    let mut window = Instant::now();
    let error = |code: &str, message: String| {
        Reply::Message(Box::new(ServerMessage::Error {
            code: code.to_string(),
            message,
        }))
    };
    while let Some(next) = stream.next().await {
        let msg = match next {
            Ok(msg) => msg,
            Err(e) => {
                if let Some((code, reason)) = close_code(&e) {
                    let _ = reply_tx.try_send(Reply::Close { code, reason });
                }
                break;
            }
        };
        let body = match msg {
            Message::Text(t) => t,
            Message::Binary(_) => {
                let _ = reply_tx.try_send(error("bad_message", "send JSON text frames".into()));
                continue;
            }
            Message::Close(_) => break,
            _ => continue,
        };
        state
            .metrics
            .ws_messages_received
            .fetch_add(1, Ordering::Relaxed);
        tokens = (tokens + refill.elapsed().as_secs_f64() * limit).min(limit);
        refill = Instant::now();
        if tokens < 1.0 {
            if window.elapsed() > Duration::from_secs(1) {
                window = Instant::now();
                over = 0;
            }
            over += 1;
            if over == 1 {
                let _ = reply_tx.try_send(error(
                    "rate_limited",
                    format!("at most {limit} messages per second; messages are being dropped"),
                ));
            }
            if f64::from(over) > 2.0 * limit {
                let _ = reply_tx.try_send(Reply::Close {
                    code: CLOSE_POLICY_VIOLATION,
                    reason: "message rate limit exceeded".into(),
                });
                break;
            }
            continue;
        }
        tokens -= 1.0;
        let parsed: Result<ClientMessage, _> = serde_json::from_str(&body);
        let cm = match parsed {
            Ok(m) => m,
            Err(e) => {
                let _ = reply_tx.try_send(error("bad_message", e.to_string()));
                continue;
            }
        };
        match &cm {
            ClientMessage::Auth { token } => {
                access = s.access(Some(token));
                if access != Access::Operator {
                    let _ = reply_tx.try_send(error("forbidden", "wrong operator token".into()));
                }
                continue;
            }
            ClientMessage::Rate { rate_hz } => {
                match check_rate(*rate_hz) {
                    Ok(r) => {
                        let _ = rate_tx.send(r);
                    }
                    Err(e) => {
                        let _ = reply_tx.try_send(error("invalid_field", e.message));
                    }
                }
                continue;
            }
            _ => {}
        }
        if access != Access::Operator {
            let _ = reply_tx.try_send(error(
                "forbidden",
                "observers cannot control the session: connect with ?token=<operator_token>".into(),
            ));
            continue;
        }
        if let Err(e) = handle(&state, &s, cm).await {
            let e = ApiError::from(e);
            let _ = reply_tx.try_send(error(e.code, e.message));
        }
    }
    drop(reply_tx);
    let _ = writer.await;
    state.metrics.ws_clients.fetch_sub(1, Ordering::Relaxed);
}

/// A control message from the operator, applied through the same domain calls as REST
/// (public for the `ws_message` fuzz target, docs/fuzzing.md).
pub async fn handle(
    state: &AppState,
    s: &Arc<Session>,
    cm: ClientMessage,
) -> Result<(), crate::teaching::TeachError> {
    let t = &state.teaching;
    s.touch();
    match cm {
        ClientMessage::Hand { hand_pose } => {
            let a = operator_action(&OperatorInput {
                wrench: None,
                hand_pose: Some(hand_pose),
            })?;
            Ok(s.send(Command::SetOperator(a))?)
        }
        ClientMessage::Wrench { wrench } => {
            let a = operator_action(&OperatorInput {
                wrench: Some(wrench),
                hand_pose: None,
            })?;
            Ok(s.send(Command::SetOperator(a))?)
        }
        ClientMessage::Release => {
            s.send(Command::SetOperator(
                crate::control::OperatorAction::Released,
            ))?;
            t.released(s).await
        }
        ClientMessage::StopSampling => t.stop_sampling(s).await.map(|_| ()),
        ClientMessage::Mode { mode } => {
            // In effect before the summary is stored.
            s.command(Command::SetMode(mode)).await?;
            state.persistence.changed();
            Ok(())
        }
        ClientMessage::Record { request } => {
            t.record(s, request.unwrap_or_default()).await.map(|_| ())
        }
        ClientMessage::Finish { request } => {
            let done = t.finish(s, request.unwrap_or_default()).await.map(|_| ());
            state.persistence.changed();
            done
        }
        ClientMessage::Cancel => t.cancel(s).await,
        ClientMessage::Auth { .. } | ClientMessage::Rate { .. } => Ok(()),
    }
}
