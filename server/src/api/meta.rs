//! OpenAPI document and docs page, robot description, scenarios, `/healthz`, `/metrics` and
//! the viewer bundle.

use super::AppState;
use super::error::ApiError;
use super::error::ErrorBody;
use super::extract::ApiPath;
use super::openapi::ErrorResponses;
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use std::path::Path;
use tower_http::services::{ServeDir, ServeFile};
use utoipa::OpenApi;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use vguide_shared::protocol::{
    InstanceInfo, RobotDescription, RobotInfo, Scenario, ScenarioSummary,
};

/// The OpenAPI 3.1 document, generated from the handlers and types.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "vguide",
        description = "6D virtual guides programmed by demonstration: guides (immutable versions), \
                       sessions with a 1 kHz virtual-mechanism controller on a simulated arm, the teaching \
                       workflow and scenarios. SI units; quaternions are [w, x, y, z], unit norm; wrenches \
                       and twists are [f; τ] / [v; ω] in the world frame at the tool centre point. Errors \
                       are { error: { code, message, details? } }; details.field names the offending field."
    ),
    paths(
        super::guides::create_guide, super::guides::list_guides, super::guides::get_guide,
        super::guides::list_versions, super::guides::get_version, super::guides::delete_guide,
        super::guides::move_key_point, super::guides::insert_key_point, super::guides::delete_key_point,
        super::guides::refine, super::guides::refine_orientation, super::guides::revert,
        super::guides::samples, super::guides::metrics, super::export::export_version,
        super::sessions::create_session, super::sessions::list_sessions, super::sessions::get_session,
        super::sessions::session_info, instances,
        super::sessions::delete_session, super::sessions::step, super::sessions::set_mode,
        super::sessions::set_guide, super::guide_sets::set_guides, super::sessions::set_operator, super::sessions::set_gains,
        super::sessions::reset, super::teach::record, super::teach::finish, super::teach::cancel, super::teach::stop_sampling,
        super::ws::upgrade,
        super::recordings::start, super::recordings::stop, super::recordings::list,
        super::recordings::download, super::recordings::delete,
        super::libraries::create_library, super::libraries::list_libraries, super::libraries::get_library,
        super::libraries::update_library, super::libraries::delete_library,
        robot, robots, robot_named, robot_meshes, scenarios, scenario, healthz, metrics,
    ),
    components(schemas(
        vguide_shared::protocol::ServerMessage, vguide_shared::protocol::ClientMessage,
        super::error::ErrorBody, super::error::ErrorObject,
    )),
    modifiers(&Security, &ErrorResponses),
    tags(
        (name = "guides", description = "Guides and their immutable versions"),
        (name = "sessions", description = "Simulated arms with the guide controller"),
        (name = "teaching", description = "Record / finish / cancel (paper Sec. 7.4)"),
        (name = "scenarios", description = "Built-in tasks (paper Sec. 8)"),
        (name = "recordings", description = "Session recordings as MCAP files"),
        (name = "libraries", description = "Named sets of guides into which demonstrations are clustered"),
        (name = "meta", description = "Robot, health, metrics"),
    )
)]
pub struct ApiDoc;

struct Security;

impl utoipa::Modify for Security {
    fn modify(&self, api: &mut utoipa::openapi::OpenApi) {
        let c = api.components.get_or_insert_with(Default::default);
        for name in ["operator_token", "api_token"] {
            c.add_security_scheme(
                name,
                SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
            );
        }
    }
}

pub fn api_routes() -> Router<AppState> {
    Router::new()
        .route("/openapi.json", get(openapi))
        .route("/instances", get(instances))
        .route("/docs", get(docs))
        .route("/robot", get(robot))
        .route("/robots", get(robots))
        .route("/robots/{name}", get(robot_named))
        .route("/robots/{name}/meshes", get(robot_meshes))
        .route("/scenarios", get(scenarios))
        .route("/scenarios/{name}", get(scenario))
}

pub fn root_routes(web_dir: &Path) -> Router<AppState> {
    let index = web_dir.join("index.html");
    let router = Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics));
    if index.is_file() {
        router.fallback_service(ServeDir::new(web_dir).fallback(ServeFile::new(index)))
    } else {
        let msg = format!(
            "<!doctype html><meta charset=utf-8><title>vguide</title><h1>vguide</h1>\
             <p>The viewer is not built in <code>{}</code>: run <code>cargo xtask build-web</code> \
             (or <code>cargo xtask run</code>). The API is at <a href=/api/v1/docs>/api/v1/docs</a>.</p>",
            web_dir.display()
        );
        router.fallback(move || async move { (StatusCode::NOT_FOUND, Html(msg)) })
    }
}

async fn openapi() -> Response {
    let doc = ApiDoc::openapi();
    (
        [(header::CONTENT_TYPE, "application/json")],
        doc.to_pretty_json().unwrap_or_default(),
    )
        .into_response()
}

async fn docs() -> Html<&'static str> {
    Html(include_str!("docs.html"))
}

/// The default robot as the viewer draws it: joint names and shapes per link (a session's
/// own robot comes in its WebSocket `hello`).
#[utoipa::path(get, path = "/api/v1/robot", tag = "meta", responses((status = 200, body = RobotDescription)))]
pub async fn robot(State(state): State<AppState>) -> Json<RobotDescription> {
    Json(state.robots.default_robot().description.clone())
}

