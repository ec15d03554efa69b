//! Target `rest`: REST JSON bodies (and query strings) through the real router
//! ([`vguide_server::app`]) and its extractors (`server/src/api/extract.rs`), in memory with
//! tower's `oneshot`, against the shared fixture (`fixture.rs`).
//!
//! Input: byte 0 picks the route (low 5 bits) and the content type (high 3 bits), byte 1 the
//! path's key point index, the rest is the body (the query string for `GET` routes). Checked:
//! no panic, no 500, every error a JSON `{ "error": … }`, no `null` inside an array of a
//! success body (serde writes NaN as `null`), no non-finite fault in the session.

use crate::check::Finding;
use crate::fixture::{self, Fixture, send};
use axum::body::Body;
use axum::http::{Request, StatusCode};
use vguide_shared::protocol::FaultKind;

/// (method, path after `/api/v1`, with `{g}` the guide, `{s}` the session, `{k}` an index;
/// whether it takes the operator token).
const ROUTES: [(&str, &str, bool); 20] = [
    ("POST", "/guides", false),
    ("PUT", "/guides/{g}/key_points/{k}", false),
    ("POST", "/guides/{g}/key_points", false),
    ("DELETE", "/guides/{g}/key_points/{k}", false),
    ("POST", "/guides/{g}/refine", false),
    ("POST", "/guides/{g}/refine_orientation", false),
    ("POST", "/guides/{g}/revert", false),
    ("GET", "/guides/{g}/samples", false),
    ("GET", "/guides/{g}/metrics", false),
    ("POST", "/sessions", false),
    ("PUT", "/sessions/{s}/operator", true),
    ("POST", "/sessions/{s}/step", true),
    ("PUT", "/sessions/{s}/mode", true),
    ("PUT", "/sessions/{s}/guide", true),
    ("PUT", "/sessions/{s}/gains", true),
    ("POST", "/sessions/{s}/reset", true),
    ("POST", "/sessions/{s}/record", true),
    ("POST", "/sessions/{s}/record/finish", true),
    ("POST", "/sessions/{s}/record/cancel", true),
    ("GET", "/guides/{g}/versions/{k}", false),
];

/// Ticks per `step` the harness lets through (the server allows 20 000; a long step is slow,
/// not interesting).
const MAX_FUZZ_TICKS: u64 = 50;

const CONTENT_TYPES: [Option<&str>; 8] = [
    Some("application/json"),
    Some("application/json; charset=utf-8"),
    None,
    Some("text/plain"),
    Some("application/json"),
    Some("APPLICATION/JSON"),
    Some("application/jsonx"),
    Some("application/json"),
];

pub fn run(data: &[u8]) -> Result<(), Finding> {
    let [selector, index, body @ ..] = data else {
        return Ok(());
    };
    let (method, template, operator) = ROUTES[usize::from(selector & 0x1f) % ROUTES.len()];
    if template.ends_with("/step") && too_long_step(body) {
        return Ok(());
    }
    let f = fixture::get();
    let k = match index {
        0..=199 => (index % 12).to_string(),
        200..=219 => "-1".into(),
        220..=239 => "99999999999999999999999".into(),
        _ => "x%20y".into(),
    };
    let mut uri = format!("/api/v1{template}")
        .replace("{g}", &f.guide_id.to_string())
        .replace("{s}", &f.session.id)
        .replace("{k}", &k);
    let mut req = Request::builder().method(method);
    let body = if method == "GET" {
        uri = format!("{uri}?{}", query(body));
        Vec::new()
    } else {
        body.to_vec()
    };
    req = req.uri(uri.as_str()).header("host", "127.0.0.1:8080");
    if let Some(ct) = CONTENT_TYPES[usize::from(selector >> 5)] {
        req = req.header("content-type", ct);
    }
    if operator {
        req = req.header("authorization", format!("Bearer {}", f.token));
    }
    let req = req
        .body(Body::from(body))
        .map_err(|e| Finding(format!("harness built a bad request: {e}")))?;
    let faults_before = f.session.snapshot().fault_count;
    let (status, bytes) = f.rt.block_on(send(&f.router, req));
    check_response(method, &uri, status, &bytes)?;
    if template == "/sessions" && status == StatusCode::CREATED {
        delete_created(f, &bytes)?;
    }
    check_faults(f, faults_before)
}

