//! `/api/v1/sessions…`: simulated arms with their controller and the operator. Anyone with
//! the id may read; mutations need the operator token returned at creation
//! (`Authorization: Bearer <operator_token>`; 401 without, 403 wrong), checked by the
//! [`Operator`] extractor before the body is read.

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::extract::{ApiJson, ApiPath, Operator, OptionalJson};
use crate::control::OperatorAction;
use crate::rt::Command;
use crate::session::{
    ExternalSpec, Identity, NewSession, Placement, SessionError, check_configuration,
    operator_action,
};
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, put};
use vguide_shared::protocol::{
    AttachGuide, BridgeEndpoint, CreateSession, Gains, GuideRef, ModeRequest, OperatorInput,
    PlantKind, ResetRequest, SessionCreated, SessionInfo, SessionState, StepRequest,
};

pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/sessions", post(create_session).get(list_sessions))
        .route("/sessions/{id}", get(get_session).delete(delete_session))
        .route("/sessions/{id}/info", get(session_info))
        .route("/sessions/{id}/step", post(step))
        .route("/sessions/{id}/mode", put(set_mode))
        .route("/sessions/{id}/guide", put(set_guide))
        .route("/sessions/{id}/operator", put(set_operator))
        .route("/sessions/{id}/gains", put(set_gains))
        .route("/sessions/{id}/reset", post(reset))
}

/// Create a session (its robot — the default unless `robot` names one of `GET /api/v1/robots` — at its start pose, paused on a manual clock or running at
/// 1 kHz in real time).
#[utoipa::path(post, path = "/api/v1/sessions", tag = "sessions", request_body = CreateSession,
    responses((status = 201, body = SessionCreated), (status = 422, body = ErrorBody),
              (status = 429, body = ErrorBody, description = "Session limit reached")))]
pub async fn create_session(
    State(state): State<AppState>,
    client: Option<axum::Extension<crate::net::ClientAddr>>,
    headers: axum::http::HeaderMap,
    ApiJson(req): ApiJson<CreateSession>,
) -> Result<Response, ApiError> {
    creation_allowed(&state, client.map(|c| c.0.0.ip()), &headers)?;
    // docs/cluster.md "Placement": the least loaded live instance (or the one asked) runs it.
    if !headers.contains_key(super::forward::FORWARDED_BY) {
        let placement = state
            .cluster
            .place(req.instance.as_deref())
            .map_err(|e| ApiError::field("instance", e.to_string()))?;
        if let Placement::On(to) = placement {
            let body = serde_json::to_vec(&req).map_err(|e| ApiError::internal(e.to_string()))?;
            let target = super::forward::Target {
                id: &to.id,
                url: &to.url,
            };
            let mut headers = headers.clone();
            headers.insert(
                header::CONTENT_TYPE,
                header::HeaderValue::from_static("application/json"),
            );
            let sent = super::forward::send(
                &state,
                target,
                axum::http::Method::POST,
                "/api/v1/sessions",
                &headers,
                body.into(),
            )
            .await;
            match sent {
                // The instance chosen for its load died since its last heartbeat: run the
                // session here instead (one asked for by name is not second-guessed).
                Err(e) if e.code == "instance_unreachable" && req.instance.is_none() => {
                    tracing::warn!(instance = %to.id, "placement target does not answer; creating here");
                }
                other => return other,
            }
        }
    } else if let Some(id) = &req.instance
        && *id != state.cluster.instance().id
    {
        return Err(ApiError::field(
            "instance",
            format!("this is instance {}, not {id}", state.cluster.instance().id),
        ));
    }
    // docs/architecture.md §11: with `--api-token`, only a session created with it may write
    // guides; a wrong token is refused, none makes a session that teaches without writing.
    let bearer = super::extract::bearer(&headers);
    let api_token = state.config.api_token.as_deref();
    if bearer.is_some() {
        crate::auth::check_api_token(api_token, bearer)?;
    }
    let guide_writer = crate::auth::check_api_token(api_token, bearer).is_ok();
    let gains = req.gains.unwrap_or_default();
    gains.validate().map_err(|(f, m)| ApiError::field(f, m))?;
    let scenario = match &req.scenario {
        Some(name) => Some(
            state
                .scenarios
                .get(name)
                .ok_or_else(|| ApiError::field("scenario", format!("no scenario `{name}`")))?,
        ),
        None => None,
    };
    let robot = match &req.robot {
        Some(name) => state.robots.get(name).ok_or_else(|| {
            ApiError::field(
                "robot",
                format!(
                    "no robot `{name}` on this server (it has: {})",
                    state.robots.names().join(", ")
                ),
            )
        })?,
        None => state.robots.default_robot(),
    };
    if req.version.is_some() && req.guide_id.is_none() {
        return Err(ApiError::field("version", "`version` needs `guide_id`"));
    }
    let guide = match req.guide_id {
        Some(id) => Some(state.guides.load_named("guide_id", id, req.version).await?),
        None => None,
    };
    let external = external_spec(&req)?;
    let (identity, operator_token) = Identity::fresh();
    let s = state.sessions.create(NewSession {
        clock: req.clock.unwrap_or_default(),
        gains,
        mode: req.mode.unwrap_or_default(),
        scenario,
        identity,
        initial_q: None,
        guide_writer,
        robot,
        external: external.as_ref().map(|(x, _)| *x),
        hidden: false,
    })?;
    if let Some(g) = guide {
        let mut teach = s.teach.lock().await;
        if let Err(e) = s.attach(&mut teach, Some(g), req.version.is_none()) {
            drop(teach);
            state.sessions.remove(&s.id);
            return Err(e.into());
        }
    }
    // The initial commands (mode, guide) take effect, so the first state shows them.
    s.settle().await?;
    // The summary is stored before the creator learns the id: a session that was announced
    // survives a restart. A store that cannot take it fails the creation (nothing half-made).
    if let Err(e) = state.persistence.save(&s).await {
        state.sessions.remove(&s.id);
        return Err(e.into());
    }
    let here = state.cluster.instance();
    let body = SessionCreated {
        ws_url: crate::session::ws_url(&here.url, &s.id),
        instance: here.id.clone(),
        id: s.id.clone(),
        operator_token,
        state: s.state(&s.snapshot()),
        bridge: s
            .bridge
            .as_ref()
            .zip(external)
            .map(|(b, (_, token))| BridgeEndpoint {
                endpoint: b.url(),
                token,
                command: b.command,
                timeout_ms: b.timeout_ms,
            }),
    };
    let loc = format!("/api/v1/sessions/{}", s.id);
    tracing::info!(session = %s.id, clock = ?s.clock, "session created");
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(body)).into_response())
}

