//! The SQLite backend (sqlx): one file, WAL mode, foreign keys, `synchronous = FULL` — a write
//! is acknowledged only after it is on disk, so it survives `kill -9` and power loss. Writers
//! take the write lock up front (`BEGIN IMMEDIATE`), so concurrent writers queue on the busy
//! timeout instead of failing a read-then-write upgrade with "database is locked".

mod library;

use super::{
    Fut, INSTANCE_COLUMNS, INSTANCE_UPDATE, InstanceRow, LibraryRow, NewLibrary, NewVersion,
    RecordingRow, SessionRow, Storage, StorageError, clock, clock_name, json, kind_name, mode,
    now_rfc3339, param, parse, to_version, version_number,
};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Row, SqlitePool};
use std::path::Path;
use std::str::FromStr;
use std::time::Duration;
use vguide_shared::protocol::{GuideSummary, GuideVersion, VersionSummary};

/// How long a writer waits for the write lock before giving up.
const BUSY_TIMEOUT: Duration = Duration::from_secs(30);

/// SQLite through sqlx.
pub struct SqliteStorage {
    pool: SqlitePool,
}

const VERSION_COLUMNS: &str = "g.id, g.name, v.version, v.key_points, v.lever_arm_m, \
    v.parameterization, v.s_max, v.created_at, v.change, v.programming_time_s";

fn version_row(r: &sqlx::sqlite::SqliteRow) -> Result<GuideVersion, StorageError> {
    Ok(GuideVersion {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        version: r.try_get::<i64, _>("version")? as u32,
        key_points: parse(r.try_get::<&str, _>("key_points")?)?,
        lever_arm_m: r.try_get("lever_arm_m")?,
        parameterization: param(r.try_get::<&str, _>("parameterization")?)?,
        s_max: r.try_get("s_max")?,
        created_at: r.try_get("created_at")?,
        change: parse(r.try_get::<&str, _>("change")?)?,
        programming_time_s: r.try_get("programming_time_s")?,
    })
}

const SESSION_COLUMNS: &str = "id, token_sha256, clock, robot, scenario, mode, guide_id, \
    guide_version, follow_latest, q, gains, owner, owner_url, lease_until_unix_ms, \
    updated_at_unix_ms, tick, guide_set";

fn session_row(r: &sqlx::sqlite::SqliteRow) -> Result<SessionRow, StorageError> {
    Ok(SessionRow {
        id: r.try_get("id")?,
        token_sha256: r.try_get("token_sha256")?,
        clock: clock(r.try_get::<&str, _>("clock")?)?,
        robot: r.try_get("robot")?,
        scenario: r.try_get("scenario")?,
        mode: mode(r.try_get::<&str, _>("mode")?)?,
        guide_id: r.try_get("guide_id")?,
        guide_version: r
            .try_get::<Option<i64>, _>("guide_version")?
            .map(version_number)
            .transpose()?,
        follow_latest: r.try_get("follow_latest")?,
        q: parse(r.try_get::<&str, _>("q")?)?,
        gains: r
            .try_get::<Option<&str>, _>("gains")?
            .map(parse)
            .transpose()?,
        owner: r.try_get("owner")?,
        owner_url: r.try_get("owner_url")?,
        lease_until_unix_ms: r.try_get("lease_until_unix_ms")?,
        updated_at_unix_ms: r.try_get("updated_at_unix_ms")?,
        tick: r.try_get::<i64, _>("tick")?.max(0) as u64,
        guide_set: r
            .try_get::<Option<&str>, _>("guide_set")?
            .map(parse)
            .transpose()?,
    })
}

/// `ON CONFLICT … DO UPDATE` only where the stored summary is free to take: nobody's, this
/// owner's already, or its lease ended before this summary was taken (docs/architecture.md §9).
const CLAIMABLE: &str = " WHERE sessions.owner IS NULL OR sessions.owner = excluded.owner \
    OR sessions.lease_until_unix_ms IS NULL \
    OR sessions.lease_until_unix_ms < excluded.updated_at_unix_ms";

