//! The recordings folder (`--recordings-dir`, docs/recordings.md "Files"): `{id}.mcap` and its
//! listing entry `{id}.json` side by side, so recordings survive restarts with no database
//! table (and a folder can be copied or pruned by hand).

use std::path::{Path, PathBuf};
use vguide_shared::protocol::{SessionRecordingInfo, SessionRecordingStatus};

/// The two files of one recording.
#[derive(Clone, Debug)]
pub struct RecordingFiles {
    pub id: String,
    pub mcap: PathBuf,
    pub sidecar: PathBuf,
}

impl RecordingFiles {
    pub fn new(dir: &Path, id: &str) -> Self {
        Self {
            id: id.to_string(),
            mcap: dir.join(format!("{id}.mcap")),
            sidecar: dir.join(format!("{id}.json")),
        }
    }
}

/// Whether `id` can name a recording (lowercase hex and dashes, as [`new_id`] makes): anything
/// else is not found, and never reaches the file system.
pub fn valid_id(id: &str) -> bool {
    (1..=64).contains(&id.len())
        && id
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b) || b == b'-')
}

/// A new recording id (a random UUID).
pub fn new_id() -> String {
    uuid::Uuid::new_v4().to_string()
}

/// Writes a listing entry atomically (a temporary file renamed over it).
pub fn write_sidecar(path: &Path, info: &SessionRecordingInfo) -> std::io::Result<()> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(
        &tmp,
        serde_json::to_vec_pretty(info).map_err(std::io::Error::other)?,
    )?;
    std::fs::rename(&tmp, path)
}

/// The listing entries in `dir`, oldest first. An entry still marked `recording` whose writer
/// is not running (`running` says which are) was cut off by a stop of the server: it is
/// reported `interrupted`, with the file's size.
pub fn list(
    dir: &Path,
    running: &dyn Fn(&str) -> bool,
) -> std::io::Result<Vec<SessionRecordingInfo>> {
    let mut out = Vec::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let path = entry?.path();
        if path.extension().is_none_or(|x| x != "json") {
            continue;
        }
        let Ok(bytes) = std::fs::read(&path) else {
            continue;
        };
        let Ok(mut info) = serde_json::from_slice::<SessionRecordingInfo>(&bytes) else {
            tracing::warn!(file = %path.display(), "not a recording listing; skipped");
            continue;
        };
        if info.status == SessionRecordingStatus::Recording && !running(&info.id) {
            info.status = SessionRecordingStatus::Interrupted;
            info.size_bytes = std::fs::metadata(path.with_extension("mcap")).map_or(0, |m| m.len());
        }
        out.push(info);
    }
    out.sort_by(|a, b| a.started_at.cmp(&b.started_at).then(a.id.cmp(&b.id)));
    Ok(out)
}

/// Bytes the MCAP files in `dir` take.
pub fn used_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir).map_or(0, |entries| {
        entries
            .flatten()
            .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
            .filter_map(|e| e.metadata().ok())
            .map(|m| m.len())
            .sum()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_that_could_escape_the_folder_are_refused() {
        assert!(valid_id(&new_id()));
        for bad in ["", "../x", "a/b", "A", "x.mcap", "abc\0", &"a".repeat(65)] {
            assert!(!valid_id(bad), "{bad:?}");
        }
    }
}
