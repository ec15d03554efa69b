//! Every instance answers every session route (docs/cluster.md, "Forwarding"): a request for a
//! session that another live instance runs is sent on to that instance over HTTP — same
//! method, path, query, body, `Authorization` and `Content-Type` — and its answer is returned
//! as if it were local. A forwarded request carries [`FORWARDED_BY`], and is never forwarded
//! again (an owner that no longer has the session answers 404 itself). The WebSocket is not
//! proxied: its upgrade on a non-owner is 421 `session_elsewhere` with `details.ws_url`, the
//! URL the viewer connects to (as `SessionInfo::ws_url` says).

use super::AppState;
use super::error::ApiError;
use crate::session::Whereabouts;
use crate::storage::SessionRow;
use axum::extract::{OriginalUri, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use serde_json::json;
use std::time::Duration;

/// Header of a forwarded request: the id of the instance that forwarded it.
pub const FORWARDED_BY: &str = "x-vguide-forwarded-by";
/// Longest a forwarded call may take (a `step` of 20 000 ticks takes ~0.3 s).
const TIMEOUT: Duration = Duration::from_secs(30);

/// The HTTP client instances talk to each other with.
pub fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(TIMEOUT)
        .connect_timeout(Duration::from_secs(2))
        // Internal calls go to the advertised URL as given; never through a proxy.
        .no_proxy()
        .build()
        .unwrap_or_default()
}

/// The session id of `/…/sessions/{id}[/…]`, if the path has one.
fn session_id(path: &str) -> Option<&str> {
    let mut parts = path.split('/').skip_while(|p| *p != "sessions").skip(1);
    parts.next().filter(|id| !id.is_empty())
}

/// Middleware on the session routes: forwards what another instance owns.
pub async fn to_owner(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if req.headers().contains_key(FORWARDED_BY) {
        return next.run(req).await;
    }
    let path = req.uri().path().to_string();
    let Some(id) = session_id(&path) else {
        return next.run(req).await;
    };
    if state.sessions.get(id).is_ok() {
        return next.run(req).await;
    }
    match state.cluster.whereabouts(id).await {
        Ok(Whereabouts::Remote(row)) if path.ends_with("/ws") => elsewhere(&row),
        Ok(Whereabouts::Remote(row)) => match forward(&state, &row, req).await {
            Ok(r) => r,
            Err(e) => e.into_response(),
        },
        Ok(Whereabouts::Moving { retry_after_s }) => moving(id, retry_after_s),
        // Not in the store: answered here (404).
        Ok(Whereabouts::Unknown) => next.run(req).await,
        Err(e) => ApiError::from(e).into_response(),
    }
}

/// 503 with `Retry-After`: the session's instance just stopped and another restarts it.
fn moving(id: &str, retry_after_s: u32) -> Response {
    let mut r = ApiError::new(
        StatusCode::SERVICE_UNAVAILABLE,
        "session_moving",
        format!(
            "session {id} is moving: its instance stopped and another instance restarts it \
             within seconds; retry"
        ),
    )
    .with_details(json!({ "retry_after_s": retry_after_s }))
    .into_response();
    if let Ok(v) = HeaderValue::from_str(&retry_after_s.to_string()) {
        r.headers_mut().insert(header::RETRY_AFTER, v);
    }
    r
}

/// 421: the WebSocket of a session on another instance.
fn elsewhere(row: &SessionRow) -> Response {
    let url = row.owner_url.as_deref().unwrap_or_default();
    let ws = crate::session::ws_url(url, &row.id);
    ApiError::new(
        StatusCode::MISDIRECTED_REQUEST,
        "session_elsewhere",
        format!("session {} runs on instance {url}: connect to {ws}", row.id),
    )
    .with_details(json!({ "ws_url": ws, "instance": row.owner }))
    .into_response()
}

/// Sends `req` to the session's owner and answers what it answered.
async fn forward(state: &AppState, row: &SessionRow, req: Request) -> Result<Response, ApiError> {
    let path_and_query = req
        .extensions()
        .get::<OriginalUri>()
        .and_then(|u| u.0.path_and_query().cloned())
        .or_else(|| req.uri().path_and_query().cloned())
        .map_or_else(String::new, |p| p.to_string());
    let method = req.method().clone();
    let headers = req.headers().clone();
    let body = axum::body::to_bytes(req.into_body(), state.config.max_body_bytes)
        .await
        .map_err(|_| {
            ApiError::new(
                StatusCode::PAYLOAD_TOO_LARGE,
                "body_too_large",
                format!(
                    "bodies are limited to {} bytes",
                    state.config.max_body_bytes
                ),
            )
        })?;
    let to = Target {
        id: row.owner.as_deref().unwrap_or_default(),
        url: row.owner_url.as_deref().unwrap_or_default(),
    };
    send(state, to, method, &path_and_query, &headers, body).await
}

/// An instance to send a request to.
#[derive(Clone, Copy, Debug)]
pub struct Target<'a> {
    pub id: &'a str,
    pub url: &'a str,
}

/// Sends one request to another instance (`Authorization` and `Content-Type` from
/// `headers`) and answers its status, `Content-Type`, `Location`, `Retry-After` and body,
/// with `x-vguide-instance` naming it.
pub async fn send(
    state: &AppState,
    to: Target<'_>,
    method: axum::http::Method,
    path_and_query: &str,
    headers: &axum::http::HeaderMap,
    body: bytes::Bytes,
) -> Result<Response, ApiError> {
    let url = format!("{}{path_and_query}", to.url.trim_end_matches('/'));
    let mut out = state
        .http
        .request(method, &url)
        .header(FORWARDED_BY, &state.cluster.instance().id);
    for name in [header::AUTHORIZATION, header::CONTENT_TYPE] {
        if let Some(v) = headers.get(&name) {
            out = out.header(name, v);
        }
    }
    let unreachable = |e: reqwest::Error| {
        ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "instance_unreachable",
            format!(
                "instance {} ({}) does not answer ({e}); if it stopped, another instance \
                 takes its sessions over within 6 s",
                to.id, to.url
            ),
        )
        .with_details(json!({ "instance": to.id }))
    };
    let answer = out.body(body).send().await.map_err(unreachable)?;
    let status = answer.status();
    let mut back = axum::http::HeaderMap::new();
    for name in [header::CONTENT_TYPE, header::LOCATION, header::RETRY_AFTER] {
        if let Some(v) = answer.headers().get(&name) {
            back.insert(name, v.clone());
        }
    }
    let bytes = answer.bytes().await.map_err(unreachable)?;
    let mut resp = (status, back, bytes).into_response();
    if let Ok(v) = HeaderValue::from_str(to.id) {
        resp.headers_mut().insert("x-vguide-instance", v);
    }
    Ok(resp)
}

#[cfg(test)]
mod tests {
    use super::session_id;

    #[test]
    fn session_ids_from_paths() {
        assert_eq!(session_id("/sessions/abc/step"), Some("abc"));
        assert_eq!(session_id("/api/v1/sessions/abc"), Some("abc"));
        assert_eq!(session_id("/sessions"), None);
        assert_eq!(session_id("/sessions/"), None);
        assert_eq!(session_id("/guides/1"), None);
    }
}
