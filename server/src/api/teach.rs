//! `/api/v1/sessions/{id}/record…`: the teaching buttons over REST (the same calls exist on
//! the WebSocket). The workflow itself is [`crate::teaching`].

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::extract::{Operator, OptionalJson};
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use vguide_shared::protocol::{FinishReply, FinishRequest, RecordRequest, RecordingState};

pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/sessions/{id}/record", post(record))
        .route("/sessions/{id}/record/finish", post(finish))
        .route("/sessions/{id}/record/cancel", post(cancel))
        .route("/sessions/{id}/record/stop", post(stop_sampling))
}

/// The record button (see the teaching workflow in the README).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/record", tag = "teaching", params(("id" = String, Path)),
    request_body = Option<RecordRequest>, security(("operator_token" = [])),
    responses((status = 200, body = RecordingState), (status = 409, body = ErrorBody)))]
pub async fn record(
    State(state): State<AppState>,
    Operator(s): Operator,
    OptionalJson(body): OptionalJson<RecordRequest>,
) -> Result<Json<RecordingState>, ApiError> {
    Ok(Json(state.teaching.record(&s, body).await?))
}

/// Finish the recording: build (phase 1), teach orientations (phase 2) or refine (portion).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/record/finish", tag = "teaching", params(("id" = String, Path)),
    request_body = Option<FinishRequest>, security(("operator_token" = [])),
    responses((status = 201, body = FinishReply), (status = 409, body = ErrorBody),
              (status = 422, body = ErrorBody)))]
pub async fn finish(
    State(state): State<AppState>,
    Operator(s): Operator,
    OptionalJson(body): OptionalJson<FinishRequest>,
) -> Result<Response, ApiError> {
    let reply = state.teaching.finish(&s, body).await?;
    s.settle().await?;
    state.persistence.changed();
    let v = &reply.version;
    let loc = format!("/api/v1/guides/{}/versions/{}", v.id, v.version);
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(reply)).into_response())
}

/// Cancel the recording.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/record/cancel", tag = "teaching", params(("id" = String, Path)),
    security(("operator_token" = [])),
    responses((status = 204), (status = 409, body = ErrorBody)))]
pub async fn cancel(
    State(state): State<AppState>,
    Operator(s): Operator,
) -> Result<StatusCode, ApiError> {
    state.teaching.cancel(&s).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// Stop continuous sampling; the recording stays (finish it, or record again to resume).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/record/stop", tag = "teaching", params(("id" = String, Path)),
    security(("operator_token" = [])),
    responses((status = 200, body = RecordingState), (status = 409, body = ErrorBody)))]
pub async fn stop_sampling(
    State(state): State<AppState>,
    Operator(s): Operator,
) -> Result<Json<RecordingState>, ApiError> {
    Ok(Json(state.teaching.stop_sampling(&s).await?))
}
