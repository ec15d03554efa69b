//! `/api/v1/guides…`: guides and their immutable versions. Every mutation answers 201 with the
//! new version object; the domain ([`crate::guides`]) validates, stores and hot-swaps it into
//! the sessions that follow the guide.

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::extract::{ApiJson, ApiPath, ApiQuery, GuideWriter};
use crate::guides::Edit;
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, put};
use serde::Deserialize;
use vguide_shared::protocol::{
    CreateGuide, GuideMetrics, GuideSamples, GuideSource, GuideSummary, GuideVersion,
    InsertKeyPoint, RefineOrientationRequest, RefineRequest, RevertRequest, VersionSummary,
};
use vguide_shared::{GuideSpec, KeyPoint};

pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/guides", post(create_guide).get(list_guides))
        .route("/guides/{id}", get(get_guide).delete(delete_guide))
        .route("/guides/{id}/versions", get(list_versions))
        .route("/guides/{id}/versions/{version}", get(get_version))
        .route(
            "/guides/{id}/versions/{version}/export",
            get(super::export::export_version),
        )
        .route("/guides/{id}/key_points", post(insert_key_point))
        .route(
            "/guides/{id}/key_points/{index}",
            put(move_key_point).delete(delete_key_point),
        )
        .route("/guides/{id}/refine", post(refine))
        .route("/guides/{id}/refine_orientation", post(refine_orientation))
        .route("/guides/{id}/revert", post(revert))
        .route("/guides/{id}/samples", get(samples))
        .route("/guides/{id}/metrics", get(metrics))
}

/// Optimistic concurrency for edits.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct EditQuery {
    /// Fail with 409 unless the guide's latest version is this one. Without it the edit
    /// applies to the latest version at commit time.
    #[param(minimum = 1)]
    pub base_version: Option<u32>,
}

/// 201 with `Location` of the new version.
pub(crate) fn created(v: &GuideVersion) -> Response {
    let loc = format!("/api/v1/guides/{}/versions/{}", v.id, v.version);
    (StatusCode::CREATED, [(header::LOCATION, loc)], Json(v)).into_response()
}

/// Applies an edit to the latest version (or 409 against `base_version`).
async fn edit(state: &AppState, id: i64, q: EditQuery, e: Edit) -> Result<Response, ApiError> {
    let v = state.guides.edit(id, q.base_version, e).await?;
    Ok(created(&v.version))
}

/// Create a guide (version 1).
#[utoipa::path(post, path = "/api/v1/guides", tag = "guides", request_body = CreateGuide,
    responses((status = 201, body = GuideVersion, description = "The first version"),
              (status = 422, body = ErrorBody, description = "Invalid key points; `details.field` names the field"),
              (status = 401, body = ErrorBody), (status = 403, body = ErrorBody)))]
pub async fn create_guide(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiJson(req): ApiJson<CreateGuide>,
) -> Result<Response, ApiError> {
    let spec = GuideSpec {
        key_points: req.key_points,
        lever_arm_m: req
            .lever_arm_m
            .unwrap_or(vguide_shared::guide::DEFAULT_LEVER_ARM_M),
        parameterization: req.parameterization.unwrap_or_default(),
    };
    let v = state
        .guides
        .create(&req.name, spec, GuideSource::Api, None)
        .await?;
    Ok(created(&v.version))
}

/// List guides with their latest version.
#[utoipa::path(get, path = "/api/v1/guides", tag = "guides", responses((status = 200, body = Vec<GuideSummary>)))]
pub async fn list_guides(
    State(state): State<AppState>,
) -> Result<Json<Vec<GuideSummary>>, ApiError> {
    Ok(Json(state.guides.list().await?))
}

/// The latest version of a guide.
#[utoipa::path(get, path = "/api/v1/guides/{id}", tag = "guides", params(("id" = i64, Path, minimum = 1)),
    responses((status = 200, body = GuideVersion), (status = 404, body = ErrorBody)))]
pub async fn get_guide(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> Result<Json<GuideVersion>, ApiError> {
    Ok(Json(state.guides.latest(id).await?))
}

/// All versions of a guide (what changed, when).
#[utoipa::path(get, path = "/api/v1/guides/{id}/versions", tag = "guides", params(("id" = i64, Path, minimum = 1)),
    responses((status = 200, body = Vec<VersionSummary>), (status = 404, body = ErrorBody)))]
pub async fn list_versions(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
) -> Result<Json<Vec<VersionSummary>>, ApiError> {
    Ok(Json(state.guides.list_versions(id).await?))
}