fn too_long_step(body: &[u8]) -> bool {
    serde_json::from_slice::<serde_json::Value>(body)
        .ok()
        .and_then(|v| v.get("ticks").and_then(serde_json::Value::as_u64))
        .is_some_and(|t| t > MAX_FUZZ_TICKS)
}

/// The bytes as a query string: URI-safe bytes as they are, the others percent-encoded.
fn query(bytes: &[u8]) -> String {
    let mut q = String::with_capacity(bytes.len());
    for &b in bytes {
        if b.is_ascii_alphanumeric() || b"-._~=&+%!$'()*,;:@/?".contains(&b) {
            q.push(char::from(b));
        } else {
            q.push_str(&format!("%{b:02X}"));
        }
    }
    q
}

pub(crate) fn check_response(
    method: &str,
    uri: &str,
    status: StatusCode,
    bytes: &[u8],
) -> Result<(), Finding> {
    let text = String::from_utf8_lossy(bytes);
    if status == StatusCode::INTERNAL_SERVER_ERROR {
        return Err(Finding(format!("{method} {uri}: 500 {text}")));
    }
    let json: Option<serde_json::Value> = serde_json::from_slice(bytes).ok();
    if status.is_client_error() || status.is_server_error() {
        let is_error = json
            .as_ref()
            .is_some_and(|v| v["error"]["code"].is_string() && v["error"]["message"].is_string());
        if !is_error {
            return Err(Finding(format!(
                "{method} {uri}: {status} without a JSON error: {text}"
            )));
        }
    } else if let Some(v) = json
        && let Some(path) = null_in_array(&v, "")
    {
        return Err(Finding(format!(
            "{method} {uri}: {status} has null (NaN?) at {path}"
        )));
    }
    Ok(())
}

/// The path of a `null` element of an array (serde_json writes NaN and ±inf as `null`).
pub(crate) fn null_in_array(v: &serde_json::Value, at: &str) -> Option<String> {
    match v {
        serde_json::Value::Array(items) => items.iter().enumerate().find_map(|(i, x)| {
            if x.is_null() {
                Some(format!("{at}[{i}]"))
            } else {
                null_in_array(x, &format!("{at}[{i}]"))
            }
        }),
        serde_json::Value::Object(m) => m
            .iter()
            .find_map(|(k, x)| null_in_array(x, &format!("{at}.{k}"))),
        _ => None,
    }
}

fn delete_created(f: &Fixture, bytes: &[u8]) -> Result<(), Finding> {
    let v: serde_json::Value = serde_json::from_slice(bytes).unwrap_or_default();
    let (Some(id), Some(token)) = (v["id"].as_str(), v["operator_token"].as_str()) else {
        return Err(Finding(format!("201 session without id or token: {v}")));
    };
    let uri = format!("/api/v1/sessions/{id}");
    let (status, _) =
        f.rt.block_on(fixture::call(&f.router, "DELETE", &uri, Some(token), ""));
    if status.is_success() {
        Ok(())
    } else {
        Err(Finding(format!("deleting a created session: {status}")))
    }
}

/// A non-finite fault of the fixture's session since `before` is a finding: every input
/// the API let through was finite.
pub(crate) fn check_faults(f: &Fixture, before: u64) -> Result<(), Finding> {
    let snap = f.session.snapshot();
    if snap.fault_count <= before {
        return Ok(());
    }
    let new = (snap.fault_count - before) as usize;
    let faults = snap.fault_list();
    for fault in faults.iter().rev().take(new) {
        if matches!(
            fault.kind,
            FaultKind::NonFiniteCommand | FaultKind::NonFiniteOutput | FaultKind::NonFiniteState
        ) {
            return Err(Finding(format!("session fault {fault:?}")));
        }
    }
    Ok(())
}
