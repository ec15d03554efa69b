//! `/api/v1/sessions…`: simulated arms with their controller, the operator, the teaching
//! workflow. Anyone with the id may read; mutations need the operator token returned at
//! creation (`Authorization: Bearer <operator_token>`; 401 without, 403 wrong).

use super::error::{ApiError, ApiJson, ApiPath, OptionalJson};
use super::{AppState, bearer, teach};
use crate::control::OperatorAction;
use crate::rt::Command;
use crate::session::{NewSession, Session, SessionManager};
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, put};
use std::sync::Arc;
use vguide_shared::protocol::{
    AttachGuide, ClockKind, CreateSession, FinishRequest, Gains, GuideVersion, ModeRequest,
    OperatorInput, RecordRequest, RecordingState, ResetRequest, SessionCreated, SessionInfo,
    SessionState, StepRequest,
};

pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/sessions", post(create_session).get(list_sessions))
        .route("/sessions/{id}", get(get_session).delete(delete_session))
        .route("/sessions/{id}/step", post(step))
        .route("/sessions/{id}/mode", put(set_mode))
        .route("/sessions/{id}/guide", put(set_guide))
        .route("/sessions/{id}/operator", put(set_operator))
        .route("/sessions/{id}/gains", put(set_gains))
        .route("/sessions/{id}/reset", post(reset))
        .route("/sessions/{id}/record", post(record))
        .route("/sessions/{id}/record/finish", post(finish))
        .route("/sessions/{id}/record/cancel", post(cancel))
        .route("/sessions/{id}/ws", get(super::ws::upgrade))
}

fn operator(state: &AppState, id: &str, headers: &HeaderMap) -> Result<Arc<Session>, ApiError> {
    let s = state.sessions.get(id)?;
    s.authorize(bearer(headers))?;
    Ok(s)
}

async fn current(s: &Arc<Session>) -> Json<SessionState> {
    s.absorb_samples().await;
    Json(s.state(&s.snapshot()))
}

/// Loads a guide version for a session.
async fn load_version(
    state: &AppState,
    guide_id: i64,
    version: Option<u32>,
) -> Result<GuideVersion, ApiError> {
    let v = match version {
        Some(v) => state.storage.version(guide_id, v).await?,
        None => state.storage.latest(guide_id).await?,
    };
    v.ok_or_else(|| {
        ApiError::field(
            "guide_id",
            match version {
                Some(v) => format!("guide {guide_id} has no version {v}"),
                None => format!("guide {guide_id} not found"),
            },
        )
    })
}

/// Create a session (default robot at its start pose, paused on a manual clock or running at
/// 1 kHz in real time).
#[utoipa::path(post, path = "/api/v1/sessions", tag = "sessions", request_body = CreateSession,
    responses((status = 201, body = SessionCreated), (status = 422, body = super::error::ErrorBody),
              (status = 429, body = super::error::ErrorBody, description = "Session limit reached")))]
pub async fn create_session(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<CreateSession>,
) -> Result<Response, ApiError> {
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
    if req.version.is_some() && req.guide_id.is_none() {
        return Err(ApiError::field("version", "`version` needs `guide_id`"));
    }
    let guide = match req.guide_id {
        Some(id) => Some(load_version(&state, id, req.version).await?),
        None => None,
    };
    let s = state.sessions.create(NewSession {
        clock: req.clock.unwrap_or_default(),
        gains,
        mode: req.mode.unwrap_or_default(),
        scenario,
    })?;
    if let Some(g) = guide {
        let mut teach = s.teach.lock().await;
        let g = Arc::new(g);
        if let Err(e) = s.attach(&mut teach, Some(g.clone()), req.version.is_none()) {
            drop(teach);
            state.sessions.remove(&s.id);
            return Err(e);
        }
        if let Some(sc) = &s.scenario
            && let Ok((_, spline)) = super::guides::build(&g.spec())
        {
            s.set_metrics(Some(sc.metrics(&spline, g.programming_time_s)));
        }
    }
    if s.clock == ClockKind::Manual {
        // Apply the initial commands (mode, guide) so the first state shows them.
        s.step(1).await?;
    }
    let body = SessionCreated {
        id: s.id.clone(),
        operator_token: SessionManager::token_of(&s).to_string(),
        state: s.state(&s.snapshot()),
    };
    let loc = format!("/api/v1/sessions/{}", s.id);
    tracing::info!(session = %s.id, clock = ?s.clock, "session created");
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(body)).into_response())
}