/// docs/architecture.md §11 "Creating sessions": the API token when
/// `--sessions-need-api-token`, and the per-address rate (not charged again for a creation
/// another live instance forwards: its client was charged there).
fn creation_allowed(
    state: &AppState,
    client: Option<std::net::IpAddr>,
    headers: &axum::http::HeaderMap,
) -> Result<(), ApiError> {
    if state.config.sessions_need_api_token {
        crate::auth::check_api_token(
            state.config.api_token.as_deref(),
            super::extract::bearer(headers),
        )?;
    }
    let Some(ip) = client else {
        return Ok(());
    };
    let forwarded =
        headers.contains_key(super::forward::FORWARDED_BY) && state.cluster.is_instance_address(ip);
    if forwarded {
        return Ok(());
    }
    state.create_rate.take(ip).map_err(|retry_s| {
        ApiError::new(
            StatusCode::TOO_MANY_REQUESTS,
            "rate_limited",
            format!(
                "at most {} session creations per minute from one address (bursts of {}); retry in {retry_s} s",
                state.config.session_creates_per_min,
                super::rate::BURST
            ),
        )
        .with_details(serde_json::json!({ "retry_after_s": retry_s }))
    })
}

/// The external plant a creation asks for, with the bridge token's hex form (`None`: the
/// Rapier arm). `command` and `bridge_timeout_ms` belong to external plants only.
fn external_spec(req: &CreateSession) -> Result<Option<(ExternalSpec, String)>, ApiError> {
    if req.plant != Some(PlantKind::External) {
        for (set, field) in [
            (req.command.is_some(), "command"),
            (req.bridge_timeout_ms.is_some(), "bridge_timeout_ms"),
        ] {
            if set {
                return Err(ApiError::field(
                    field,
                    format!("`{field}` is for `plant: external` sessions"),
                ));
            }
        }
        return Ok(None);
    }
    let timeout_ms = req
        .bridge_timeout_ms
        .unwrap_or(crate::bridge::DEFAULT_TIMEOUT_MS);
    if !(1..=crate::bridge::MAX_TIMEOUT_MS).contains(&timeout_ms) {
        return Err(ApiError::field(
            "bridge_timeout_ms",
            format!("must be within 1 ‥ {} ms", crate::bridge::MAX_TIMEOUT_MS),
        ));
    }
    let hex = crate::auth::random_hex(vguide_shared::bridge::TOKEN_BYTES);
    let token = vguide_shared::bridge::parse_token(&hex)
        .ok_or_else(|| ApiError::internal("bridge token"))?;
    Ok(Some((
        ExternalSpec {
            command: req.command.unwrap_or_default(),
            timeout_ms,
            token,
        },
        hex,
    )))
}

