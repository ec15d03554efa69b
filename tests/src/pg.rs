//! A throwaway Postgres cluster for tests and benchmarks (docs/architecture.md §9): Debian's
//! `postgresql` binaries (`/usr/lib/postgresql/<N>/bin`, or `VGUIDE_PG_BIN`), `initdb` into a
//! fresh temp dir (as the `postgres` user when run as root: Postgres refuses to run as root),
//! `pg_ctl start` on a free port of 127.0.0.1 only (its Unix socket in that temp dir, trust
//! authentication: nothing else can reach it), one database per test ([`PgCluster::create_database`]).
//!
//! The cluster is run by a supervising shell whose stdin is a pipe from this process: when the
//! pipe closes (the cluster is dropped, or this process exits or is killed, even with
//! `kill -9`), the shell stops Postgres and deletes the temp dir. So the per-binary cluster of
//! [`shared`] needs no `Drop` of a static (which Rust never runs) and leaks nothing.
//!
//! Only std and anyhow: `server/tests/durability.rs` includes this file too.

use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

/// Server settings of the test clusters: durable (`fsync`, `synchronous_commit` stay on, as in
/// production), small, quick to start and stop.
pub const TEST_SETTINGS: &[(&str, &str)] = &[
    ("max_connections", "200"),
    ("shared_buffers", "32MB"),
    ("log_min_messages", "warning"),
];

/// The supervisor: sets the cluster up (`initdb --no-sync`: the cluster is thrown away, and the
/// server still fsyncs its own commits), then serves `start` / `stop` lines from stdin (answering
/// `ok` or `error: …`) until stdin closes, then stops Postgres and deletes the temp dir.
const SUPERVISOR: &str = r#"
BIN=$1; DIR=$2; PORT=$3; OPTS=$4
fail() { printf 'error: %s\n' "$(echo "$1" | tr '\n' ' ')"; }
start() {
    if "$BIN/pg_ctl" -D "$DIR/data" -l "$DIR/server.log" -w -t 120 \
        -o "-p $PORT -k $DIR -c listen_addresses=127.0.0.1 $OPTS" start >/dev/null 2>&1
    then echo ok; else fail "pg_ctl start: $(tail -n 5 "$DIR/server.log" 2>&1)"; fi
}
stop() {
    if "$BIN/pg_ctl" -D "$DIR/data" -m fast -w stop >/dev/null 2>&1
    then echo ok; else fail "pg_ctl stop failed"; fi
}
if ! "$BIN/initdb" -D "$DIR/data" -U postgres -A trust -E UTF8 --no-instructions --no-sync \
    >"$DIR/initdb.log" 2>&1
then
    fail "initdb: $(tail -n 5 "$DIR/initdb.log")"
else
    start
    while read -r cmd; do
        case "$cmd" in
            start) start ;;
            stop) stop ;;
            *) fail "unknown command $cmd" ;;
        esac
    done
    "$BIN/pg_ctl" -D "$DIR/data" -m immediate -w stop >/dev/null 2>&1
fi
cd / && rm -rf "$DIR"
"#;

static CLUSTERS: AtomicUsize = AtomicUsize::new(0);
static DATABASES: AtomicUsize = AtomicUsize::new(0);

/// A running throwaway cluster; stopped and deleted when dropped.
pub struct PgCluster {
    /// Its TCP port on 127.0.0.1.
    pub port: u16,
    bin: PathBuf,
    dir: PathBuf,
    link: Mutex<Option<(ChildStdin, BufReader<ChildStdout>)>>,
    supervisor: Child,
}

/// The cluster shared by every test of this test binary (started on first use).
pub fn shared() -> &'static PgCluster {
    static SHARED: OnceLock<PgCluster> = OnceLock::new();
    SHARED.get_or_init(|| PgCluster::start(TEST_SETTINGS).expect("start the test Postgres"))
}

/// A fresh database on the [`shared`] cluster; returns its URL.
pub fn fresh_database() -> Result<String> {
    shared().create_database()
}

/// The folder of Postgres' server binaries: `VGUIDE_PG_BIN`, else the newest
/// `/usr/lib/postgresql/<N>/bin` that has `initdb`.
pub fn bin_dir() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os("VGUIDE_PG_BIN") {
        return Ok(PathBuf::from(dir));
    }
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir("/usr/lib/postgresql")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let major = e.file_name().to_str()?.parse::<u32>().ok()?;
            let bin = e.path().join("bin");
            bin.join("initdb").exists().then_some((major, bin))
        })
        .collect();
    found.sort();
    match found.pop() {
        Some((_, bin)) => Ok(bin),
        None => bail!(
            "no Postgres server binaries in /usr/lib/postgresql/*/bin: \
             `apt-get install -y postgresql` (cargo xtask test installs it) or set VGUIDE_PG_BIN"
        ),
    }
}

fn running_as_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// An empty `dir`, owned by `postgres` when running as root.
fn prepare_dir(dir: &Path, root: bool) -> Result<()> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir(dir).with_context(|| format!("creating {}", dir.display()))?;
    if root {
        let id = |flag: &str| -> Result<u32> {
            let out = Command::new("id").args([flag, "postgres"]).output()?;
            if !out.status.success() {
                bail!("running as root needs the `postgres` user (Debian's postgresql package)");
            }
            Ok(String::from_utf8_lossy(&out.stdout).trim().parse()?)
        };
        std::os::unix::fs::chown(dir, Some(id("-u")?), Some(id("-g")?))?;
    }
    Ok(())
}