/// List sessions.
#[utoipa::path(get, path = "/api/v1/sessions", tag = "sessions", responses((status = 200, body = Vec<SessionInfo>)))]
pub async fn list_sessions(State(state): State<AppState>) -> Json<Vec<SessionInfo>> {
    Json(
        state
            .sessions
            .list()
            .iter()
            .map(|s| {
                let snap = s.snapshot();
                SessionInfo {
                    id: s.id.clone(),
                    clock: s.clock,
                    mode: snap.mode,
                    guide: snap.guide,
                    tick: snap.tick,
                    scenario: s.scenario.as_ref().map(|sc| sc.name.clone()),
                }
            })
            .collect(),
    )
}

/// The state snapshot (q, q̇, tool and VM poses, s_vm, forces, mode, timing statistics).
#[utoipa::path(get, path = "/api/v1/sessions/{id}", tag = "sessions", params(("id" = String, Path)),
    responses((status = 200, body = SessionState), (status = 404, body = super::error::ErrorBody)))]
pub async fn get_session(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<SessionState>, ApiError> {
    let s = state.sessions.get(&id)?;
    Ok(current(&s).await)
}

/// Delete a session (its real-time loop stops).
#[utoipa::path(delete, path = "/api/v1/sessions/{id}", tag = "sessions", params(("id" = String, Path)),
    security(("operator_token" = [])),
    responses((status = 204), (status = 401, body = super::error::ErrorBody), (status = 403, body = super::error::ErrorBody),
              (status = 404, body = super::error::ErrorBody)))]
pub async fn delete_session(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
) -> Result<StatusCode, ApiError> {
    operator(&state, &id, &headers)?;
    state.sessions.remove(&id);
    tracing::info!(session = %id, "session deleted");
    Ok(StatusCode::NO_CONTENT)
}

/// Run `ticks` control periods of 1 ms (manual clock only).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/step", tag = "sessions", params(("id" = String, Path)),
    request_body = StepRequest, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 409, body = super::error::ErrorBody, description = "Not a manual-clock session"),
              (status = 422, body = super::error::ErrorBody)))]
pub async fn step(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
    ApiJson(req): ApiJson<StepRequest>,
) -> Result<Json<SessionState>, ApiError> {
    let s = operator(&state, &id, &headers)?;
    let snap = s.step(req.ticks).await?;
    Ok(Json(s.state(&snap)))
}

/// Applies a command, steps a manual session once so it takes effect, returns the state.
async fn command(s: &Arc<Session>, cmd: Command) -> Result<Json<SessionState>, ApiError> {
    s.send(cmd)?;
    if s.clock == ClockKind::Manual {
        // Commands take effect at the next tick: run one so the answer shows them.
        s.step(1).await?;
    }
    Ok(current(s).await)
}

/// Set the controller mode.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/mode", tag = "sessions", params(("id" = String, Path)),
    request_body = ModeRequest, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = super::error::ErrorBody)))]
pub async fn set_mode(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
    ApiJson(req): ApiJson<ModeRequest>,
) -> Result<Json<SessionState>, ApiError> {
    let s = operator(&state, &id, &headers)?;
    command(&s, Command::SetMode(req.mode)).await
}

/// Attach a guide version or hot-swap to another (`guide_id: null` detaches). Without
/// `version` the session follows the guide's latest version as it is edited.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/guide", tag = "sessions", params(("id" = String, Path)),
    request_body = AttachGuide, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = super::error::ErrorBody)))]
pub async fn set_guide(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
    ApiJson(req): ApiJson<AttachGuide>,
) -> Result<Json<SessionState>, ApiError> {
    let s = operator(&state, &id, &headers)?;
    let version = match req.guide_id {
        Some(g) => Some(Arc::new(load_version(&state, g, req.version).await?)),
        None => {
            if req.version.is_some() {
                return Err(ApiError::field("version", "`version` needs `guide_id`"));
            }
            None
        }
    };
    {
        let mut teach = s.teach.lock().await;
        if teach.recording.is_some() {
            return Err(ApiError::conflict(
                "recording_in_progress",
                "finish or cancel the recording before changing the guide",
            ));
        }
        s.attach(&mut teach, version.clone(), req.version.is_none())?;
        if let Some(sc) = &s.scenario {
            let m = version
                .as_ref()
                .and_then(|v| super::guides::build(&v.spec()).ok())
                .map(|(_, spline)| {
                    sc.metrics(&spline, version.as_ref().and_then(|v| v.programming_time_s))
                });
            s.set_metrics(m);
        }
    }
    if s.clock == ClockKind::Manual {
        s.step(1).await?;
    }
    Ok(current(&s).await)
}

/// The operator: `{ "wrench": [6] }`, `{ "hand_pose": { position, orientation? } }` or `{}`
/// (release). Forces in N, torques in N·m, world frame, at the TCP.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/operator", tag = "sessions", params(("id" = String, Path)),
    request_body = OperatorInput, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = super::error::ErrorBody)))]
