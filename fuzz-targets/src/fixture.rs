//! One real server state shared by the `rest` and `ws_message` targets: the router of
//! [`vguide_server::app`] on a SQLite file in a temp dir (on `/dev/shm` when there is one, so
//! `synchronous = FULL` costs no disk flush), with a guide and a manual-clock session on it.

use axum::Router;
use axum::body::Body;
use axum::http::{Request, StatusCode};
use std::sync::{Arc, OnceLock};
use tower::ServiceExt;
use vguide_server::config::Config;
use vguide_server::robot::catalogue::Robots;
use vguide_server::session::Session;
use vguide_server::{AppInner, AppState, app, storage};

/// The guide every fixture starts with: a 4 key point arc in front of the UR5e.
pub const SEED_GUIDE: &str = r#"{"name":"fuzz","key_points":[
 {"position":[0.4,-0.2,0.3],"orientation":[0,1,0,0]},
 {"position":[0.45,-0.05,0.32],"orientation":[0,1,0,0]},
 {"position":[0.45,0.1,0.35],"orientation":[0,0.9238795325112867,0.3826834323650898,0]},
 {"position":[0.4,0.25,0.3],"orientation":[0,0.7071067811865476,0.7071067811865476,0]}]}"#;

pub struct Fixture {
    pub rt: tokio::runtime::Runtime,
    pub state: AppState,
    pub router: Router,
    pub guide_id: i64,
    pub session: Arc<Session>,
    pub token: String,
    _dir: tempfile::TempDir,
}

/// The shared fixture, built on first use.
pub fn get() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| build().expect("the fuzz fixture starts"))
}

fn build() -> Result<Fixture, String> {
    // A static is never dropped: each process leaves its `vguide-fuzz-*` dir behind (a few
    // hundred kB to a few MB; `rm -rf /dev/shm/vguide-fuzz-*` after a campaign).
    let shm = std::path::Path::new("/dev/shm");
    let prefix = tempfile::Builder::new().prefix("vguide-fuzz-").clone();
    let dir = if shm.is_dir() {
        prefix.tempdir_in(shm)
    } else {
        prefix.tempdir()
    }
    .map_err(|e| e.to_string())?;
    let mut config = Config::for_tests(dir.path().join("fuzz.db"));
    config.rt_workers = Some(1);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    let (state, router, guide_id, session, token) = rt.block_on(async {
        let storage = storage::open(&config.database_url())
            .await
            .map_err(|e| e.to_string())?;
        let instance = config.instance("127.0.0.1:8080".parse().expect("an address"));
        let state = AppInner::new(config, Robots::builtin(), storage, instance)
            .map_err(|e| e.to_string())?;
        let router = app(state.clone());
        let (status, guide) = call(&router, "POST", "/api/v1/guides", None, SEED_GUIDE).await;
        if status != StatusCode::CREATED {
            return Err(format!("creating the seed guide: {status} {guide}"));
        }
        let guide_id = guide["id"].as_i64().ok_or("no guide id")?;
        let body = format!(r#"{{"guide_id":{guide_id},"clock":"manual"}}"#);
        let (status, created) = call(&router, "POST", "/api/v1/sessions", None, &body).await;
        if status != StatusCode::CREATED {
            return Err(format!("creating the session: {status} {created}"));
        }
        let id = created["id"].as_str().ok_or("no session id")?;
        let token = created["operator_token"].as_str().ok_or("no token")?;
        let session = state.sessions.get(id).map_err(|e| e.to_string())?;
        Ok::<_, String>((state, router, guide_id, session, token.to_string()))
    })?;
    Ok(Fixture {
        rt,
        state,
        router,
        guide_id,
        session,
        token,
        _dir: dir,
    })
}

/// One in-memory request through the router: its status and its body as JSON (`Null` when
/// the body is not JSON).
pub async fn call(
    router: &Router,
    method: &str,
    uri: &str,
    token: Option<&str>,
    body: &str,
) -> (StatusCode, serde_json::Value) {
    let mut req = Request::builder()
        .method(method)
        .uri(uri)
        .header("host", "127.0.0.1:8080")
        .header("content-type", "application/json");
    if let Some(t) = token {
        req = req.header("authorization", format!("Bearer {t}"));
    }
    let req = req
        .body(Body::from(body.to_string()))
        .expect("a valid request");
    let (status, bytes) = send(router, req).await;
    (
        status,
        serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null),
    )
}

/// Sends `req` and reads the whole response.
pub async fn send(router: &Router, req: Request<Body>) -> (StatusCode, axum::body::Bytes) {
    let resp = router
        .clone()
        .oneshot(req)
        .await
        .expect("the router is infallible");
    let status = resp.status();
    let bytes = axum::body::to_bytes(resp.into_body(), usize::MAX)
        .await
        .unwrap_or_default();
    (status, bytes)
}
