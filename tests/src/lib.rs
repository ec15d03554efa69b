//! # vguide-tests
//!
//! Support for the end-to-end tests: a real server on an ephemeral port ([`TestServer`]), a
//! small REST client ([`Api`]) and WebSocket helpers ([`Ws`]), the headless browser driver
//! ([`cdp`]), a TCP proxy that can cut the link ([`proxy`]), the virtual trainee of the
//! contour task ([`trainee`]) and a throwaway Postgres ([`pg`]). Suites run against both
//! storage backends ([`Backend`], [`backend_tests!`]).

pub mod cdp;
pub mod mujoco;
pub mod pg;
pub mod proxy;
pub mod trainee;

use anyhow::{Context, Result, bail};
use futures_util::{SinkExt, StreamExt};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::Duration;
use tokio::net::TcpStream;
use tokio::sync::oneshot;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};
use vguide_server::config::Config;

/// A storage backend to run a test against (docs/architecture.md §9).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// A SQLite file in a temp dir.
    Sqlite,
    /// A fresh database on this test binary's throwaway Postgres ([`pg::shared`]).
    Postgres,
}

impl Backend {
    /// Both backends.
    pub const ALL: [Backend; 2] = [Backend::Sqlite, Backend::Postgres];

    pub fn name(self) -> &'static str {
        match self {
            Self::Sqlite => "sqlite",
            Self::Postgres => "postgres",
        }
    }
}

/// A test configuration on a fresh, empty database of `backend`: a SQLite file in the returned
/// temp dir (keep it alive), or a new Postgres database (`database_url`).
pub async fn test_config(backend: Backend) -> Result<(Config, tempfile::TempDir)> {
    let dir = tempfile::tempdir()?;
    let mut config = Config::for_tests(dir.path().join("vguide.db"));
    if backend == Backend::Postgres {
        config.database_url = Some(postgres_database().await?);
    }
    Ok((config, dir))
}

/// A fresh, empty database: its URL and, for SQLite, the temp dir of its file (deleted on drop).
pub struct TestDb {
    pub url: String,
    _dir: Option<tempfile::TempDir>,
}

/// A fresh, empty database of `backend`.
pub async fn fresh_database(backend: Backend) -> Result<TestDb> {
    match backend {
        Backend::Sqlite => {
            let dir = tempfile::tempdir()?;
            Ok(TestDb {
                url: format!("sqlite://{}", dir.path().join("vguide.db").display()),
                _dir: Some(dir),
            })
        }
        Backend::Postgres => Ok(TestDb {
            url: postgres_database().await?,
            _dir: None,
        }),
    }
}

/// A new database on this binary's shared Postgres (started on first use).
async fn postgres_database() -> Result<String> {
    tokio::task::spawn_blocking(pg::fresh_database)
        .await
        .context("creating a Postgres database")?
}

/// Runs each `async fn NAME(backend: Backend) -> anyhow::Result<()>` of the test file as two
/// tests, `sqlite::NAME` and `postgres::NAME`: one test body, two backends.
#[macro_export]
macro_rules! backend_tests {
    ($($name:ident),+ $(,)?) => {
        mod sqlite {
            $(
                #[tokio::test]
                async fn $name() -> anyhow::Result<()> {
                    super::$name($crate::Backend::Sqlite).await
                }
            )+
        }
        mod postgres {
            $(
                #[tokio::test]
                async fn $name() -> anyhow::Result<()> {
                    super::$name($crate::Backend::Postgres).await
                }
            )+
        }
    };
}

/// A real vguide server (in this process) on 127.0.0.1 and an ephemeral port, with its own
/// database (SQLite file or Postgres database).
pub struct TestServer {
    pub base: String,
    pub addr: std::net::SocketAddr,
    pub db: PathBuf,
    pub config: Config,
    shutdown: Option<oneshot::Sender<()>>,
    handle: Option<tokio::task::JoinHandle<Result<()>>>,
    _dir: Option<tempfile::TempDir>,
}

impl TestServer {
    /// A server on a fresh SQLite database.
    pub async fn spawn() -> Result<Self> {
        Self::spawn_with_backend(Backend::Sqlite).await
    }

