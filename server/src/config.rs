//! Command line and environment configuration of `vguide-server` (docs/architecture.md,
//! "Running the server").

use clap::Parser;
use std::net::SocketAddr;
use std::path::PathBuf;

/// The folder `cargo xtask build-web` writes, relative to the workspace root.
pub const DEFAULT_WEB_DIR: &str = "web/dist";

/// vguide server: a 1 kHz virtual-guide controller on simulated 6- or 7-joint arms, with REST,
/// WebSocket and the web viewer.
#[derive(Clone, Debug, Parser)]
#[command(name = "vguide-server", version, about)]
pub struct Config {
    /// Address to listen on.
    #[arg(long, env = "VGUIDE_BIND", default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// SQLite database file (created if missing): shorthand for
    /// `--database-url sqlite://PATH`.
    #[arg(long, env = "VGUIDE_DB", default_value = "./vguide.db")]
    pub db: PathBuf,
    /// Database URL: `sqlite://PATH` or `postgres://USER[:PASSWORD]@HOST[:PORT]/DB`
    /// (default: `sqlite://` + `--db`).
    #[arg(long, env = "VGUIDE_DATABASE_URL")]
    pub database_url: Option<String>,
    /// Folder with the built viewer (index.html, JS, wasm).
    #[arg(long, env = "VGUIDE_WEB_DIR", default_value = DEFAULT_WEB_DIR)]
    pub web_dir: PathBuf,
    /// Most sessions at once.
    #[arg(long, env = "VGUIDE_MAX_SESSIONS", default_value_t = 64)]
    pub max_sessions: usize,
    /// A session with no operator command and no WebSocket viewer for this long ends, s
    /// (0: never).
    #[arg(long, env = "VGUIDE_SESSION_IDLE_S", default_value_t = 1800)]
    pub session_idle_s: u64,
    /// Real-time worker threads (default: one per core).
    #[arg(long, env = "VGUIDE_RT_WORKERS")]
    pub rt_workers: Option<usize>,
    /// CPUs the real-time workers run on, e.g. `1` or `2,3` (default: any). With
    /// `--async-cpus`, the loop and the rest of the server keep to separate cores.
    #[arg(long, env = "VGUIDE_RT_CPUS", value_delimiter = ',')]
    pub rt_cpus: Vec<usize>,
    /// CPUs for everything else: the async runtime, the compute pool, recording writers
    /// (default: any).
    #[arg(long, env = "VGUIDE_ASYNC_CPUS", value_delimiter = ',')]
    pub async_cpus: Vec<usize>,
    /// Worker threads of the async runtime (default: one per core).
    #[arg(long, env = "VGUIDE_ASYNC_WORKERS")]
    pub async_workers: Option<usize>,
    /// `SCHED_FIFO` priority 1 ‥ 99 of the real-time workers; 0: the normal scheduler.
    /// Needs root, CAP_SYS_NICE or an rtprio limit (`ulimit -r`); without, each worker warns
    /// once and runs under the normal scheduler (README, "Performance").
    #[arg(long, env = "VGUIDE_RT_FIFO_PRIORITY", default_value_t = 50, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub rt_fifo_priority: i32,
    /// The real-time workers sleep until this long before each deadline and spin the rest,
    /// µs (0, default: they sleep to the deadline). Costs a core's time while spinning.
    #[arg(long, env = "VGUIDE_RT_SPIN_US", default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=500))]
    pub rt_spin_us: u64,
    /// `SCHED_FIFO` priority of the async runtime's threads (WebSocket frames, REST), below
    /// `--rt-fifo-priority`; 0 (default): the normal scheduler. With it, the loop still
    /// preempts the runtime, and the runtime preempts every normal thread of the machine
    /// (README, "Performance").
    #[arg(long, env = "VGUIDE_ASYNC_FIFO_PRIORITY", default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=98))]
    pub async_fifo_priority: i32,
    /// Lock the process's memory (`mlockall`) so the loop takes no page faults; without the
    /// privilege, a warning.
    #[arg(long, env = "VGUIDE_MLOCKALL")]
    pub mlockall: bool,
    /// If set, creating and editing guides over REST needs `Authorization: Bearer <token>`,
    /// and only sessions created with it may write guides by teaching.
    #[arg(long, env = "VGUIDE_API_TOKEN")]
    pub api_token: Option<String>,
    /// With `--api-token`: creating a session needs it too (`Authorization: Bearer`), not
    /// only writing guides (docs/architecture.md §11).
    #[arg(long, env = "VGUIDE_SESSIONS_NEED_API_TOKEN")]
    pub sessions_need_api_token: bool,
    /// Session creations a client address may make per minute (after a burst of 20; 0: no
    /// limit).
    #[arg(long, env = "VGUIDE_SESSION_CREATES_PER_MIN", default_value_t = 120)]
    pub session_creates_per_min: u32,
    /// Listen on a non-loopback address without `--api-token` (anyone who reaches the port
    /// can then edit and delete every guide).
    #[arg(long, env = "VGUIDE_INSECURE_NO_AUTH")]
    pub insecure_no_auth: bool,
    /// A connection that has not sent a whole request head within this long (new, or idle
    /// between keep-alive requests) is closed, s (docs/architecture.md §13).
    #[arg(long, env = "VGUIDE_HEADER_TIMEOUT_S", default_value_t = 10)]
    pub header_timeout_s: u64,
    /// A request body not received within this long ends the request with 408, s.
    #[arg(long, env = "VGUIDE_BODY_TIMEOUT_S", default_value_t = 30)]
    pub body_timeout_s: u64,
    /// Most open HTTP connections from one client address (more are closed at once).
    #[arg(long, env = "VGUIDE_MAX_CONNECTIONS_PER_CLIENT", default_value_t = 256)]
    pub max_connections_per_client: usize,
    /// Most open HTTP connections in all (default: 90 % of the open-file limit).
    #[arg(long, env = "VGUIDE_MAX_CONNECTIONS")]
    pub max_connections: Option<usize>,
    /// Largest request body, bytes.
    #[arg(long, env = "VGUIDE_MAX_BODY_BYTES", default_value_t = 2 * 1024 * 1024)]
    pub max_body_bytes: usize,
    /// Most WebSocket messages a client may send per second (averaged over one second).
    #[arg(long, env = "VGUIDE_WS_MAX_MESSAGES_PER_S", default_value_t = 200)]
    pub ws_max_messages_per_s: u32,
    /// Origins allowed to open a WebSocket besides the server's own (`*` allows any).
    #[arg(
        long = "allowed-origin",
        env = "VGUIDE_ALLOWED_ORIGINS",
        value_delimiter = ','
    )]
    pub allowed_origins: Vec<String>,
    /// Public base URL of this server, as clients and other instances reach it (stored with
    /// the sessions it runs; default `http://` + the bound address).
    #[arg(long, env = "VGUIDE_ADVERTISE_URL")]
    pub advertise_url: Option<String>,
    /// This server's id in the store: whose sessions are whose (default: the advertised URL,
    /// so a server restarted at the same address takes its sessions back at once).
    #[arg(long, env = "VGUIDE_INSTANCE_ID")]
    pub instance_id: Option<String>,
    /// Log filter (`RUST_LOG` syntax), e.g. `info,vguide_server=debug`.
    #[arg(long, env = "VGUIDE_LOG", default_value = "info")]
    pub log: String,
    /// A robot for the catalogue, `NAME=PATH.urdf[:TIP_LINK]` (repeatable; the built-in
    /// `ur5e` is always there and the default). docs/robots.md says how a URDF is read.
    #[arg(long = "robot", env = "VGUIDE_ROBOTS", value_delimiter = ',')]
    pub robots: Vec<crate::robot::catalogue::RobotSpec>,
    /// A folder `package://` and relative mesh paths are also looked up in (repeatable).
    #[arg(long = "robot-path", env = "VGUIDE_ROBOT_PATH", value_delimiter = ',')]
    pub robot_paths: Vec<PathBuf>,
    /// A robot's home configuration, `NAME=q1,…,qn` rad (repeatable; otherwise the search
    /// of docs/robots.md "Home configuration").
    #[arg(long = "robot-home", env = "VGUIDE_ROBOT_HOME", value_delimiter = ';')]
    pub robot_homes: Vec<crate::robot::catalogue::HomeSpec>,
    /// What a missing visual mesh means: `error` (a startup error naming the file and the
    /// link), `collision` (draw the link's collision geometry) or `primitive`.
    #[arg(long, env = "VGUIDE_ROBOT_MISSING_MESHES", default_value = "error")]
    pub robot_missing_meshes: crate::robot::urdf::MissingMeshes,
    /// Address external plants' bridge sockets listen on, one ephemeral UDP port per session
    /// (docs/bridge.md).
    #[arg(long, env = "VGUIDE_BRIDGE_BIND", default_value = "127.0.0.1")]
    pub bridge_bind: std::net::IpAddr,
    /// Folder of the session recordings (MCAP, docs/recordings.md; default: `recordings/`
    /// beside the SQLite database, or `./vguide-recordings` with Postgres).
    #[arg(long, env = "VGUIDE_RECORDINGS_DIR")]
    pub recordings_dir: Option<PathBuf>,
    /// Longest session recording, s of session time (it stops itself there).
    #[arg(long, env = "VGUIDE_MAX_RECORDING_S", default_value_t = 3600)]
    pub max_recording_s: u64,
    /// Disk budget of all recordings, MB: a recording stops when the folder reaches it, and
    /// none starts while it is full.
    #[arg(long, env = "VGUIDE_RECORDINGS_BUDGET_MB", default_value_t = 2048)]
    pub recordings_budget_mb: u64,
}

