//! MuJoCo for the bridge tests: `tests/bridge/mujoco_plant.py` runs MuJoCo as the external
//! robot of a session (docs/bridge.md). Installed with pip into a venv of its own,
//! `target/venv-mujoco/`, so the system Python stays as it is; the tests find its interpreter
//! in `VGUIDE_MUJOCO_PYTHON`.

use crate::{apt_install, root, run};
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::Command;

/// What pip installs; MuJoCo pinned to the version of the README's timings (docs/robots.md).
const PACKAGES: [&str; 2] = ["mujoco==4.0.1", "numpy"];
/// Written into the venv once [`PACKAGES`] are installed; holds them, one per line.
const STAMP: &str = ".vguide-installed";

/// Creates `target/venv-mujoco/` and pip-installs [`PACKAGES`] into it unless its stamp file
/// says they are there; returns the venv's `python`. Needs `python3 -m venv` (Debian's
/// `python3-venv`, installed with apt-get when ensurepip is missing, as root) and PyPI on the
/// first call only.
pub(crate) fn ensure_mujoco_python() -> Result<PathBuf> {
    let venv = root().join("target").join("venv-mujoco");
    let python = venv.join("bin").join("python");
    let stamp = venv.join(STAMP);
    let installed = std::fs::read_to_string(&stamp)
        .is_ok_and(|s| s.split_whitespace().eq(PACKAGES))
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
        apt_install(
            &["python3-venv"],
            "the MuJoCo bridge tests need `python3 -m venv`",
        )?;
    }
    eprintln!(
        "xtask> installing {} into {}",
        PACKAGES.join(" "),
        venv.display()
    );
    // --clear: a venv left half-made by an earlier run starts afresh.
    run(Command::new("python3")
        .args(["-m", "venv", "--clear"])
        .arg(&venv))
    .context("could not create the MuJoCo venv (needs python3 with venv)")?;
    run(Command::new(&python)
        .args(["-m", "pip", "install"])
        .args(PACKAGES)
        .stdout(std::io::stderr()))
    .with_context(|| {
        format!(
            "could not install {} (needs access to PyPI)",
            PACKAGES.join(" ")
        )
    })?;
    // Last: the stamp says everything above is done.
    std::fs::write(&stamp, PACKAGES.join("\n") + "\n")
        .with_context(|| format!("could not write {}", stamp.display()))?;
    Ok(python)
}