/// Inserts or updates a session summary (`condition`: "" always, or [`CLAIMABLE`]); whether a
/// row was written.
async fn write_session(
    pool: &sqlx::SqlitePool,
    r: &SessionRow,
    condition: &str,
) -> Result<bool, StorageError> {
    r.validate()?;
    let sql = format!(
        "INSERT INTO sessions ({SESSION_COLUMNS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) \
         ON CONFLICT (id) DO UPDATE SET token_sha256 = excluded.token_sha256, \
         clock = excluded.clock, robot = excluded.robot, scenario = excluded.scenario, \
         mode = excluded.mode, guide_id = excluded.guide_id, \
         guide_version = excluded.guide_version, follow_latest = excluded.follow_latest, \
         q = excluded.q, gains = excluded.gains, owner = excluded.owner, \
         owner_url = excluded.owner_url, lease_until_unix_ms = excluded.lease_until_unix_ms, \
         updated_at_unix_ms = excluded.updated_at_unix_ms, tick = excluded.tick, \
         guide_set = excluded.guide_set{condition}"
    );
    let gains = r.gains.as_ref().map(json).transpose()?;
    let guide_set = r.guide_set.as_ref().map(json).transpose()?;
    let done = sqlx::query(&sql)
        .bind(&r.id)
        .bind(&r.token_sha256)
        .bind(clock_name(r.clock))
        .bind(&r.robot)
        .bind(&r.scenario)
        .bind(r.mode.as_str())
        .bind(r.guide_id)
        .bind(r.guide_version.map(i64::from))
        .bind(r.follow_latest)
        .bind(json(&r.q)?)
        .bind(gains)
        .bind(&r.owner)
        .bind(&r.owner_url)
        .bind(r.lease_until_unix_ms)
        .bind(r.updated_at_unix_ms)
        .bind(i64::try_from(r.tick).unwrap_or(i64::MAX))
        .bind(guide_set)
        .execute(pool)
        .await?;
    Ok(done.rows_affected() > 0)
}

impl SqliteStorage {
    /// Opens (creating if missing) the database file and runs the migrations.
    pub async fn open(path: &Path) -> Result<Self, StorageError> {
        Self::connect(&format!("sqlite://{}", path.display()), 4).await
    }

    /// Opens `sqlite://PATH` or `sqlite::memory:`.
    pub async fn connect_url(url: &str) -> Result<Self, StorageError> {
        if url.trim_start_matches("sqlite:").starts_with(":memory:") {
            Self::in_memory().await
        } else {
            Self::connect(url, 4).await
        }
    }

    /// A private in-memory database (tests).
    pub async fn in_memory() -> Result<Self, StorageError> {
        // One connection: every connection to `:memory:` is a different database.
        Self::connect("sqlite::memory:", 1).await
    }

    async fn connect(url: &str, max: u32) -> Result<Self, StorageError> {
        let opts = SqliteConnectOptions::from_str(url)?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .foreign_keys(true)
            .busy_timeout(BUSY_TIMEOUT);
        let pool = SqlitePoolOptions::new()
            .max_connections(max)
            .connect_with(opts)
            .await?;
        sqlx::migrate!("./migrations/sqlite").run(&pool).await?;
        Ok(Self { pool })
    }

    async fn insert_version(
        tx: &mut sqlx::SqliteConnection,
        id: i64,
        version: u32,
        v: &NewVersion,
    ) -> Result<String, StorageError> {
        let created_at = now_rfc3339();
        sqlx::query(
            "INSERT INTO guide_versions (guide_id, version, key_points, lever_arm_m, \
             parameterization, s_max, created_at, change, programming_time_s) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(id)
        .bind(version as i64)
        .bind(json(&v.spec.key_points)?)
        .bind(v.spec.lever_arm_m)
        .bind(v.spec.parameterization.as_str())
        .bind(v.s_max)
        .bind(&created_at)
        .bind(json(&v.change)?)
        .bind(v.programming_time_s)
        .execute(&mut *tx)
        .await?;
        Ok(created_at)
    }
}

impl Storage for SqliteStorage {
    fn create_guide<'a>(&'a self, name: &'a str, v: NewVersion) -> Fut<'a, GuideVersion> {
        Box::pin(async move {
            let mut tx = self.pool.begin_with("BEGIN IMMEDIATE").await?;
            let now = now_rfc3339();
            let id: i64 =
                sqlx::query("INSERT INTO guides (name, created_at) VALUES (?, ?) RETURNING id")
                    .bind(name)
                    .bind(&now)
                    .fetch_one(&mut *tx)
                    .await?
                    .try_get("id")?;
            let created_at = Self::insert_version(&mut tx, id, 1, &v).await?;
            tx.commit().await?;
            Ok(to_version(id, name.to_string(), 1, created_at, v))
        })
    }

    fn append_version(&self, id: i64, base: u32, v: NewVersion) -> Fut<'_, GuideVersion> {
        Box::pin(async move {
            let mut tx = self.pool.begin_with("BEGIN IMMEDIATE").await?;
            let row = sqlx::query(
                "SELECT g.name, MAX(v.version) AS latest FROM guides g \
                 JOIN guide_versions v ON v.guide_id = g.id WHERE g.id = ? GROUP BY g.id",
            )
            .bind(id)
            .fetch_optional(&mut *tx)
            .await?
            .ok_or(StorageError::NotFound { id })?;
            let name: String = row.try_get("name")?;
            let latest = row.try_get::<i64, _>("latest")? as u32;
            if latest != base {
                return Err(StorageError::Conflict {
                    id,
                    expected: base,
                    latest,
                });
            }
            let created_at = match Self::insert_version(&mut tx, id, base + 1, &v).await {
                Err(StorageError::Database(sqlx::Error::Database(e)))
                    if e.is_unique_violation() =>
                {
                    return Err(StorageError::Conflict {
                        id,
                        expected: base,
                        latest: base + 1,
                    });
                }
                other => other?,
            };
            tx.commit().await?;
            Ok(to_version(id, name, base + 1, created_at, v))
        })
    }