impl Config {
    /// The database URL in effect: `--database-url`, else `sqlite://` + `--db`.
    pub fn database_url(&self) -> String {
        self.database_url
            .clone()
            .unwrap_or_else(|| format!("sqlite://{}", self.db.display()))
    }

    /// The recordings folder in effect (`--recordings-dir`, else beside the database).
    pub fn recordings_dir(&self) -> PathBuf {
        if let Some(d) = &self.recordings_dir {
            return d.clone();
        }
        let url = self.database_url();
        match url.strip_prefix("sqlite://") {
            Some(path) => {
                let path = path.split('?').next().unwrap_or(path);
                let parent = std::path::Path::new(path)
                    .parent()
                    .unwrap_or(std::path::Path::new("."));
                let parent = if parent.as_os_str().is_empty() {
                    std::path::Path::new(".")
                } else {
                    parent
                };
                parent.join("recordings")
            }
            None => PathBuf::from("vguide-recordings"),
        }
    }

    /// The robot catalogue this configuration names (a startup error if a URDF is bad).
    pub fn load_robots(
        &self,
    ) -> Result<crate::robot::catalogue::Robots, crate::robot::catalogue::CatalogueError> {
        crate::robot::catalogue::Robots::load(
            &self.robots,
            &self.robot_homes,
            &self.robot_paths,
            self.robot_missing_meshes,
        )
    }