    /// A server on a fresh database of `backend`.
    pub async fn spawn_with_backend(backend: Backend) -> Result<Self> {
        let (config, dir) = test_config(backend).await?;
        let mut s = Self::spawn_with(config).await?;
        s._dir = Some(dir);
        Ok(s)
    }

    /// A server with this configuration (its `db` is used as is; `bind` should use port 0).
    pub async fn spawn_with(config: Config) -> Result<Self> {
        let listener = tokio::net::TcpListener::bind(config.bind).await?;
        let addr = listener.local_addr()?;
        let (tx, rx) = oneshot::channel::<()>();
        let cfg = config.clone();
        let handle = tokio::spawn(async move {
            vguide_server::serve(cfg, listener, async {
                let _ = rx.await;
            })
            .await
        });
        let s = Self {
            base: format!("http://{addr}"),
            addr,
            db: config.db.clone(),
            config,
            shutdown: Some(tx),
            handle: Some(handle),
            _dir: None,
        };
        // Wait until it answers.
        let api = s.api();
        for _ in 0..100 {
            if api.get("/healthz").await.is_ok() {
                return Ok(s);
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        bail!("the test server did not come up")
    }

    pub fn api(&self) -> Api {
        Api::new(&self.base)
    }

    /// Graceful shutdown (stops loops, closes the database); returns the temp dir to reuse it.
    pub async fn stop(mut self) -> Result<Option<tempfile::TempDir>> {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(h) = self.handle.take() {
            h.await.context("server task panicked")??;
        }
        Ok(self._dir.take())
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
    }
}

/// A JSON response.
#[derive(Debug, Clone)]
pub struct Resp {
    pub status: StatusCode,
    pub json: Value,
}

impl Resp {
    /// The error code of an error response.
    pub fn code(&self) -> &str {
        self.json["error"]["code"].as_str().unwrap_or("")
    }

    /// `details.field` of an error response.
    pub fn field(&self) -> &str {
        self.json["error"]["details"]["field"]
            .as_str()
            .unwrap_or("")
    }
}

/// A minimal REST client for the tests.
#[derive(Clone)]
pub struct Api {
    pub http: reqwest::Client,
    pub base: String,
}

impl Api {
    pub fn new(base: &str) -> Self {
        Self {
            http: reqwest::Client::builder()
                .timeout(Duration::from_secs(120))
                .build()
                .expect("reqwest client"),
            base: base.to_string(),
        }
    }

    /// Any request; `token` goes in `Authorization: Bearer`.
    pub async fn request(
        &self,
        method: Method,
        path: &str,
        token: Option<&str>,
        body: Option<&Value>,
    ) -> Result<Resp> {
        let mut rb = self.http.request(method, format!("{}{path}", self.base));
        if let Some(t) = token {
            rb = rb.bearer_auth(t);
        }
        if let Some(b) = body {
            rb = rb.json(b);
        }
        let r = rb.send().await?;
        let status = r.status();
        let text = r.text().await?;
        let json = if text.is_empty() {
            Value::Null
        } else {
            serde_json::from_str(&text).unwrap_or(Value::String(text))
        };
        Ok(Resp { status, json })
    }

    /// A raw body with a content type (for malformed-input tests).
    pub async fn raw(
        &self,
        method: Method,
        path: &str,
        token: Option<&str>,
        content_type: &str,
        body: Vec<u8>,
    ) -> Result<Resp> {
        let mut rb = self
            .http
            .request(method, format!("{}{path}", self.base))
            .header("content-type", content_type)
            .body(body);
        if let Some(t) = token {
            rb = rb.bearer_auth(t);
        }
        let r = rb.send().await?;
        let status = r.status();
        let text = r.text().await?;
        Ok(Resp {
            status,
            json: serde_json::from_str(&text).unwrap_or(Value::String(text)),
        })
    }

    pub async fn get(&self, path: &str) -> Result<Resp> {
        self.request(Method::GET, path, None, None).await
    }

    pub async fn post(&self, path: &str, token: Option<&str>, body: &Value) -> Result<Resp> {
        self.request(Method::POST, path, token, Some(body)).await
    }

    pub async fn put(&self, path: &str, token: Option<&str>, body: &Value) -> Result<Resp> {
        self.request(Method::PUT, path, token, Some(body)).await
    }

    pub async fn delete(&self, path: &str, token: Option<&str>) -> Result<Resp> {
        self.request(Method::DELETE, path, token, None).await
    }

    /// Creates a guide; returns the version object.
    pub async fn create_guide(&self, name: &str, key_points: &Value) -> Result<Value> {
        let r = self
            .post(
                "/api/v1/guides",
                None,
                &json!({ "name": name, "key_points": key_points }),
            )
            .await?;
        if r.status != StatusCode::CREATED {
            bail!("create guide: {} {}", r.status, r.json);
        }
        Ok(r.json)
    }

    /// Creates a session; returns its handle.
    pub async fn create_session(&self, body: &Value) -> Result<SessionHandle> {
        let r = self.post("/api/v1/sessions", None, body).await?;
        if r.status != StatusCode::CREATED {
            bail!("create session: {} {}", r.status, r.json);
        }
        Ok(SessionHandle {
            api: self.clone(),
            id: r.json["id"].as_str().context("id")?.to_string(),
            token: r.json["operator_token"]
                .as_str()
                .context("token")?
                .to_string(),
        })
    }
}

/// What advances a session's time by whole ticks and answers the state after them: a
/// manual-clock session (`POST …/step`), or a lockstep external plant stepped on request
/// ([`mujoco::MujocoPlant`]). Lets one scripted scenario run on either plant.
pub trait Stepper {
    fn step(&self, ticks: u64) -> impl std::future::Future<Output = Result<Value>> + Send;
}

impl Stepper for SessionHandle {
    async fn step(&self, ticks: u64) -> Result<Value> {
        SessionHandle::step(self, ticks).await
    }
}

/// A session and its operator token.
#[derive(Clone)]
pub struct SessionHandle {
    pub api: Api,
    pub id: String,
    pub token: String,
}

impl SessionHandle {
    pub fn path(&self, rest: &str) -> String {
        format!("/api/v1/sessions/{}{rest}", self.id)
    }

    async fn ok(&self, method: Method, rest: &str, body: Option<&Value>) -> Result<Value> {
        let r = self
            .api
            .request(method, &self.path(rest), Some(&self.token), body)
            .await?;
        if !r.status.is_success() {
            bail!("{rest}: {} {}", r.status, r.json);
        }
        Ok(r.json)
    }

    pub async fn state(&self) -> Result<Value> {
        Ok(self.api.get(&self.path("")).await?.json)
    }

    pub async fn step(&self, ticks: u64) -> Result<Value> {
        self.ok(Method::POST, "/step", Some(&json!({ "ticks": ticks })))
            .await
    }

    pub async fn mode(&self, mode: &str) -> Result<Value> {
        self.ok(Method::PUT, "/mode", Some(&json!({ "mode": mode })))
            .await
    }

    pub async fn hand(&self, p: [f64; 3], q: Option<[f64; 4]>) -> Result<Value> {
        let mut hp = json!({ "position": p });
        if let Some(q) = q {
            hp["orientation"] = json!(q);
        }
        self.ok(Method::PUT, "/operator", Some(&json!({ "hand_pose": hp })))
            .await
    }

    pub async fn wrench(&self, w: [f64; 6]) -> Result<Value> {
        self.ok(Method::PUT, "/operator", Some(&json!({ "wrench": w })))
            .await
    }

    pub async fn release(&self) -> Result<Value> {
        self.ok(Method::PUT, "/operator", Some(&json!({}))).await
    }

    pub async fn record(&self, body: Option<&Value>) -> Result<Value> {
        self.ok(Method::POST, "/record", body).await
    }

    pub async fn finish(&self, body: Option<&Value>) -> Result<Value> {
        self.ok(
            Method::POST,
            "/record/finish",
            Some(body.unwrap_or(&json!({}))),
        )
        .await
    }

    pub async fn cancel(&self) -> Result<Value> {
        self.ok(Method::POST, "/record/cancel", None).await
    }

    pub async fn attach(&self, guide_id: i64, version: Option<u32>) -> Result<Value> {
        self.ok(
            Method::PUT,
            "/guide",
            Some(&json!({ "guide_id": guide_id, "version": version })),
        )
        .await
    }

    /// Opens the session's WebSocket (with the operator token when `operator`).
    pub async fn ws(&self, rate_hz: f64, operator: bool) -> Result<Ws> {
        self.ws_encoded(rate_hz, operator, "json").await
    }

    /// Opens the session's WebSocket with `?encoding=` (`json`, `binary`).
    pub async fn ws_encoded(&self, rate_hz: f64, operator: bool, encoding: &str) -> Result<Ws> {
        let base = self.api.base.replacen("http://", "ws://", 1);
        let mut url = format!(
            "{base}{}?rate_hz={rate_hz}&encoding={encoding}",
            self.path("/ws")
        );
        if operator {
            url.push_str(&format!("&token={}", self.token));
        }
        let (ws, _) = tokio_tungstenite::connect_async(url).await?;
        Ok(Ws { ws })
    }
}

/// A WebSocket client.
pub struct Ws {
    pub ws: WebSocketStream<MaybeTlsStream<TcpStream>>,
}

impl Ws {
    /// Next JSON text message (with a timeout).
    pub async fn next_json(&mut self, timeout: Duration) -> Result<Value> {
        loop {
            let msg = tokio::time::timeout(timeout, self.ws.next())
                .await
                .context("no WebSocket message in time")?
                .context("WebSocket closed")??;
            match msg {
                Message::Text(t) => return Ok(serde_json::from_str(&t)?),
                Message::Close(c) => bail!("closed: {c:?}"),
                _ => continue,
            }
        }
    }

    /// Next message of a given `type`.
    pub async fn next_of(&mut self, kind: &str, timeout: Duration) -> Result<Value> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            let v = self.next_json(left).await?;
            if v["type"] == kind {
                return Ok(v);
            }
        }
    }