/// List the sessions of the cluster: this instance's, and those other live instances run
/// (from their summaries, ≤ 1 s old; docs/cluster.md).
#[utoipa::path(get, path = "/api/v1/sessions", tag = "sessions", responses((status = 200, body = Vec<SessionInfo>),
    (status = 503, body = ErrorBody, description = "The store is unreachable (only this instance's sessions could be listed)")))]
pub async fn list_sessions(
    State(state): State<AppState>,
) -> Result<Json<Vec<SessionInfo>>, ApiError> {
    let mut rows: Vec<SessionInfo> = state
        .sessions
        .list()
        .iter()
        .filter(|s| s.ready.load(std::sync::atomic::Ordering::Acquire))
        .map(|s| local_info(&state, s))
        .collect();
    for r in state.cluster.remote_sessions().await? {
        if rows.iter().any(|l| l.id == r.id) {
            continue;
        }
        rows.push(remote_info(r));
    }
    rows.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(Json(rows))
}

fn local_info(state: &AppState, s: &crate::session::Session) -> SessionInfo {
    let snap = s.snapshot();
    let here = state.cluster.instance();
    SessionInfo {
        id: s.id.clone(),
        clock: s.clock,
        mode: snap.mode,
        guide: snap.guide,
        tick: snap.tick,
        scenario: s.scenario.as_ref().map(|sc| sc.name.clone()),
        ws_url: crate::session::ws_url(&here.url, &s.id),
        instance: here.id.clone(),
    }
}

fn remote_info(r: crate::storage::SessionRow) -> SessionInfo {
    let url = r.owner_url.clone().unwrap_or_default();
    SessionInfo {
        ws_url: crate::session::ws_url(&url, &r.id),
        instance: r.owner.unwrap_or_default(),
        clock: r.clock,
        mode: r.mode,
        guide: r
            .guide_id
            .zip(r.guide_version)
            .map(|(id, version)| GuideRef { id, version }),
        tick: r.tick,
        scenario: r.scenario,
        id: r.id,
    }
}

/// Where a session runs: its instance and the WebSocket URL a viewer connects to (forwarded
/// to the owner when another instance runs it).
#[utoipa::path(get, path = "/api/v1/sessions/{id}/info", tag = "sessions", params(("id" = String, Path)),
    responses((status = 200, body = SessionInfo), (status = 404, body = ErrorBody)))]
pub async fn session_info(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<SessionInfo>, ApiError> {
    let s = state.sessions.get(&id)?;
    Ok(Json(local_info(&state, &s)))
}

/// The state snapshot (q, q̇, tool and VM poses, s_vm, forces, mode, timing statistics).
#[utoipa::path(get, path = "/api/v1/sessions/{id}", tag = "sessions", params(("id" = String, Path)),
    responses((status = 200, body = SessionState), (status = 404, body = ErrorBody)))]
pub async fn get_session(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<SessionState>, ApiError> {
    let s = state.sessions.get(&id)?;
    Ok(Json(s.current_state().await))
}

/// Delete a session (its real-time loop stops).
#[utoipa::path(delete, path = "/api/v1/sessions/{id}", tag = "sessions", params(("id" = String, Path)),
    security(("operator_token" = [])),
    responses((status = 204), (status = 401, body = ErrorBody), (status = 403, body = ErrorBody),
              (status = 404, body = ErrorBody),
              (status = 503, body = ErrorBody, description = "The store is unreachable; nothing was deleted")))]
pub async fn delete_session(
    State(state): State<AppState>,
    Operator(s): Operator,
) -> Result<StatusCode, ApiError> {
    // The stored summary goes first: a session deleted while the store is down is not
    // deleted (503) rather than resurrected by the next restart.
    state.persistence.delete(&s.id).await?;
    tracing::info!(session = %s.id, "session deleted");
    Ok(StatusCode::NO_CONTENT)
}

