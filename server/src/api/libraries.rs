//! `/api/v1/libraries…`: named sets of guides for one task (docs/blending.md "Libraries").
//! Reading is open; writes need the API token when one is set, as guide writes do.

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::extract::{ApiJson, ApiPath, GuideWriter};
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use vguide_shared::protocol::{Library, LibraryRequest};

pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/libraries", get(list_libraries).post(create_library))
        .route(
            "/libraries/{id}",
            get(get_library).put(update_library).delete(delete_library),
        )
}

/// Create a library: a name, guides (ids of existing guides) and the merge threshold that
/// decides whether a demonstration finished with `{"library": id}` refines the nearest guide
/// or becomes a new one.
#[utoipa::path(post, path = "/api/v1/libraries", tag = "libraries", request_body = LibraryRequest,
    responses((status = 201, body = Library), (status = 422, body = ErrorBody),
              (status = 401, body = ErrorBody), (status = 403, body = ErrorBody)))]
pub async fn create_library(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiJson(req): ApiJson<LibraryRequest>,
) -> Result<Response, ApiError> {
    let lib = state.libraries.create(&req).await?;
    let loc = format!("/api/v1/libraries/{}", lib.id);
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(lib)).into_response())
}

/// Every library.
#[utoipa::path(get, path = "/api/v1/libraries", tag = "libraries",
    responses((status = 200, body = Vec<Library>)))]
pub async fn list_libraries(State(state): State<AppState>) -> Result<Json<Vec<Library>>, ApiError> {
    Ok(Json(state.libraries.list().await?))
}

/// One library (guides deleted since it was written are left out).
#[utoipa::path(get, path = "/api/v1/libraries/{id}", tag = "libraries", params(("id" = i64, Path, minimum = 1)),
    responses((status = 200, body = Library), (status = 404, body = ErrorBody)))]
pub async fn get_library(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> Result<Json<Library>, ApiError> {
    Ok(Json(state.libraries.get(id).await?))
}

/// Replace a library's name, guides and threshold.
#[utoipa::path(put, path = "/api/v1/libraries/{id}", tag = "libraries", params(("id" = i64, Path, minimum = 1)),
    request_body = LibraryRequest,
    responses((status = 200, body = Library), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody),
              (status = 401, body = ErrorBody), (status = 403, body = ErrorBody)))]
pub async fn update_library(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath(id): ApiPath<i64>,
    ApiJson(req): ApiJson<LibraryRequest>,
) -> Result<Json<Library>, ApiError> {
    Ok(Json(state.libraries.update(id, &req).await?))
}

/// Delete a library (its guides stay).
#[utoipa::path(delete, path = "/api/v1/libraries/{id}", tag = "libraries", params(("id" = i64, Path, minimum = 1)),
    responses((status = 204), (status = 404, body = ErrorBody),
              (status = 401, body = ErrorBody), (status = 403, body = ErrorBody)))]
pub async fn delete_library(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath(id): ApiPath<i64>,
) -> Result<StatusCode, ApiError> {
    state.libraries.delete(id).await?;
    Ok(StatusCode::NO_CONTENT)
}
