//! vguide's task runner:
//! - `cargo xtask run`: build the viewer and the server, start them, create a demo session;
//! - `cargo xtask test`: everything CI checks, installing what it needs first;
//! - `cargo xtask build-web`: the WASM viewer into `web/dist/`;
//! - `cargo xtask robot-data`: fetch the example-robot-data arms and print their package root;
//! - `cargo xtask fuzz --seconds N`: every fuzz target for N seconds (docs/fuzzing.md).

mod fuzz;
mod robot_data;
mod run;
mod venv;
mod web;

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("test") => test(&args[1..]),
        Some("build-web") => web::build_web(),
        Some("fuzz") => fuzz::fuzz(&args[1..]),
        Some("schemathesis") => schemathesis(&args[1..]),
        Some("run") => run::run_demo(&args[1..]),
        Some("robot-data") => {
            println!("{}", robot_data::ensure_robot_data()?.display());
            Ok(())
        }
        _ => {
            eprintln!(
                "usage: cargo xtask <command>\n\n\
                 commands:\n  \
                 run         build the viewer and the server (release), start the server on\n              \
                 127.0.0.1:8080 (VGUIDE_BIND), create the contour demo and print its URL;\n              \
                 extra arguments go to vguide-server\n  \
                 test        install what is missing (wasm32 target, Debian's chromium and\n              \
                 postgresql, the example-robot-data wheel, MuJoCo in\n              \
                 target/venv-mujoco for the bridge tests), then fmt,\n              \
                 clippy, wasm32 check, dependency-boundary check, docs, the viewer\n              \
                 bundle and all tests (browser tests included; the API, teaching,\n              \
                 storage and durability suites on SQLite and on a throwaway Postgres);\n              \
                 --full also runs the tests marked #[ignore] (none at the moment)\n  \
                 build-web   build the WASM viewer into web/dist/\n  \
                 robot-data  fetch and unpack example-robot-data 6.0.0 (Panda, UR) into\n              \
                 target/robot-data/ (docs/robots.md) and print its package root\n  \
                 fuzz        --seconds N [--target NAME]...: run every cargo-fuzz target\n              \
                 (guide, ws_message, urdf, rest) for N seconds each, one at a time,\n              \
                 installing nightly and cargo-fuzz if missing (docs/fuzzing.md)\n  \
                 schemathesis [--max-examples N]: the OpenAPI conformance test\n              \
                 (tests/tests/schemathesis.rs) with N cases per operation (default\n              \
                 100; `cargo xtask test` runs 25)"
            );
            bail!("unknown or missing command")
        }
    }
}

/// The workspace root (xtask lives in `<root>/xtask`).
pub(crate) fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask is inside the workspace")
        .to_path_buf()
}

/// `cargo` at the workspace root. Incremental compilation is off: every xtask build is a
/// whole-workspace check, where incremental caches only cost disk (gigabytes on a clean clone).
pub(crate) fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root()).env("CARGO_INCREMENTAL", "0");
    c
}

/// Runs a command, echoing it, and fails with its status.
pub(crate) fn run(cmd: &mut Command) -> Result<()> {
    eprintln!("xtask> {cmd:?}");
    let status = cmd
        .status()
        .with_context(|| format!("could not start {cmd:?}"))?;
    if !status.success() {
        bail!("{cmd:?} failed with {status}");
    }
    Ok(())
}

