//! The error responses of the OpenAPI document (docs/architecture.md §13, "What the document
//! promises"). The handlers declare their own outcomes; the errors that come from the
//! extractors, the auth extractor, the Host check and the cluster's forwarding are the same
//! for every route of a kind, so they are added here, from what each operation has: a body,
//! query or path parameters, a security requirement, a session in its path.

use utoipa::openapi::path::{Operation, ParameterIn};
use utoipa::openapi::security::SecurityRequirement;
use utoipa::openapi::{Content, OpenApi, Ref, RefOr, ResponseBuilder};

/// Adds the shared error responses to every operation that can give them.
pub struct ErrorResponses;

/// A response with the JSON error body (`ErrorBody`).
fn error(description: &str) -> RefOr<utoipa::openapi::Response> {
    RefOr::T(
        ResponseBuilder::new()
            .description(description)
            .content(
                "application/json",
                Content::new(Some(Ref::from_schema_name("ErrorBody"))),
            )
            .build(),
    )
}

/// Documents `status` on `op` unless the handler already did.
fn add(op: &mut Operation, status: u16, description: &str) {
    op.responses
        .responses
        .entry(status.to_string())
        .or_insert_with(|| error(description));
}

/// Whether the operation needs the named security scheme.
fn needs(op: &Operation, scheme: &str) -> bool {
    op.security
        .iter()
        .flatten()
        .any(|req| serde_json::to_value(req).is_ok_and(|v| v.get(scheme).is_some()))
}

/// Routes that need `--api-token` when one is set: every guide write, and session creation
/// under `--sessions-need-api-token`. Optional in the document (`{}` is the second
/// alternative), since a loopback server may run without one.
fn api_token_route(path: &str, method: &str) -> bool {
    ((path.starts_with("/api/v1/guides") || path.starts_with("/api/v1/libraries"))
        && method != "get")
        || (path == "/api/v1/sessions" && method == "post")
}

fn document(path: &str, method: &str, op: &mut Operation) {
    if api_token_route(path, method) && op.security.is_none() {
        op.security = Some(vec![
            SecurityRequirement::new("api_token", Vec::<String>::new()),
            SecurityRequirement::default(),
        ]);
    }
    add(
        op,
        421,
        "`host_not_allowed`: the Host header is not a name this server serves",
    );
    let params = op.parameters.iter().flatten();
    let (mut in_path, mut in_query) = (false, false);
    for p in params {
        match p.parameter_in {
            ParameterIn::Path => in_path = true,
            ParameterIn::Query => in_query = true,
            _ => {}
        }
    }
    if in_path {
        add(
            op,
            400,
            "`invalid_path`: a path parameter does not parse (details.field)",
        );
        add(op, 404, "`not_found`: no such resource");
    }
    if in_query {
        add(
            op,
            400,
            "`invalid_query`: a query parameter is unknown or does not parse",
        );
        add(
            op,
            422,
            "A query parameter is out of range (details.field names it)",
        );
    }
    if op.request_body.is_some() {
        add(op, 400, "`malformed_json`: the body is not JSON");
        add(
            op,
            408,
            "`body_timeout`: the body did not arrive within --body-timeout-s",
        );
        add(
            op,
            413,
            "`body_too_large`: the body is over the route's limit",
        );
        add(
            op,
            415,
            "`unsupported_media_type`: Content-Type is not application/json",
        );
        add(
            op,
            422,
            "The body is JSON but does not fit (details.field names the field)",
        );
    }
    if needs(op, "operator_token") || needs(op, "api_token") {
        add(
            op,
            401,
            "`unauthorized`: the token is missing or wrong (Authorization: Bearer)",
        );
        add(
            op,
            403,
            "`forbidden`: the token is valid but does not allow this",
        );
    }
    if path.starts_with("/api/v1/sessions/{id}/") && method != "get" {
        add(
            op,
            409,
            "The session's state forbids it now: `recording_in_progress`, `wrong_mode`, \
             `not_manual`, `no_guide`, `no_recording`, …",
        );
    }
    if path.starts_with("/api/v1/sessions/{id}") {
        add(
            op,
            503,
            "`session_moving` (Retry-After) while the session's instance is replaced, \
             or `instance_unreachable`",
        );
    }
    if path == "/api/v1/sessions" && method == "post" {
        add(
            op,
            429,
            "`rate_limited` (this address creates too fast; Retry-After) or \
             `too_many_sessions` (at --max-sessions; the message says when one frees up)",
        );
        add(
            op,
            503,
            "`runtime_full`: no real-time worker has room for another session",
        );
    }
    let guide_write = path.starts_with("/api/v1/guides") && method != "get";
    if guide_write {
        add(
            op,
            409,
            "`version_conflict` (base_version is not the latest) or `guide_in_use` (a live session follows it)",
        );
        add(
            op,
            503,
            "`store_unavailable`: the guide store is not reachable",
        );
    }
}

impl utoipa::Modify for ErrorResponses {
    fn modify(&self, api: &mut OpenApi) {
        for (path, item) in api.paths.paths.iter_mut() {
            let ops = [
                ("get", item.get.as_mut()),
                ("put", item.put.as_mut()),
                ("post", item.post.as_mut()),
                ("delete", item.delete.as_mut()),
            ];
            for (method, op) in ops {
                if let Some(op) = op {
                    document(path, method, op);
                }
            }
        }
    }
}
