//! The HTTP + WebSocket API (docs/architecture.md, "REST and WebSocket contract"): routing,
//! extraction and the mapping of domain errors to HTTP — nothing else. The domain lives in
//! [`crate::session`], [`crate::guides`] and [`crate::teaching`]. [`app`] builds the router that
//! `main` serves and that tests start on an ephemeral port.

pub mod error;
pub mod export;
pub mod extract;
pub mod forward;
pub mod guide_sets;
pub mod guides;
pub mod host;
pub mod libraries;
pub mod meta;
pub mod openapi;
pub mod rate;
pub mod recordings;
pub mod sessions;
pub mod teach;
pub mod ws;

pub use extract::bearer;

use crate::compute::Compute;
use crate::config::Config;
use crate::guides::Guides;
use crate::metrics::Metrics;
use crate::robot::catalogue::Robots;
use crate::scenario::Scenarios;
use crate::session::{Cluster, Instance, Persistence, SessionManager};
use crate::storage::Storage;
use crate::teaching::Teaching;
use axum::Router;
use axum::extract::{DefaultBodyLimit, MatchedPath, Request, State};
use axum::middleware::{self, Next};
use axum::response::Response;
use error::ApiError;
use std::sync::Arc;
use std::time::Instant;

/// Everything handlers share.
pub struct AppInner {
    pub config: Config,
    pub storage: Arc<dyn Storage>,
    pub sessions: Arc<SessionManager>,
    pub guides: Arc<Guides>,
    /// The session summaries in the store (restart and takeover).
    pub persistence: Arc<Persistence>,
    /// The other instances on the store: placement, forwarding, guide edits made elsewhere.
    pub cluster: Arc<Cluster>,
    /// HTTP client for forwarding to other instances ([`forward`]).
    pub http: reqwest::Client,
    /// Session creations per client address ([`rate`]).
    pub create_rate: rate::RateLimiter,
    pub teaching: Teaching,
    /// Libraries of guides (docs/blending.md "Libraries").
    pub libraries: Arc<crate::library::Libraries>,
    /// Session recordings (MCAP files in `--recordings-dir`).
    pub recorders: Arc<crate::recorder::Recorders>,
    /// The server's robots (`--robot`); the first is the default.
    pub robots: Robots,
    pub scenarios: Scenarios,
    pub metrics: Metrics,
    pub started: Instant,
    /// Names besides IP literals and `localhost` that `Host` may carry ([`host`]).
    pub known_hosts: Vec<String>,
}

/// Cheaply clonable application state.
pub type AppState = Arc<AppInner>;

impl AppInner {
    /// Builds the state: robots, scenarios, real-time workers, the domain services.
    pub fn new(
        config: Config,
        robots: Robots,
        storage: Arc<dyn Storage>,
        instance: Instance,
    ) -> std::io::Result<AppState> {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let workers = config.rt_workers.unwrap_or(cores);
        let sessions = Arc::new(
            SessionManager::new(config.max_sessions, workers)?
                .with_idle_limit(config.session_idle_s)
                .with_bridge_ip(config.bridge_bind),
        );
        let guides = Arc::new(Guides::new(
            storage.clone(),
            sessions.clone(),
            Compute::new(cores),
        ));
        let libraries = Arc::new(crate::library::Libraries::new(storage.clone()));
        let scenarios = Scenarios::builtin(&robots.default_robot().model);
        let known_hosts = host::known_names(Some(&instance.url), &config.allowed_origins);
        let cluster = Arc::new(Cluster::new(
            storage.clone(),
            sessions.clone(),
            guides.clone(),
            instance.clone(),
        ));
        let persistence = Arc::new(Persistence::new(
            storage.clone(),
            sessions.clone(),
            guides.clone(),
            scenarios.clone(),
            robots.clone(),
            instance,
            config.api_token.is_some(),
        ));
        Ok(Arc::new(Self {
            scenarios,
            persistence,
            cluster,
            http: forward::client(),
            create_rate: rate::RateLimiter::new(config.session_creates_per_min),
            teaching: Teaching::new(guides.clone(), storage.clone(), libraries.clone()),
            libraries,
            recorders: Arc::new(crate::recorder::Recorders::new(
                config.recordings_dir(),
                config.max_recording_s,
                config.recordings_budget_mb,
            )),
            guides,
            robots,
            sessions,
            storage,
            config,
            metrics: Metrics::default(),
            started: Instant::now(),
            known_hosts,
        }))
    }
}

async fn track(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let method = req.method().to_string();
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map_or_else(|| "unmatched".to_string(), |p| p.as_str().to_string());
    let t0 = Instant::now();
    let resp = next.run(req).await;
    state.metrics.http(
        &method,
        &route,
        resp.status().as_u16(),
        t0.elapsed().as_secs_f64(),
    );
    resp
}

/// The whole router: `/api/v1/…`, `/metrics`, `/healthz` and the viewer bundle.
pub fn app(state: AppState) -> Router {
    // `route_layer`: the middleware then sees the matched route template (`MatchedPath`).
    let tracked = || middleware::from_fn_with_state(state.clone(), track);
    // Session routes answer for sessions on other instances too (docs/cluster.md).
    let session_routes = Router::new()
        .merge(sessions::routes())
        .merge(guide_sets::routes())
        .merge(teach::routes())
        .merge(ws::routes())
        .merge(recordings::session_routes())
        .route_layer(middleware::from_fn_with_state(
            state.clone(),
            forward::to_owner,
        ));
    let api = Router::new()
        .merge(guides::routes())
        .merge(libraries::routes())
        .merge(recordings::routes())
        .merge(session_routes)
        .merge(meta::api_routes())
        .route_layer(tracked())
        .fallback(|| async { ApiError::not_found("no such API route") })
        // Issue 12 finding 5: a wrong method was a 405 with an empty body.
        .method_not_allowed_fallback(|method: axum::http::Method| async move {
            ApiError::new(
                axum::http::StatusCode::METHOD_NOT_ALLOWED,
                "method_not_allowed",
                format!("{method} is not allowed on this route (see /api/v1/openapi.json)"),
            )
        });
    Router::new()
        .nest("/api/v1", api)
        .merge(meta::root_routes(&state.config.web_dir).route_layer(tracked()))
        .layer(DefaultBodyLimit::max(state.config.max_body_bytes))
        // docs/architecture.md §13: a body trickled in (1 byte per 5 s) ends with 408.
        .layer(tower_http::timeout::RequestBodyTimeoutLayer::new(
            std::time::Duration::from_secs(state.config.body_timeout_s.max(1)),
        ))
        .layer(middleware::from_fn_with_state(
            state.clone(),
            host::check_host,
        ))
        .with_state(state)
}
