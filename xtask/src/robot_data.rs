//! The example-robot-data wheel (docs/robots.md, "Fetching example-robot-data"): the Panda and
//! UR10 URDFs and meshes the robot tests load. Not committed; fetched with pip into
//! `target/robot-data/` and unpacked there, exactly as `server/tests/fixtures/gen_robots.py`
//! does (same constants, same stamp file, so either one reuses what the other fetched).

use crate::{root, run};
use anyhow::{Context, Result, bail};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;

const VERSION: &str = "6.0.0";
const WHEEL: &str = "example_robot_data-6.0.0-0-py3-none-any.whl";
const WHEEL_SHA256: &str = "424092a8093411ac2cd4ccc0572382bfc6b5eb4833aa984ef5e671dd67cd0a6e";
/// The folder of the wheel that `package://example-robot-data/` points at.
const PREFIX: &str = "cmeel.prefix/share/example-robot-data/";
/// The only members unpacked (under [`PREFIX`]); also the stamp file's content.
const FOLDERS: [&str; 2] = ["robots/panda_description/", "robots/ur_description/"];
const STAMP: &str = ".vguide-unpacked";

/// Unzips the members of `wheel` whose names start with one of the prefixes into `dest`,
/// keeping their paths (Python's zipfile: pip needs Python anyway, and xtask needs no zip
/// crate). Prints how many members it wrote; fails when none matched.
const UNZIP_PY: &str = "\
import sys, zipfile
wheel, dest, prefixes = sys.argv[1], sys.argv[2], tuple(sys.argv[3:])
with zipfile.ZipFile(wheel) as z:
    members = [n for n in z.namelist() if n.startswith(prefixes)]
    if not members:
        sys.exit(f'{wheel}: no member starts with {prefixes}')
    z.extractall(dest, members)
print(f'xtask> unpacked {len(members)} files into {dest}', file=sys.stderr)
";

/// `target/robot-data/example-robot-data-6.0.0/` (the unpacked wheel, `cmeel.prefix/` inside).
fn unpacked_dir() -> PathBuf {
    root()
        .join("target")
        .join("robot-data")
        .join(format!("example-robot-data-{VERSION}"))
}

/// The package root inside an unpacked wheel: `package://example-robot-data/X` is `<it>/X`.
fn package_root(unpacked: &Path) -> PathBuf {
    unpacked.join(PREFIX.trim_end_matches('/'))
}

/// The hand-made equivalent of [`ensure_robot_data`], for error messages.
fn by_hand(wheels: &Path, unpacked: &Path) -> String {
    format!(
        "to do it by hand: `python3 -m pip download example-robot-data=={VERSION} --no-deps \
         --only-binary=:all: -d {}` (sha256 of {WHEEL} must be {WHEEL_SHA256}), then unzip the \
         members under {PREFIX}{} and {PREFIX}{} into {} keeping their paths, and write the \
         stamp file {} listing `{}` one per line (docs/robots.md, \"Fetching \
         example-robot-data\")",
        wheels.display(),
        FOLDERS[0],
        FOLDERS[1],
        unpacked.display(),
        unpacked.join(STAMP).display(),
        FOLDERS.join(" "),
    )
}

fn sha256_hex(path: &Path) -> Result<String> {
    let mut file =
        std::fs::File::open(path).with_context(|| format!("could not open {}", path.display()))?;
    let mut hasher = Sha256::new();
    std::io::copy(&mut file, &mut hasher)
        .with_context(|| format!("could not read {}", path.display()))?;
    Ok(format!("{:x}", hasher.finalize()))
}

/// Whether the stamp says the robot folders are unpacked (and the package root is there).
fn is_unpacked(unpacked: &Path) -> bool {
    let Ok(stamp) = std::fs::read_to_string(unpacked.join(STAMP)) else {
        return false;
    };
    stamp.split_whitespace().eq(FOLDERS) && package_root(unpacked).is_dir()
}

/// Fetches and unpacks example-robot-data 6.0.0's Panda and UR folders into
/// `target/robot-data/example-robot-data-6.0.0/` unless its stamp file says they are there,
/// and returns the package root (the folder `package://example-robot-data/` points at):
/// `target/robot-data/example-robot-data-6.0.0/cmeel.prefix/share/example-robot-data`.
///
/// Needs `python3 -m pip` and the network on the first call only; the wheel (131 MB) is kept
/// in `target/robot-data/wheels/` and not downloaded again while its sha256 is right.
pub(crate) fn ensure_robot_data() -> Result<PathBuf> {
    let unpacked = unpacked_dir();
    if is_unpacked(&unpacked) {
        return Ok(package_root(&unpacked));
    }
    let wheels = root().join("target").join("robot-data").join("wheels");
    let wheel = wheels.join(WHEEL);
    let hand = || by_hand(&wheels, &unpacked);

    let have_wheel = wheel.is_file() && sha256_hex(&wheel)? == WHEEL_SHA256;
    if !have_wheel {
        if wheel.exists() {
            // pip would keep a wrong file ("already downloaded"); fetch it afresh.
            std::fs::remove_file(&wheel)
                .with_context(|| format!("could not remove {}", wheel.display()))?;
        }
        std::fs::create_dir_all(&wheels)
            .with_context(|| format!("could not create {}", wheels.display()))?;
        eprintln!("xtask> fetching example-robot-data {VERSION} (131 MB) for the robot tests");
        run(Command::new("python3")
            .args(["-m", "pip", "download"])
            .arg(format!("example-robot-data=={VERSION}"))
            .args(["--no-deps", "--only-binary=:all:", "-d"])
            .arg(&wheels)
            // stdout is for the path (`cargo xtask robot-data`).
            .stdout(std::io::stderr()))
        .with_context(|| {
            format!(
                "could not download the example-robot-data wheel (needs python3 with pip, \
                 e.g. `apt-get install python3-pip`, and access to PyPI); {}",
                hand()
            )
        })?;
        if !wheel.is_file() {
            bail!(
                "pip download did not produce {}; {}",
                wheel.display(),
                hand()
            );
        }
        let got = sha256_hex(&wheel)?;
        if got != WHEEL_SHA256 {
            bail!(
                "{}: sha256 {got}, expected {WHEEL_SHA256} (a different build of \
                 example-robot-data {VERSION}?); delete it and retry, or {}",
                wheel.display(),
                hand()
            );
        }
    }

    // Start from an empty folder: a half-finished earlier unpack leaves no stale files.
    if unpacked.exists() {
        std::fs::remove_dir_all(&unpacked)
            .with_context(|| format!("could not remove {}", unpacked.display()))?;
    }
    std::fs::create_dir_all(&unpacked)
        .with_context(|| format!("could not create {}", unpacked.display()))?;
    run(Command::new("python3")
        .args(["-c", UNZIP_PY])
        .arg(&wheel)
        .arg(&unpacked)
        .args(FOLDERS.map(|f| format!("{PREFIX}{f}"))))
    .with_context(|| format!("could not unpack {}; {}", wheel.display(), hand()))?;
    for folder in FOLDERS {
        let dir = package_root(&unpacked).join(folder);
        if !dir.is_dir() {
            bail!("{} is missing after unpacking; {}", dir.display(), hand());
        }
    }
    // Last: the stamp says everything above is done.
    let stamp = unpacked.join(STAMP);
    std::fs::write(&stamp, FOLDERS.join("\n") + "\n")
        .with_context(|| format!("could not write {}", stamp.display()))?;
    Ok(package_root(&unpacked))
}
