//! `cargo xtask fuzz --seconds N [--target NAME]…`: every cargo-fuzz target of `fuzz/` for N
//! seconds each, one libFuzzer process at a time (docs/fuzzing.md). Installs the nightly
//! toolchain and cargo-fuzz when missing. Each target grows `fuzz/corpus/<target>/` from the
//! committed `fuzz/seeds/<target>/`; a crash lands in `fuzz/artifacts/<target>/`.

use crate::{output, root, run};
use anyhow::{Context, Result, bail};
use std::process::{Command, Stdio};

/// The targets, as `fuzz/Cargo.toml` names them (and `fuzz-targets/src/lib.rs` `TARGETS`).
const TARGETS: [&str; 4] = ["guide", "ws_message", "urdf", "rest"];

pub fn fuzz(args: &[String]) -> Result<()> {
    let mut seconds: u64 = 60;
    let mut only: Vec<String> = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seconds" => {
                seconds = it
                    .next()
                    .context("--seconds needs a number")?
                    .parse()
                    .context("--seconds needs a whole number of seconds")?;
            }
            "--target" => only.push(it.next().context("--target needs a name")?.clone()),
            other => bail!("unknown argument `{other}` to `cargo xtask fuzz`"),
        }
    }
    if let Some(t) = only.iter().find(|t| !TARGETS.contains(&t.as_str())) {
        bail!("no fuzz target `{t}` (targets: {})", TARGETS.join(", "));
    }
    ensure_nightly()?;
    ensure_cargo_fuzz()?;
    let mut results = Vec::new();
    for target in TARGETS
        .iter()
        .filter(|t| only.is_empty() || only.iter().any(|o| o == *t))
    {
        results.push((*target, run_target(target, seconds)?));
    }
    eprintln!("xtask> fuzz: executions per target ({seconds} s each)");
    let mut total = 0;
    for (target, execs) in &results {
        eprintln!("xtask>   {target:<12} {execs:>12}");
        total += execs;
    }
    eprintln!("xtask>   {:<12} {total:>12}", "total");
    Ok(())
}

fn ensure_nightly() -> Result<()> {
    let toolchains = output(Command::new("rustup").args(["toolchain", "list"]))
        .context("rustup is needed to install the nightly toolchain for cargo-fuzz")?;
    if !toolchains.lines().any(|l| l.starts_with("nightly")) {
        run(Command::new("rustup").args([
            "toolchain",
            "install",
            "nightly",
            "--profile",
            "minimal",
        ]))?;
    }
    Ok(())
}

fn ensure_cargo_fuzz() -> Result<()> {
    let present = Command::new("cargo")
        .args(["fuzz", "--version"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !present {
        run(Command::new("cargo").args(["install", "cargo-fuzz", "--locked"]))?;
    }
    Ok(())
}

/// Runs one target for `seconds`; returns its executions (libFuzzer's final stats).
fn run_target(target: &str, seconds: u64) -> Result<u64> {
    let fuzz = root().join("fuzz");
    let corpus = fuzz.join("corpus").join(target);
    let artifacts = fuzz.join("artifacts").join(target);
    std::fs::create_dir_all(&corpus)?;
    std::fs::create_dir_all(&artifacts)?;
    // Not `cargo()`: `$CARGO` is the stable cargo that runs xtask; cargo-fuzz needs nightly.
    let mut cmd = Command::new("rustup");
    cmd.current_dir(root())
        .env("CARGO_INCREMENTAL", "0")
        .args(["run", "nightly", "cargo"])
        // Safe Rust only (no `unsafe`): no sanitizer, which runs several times faster; debug
        // assertions on, so an overflow is a crash.
        .args([
            "fuzz",
            "run",
            "--sanitizer",
            "none",
            "--debug-assertions",
            target,
        ])
        .arg(&corpus)
        .arg(fuzz.join("seeds").join(target))
        .arg("--")
        .arg(format!("-max_total_time={seconds}"))
        .arg(format!("-artifact_prefix={}/", artifacts.display()))
        .arg("-print_final_stats=1");
    // libFuzzer reports on stderr: into a log to follow (`tail -f`) and to read the count from.
    let log_path = fuzz.join("artifacts").join(format!("{target}.log"));
    cmd.stderr(std::fs::File::create(&log_path)?);
    eprintln!("xtask> {cmd:?} 2> {}", log_path.display());
    let status = cmd
        .status()
        .with_context(|| format!("could not start {cmd:?}"))?;
    let log = String::from_utf8_lossy(&std::fs::read(&log_path)?).into_owned();
    let tail: Vec<&str> = log.lines().rev().take(25).collect();
    for line in tail.iter().rev() {
        eprintln!("{line}");
    }
    if !status.success() {
        bail!(
            "fuzz target `{target}` failed ({status}); the input is in {}",
            artifacts.display()
        );
    }
    executions(&log).with_context(|| format!("no execution count in the `{target}` log"))
}

/// `stat::number_of_executed_units: N` of libFuzzer's final stats.
fn executions(log: &str) -> Option<u64> {
    log.lines()
        .find_map(|l| l.strip_prefix("stat::number_of_executed_units:"))
        .and_then(|n| n.trim().parse().ok())
}