/// Run `ticks` control periods of 1 ms (manual clock only).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/step", tag = "sessions", params(("id" = String, Path)),
    request_body = StepRequest, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 409, body = ErrorBody, description = "Not a manual-clock session"),
              (status = 422, body = ErrorBody)))]
pub async fn step(
    Operator(s): Operator,
    ApiJson(req): ApiJson<StepRequest>,
) -> Result<Json<SessionState>, ApiError> {
    let snap = s.step(req.ticks).await?;
    Ok(Json(s.state(&snap)))
}

/// Applies a command, lets it take effect, answers the state.
async fn command(
    s: &crate::session::Session,
    cmd: Command,
) -> Result<Json<SessionState>, ApiError> {
    s.command(cmd).await?;
    Ok(Json(s.current_state().await))
}

/// Set the controller mode.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/mode", tag = "sessions", params(("id" = String, Path)),
    request_body = ModeRequest, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = ErrorBody)))]
pub async fn set_mode(
    State(state): State<AppState>,
    Operator(s): Operator,
    ApiJson(req): ApiJson<ModeRequest>,
) -> Result<Json<SessionState>, ApiError> {
    let reply = command(&s, Command::SetMode(req.mode)).await;
    state.persistence.changed();
    reply
}

/// Attach a guide version or hot-swap to another (`guide_id: null` detaches). Without
/// `version` the session follows the guide's latest version as it is edited.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/guide", tag = "sessions", params(("id" = String, Path)),
    request_body = AttachGuide, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = ErrorBody)))]
pub async fn set_guide(
    State(state): State<AppState>,
    Operator(s): Operator,
    ApiJson(req): ApiJson<AttachGuide>,
) -> Result<Json<SessionState>, ApiError> {
    let guide = match req.guide_id {
        Some(g) => Some(state.guides.load_named("guide_id", g, req.version).await?),
        None if req.version.is_some() => {
            return Err(ApiError::field("version", "`version` needs `guide_id`"));
        }
        None => None,
    };
    state
        .teaching
        .attach(&s, guide, req.version.is_none())
        .await?;
    s.settle().await?;
    state.persistence.changed();
    Ok(Json(s.current_state().await))
}

/// The operator: `{ "wrench": [6] }`, `{ "hand_pose": { position, orientation? } }` or `{}`
/// (release). Forces in N, torques in N·m, world frame, at the TCP.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/operator", tag = "sessions", params(("id" = String, Path)),
    request_body = OperatorInput, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = ErrorBody)))]
pub async fn set_operator(
    State(state): State<AppState>,
    Operator(s): Operator,
    ApiJson(req): ApiJson<OperatorInput>,
) -> Result<Json<SessionState>, ApiError> {
    let action = operator_action(&req)?;
    let released = action == OperatorAction::Released;
    s.command(Command::SetOperator(action)).await?;
    if released {
        state.teaching.released(&s).await?;
    }
    Ok(Json(s.current_state().await))
}

/// Replace the controller gains.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/gains", tag = "sessions", params(("id" = String, Path)),
    request_body = Gains, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = ErrorBody)))]
pub async fn set_gains(
    State(state): State<AppState>,
    Operator(s): Operator,
    ApiJson(gains): ApiJson<Gains>,
) -> Result<Json<SessionState>, ApiError> {
    gains.validate().map_err(|(f, m)| ApiError::field(f, m))?;
    s.set_gains(gains).await?;
    state.persistence.changed();
    Ok(Json(s.current_state().await))
}

/// Put the arm at rest in a configuration (default: the session's start pose).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/reset", tag = "sessions", params(("id" = String, Path)),
    request_body = Option<ResetRequest>, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = ErrorBody)))]
pub async fn reset(
    State(state): State<AppState>,
    Operator(s): Operator,
    OptionalJson(req): OptionalJson<ResetRequest>,
) -> Result<Json<SessionState>, ApiError> {
    if s.bridge.is_some() {
        return Err(SessionError::ExternalPlant {
            action: "putting the arm in a configuration",
        }
        .into());
    }
    let q = match &req.q {
        Some(q) => check_configuration(&s.robot.model, q)?,
        None => s.start_q,
    };
    s.send(Command::SetOperator(OperatorAction::Released))?;
    let reply = command(&s, Command::SetConfiguration(q)).await;
    state.persistence.changed();
    reply
}