pub(crate) fn output(cmd: &mut Command) -> Result<String> {
    let out = cmd
        .output()
        .with_context(|| format!("could not start {cmd:?}"))?;
    if !out.status.success() {
        bail!(
            "{cmd:?} failed with {}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// `rustup target add wasm32-unknown-unknown` unless it is installed.
pub(crate) fn ensure_wasm_target() -> Result<()> {
    let installed = output(Command::new("rustup").args(["target", "list", "--installed"]))
        .context("rustup is needed to install the wasm32-unknown-unknown target")?;
    if !installed
        .lines()
        .any(|l| l.trim() == "wasm32-unknown-unknown")
    {
        run(Command::new("rustup").args(["target", "add", "wasm32-unknown-unknown"]))?;
    }
    Ok(())
}

/// docs/architecture.md §1: `vguide-shared` and `vguide-web` must not pull in tokio, axum or rapier
/// (nor hyper, which would mean a server stack). Checked on the host and the wasm32 graph.
fn check_dependency_boundaries() -> Result<()> {
    const FORBIDDEN: [&str; 5] = ["tokio", "axum", "rapier3d", "rapier3d-f64", "hyper"];
    for (krate, target) in [
        ("vguide-shared", None),
        ("vguide-shared", Some("wasm32-unknown-unknown")),
        ("vguide-web", None),
        ("vguide-web", Some("wasm32-unknown-unknown")),
    ] {
        let mut cmd = cargo();
        cmd.args(["tree", "-p", krate, "-e", "normal", "--prefix", "none"]);
        if let Some(t) = target {
            cmd.args(["--target", t]);
        }
        let tree = output(&mut cmd)?;
        for line in tree.lines() {
            let name = line.split_whitespace().next().unwrap_or("");
            if FORBIDDEN.contains(&name) {
                bail!(
                    "{krate} ({}) depends on {name}: docs/architecture.md §1 forbids it",
                    target.unwrap_or("host")
                );
            }
        }
        eprintln!(
            "xtask> {krate} ({}): no {}",
            target.unwrap_or("host"),
            FORBIDDEN.join("/")
        );
    }
    Ok(())
}

/// Whether this process runs as root (apt-get needs it).
fn running_as_root() -> bool {
    output(Command::new("id").arg("-u"))
        .map(|u| u.trim() == "0")
        .unwrap_or(false)
}

/// `apt-get install` of Debian packages (as root), for what `why` needs.
fn apt_install(packages: &[&str], why: &str) -> Result<()> {
    if !running_as_root() {
        bail!(
            "{why}: run `sudo apt-get install -y {}`",
            packages.join(" ")
        );
    }
    run(Command::new("apt-get").arg("update"))?;
    run(Command::new("apt-get")
        .args(["install", "-y", "--no-install-recommends"])
        .args(packages)
        .env("DEBIAN_FRONTEND", "noninteractive"))
}

/// Debian's Chromium for the browser tests: installed with apt-get when missing (as root).
fn ensure_chromium() -> Result<()> {
    if Path::new("/usr/bin/chromium").exists() {
        return Ok(());
    }
    apt_install(&["chromium"], "the browser tests need Debian's chromium")
}

/// Debian's Postgres server binaries (`/usr/lib/postgresql/<N>/bin`): the suites that run on
/// both storage backends start their own throwaway clusters with them (`tests/src/pg.rs`,
/// docs/architecture.md §9). Installed with apt-get when missing (as root); `VGUIDE_PG_BIN`
/// names another folder.
fn ensure_postgresql() -> Result<()> {
    if std::env::var_os("VGUIDE_PG_BIN").is_some() {
        return Ok(());
    }
    let installed = std::fs::read_dir("/usr/lib/postgresql")
        .map(|dir| {
            dir.flatten()
                .any(|e| e.path().join("bin").join("initdb").exists())
        })
        .unwrap_or(false);
    if installed {
        return Ok(());
    }
    apt_install(
        &["postgresql"],
        "the storage tests need Debian's postgresql (initdb, pg_ctl)",
    )
}

/// `cargo xtask schemathesis [--max-examples N]`: the long run of the OpenAPI conformance
/// test (docs/architecture.md §13), N generated cases per operation.
fn schemathesis(args: &[String]) -> Result<()> {
    let max_examples = match args {
        [] => "100".to_string(),
        [flag, n] if flag == "--max-examples" && n.parse::<u32>().is_ok_and(|n| n > 0) => n.clone(),
        _ => bail!("usage: cargo xtask schemathesis [--max-examples N], N ≥ 1"),
    };
    let cli = venv::ensure_schemathesis()?;
    run(cargo()
        .args([
            "test",
            "-p",
            "vguide-tests",
            "--test",
            "schemathesis",
            "--",
            "--nocapture",
        ])
        .env("VGUIDE_SCHEMATHESIS", &cli)
        .env("VGUIDE_SCHEMATHESIS_MAX_EXAMPLES", max_examples))
}

fn test(args: &[String]) -> Result<()> {
    // `--full` also runs the tests marked `#[ignore]` (slow ones; none at the moment).
    let full = args.iter().any(|a| a == "--full");
    if let Some(a) = args.iter().find(|a| *a != "--full") {
        bail!("unknown argument `{a}` to `cargo xtask test` (only --full)");
    }
    ensure_wasm_target()?;
    ensure_chromium()?;
    ensure_postgresql()?;
    // The Panda and UR10 tests load their URDFs and meshes from here (docs/robots.md).
    let robot_data = robot_data::ensure_robot_data()?;
    // MuJoCo as the external robot of the bridge tests (tests/bridge/mujoco_plant.py).
    let mujoco_python = venv::ensure_mujoco_python()?;
    // schemathesis against the served OpenAPI document (tests/tests/schemathesis.rs).
    let schemathesis = venv::ensure_schemathesis()?;
    // Foxglove's MCAP reader, for the MCAP export test (tests/mcap/read_mcap.py).
    let mcap_python = venv::ensure_mcap_python()?;
    run(cargo().args(["fmt", "--all", "--", "--check"]))?;
    run(cargo().args([
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ]))?;
    run(cargo().args([
        "check",
        "-p",
        "vguide-shared",
        "--target",
        "wasm32-unknown-unknown",
    ]))?;
    // The viewer's app, renderer and network code only exist on wasm32.
    run(cargo().args([
        "clippy",
        "-p",
        "vguide-web",
        "--target",
        "wasm32-unknown-unknown",
        "--",
        "-D",
        "warnings",
    ]))?;
    check_dependency_boundaries()?;
    // The Python bridge client's own tests (standard library only).
    run(Command::new("python3").current_dir(root()).args([
        "-m",
        "unittest",
        "discover",
        "-s",
        "tests/bridge",
        "-p",
        "test_*.py",
    ]))?;
    run(cargo()
        .args(["doc", "--workspace", "--no-deps"])
        .env("RUSTDOCFLAGS", "-D warnings"))?;
    // The browser tests load the viewer bundle.
    web::build_web()?;
    let mut test = cargo();
    test.args(["test", "--workspace"]);
    if full {
        test.args(["--", "--include-ignored"]);
    }
    run(test
        .env("VGUIDE_ROBOT_DATA", &robot_data)
        .env("VGUIDE_MUJOCO_PYTHON", &mujoco_python)
        .env("VGUIDE_SCHEMATHESIS", &schemathesis)
        .env("VGUIDE_MCAP_PYTHON", &mcap_python))?;
    eprintln!("xtask> all checks passed");
    Ok(())
}