    /// The HTTP listener's limits.
    pub fn net_limits(&self) -> crate::net::Limits {
        crate::net::Limits {
            header_timeout: std::time::Duration::from_secs(self.header_timeout_s.max(1)),
            max_per_client: self.max_connections_per_client.max(1),
            max_total: self
                .max_connections
                .unwrap_or_else(crate::net::default_max_total)
                .max(1),
        }
    }

    /// This server as the store knows it, once it listens on `bound`.
    pub fn instance(&self, bound: SocketAddr) -> crate::session::Instance {
        let url = self
            .advertise_url
            .clone()
            .unwrap_or_else(|| format!("http://{bound}"))
            .trim_end_matches('/')
            .to_string();
        crate::session::Instance {
            id: self.instance_id.clone().unwrap_or_else(|| url.clone()),
            url,
        }
    }

    /// docs/architecture.md §11: a server reachable beyond this machine needs an API token
    /// (or `--insecure-no-auth`).
    pub fn check_exposure(&self) -> Result<(), String> {
        if self.bind.ip().is_loopback() || self.api_token.is_some() || self.insecure_no_auth {
            return Ok(());
        }
        Err(format!(
            "refusing to listen on {} without an API token: anyone who reaches it could edit \
             and delete every guide. Set `--api-token <secret>` (or VGUIDE_API_TOKEN), bind to \
             127.0.0.1, or pass `--insecure-no-auth` to run open anyway",
            self.bind
        ))
    }

