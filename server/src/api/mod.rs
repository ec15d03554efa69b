//! The HTTP + WebSocket API (docs/architecture.md, "REST and WebSocket contract"): routing,
//! extraction and the mapping of domain errors to HTTP — nothing else. The domain lives in
//! [`crate::session`], [`crate::guides`] and [`crate::teaching`]. [`app`] builds the router that
//! `main` serves and that tests start on an ephemeral port.

pub mod error;
pub mod extract;
pub mod guides;
pub mod host;
pub mod meta;
pub mod sessions;
pub mod teach;
pub mod ws;

pub use extract::bearer;

use crate::compute::Compute;
use crate::config::Config;
use crate::guides::Guides;
use crate::metrics::Metrics;
use crate::robot::{RobotModel, Shape};
use crate::scenario::Scenarios;
use crate::session::{Instance, Persistence, SessionManager};
use crate::storage::Storage;
use crate::teaching::Teaching;
use axum::Router;
use axum::extract::{DefaultBodyLimit, MatchedPath, Request, State};
use axum::middleware::{self, Next};
use axum::response::Response;
use error::ApiError;
use std::sync::Arc;
use std::time::Instant;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{RobotDescription, RobotShape};

/// Everything handlers share.
pub struct AppInner {
    pub config: Config,
    pub storage: Arc<dyn Storage>,
    pub sessions: Arc<SessionManager>,
    pub guides: Arc<Guides>,
    /// The session summaries in the store (restart and takeover).
    pub persistence: Arc<Persistence>,
    pub teaching: Teaching,
    pub robot: Arc<RobotModel>,
    pub robot_description: RobotDescription,
    pub scenarios: Scenarios,
    pub metrics: Metrics,
    pub started: Instant,
    /// Names besides IP literals and `localhost` that `Host` may carry ([`host`]).
    pub known_hosts: Vec<String>,
}

/// Cheaply clonable application state.
pub type AppState = Arc<AppInner>;

impl AppInner {
    /// Builds the state: default robot, scenarios, real-time workers, the domain services.
    pub fn new(
        config: Config,
        storage: Arc<dyn Storage>,
        instance: Instance,
    ) -> std::io::Result<AppState> {
        let robot = Arc::new(RobotModel::ur5e());
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let workers = config.rt_workers.unwrap_or(cores);
        let sessions = Arc::new(
            SessionManager::new(robot.clone(), config.max_sessions, workers)?
                .with_idle_limit(config.session_idle_s),
        );
        let guides = Arc::new(Guides::new(
            storage.clone(),
            sessions.clone(),
            Compute::new(cores),
        ));
        let scenarios = Scenarios::builtin(&robot);
        let known_hosts = host::known_names(Some(&instance.url), &config.allowed_origins);
        let persistence = Arc::new(Persistence::new(
            storage.clone(),
            sessions.clone(),
            guides.clone(),
            scenarios.clone(),
            instance,
            config.api_token.is_some(),
        ));
        Ok(Arc::new(Self {
            robot_description: describe_robot(&robot),
            scenarios,
            persistence,
            teaching: Teaching::new(guides.clone(), storage.clone()),
            guides,
            robot,
            sessions,
            storage,
            config,
            metrics: Metrics::default(),
            started: Instant::now(),
            known_hosts,
        }))
    }
}

fn describe_robot(m: &RobotModel) -> RobotDescription {
    RobotDescription {
        name: m.name.clone(),
        joint_names: m.joints.iter().map(|j| j.name.clone()).collect(),
        shapes: m
            .visuals
            .iter()
            .map(|v| {
                let (shape, size_m) = match v.shape {
                    Shape::Box { size_m } => ("box", size_m),
                    Shape::Cylinder { radius_m, length_m } => {
                        ("cylinder", [radius_m, length_m, 0.0])
                    }
                    Shape::Sphere { radius_m } => ("sphere", [radius_m, 0.0, 0.0]),
                };
                RobotShape {
                    link: v.frame,
                    origin: KeyPoint::new(
                        v.frame_from_shape.translation.vector,
                        *v.frame_from_shape.rotation.quaternion(),
                    ),
                    shape: shape.into(),
                    size_m,
                    rgba: v.rgba,
                }
            })
            .collect(),
        tcp_in_last_link: {
            let t = m.last_from_tip * m.tip_from_tcp;
            KeyPoint::new(t.translation.vector, *t.rotation.quaternion())
        },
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
    let api = Router::new()
        .merge(guides::routes())
        .merge(sessions::routes())
        .merge(teach::routes())
        .merge(ws::routes())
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
        .layer(middleware::from_fn_with_state(
            state.clone(),
            host::check_host,
        ))
        .with_state(state)
}