/// One version of a guide.
#[utoipa::path(get, path = "/api/v1/guides/{id}/versions/{version}", tag = "guides",
    params(("id" = i64, Path, minimum = 1), ("version" = u32, Path, minimum = 1)),
    responses((status = 200, body = GuideVersion), (status = 404, body = ErrorBody)))]
pub async fn get_version(
    State(state): State<AppState>,
    ApiPath((id, version)): ApiPath<(i64, u32)>,
) -> Result<Json<GuideVersion>, ApiError> {
    Ok(Json(state.guides.version(id, version).await?))
}

/// Delete a guide and all its versions; refused (409 `guide_in_use`, `details.sessions`) while
/// a live session of this server has it attached.
#[utoipa::path(delete, path = "/api/v1/guides/{id}", tag = "guides", params(("id" = i64, Path, minimum = 1)),
    responses((status = 204), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn delete_guide(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath(id): ApiPath<i64>,
) -> Result<StatusCode, ApiError> {
    state.guides.delete(id).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// Replace key point `index` (a new version).
#[utoipa::path(put, path = "/api/v1/guides/{id}/key_points/{index}", tag = "guides",
    params(("id" = i64, Path, minimum = 1), ("index" = usize, Path, maximum = 9_999), EditQuery), request_body = KeyPoint,
    responses((status = 201, body = GuideVersion), (status = 404, body = ErrorBody),
              (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn move_key_point(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath((id, index)): ApiPath<(i64, usize)>,
    ApiQuery(q): ApiQuery<EditQuery>,
    ApiJson(key_point): ApiJson<KeyPoint>,
) -> Result<Response, ApiError> {
    edit(&state, id, q, Edit::MoveKeyPoint { index, key_point }).await
}

/// Insert a key point so that it becomes `index` (a new version).
#[utoipa::path(post, path = "/api/v1/guides/{id}/key_points", tag = "guides",
    params(("id" = i64, Path, minimum = 1), EditQuery), request_body = InsertKeyPoint,
    responses((status = 201, body = GuideVersion), (status = 404, body = ErrorBody),
              (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn insert_key_point(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<EditQuery>,
    ApiJson(req): ApiJson<InsertKeyPoint>,
) -> Result<Response, ApiError> {
    let e = Edit::InsertKeyPoint {
        index: req.index,
        key_point: req.key_point,
    };
    edit(&state, id, q, e).await
}

/// Delete key point `index` (a new version).
#[utoipa::path(delete, path = "/api/v1/guides/{id}/key_points/{index}", tag = "guides",
    params(("id" = i64, Path, minimum = 1), ("index" = usize, Path, maximum = 9_999), EditQuery),
    responses((status = 201, body = GuideVersion), (status = 404, body = ErrorBody),
              (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn delete_key_point(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath((id, index)): ApiPath<(i64, usize)>,
    ApiQuery(q): ApiQuery<EditQuery>,
) -> Result<Response, ApiError> {
    edit(&state, id, q, Edit::DeleteKeyPoint { index }).await
}

/// Sec. 7.2 local refinement with a new portion (a new version).
#[utoipa::path(post, path = "/api/v1/guides/{id}/refine", tag = "guides",
    params(("id" = i64, Path, minimum = 1), EditQuery), request_body = RefineRequest,
    responses((status = 201, body = GuideVersion), (status = 404, body = ErrorBody),
              (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn refine(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<EditQuery>,
    ApiJson(req): ApiJson<RefineRequest>,
) -> Result<Response, ApiError> {
    let e = Edit::Refine {
        portion: req.portion,
        alpha_1: req.alpha_1,
        alpha_2: req.alpha_2,
    };
    edit(&state, id, q, e).await
}

/// Sec. 7.3 orientation refinement at s (a new version).
#[utoipa::path(post, path = "/api/v1/guides/{id}/refine_orientation", tag = "guides",
    params(("id" = i64, Path, minimum = 1), EditQuery), request_body = RefineOrientationRequest,
    responses((status = 201, body = GuideVersion), (status = 404, body = ErrorBody),
              (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn refine_orientation(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<EditQuery>,
    ApiJson(req): ApiJson<RefineOrientationRequest>,
) -> Result<Response, ApiError> {
    let e = Edit::TeachOrientations {
        taught: vec![(req.s, req.orientation)],
        insert_threshold_m: req.insert_threshold_m,
    };
    edit(&state, id, q, e).await
}

/// Make the key points of an earlier version the latest (a new version; undo/redo).
#[utoipa::path(post, path = "/api/v1/guides/{id}/revert", tag = "guides",
    params(("id" = i64, Path, minimum = 1), EditQuery), request_body = RevertRequest,
    responses((status = 201, body = GuideVersion), (status = 404, body = ErrorBody),
              (status = 409, body = ErrorBody)))]
pub async fn revert(
    State(state): State<AppState>,
    _: GuideWriter,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<EditQuery>,
    ApiJson(req): ApiJson<RevertRequest>,
) -> Result<Response, ApiError> {
    let e = Edit::Revert {
        to_version: req.version,
    };
    edit(&state, id, q, e).await
}

/// Where to sample.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct SampleQuery {
    /// Number of samples uniform in s (2 ‥ 10 000).
    #[param(minimum = 2, maximum = 10_000)]
    pub count: Option<usize>,
    /// Comma-separated s values (at most 10 000), m.
    #[param(
        pattern = r"^ *-?[0-9]+(\.[0-9]+)?([eE][+-]?[0-9]+)?( *, *-?[0-9]+(\.[0-9]+)?([eE][+-]?[0-9]+)?)* *$"
    )]
    pub s: Option<String>,
    /// Version to sample (default: latest).
    #[param(minimum = 1)]
    pub version: Option<u32>,
}

/// Most samples per request.
pub const MAX_SAMPLES: usize = 10_000;

/// The s values a sample query asks for, checked against `s_max`: 400 naming the parameter
/// if `s` does not parse, 422 naming it if the values are out of range or both are given
/// (docs/architecture.md §6, "What the document promises").
fn sample_points(q: &SampleQuery, s_max: f64) -> Result<Vec<f64>, ApiError> {
    let field = |f: &str, m: String| ApiError::field(f, m);
    let uniform = |n: usize| (0..n).map(|k| s_max * k as f64 / (n - 1) as f64).collect();
    match (q.count, &q.s) {
        (Some(_), Some(_)) => Err(field("count", "give `count` or `s`, not both".into())),
        (Some(n), None) if !(2..=MAX_SAMPLES).contains(&n) => Err(field(
            "count",
            format!("must be within 2 ‥ {MAX_SAMPLES}, got {n}"),
        )),
        (Some(n), None) => Ok(uniform(n)),
        (None, Some(list)) => {
            let vals: Vec<f64> = list
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    ApiError::bad_request("invalid_query", "`s` must be comma-separated numbers")
                        .with_details(serde_json::json!({ "field": "s" }))
                })?;
            if vals.len() > MAX_SAMPLES {
                return Err(field("s", format!("at most {MAX_SAMPLES} values")));
            }
            if let Some(bad) = vals
                .iter()
                .find(|x| !x.is_finite() || **x < 0.0 || **x > s_max)
            {
                return Err(field("s", format!("{bad} is outside [0, {s_max}]")));
            }
            Ok(vals)
        }
        (None, None) => Ok(uniform(101)),
    }
}

/// Sample X_vm(s) and J_s(s).
#[utoipa::path(get, path = "/api/v1/guides/{id}/samples", tag = "guides",
    params(("id" = i64, Path, minimum = 1), SampleQuery),
    responses((status = 200, body = GuideSamples), (status = 400, body = ErrorBody),
              (status = 404, body = ErrorBody)))]
pub async fn samples(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<SampleQuery>,
) -> Result<Response, ApiError> {
    let g = state.guides.load(id, q.version).await?;
    let s = sample_points(&q, g.active.spline.s_max())?;
    let samples = state.guides.sample(&g, s).await?;
    // Up to ~3 MB of JSON: written on the compute pool, not on an async worker (finding 9).
    let body = state
        .guides
        .compute()
        .run(move || serde_json::to_vec(&samples))
        .await
        .map_err(|e| ApiError::internal(e.to_string()))?
        .map_err(|e| ApiError::internal(format!("could not write the samples: {e}")))?;
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

/// Which scenario to measure against.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct MetricsQuery {
    /// Scenario name (e.g. `contour`).
    pub scenario: String,
    /// Version (default: latest).
    #[param(minimum = 1)]
    pub version: Option<u32>,
}

/// Sec. 8.3 metrics of a guide against a scenario's reference path.
#[utoipa::path(get, path = "/api/v1/guides/{id}/metrics", tag = "guides",
    params(("id" = i64, Path, minimum = 1), MetricsQuery),
    responses((status = 200, body = GuideMetrics), (status = 404, body = ErrorBody)))]
pub async fn metrics(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<MetricsQuery>,
) -> Result<Json<GuideMetrics>, ApiError> {
    let sc = state.scenarios.get(&q.scenario).ok_or_else(|| {
        ApiError::not_found(format!("scenario `{}` not found", q.scenario))
            .with_details(serde_json::json!({ "field": "scenario" }))
    })?;
    let g = state.guides.load(id, q.version).await?;
    Ok(Json(state.guides.metrics(&g, sc).await?))
}