    pub async fn send(&mut self, v: &Value) -> Result<()> {
        self.ws.send(Message::Text(v.to_string().into())).await?;
        Ok(())
    }
}

/// Distance from `p` to a polyline.
pub fn distance_to_polyline(p: [f64; 3], line: &[[f64; 3]]) -> f64 {
    let p = nalgebra::Vector3::from(p);
    line.windows(2)
        .map(|w| {
            let a = nalgebra::Vector3::from(w[0]);
            let b = nalgebra::Vector3::from(w[1]);
            let ab = b - a;
            let u = ((p - a).dot(&ab) / ab.norm_squared().max(1e-18)).clamp(0.0, 1.0);
            (a + ab * u - p).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// A `[f64; N]` from a JSON array.
pub fn arr<const N: usize>(v: &Value) -> [f64; N] {
    std::array::from_fn(|i| v[i].as_f64().unwrap_or(f64::NAN))
}

/// The repository's root.
pub fn workspace_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A test server that serves the viewer bundle of `cargo xtask build-web`, on a fresh
/// SQLite database in the returned temporary directory.
pub async fn viewer_server() -> Result<(TestServer, tempfile::TempDir)> {
    let dist = workspace_dir().join("web/dist");
    anyhow::ensure!(
        dist.join("index.html").is_file(),
        "the viewer bundle is missing in {}: run `cargo xtask build-web` (cargo xtask test does)",
        dist.display()
    );
    let dir = tempfile::tempdir()?;
    let mut cfg = Config::for_tests(dir.path().join("v.db"));
    cfg.web_dir = dist;
    Ok((TestServer::spawn_with(cfg).await?, dir))
}

/// Saves a screenshot as `target/browser-{name}.png`.
pub fn save_screenshot(name: &str, png: &[u8]) {
    let dir = workspace_dir().join("target");
    let _ = std::fs::create_dir_all(&dir);
    let _ = std::fs::write(dir.join(format!("browser-{name}.png")), png);
}

/// The unpacked example-robot-data package root (`package://example-robot-data/`) that
/// `cargo xtask test` fetches (`VGUIDE_ROBOT_DATA`, else under `target/robot-data/`).
pub fn robot_data_dir() -> PathBuf {
    let root = vguide_server::robot::example_robot_data_root();
    assert!(
        root.is_dir(),
        "example-robot-data is not at {}: run `cargo xtask robot-data` (cargo xtask test does)",
        root.display()
    );
    root
}