    fn latest(&self, id: i64) -> Fut<'_, Option<GuideVersion>> {
        Box::pin(async move {
            let q = format!(
                "SELECT {VERSION_COLUMNS} FROM guides g JOIN guide_versions v ON v.guide_id = g.id \
                 WHERE g.id = ? ORDER BY v.version DESC LIMIT 1"
            );
            let row = sqlx::query(&q).bind(id).fetch_optional(&self.pool).await?;
            row.as_ref().map(version_row).transpose()
        })
    }

    fn latest_version_number(&self, id: i64) -> Fut<'_, Option<u32>> {
        Box::pin(async move {
            let n: Option<i64> =
                sqlx::query_scalar("SELECT MAX(version) FROM guide_versions WHERE guide_id = ?")
                    .bind(id)
                    .fetch_one(&self.pool)
                    .await?;
            n.map(version_number).transpose()
        })
    }

    fn version(&self, id: i64, version: u32) -> Fut<'_, Option<GuideVersion>> {
        Box::pin(async move {
            let q = format!(
                "SELECT {VERSION_COLUMNS} FROM guides g JOIN guide_versions v ON v.guide_id = g.id \
                 WHERE g.id = ? AND v.version = ?"
            );
            let row = sqlx::query(&q)
                .bind(id)
                .bind(version as i64)
                .fetch_optional(&self.pool)
                .await?;
            row.as_ref().map(version_row).transpose()
        })
    }

    fn list_guides(&self) -> Fut<'_, Vec<GuideSummary>> {
        Box::pin(async move {
            let rows = sqlx::query(
                "SELECT g.id, g.name, v.version, json_array_length(v.key_points) AS n, v.s_max, v.created_at \
                 FROM guides g JOIN guide_versions v ON v.guide_id = g.id \
                 WHERE v.version = (SELECT MAX(version) FROM guide_versions WHERE guide_id = g.id) \
                 ORDER BY g.id",
            )
            .fetch_all(&self.pool)
            .await?;
            rows.iter()
                .map(|r| {
                    Ok(GuideSummary {
                        id: r.try_get("id")?,
                        name: r.try_get("name")?,
                        latest_version: r.try_get::<i64, _>("version")? as u32,
                        key_points: r.try_get::<i64, _>("n")? as usize,
                        s_max: r.try_get("s_max")?,
                        updated_at: r.try_get("created_at")?,
                    })
                })
                .collect()
        })
    }

    fn list_versions(&self, id: i64) -> Fut<'_, Option<Vec<VersionSummary>>> {
        Box::pin(async move {
            let rows = sqlx::query(
                "SELECT version, created_at, change, json_array_length(key_points) AS n, programming_time_s \
                 FROM guide_versions WHERE guide_id = ? ORDER BY version",
            )
            .bind(id)
            .fetch_all(&self.pool)
            .await?;
            if rows.is_empty() {
                return Ok(None);
            }
            rows.iter()
                .map(|r| {
                    Ok(VersionSummary {
                        version: r.try_get::<i64, _>("version")? as u32,
                        created_at: r.try_get("created_at")?,
                        change: parse(r.try_get::<&str, _>("change")?)?,
                        key_points: r.try_get::<i64, _>("n")? as usize,
                        programming_time_s: r.try_get("programming_time_s")?,
                    })
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some)
        })
    }

    fn delete_guide(&self, id: i64) -> Fut<'_, bool> {
        Box::pin(async move {
            let r = sqlx::query("DELETE FROM guides WHERE id = ?")
                .bind(id)
                .execute(&self.pool)
                .await?;
            Ok(r.rows_affected() > 0)
        })
    }

    fn save_recording(&self, r: RecordingRow) -> Fut<'_, i64> {
        Box::pin(async move {
            let kind = kind_name(r.kind);
            let id: i64 = sqlx::query(
                "INSERT INTO recordings (session_id, kind, points, s, started_at_s, finished_at_s, \
                 outcome, guide_id, guide_version, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) \
                 RETURNING id",
            )
            .bind(&r.session_id)
            .bind(kind)
            .bind(json(&r.points)?)
            .bind(json(&r.s)?)
            .bind(r.started_at_s)
            .bind(r.finished_at_s)
            .bind(if r.finished { "finished" } else { "cancelled" })
            .bind(r.guide.map(|g| g.0))
            .bind(r.guide.map(|g| g.1 as i64))
            .bind(now_rfc3339())
            .fetch_one(&self.pool)
            .await?
            .try_get("id")?;
            Ok(id)
        })
    }

    fn count_recordings(&self) -> Fut<'_, i64> {
        Box::pin(async move {
            Ok(sqlx::query("SELECT COUNT(*) AS n FROM recordings")
                .fetch_one(&self.pool)
                .await?
                .try_get("n")?)
        })
    }

    fn upsert_session<'a>(&'a self, r: &'a SessionRow) -> Fut<'a, ()> {
        Box::pin(async move {
            write_session(&self.pool, r, "").await?;
            Ok(())
        })
    }

    fn claim_session<'a>(&'a self, r: &'a SessionRow) -> Fut<'a, bool> {
        Box::pin(async move { write_session(&self.pool, r, CLAIMABLE).await })
    }

    fn session<'a>(&'a self, id: &'a str) -> Fut<'a, Option<SessionRow>> {
        Box::pin(async move {
            let q = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = ?");
            let row = sqlx::query(&q).bind(id).fetch_optional(&self.pool).await?;
            row.as_ref().map(session_row).transpose()
        })
    }

    fn list_sessions(&self) -> Fut<'_, Vec<SessionRow>> {
        Box::pin(async move {
            let q = format!("SELECT {SESSION_COLUMNS} FROM sessions ORDER BY id");
            let rows = sqlx::query(&q).fetch_all(&self.pool).await?;
            rows.iter().map(session_row).collect()
        })
    }

    fn delete_session<'a>(&'a self, id: &'a str) -> Fut<'a, bool> {
        Box::pin(async move {
            let r = sqlx::query("DELETE FROM sessions WHERE id = ?")
                .bind(id)
                .execute(&self.pool)
                .await?;
            Ok(r.rows_affected() > 0)
        })
    }

    fn ping(&self) -> Fut<'_, ()> {
        Box::pin(async move {
            sqlx::query("SELECT 1").execute(&self.pool).await?;
            Ok(())
        })
    }

    fn upsert_instance<'a>(&'a self, r: &'a InstanceRow) -> Fut<'a, ()> {
        Box::pin(async move {
            sqlx::query(&format!(
                "INSERT INTO instances ({INSTANCE_COLUMNS}) VALUES (?, ?, ?, ?, ?) \
                 ON CONFLICT (id) DO UPDATE SET {INSTANCE_UPDATE}"
            ))
            .bind(&r.id)
            .bind(&r.url)
            .bind(i64::from(r.sessions))
            .bind(r.lease_until_unix_ms)
            .bind(r.updated_at_unix_ms)
            .execute(&self.pool)
            .await?;
            Ok(())
        })
    }

    fn list_instances(&self) -> Fut<'_, Vec<InstanceRow>> {
        Box::pin(async move {
            let rows = sqlx::query(&format!(
                "SELECT {INSTANCE_COLUMNS} FROM instances ORDER BY id"
            ))
            .fetch_all(&self.pool)
            .await?;
            rows.iter()
                .map(|r| {
                    Ok(InstanceRow {
                        id: r.try_get("id")?,
                        url: r.try_get("url")?,
                        sessions: r.try_get::<i64, _>("sessions")?.clamp(0, u32::MAX.into()) as u32,
                        lease_until_unix_ms: r.try_get("lease_until_unix_ms")?,
                        updated_at_unix_ms: r.try_get("updated_at_unix_ms")?,
                    })
                })
                .collect()
        })
    }

    fn delete_instance<'a>(&'a self, id: &'a str) -> Fut<'a, ()> {
        Box::pin(async move {
            sqlx::query("DELETE FROM instances WHERE id = ?")
                .bind(id)
                .execute(&self.pool)
                .await?;
            Ok(())
        })
    }

    fn create_library<'a>(&'a self, l: NewLibrary<'a>) -> Fut<'a, LibraryRow> {
        Box::pin(self.insert_library(l))
    }

    fn library(&self, id: i64) -> Fut<'_, Option<LibraryRow>> {
        Box::pin(self.select_library(id))
    }

    fn list_libraries(&self) -> Fut<'_, Vec<LibraryRow>> {
        Box::pin(self.select_libraries())
    }

    fn update_library<'a>(&'a self, id: i64, l: NewLibrary<'a>) -> Fut<'a, Option<LibraryRow>> {
        Box::pin(self.replace_library(id, l))
    }

    fn delete_library(&self, id: i64) -> Fut<'_, bool> {
        Box::pin(self.remove_library(id))
    }

    fn close(&self) -> Fut<'_, ()> {
        Box::pin(async move {
            // Fold the WAL back into the main file before closing.
            sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)")
                .execute(&self.pool)
                .await?;
            self.pool.close().await;
            Ok(())
        })
    }
}
