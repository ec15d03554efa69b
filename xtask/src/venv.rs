//! Python tools the tests run, each pip-installed into a venv of its own under `target/`, so
//! the system Python stays as it is:
//!
//! - MuJoCo (`target/venv-mujoco/`): `tests/bridge/mujoco_plant.py` runs it as the external
//!   robot of a session (docs/bridge.md); the tests find its interpreter in
//!   `VGUIDE_MUJOCO_PYTHON`.
//! - schemathesis (`target/venv-schemathesis/`): `tests/tests/schemathesis.rs` runs it
//!   against the served OpenAPI document (docs/architecture.md §13); the tests find it in
//!   `VGUIDE_SCHEMATHESIS`.
//! - the `mcap` reader, `jsonschema` and `foxglove-schemas-protobuf` (`target/venv-mcap/`): `tests/tests/export.rs` reads
//!   vguide's MCAP files with them (`tests/mcap/read_mcap.py`); the tests find the
//!   interpreter in `VGUIDE_MCAP_PYTHON`.

use crate::{apt_install, root, run};
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::Command;

/// MuJoCo, pinned to the version of the README's timings (docs/robots.md).
const MUJOCO: [&str; 2] = ["mujoco==4.0.1", "numpy"];
/// schemathesis, pinned so a new release's checks do not change CI's verdict unannounced.
const SCHEMATHESIS: [&str; 1] = ["schemathesis==4.32.5"];
/// Foxglove's MCAP reader, a JSON Schema validator and Foxglove's published message
/// definitions: the outside readers of vguide's MCAP.
const MCAP: [&str; 3] = [
    "mcap==1.6.0",
    "jsonschema==4.26.0",
    "foxglove-schemas-protobuf==0.4.0",
];
/// Written into a venv once its packages are installed; holds them, one per line.
const STAMP: &str = ".vguide-installed";

/// `target/venv-mujoco/bin/python`, with [`MUJOCO`] installed.
pub(crate) fn ensure_mujoco_python() -> Result<PathBuf> {
    ensure_venv("venv-mujoco", &MUJOCO, "the MuJoCo bridge tests")
}

/// `target/venv-schemathesis/bin/schemathesis`, with [`SCHEMATHESIS`] installed.
pub(crate) fn ensure_schemathesis() -> Result<PathBuf> {
    let python = ensure_venv(
        "venv-schemathesis",
        &SCHEMATHESIS,
        "the OpenAPI conformance test",
    )?;
    Ok(python.with_file_name("schemathesis"))
}

/// `target/venv-mcap/bin/python`, with [`MCAP`] installed.
pub(crate) fn ensure_mcap_python() -> Result<PathBuf> {
    ensure_venv("venv-mcap", &MCAP, "the MCAP reader tests")
}

/// Creates `target/<name>/` and pip-installs `packages` into it unless its stamp file says
/// they are there; returns the venv's `python`. Needs `python3 -m venv` (Debian's
/// `python3-venv`, installed with apt-get when ensurepip is missing, as root) and PyPI on the
/// first call only. `why` says who needs it, for the errors.
fn ensure_venv(name: &str, packages: &[&str], why: &str) -> Result<PathBuf> {
    let venv = root().join("target").join(name);
    let python = venv.join("bin").join("python");
    let stamp = venv.join(STAMP);
    let installed = std::fs::read_to_string(&stamp)
        .is_ok_and(|s| s.split_whitespace().eq(packages.iter().copied()))
        && python.exists();
    if installed {
        return Ok(python);
    }
    // Debian's python3 has no ensurepip (so no `venv` with pip) without python3-venv.
    let has_ensurepip = Command::new("python3")
        .args(["-c", "import ensurepip"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_ensurepip {
        apt_install(&["python3-venv"], &format!("{why} need `python3 -m venv`"))?;
    }
    eprintln!(
        "xtask> installing {} into {}",
        packages.join(" "),
        venv.display()
    );
    // --clear: a venv left half-made by an earlier run starts afresh.
    run(Command::new("python3")
        .args(["-m", "venv", "--clear"])
        .arg(&venv))
    .with_context(|| {
        format!(
            "could not create {} (needs python3 with venv)",
            venv.display()
        )
    })?;
    run(Command::new(&python)
        .args(["-m", "pip", "install"])
        .args(packages)
        .stdout(std::io::stderr()))
    .with_context(|| {
        format!(
            "could not install {} for {why} (needs access to PyPI)",
            packages.join(" ")
        )
    })?;
    // Last: the stamp says everything above is done.
    std::fs::write(&stamp, packages.join("\n") + "\n")
        .with_context(|| format!("could not write {}", stamp.display()))?;
    Ok(python)
}