    /// The async runtime must stay below the loop: refuses `--async-fifo-priority` at or above
    /// a non-zero `--rt-fifo-priority`, and any `--async-fifo-priority` when the loop itself
    /// runs under the normal scheduler (the runtime would then preempt it).
    pub fn check_priorities(&self) -> Result<(), String> {
        let (rt, asy) = (self.rt_fifo_priority, self.async_fifo_priority);
        if asy > 0 && (rt == 0 || asy >= rt) {
            return Err(format!(
                "--async-fifo-priority {asy} must be below --rt-fifo-priority ({rt}): the \
                 async runtime would preempt the 1 kHz loop"
            ));
        }
        Ok(())
    }

    /// A configuration for tests: ephemeral port, in-memory-like defaults.
    pub fn for_tests(db: PathBuf) -> Self {
        Self {
            bind: "127.0.0.1:0".parse().expect("valid address"),
            db,
            database_url: None,
            web_dir: PathBuf::from(DEFAULT_WEB_DIR),
            max_sessions: 64,
            session_idle_s: 1800,
            rt_workers: Some(2),
            rt_cpus: Vec::new(),
            async_cpus: Vec::new(),
            async_workers: None,
            // Tests keep the normal scheduler: a test machine's cores are shared.
            rt_fifo_priority: 0,
            async_fifo_priority: 0,
            rt_spin_us: 0,
            mlockall: false,
            api_token: None,
            sessions_need_api_token: false,
            session_creates_per_min: 0,
            insecure_no_auth: false,
            max_body_bytes: 2 * 1024 * 1024,
            header_timeout_s: 10,
            body_timeout_s: 30,
            max_connections_per_client: 256,
            max_connections: None,
            ws_max_messages_per_s: 200,
            allowed_origins: Vec::new(),
            advertise_url: None,
            instance_id: None,
            log: "warn".into(),
            robots: Vec::new(),
            robot_paths: Vec::new(),
            robot_homes: Vec::new(),
            robot_missing_meshes: Default::default(),
            bridge_bind: std::net::Ipv4Addr::LOCALHOST.into(),
            recordings_dir: None,
            max_recording_s: 3600,
            recordings_budget_mb: 2048,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_async_runtime_stays_below_the_loop() {
        let mut c = Config::for_tests(PathBuf::from("x.db"));
        assert!(c.check_priorities().is_ok());
        c.async_fifo_priority = 10;
        let e = c.check_priorities().unwrap_err();
        assert!(e.contains("--async-fifo-priority 10"), "{e}");
        c.rt_fifo_priority = 10;
        assert!(c.check_priorities().is_err(), "equal priorities");
        c.rt_fifo_priority = 50;
        assert!(c.check_priorities().is_ok());
    }

    #[test]
    fn an_exposed_server_needs_a_token_or_an_explicit_opt_out() {
        let mut c = Config::for_tests(PathBuf::from("x.db"));
        c.bind = "0.0.0.0:8080".parse().unwrap();
        let e = c.check_exposure().unwrap_err();
        assert!(
            e.contains("--api-token") && e.contains("--insecure-no-auth"),
            "{e}"
        );
        c.api_token = Some("secret".into());
        assert!(c.check_exposure().is_ok());
        c.api_token = None;
        c.insecure_no_auth = true;
        assert!(c.check_exposure().is_ok());
        c.insecure_no_auth = false;
        c.bind = "[::1]:8080".parse().unwrap();
        assert!(c.check_exposure().is_ok(), "loopback is fine");
    }
}