impl PgCluster {
    /// `initdb` and `pg_ctl start` a new cluster with these server settings (`-c NAME=VALUE`).
    pub fn start(settings: &[(&str, &str)]) -> Result<Self> {
        let bin = bin_dir()?;
        let dir = std::env::temp_dir().join(format!(
            "vguide-pg-{}-{}",
            std::process::id(),
            CLUSTERS.fetch_add(1, Ordering::Relaxed)
        ));
        let root = running_as_root();
        let opts: String = settings
            .iter()
            .map(|(k, v)| format!("-c {k}={v}"))
            .collect::<Vec<_>>()
            .join(" ");
        // A port can be taken between probing and binding: try a few.
        let mut last = String::new();
        for _ in 0..3 {
            prepare_dir(&dir, root)?;
            let port = free_port()?;
            let mut cmd = if root {
                let mut c = Command::new("runuser");
                c.args(["-u", "postgres", "--", "sh"]);
                c
            } else {
                Command::new("sh")
            };
            cmd.arg("-c")
                .arg(SUPERVISOR)
                .arg("vguide-pg")
                .arg(&bin)
                .arg(&dir)
                .arg(port.to_string())
                .arg(&opts)
                .current_dir(&dir)
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit());
            let mut supervisor = cmd.spawn().context("starting the Postgres supervisor")?;
            let stdin = supervisor.stdin.take().context("supervisor stdin")?;
            let stdout = BufReader::new(supervisor.stdout.take().context("supervisor stdout")?);
            let cluster = Self {
                port,
                bin: bin.clone(),
                dir: dir.clone(),
                link: Mutex::new(Some((stdin, stdout))),
                supervisor,
            };
            match cluster.answer() {
                Ok(()) => return Ok(cluster),
                Err(e) => {
                    last = e.to_string();
                    if last.contains("initdb") {
                        break;
                    }
                    // Dropping closes the pipe: the supervisor stops Postgres, deletes the dir.
                    drop(cluster);
                }
            }
        }
        bail!("could not start Postgres: {last}")
    }

    /// Reads the supervisor's answer to the last command.
    fn answer(&self) -> Result<()> {
        let mut link = self.link.lock().unwrap_or_else(|p| p.into_inner());
        let (_, out) = link.as_mut().context("the cluster is shut down")?;
        let mut line = String::new();
        if out.read_line(&mut line)? == 0 {
            bail!("the Postgres supervisor exited");
        }
        match line.trim() {
            "ok" => Ok(()),
            other => bail!("{other}"),
        }
    }

    fn command(&self, cmd: &str) -> Result<()> {
        {
            let mut link = self.link.lock().unwrap_or_else(|p| p.into_inner());
            let (stdin, _) = link.as_mut().context("the cluster is shut down")?;
            writeln!(stdin, "{cmd}")?;
            stdin.flush()?;
        }
        self.answer()
    }

    /// Stops the Postgres server (`pg_ctl stop -m fast`: connections are cut), keeping its data:
    /// the store going down.
    pub fn stop_server(&self) -> Result<()> {
        self.command("stop")
    }

    /// Starts it again on the same port and data: the store coming back.
    pub fn start_server(&self) -> Result<()> {
        self.command("start")
    }

    /// `postgres://postgres@127.0.0.1:PORT/DB`.
    pub fn url(&self, db: &str) -> String {
        format!("postgres://postgres@127.0.0.1:{}/{db}", self.port)
    }

    /// Runs one SQL statement with `psql` on database `db`; returns its unaligned output.
    pub fn psql(&self, db: &str, sql: &str) -> Result<String> {
        let out = Command::new(self.bin.join("psql"))
            .args([
                "-X",
                "-q",
                "-A",
                "-t",
                "-v",
                "ON_ERROR_STOP=1",
                "-h",
                "127.0.0.1",
            ])
            .args([
                "-p",
                &self.port.to_string(),
                "-U",
                "postgres",
                "-d",
                db,
                "-c",
                sql,
            ])
            .current_dir(Path::new("/"))
            .output()
            .context("running psql")?;
        if !out.status.success() {
            bail!(
                "psql `{sql}`: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
    }

    /// Creates a fresh, empty database; returns its URL.
    pub fn create_database(&self) -> Result<String> {
        let name = format!(
            "vguide_{}_{}",
            std::process::id(),
            DATABASES.fetch_add(1, Ordering::Relaxed)
        );
        self.psql("postgres", &format!("CREATE DATABASE {name}"))?;
        Ok(self.url(&name))
    }

    /// The cluster's temp dir (data, logs, socket).
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for PgCluster {
    fn drop(&mut self) {
        // Closing stdin makes the supervisor stop Postgres and delete the dir.
        drop(self.link.lock().unwrap_or_else(|p| p.into_inner()).take());
        let _ = self.supervisor.wait();
    }
}
