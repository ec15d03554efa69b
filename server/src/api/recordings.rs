//! Session recordings over HTTP (docs/recordings.md): start and stop on a session (operator
//! token), list, download (the MCAP file, streamed) and delete (the API token when one is
//! set). The domain is [`crate::recorder`].

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::extract::{ApiPath, GuideWriter, Operator, OptionalJson};
use axum::Json;
use axum::Router;
use axum::body::Body;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use vguide_shared::protocol::{SessionRecordingInfo, StartSessionRecording};

/// `/sessions/{id}/recordings…`: answered by the instance that runs the session.
pub fn session_routes() -> Router<AppState> {
    Router::new()
        .route("/sessions/{id}/recordings", post(start))
        .route("/sessions/{id}/recordings/stop", post(stop))
}

/// `/recordings…`: this instance's recordings folder.
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/recordings", get(list))
        .route("/recordings/{id}", get(download).delete(delete))
}

/// Start recording the session as MCAP (`rate_hz` snapshots per second of session time,
/// default 100). One recording per session at a time.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/recordings", tag = "recordings",
    params(("id" = String, Path)), request_body = Option<StartSessionRecording>,
    security(("operator_token" = [])),
    responses((status = 201, body = SessionRecordingInfo), (status = 409, body = ErrorBody),
              (status = 422, body = ErrorBody), (status = 507, body = ErrorBody)))]
pub async fn start(
    State(state): State<AppState>,
    Operator(s): Operator,
    OptionalJson(req): OptionalJson<StartSessionRecording>,
) -> Result<Response, ApiError> {
    s.touch();
    let info = state.recorders.start(s, &req).await?;
    tracing::info!(recording = %info.id, session = %info.session_id, rate_hz = info.rate_hz,
                   "session recording started");
    let loc = info.url.clone();
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(info)).into_response())
}

/// Stop the session's recording; answers once the file is closed.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/recordings/stop", tag = "recordings",
    params(("id" = String, Path)), security(("operator_token" = [])),
    responses((status = 200, body = SessionRecordingInfo), (status = 409, body = ErrorBody)))]
pub async fn stop(
    State(state): State<AppState>,
    Operator(s): Operator,
) -> Result<Json<SessionRecordingInfo>, ApiError> {
    s.touch();
    let info = state.recorders.stop(&s.id).await?;
    tracing::info!(recording = %info.id, messages = info.messages, bytes = info.size_bytes,
                   "session recording stopped");
    Ok(Json(info))
}

/// This server's recordings, oldest first.
#[utoipa::path(get, path = "/api/v1/recordings", tag = "recordings",
    responses((status = 200, body = [SessionRecordingInfo])))]
pub async fn list(
    State(state): State<AppState>,
) -> Result<Json<Vec<SessionRecordingInfo>>, ApiError> {
    Ok(Json(state.recorders.list().await?))
}

/// The MCAP file (streamed; a recording in progress is readable up to its last second).
#[utoipa::path(get, path = "/api/v1/recordings/{id}", tag = "recordings",
    params(("id" = String, Path)),
    responses((status = 200, description = "The MCAP file; `Content-Disposition: attachment`",
               content((Vec<u8> = "application/x-mcap"))),
              (status = 404, body = ErrorBody)))]
pub async fn download(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Response, ApiError> {
    let (info, path) = state.recorders.get(&id).await?;
    let file = tokio::fs::File::open(&path)
        .await
        .map_err(|_| ApiError::not_found(format!("recording {id} has no file")))?;
    let len = file.metadata().await.map(|m| m.len()).ok();
    let body = Body::from_stream(tokio_util::io::ReaderStream::new(file));
    let disposition = format!(
        "attachment; filename=\"vguide-{}-{}.mcap\"",
        info.session_id, id
    );
    let mut resp = (
        [
            (header::CONTENT_TYPE, "application/x-mcap".to_string()),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        body,
    )
        .into_response();
    if let Some(len) = len {
        resp.headers_mut()
            .insert(header::CONTENT_LENGTH, len.into());
    }
    Ok(resp)
}

/// Delete a finished recording (the API token when the server has one).
#[utoipa::path(delete, path = "/api/v1/recordings/{id}", tag = "recordings",
    params(("id" = String, Path)),
    responses((status = 204), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn delete(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath(id): ApiPath<String>,
) -> Result<StatusCode, ApiError> {
    state.recorders.delete(&id).await?;
    Ok(StatusCode::NO_CONTENT)
}