/// The server's robots (`--robot`): chain, joint limits, home configuration.
#[utoipa::path(get, path = "/api/v1/robots", tag = "meta", responses((status = 200, body = Vec<RobotInfo>)))]
pub async fn robots(State(state): State<AppState>) -> Json<Vec<RobotInfo>> {
    let default = state.robots.default_robot().name.clone();
    Json(
        state
            .robots
            .list()
            .iter()
            .map(|r| r.info(r.name == default))
            .collect(),
    )
}

/// One robot of the catalogue.
#[utoipa::path(get, path = "/api/v1/robots/{name}", tag = "meta", params(("name" = String, Path)),
    responses((status = 200, body = RobotInfo), (status = 404, body = ErrorBody)))]
pub async fn robot_named(
    State(state): State<AppState>,
    ApiPath(name): ApiPath<String>,
) -> Result<Json<RobotInfo>, ApiError> {
    let default = state.robots.default_robot().name.clone();
    let r = state
        .robots
        .get(&name)
        .ok_or_else(|| ApiError::not_found(format!("robot `{name}` not found")))?;
    Ok(Json(r.info(r.name == default)))
}

/// A robot's visual meshes for the viewer: the `vguide_shared::robot_mesh` binary (one
/// triangle list per link and colour, link frames, m; ≤ 300 000 triangles). Revalidated by
/// ETag (`If-None-Match` → 304).
#[utoipa::path(get, path = "/api/v1/robots/{name}/meshes", tag = "meta", params(("name" = String, Path)),
    responses((status = 200, content_type = "application/octet-stream", description = "The meshes"),
              (status = 304, description = "Not modified (If-None-Match)"),
              (status = 404, body = ErrorBody, description = "No such robot, or it has no meshes")))]
pub async fn robot_meshes(
    State(state): State<AppState>,
    ApiPath(name): ApiPath<String>,
    headers: axum::http::HeaderMap,
) -> Result<Response, ApiError> {
    let r = state
        .robots
        .get(&name)
        .ok_or_else(|| ApiError::not_found(format!("robot `{name}` not found")))?;
    let m = r
        .meshes
        .as_ref()
        .ok_or_else(|| ApiError::not_found(format!("robot `{name}` has no visual meshes")))?;
    let cache = [
        (header::ETAG, m.etag.clone()),
        (header::CACHE_CONTROL, "no-cache".to_string()),
    ];
    let matches = headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|t| t.trim() == m.etag || t.trim() == "*");
    if matches {
        return Ok((StatusCode::NOT_MODIFIED, cache).into_response());
    }
    Ok((
        cache,
        [(header::CONTENT_TYPE, "application/octet-stream".to_string())],
        m.bytes.clone(),
    )
        .into_response())
}

/// Built-in scenarios.
#[utoipa::path(get, path = "/api/v1/scenarios", tag = "scenarios", responses((status = 200, body = Vec<ScenarioSummary>)))]
pub async fn scenarios(State(state): State<AppState>) -> Json<Vec<ScenarioSummary>> {
    Json(state.scenarios.list())
}

/// One scenario with its reference path (samples ≤ 5 mm apart, ideal tool orientation
/// `[w, x, y, z]`).
#[utoipa::path(get, path = "/api/v1/scenarios/{name}", tag = "scenarios", params(("name" = String, Path)),
    responses((status = 200, body = Scenario), (status = 404, body = super::error::ErrorBody)))]
pub async fn scenario(
    State(state): State<AppState>,
    ApiPath(name): ApiPath<String>,
) -> Result<Json<Scenario>, ApiError> {
    state
        .scenarios
        .get(&name)
        .map(|s| Json(s.public()))
        .ok_or_else(|| ApiError::not_found(format!("scenario `{name}` not found")))
}

/// Liveness: `ok` with the session count, uptime, this instance and whether the store answers
/// (`store`: `ok` or `unreachable`; the loops run either way, so this stays 200).
#[utoipa::path(get, path = "/healthz", tag = "meta", responses((status = 200, description = "The server is up")))]
pub async fn healthz(State(state): State<AppState>) -> Json<serde_json::Value> {
    let ping = tokio::time::timeout(std::time::Duration::from_secs(2), state.storage.ping()).await;
    let store = match ping {
        Ok(Ok(())) => "ok",
        Ok(Err(_)) | Err(_) => "unreachable",
    };
    let instance = state.persistence.instance();
    Json(serde_json::json!({
        "status": "ok",
        "store": store,
        "instance": { "id": instance.id, "url": instance.url },
        "sessions": state.sessions.len(),
        "uptime_s": state.started.elapsed().as_secs_f64(),
        "rt_workers": state.sessions.worker_loads(),
    }))
}

/// The live instances of the cluster (docs/cluster.md): this one first, then every other
/// instance on the store whose lease has not ended.
#[utoipa::path(get, path = "/api/v1/instances", tag = "meta", responses((status = 200, body = Vec<InstanceInfo>)))]
pub async fn instances(State(state): State<AppState>) -> Json<Vec<InstanceInfo>> {
    let rows = state.cluster.live_instances();
    Json(
        rows.into_iter()
            .enumerate()
            .map(|(i, r)| InstanceInfo {
                id: r.id,
                url: r.url,
                sessions: r.sessions,
                this: i == 0,
            })
            .collect(),
    )
}

/// Prometheus text exposition.
#[utoipa::path(get, path = "/metrics", tag = "meta", responses((status = 200, description = "Prometheus text format")))]
pub async fn metrics(State(state): State<AppState>) -> Response {
    let counters: Vec<_> = state
        .sessions
        .list()
        .iter()
        .map(|s| s.shared.timing_counters())
        .collect();
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        state.metrics.render(&counters),
    )
        .into_response()
}