pub async fn set_operator(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
    ApiJson(req): ApiJson<OperatorInput>,
) -> Result<Json<SessionState>, ApiError> {
    let s = operator(&state, &id, &headers)?;
    let action = validate_operator(&req)?;
    command(&s, Command::SetOperator(action)).await
}

/// Checks an operator input: finite numbers, a non-zero hand quaternion, forces ≤ 1 kN.
pub fn validate_operator(req: &OperatorInput) -> Result<OperatorAction, ApiError> {
    if let Some(w) = req.wrench
        && let Some(i) = w.iter().position(|v| !v.is_finite() || v.abs() > 1000.0)
    {
        return Err(ApiError::field(
            format!("wrench[{i}]"),
            "must be a finite number with |value| ≤ 1000",
        ));
    }
    if let Some(h) = req.hand_pose {
        if let Some(i) = h
            .position
            .iter()
            .position(|v| !v.is_finite() || v.abs() > 10.0)
        {
            return Err(ApiError::field(
                format!("hand_pose.position[{i}]"),
                "must be a finite number within ±10 m",
            ));
        }
        if let Some(q) = h.orientation {
            vguide_shared::guide::validate_key_point(
                0,
                &vguide_shared::KeyPoint {
                    position: h.position,
                    orientation: q,
                },
            )
            .map_err(|e| ApiError::field("hand_pose.orientation", e.to_string()))?;
        }
    }
    OperatorAction::from_input(req).map_err(|m| ApiError::field("body", m))
}

/// Replace the controller gains.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/gains", tag = "sessions", params(("id" = String, Path)),
    request_body = Gains, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = super::error::ErrorBody)))]
pub async fn set_gains(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
    ApiJson(gains): ApiJson<Gains>,
) -> Result<Json<SessionState>, ApiError> {
    let s = operator(&state, &id, &headers)?;
    gains.validate().map_err(|(f, m)| ApiError::field(f, m))?;
    command(&s, Command::SetGains(gains)).await
}

/// Put the arm at rest in a configuration (default: the session's start pose).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/reset", tag = "sessions", params(("id" = String, Path)),
    request_body = ResetRequest, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = super::error::ErrorBody)))]
pub async fn reset(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
    OptionalJson(req): OptionalJson<ResetRequest>,
) -> Result<Json<SessionState>, ApiError> {
    let s = operator(&state, &id, &headers)?;
    let q = req.q.unwrap_or(s.start_q);
    for (i, (v, j)) in q.iter().zip(&state.robot.joints).enumerate() {
        if !v.is_finite() || *v < j.lower_rad || *v > j.upper_rad {
            return Err(ApiError::field(
                format!("q[{i}]"),
                format!(
                    "must be within the joint limits [{}, {}] rad",
                    j.lower_rad, j.upper_rad
                ),
            ));
        }
    }
    s.send(Command::SetOperator(OperatorAction::Released))?;
    command(&s, Command::SetConfiguration(q)).await
}

/// The record button (see the teaching workflow in the README).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/record", tag = "teaching", params(("id" = String, Path)),
    request_body = RecordRequest, security(("operator_token" = [])),
    responses((status = 200, body = RecordingState), (status = 409, body = super::error::ErrorBody)))]
pub async fn record(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
    OptionalJson(body): OptionalJson<RecordRequest>,
) -> Result<Json<RecordingState>, ApiError> {
    let s = operator(&state, &id, &headers)?;
    Ok(Json(teach::record(&s, body).await?))
}

/// Finish the recording: build (phase 1), teach orientations (phase 2) or refine (portion).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/record/finish", tag = "teaching", params(("id" = String, Path)),
    request_body = FinishRequest, security(("operator_token" = [])),
    responses((status = 201, body = GuideVersion), (status = 409, body = super::error::ErrorBody),
              (status = 422, body = super::error::ErrorBody)))]
pub async fn finish(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
    OptionalJson(body): OptionalJson<FinishRequest>,
) -> Result<Response, ApiError> {
    let s = operator(&state, &id, &headers)?;
    let v = teach::finish(&state, &s, body).await?;
    if s.clock == ClockKind::Manual {
        s.step(1).await?;
    }
    let loc = format!("/api/v1/guides/{}/versions/{}", v.id, v.version);
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(v)).into_response())
}

/// Cancel the recording.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/record/cancel", tag = "teaching", params(("id" = String, Path)),
    security(("operator_token" = [])),
    responses((status = 204), (status = 409, body = super::error::ErrorBody)))]
pub async fn cancel(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiPath(id): ApiPath<String>,
) -> Result<StatusCode, ApiError> {
    let s = operator(&state, &id, &headers)?;
    teach::cancel(&state, &s).await?;
    Ok(StatusCode::NO_CONTENT)
}
