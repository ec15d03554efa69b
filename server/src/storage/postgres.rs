//! The Postgres backend (sqlx), for several instances on one store (docs/architecture.md §9).
//! The same semantics as the SQLite backend: versions are immutable rows and
//! [`Storage::append_version`] is atomic: it locks the guide's row (`FOR NO KEY UPDATE`), so
//! concurrent appenders queue on the lock and every one but the first sees the new latest
//! version and gets [`StorageError::Conflict`], never a database error. A write is
//! acknowledged once Postgres committed it (with the server's default `synchronous_commit`,
//! on disk). Lost connections, a refused connection, a database shutting down and a pool
//! that has no connection within [`ACQUIRE_TIMEOUT`] are [`StorageError::Unavailable`].

mod library;

use super::{
    Fut, INSTANCE_COLUMNS, INSTANCE_UPDATE, InstanceRow, LibraryRow, NewLibrary, NewVersion,
    RecordingRow, SessionRow, Storage, StorageError, VersionEvent, clock, clock_name, json,
    kind_name, mode, param, parse, rfc3339, to_version, truncate_to_ms, version_number,
};
use sqlx::postgres::{PgConnectOptions, PgPool, PgPoolOptions, PgRow};
use sqlx::{PgConnection, Row};
use std::future::Future;
use std::str::FromStr;
use std::time::Duration;
use time::OffsetDateTime;
use vguide_shared::protocol::{GuideSummary, GuideVersion, VersionSummary};

/// Connections per instance. Postgres' default `max_connections` (100) then serves about ten
/// instances.
pub const MAX_CONNECTIONS: u32 = 8;
/// How long a call waits for a connection (a new one, or a pooled one to free up) before it is
/// [`StorageError::Unavailable`].
pub const ACQUIRE_TIMEOUT: Duration = Duration::from_secs(3);

/// Postgres through sqlx.
pub struct PostgresStorage {
    pool: PgPool,
}

const VERSION_COLUMNS: &str = "g.id, g.name, v.version, v.key_points::text AS key_points, \
    v.lever_arm_m, v.parameterization, v.s_max, v.created_at, v.change::text AS change, \
    v.programming_time_s";

const SESSION_COLUMNS: &str = "id, token_sha256, clock, robot, scenario, mode, guide_id, \
    guide_version, follow_latest, q, gains, owner, owner_url, lease_until_unix_ms, \
    updated_at_unix_ms, tick, guide_set";

fn version_row(r: &PgRow) -> Result<GuideVersion, StorageError> {
    Ok(GuideVersion {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        version: version_number(r.try_get::<i32, _>("version")?.into())?,
        key_points: parse(r.try_get::<&str, _>("key_points")?)?,
        lever_arm_m: r.try_get("lever_arm_m")?,
        parameterization: param(r.try_get::<&str, _>("parameterization")?)?,
        s_max: r.try_get("s_max")?,
        created_at: rfc3339(r.try_get("created_at")?),
        change: parse(r.try_get::<&str, _>("change")?)?,
        programming_time_s: r.try_get("programming_time_s")?,
    })
}

fn session_row(r: &PgRow) -> Result<SessionRow, StorageError> {
    Ok(SessionRow {
        id: r.try_get("id")?,
        token_sha256: r.try_get("token_sha256")?,
        clock: clock(r.try_get::<&str, _>("clock")?)?,
        robot: r.try_get("robot")?,
        scenario: r.try_get("scenario")?,
        mode: mode(r.try_get::<&str, _>("mode")?)?,
        guide_id: r.try_get("guide_id")?,
        guide_version: r
            .try_get::<Option<i32>, _>("guide_version")?
            .map(|v| version_number(v.into()))
            .transpose()?,
        follow_latest: r.try_get("follow_latest")?,
        q: r.try_get("q")?,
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

/// Postgres error codes (SQLSTATE) that mean the store cannot be reached rather than that the
/// statement failed: class 08 (connection exception), 53300 (too many connections), 57P01–03
/// (shutting down, cannot connect now).
fn unavailable_code(code: &str) -> bool {
    code.starts_with("08") || matches!(code, "53300" | "57P01" | "57P02" | "57P03")
}

/// Reclassifies database errors whose SQLSTATE means "unreachable" as `Unavailable`.
fn classify(e: StorageError) -> StorageError {
    match e {
        StorageError::Database(sqlx::Error::Database(db))
            if db.code().is_some_and(|c| unavailable_code(&c)) =>
        {
            StorageError::Unavailable {
                source: sqlx::Error::Database(db),
            }
        }
        other => other,
    }
}

/// Boxes a storage call, classifying its error.
fn call<'a, T: Send + 'a>(
    f: impl Future<Output = Result<T, StorageError>> + Send + 'a,
) -> Fut<'a, T> {
    Box::pin(async move { f.await.map_err(classify) })
}

/// The version number as Postgres' INTEGER; `None` beyond it (no such version can exist).
fn pg_version(v: u32) -> Option<i32> {
    i32::try_from(v).ok()
}

/// `ON CONFLICT … DO UPDATE` only where the stored summary is free to take: nobody's, this
/// owner's already, or its lease ended before this summary was taken (docs/architecture.md §9).
const CLAIMABLE: &str = " WHERE sessions.owner IS NULL OR sessions.owner = excluded.owner \
    OR sessions.lease_until_unix_ms IS NULL \
    OR sessions.lease_until_unix_ms < excluded.updated_at_unix_ms";

/// Inserts or updates a session summary (`condition`: "" always, or [`CLAIMABLE`]); whether a
/// row was written.
async fn write_session(
    pool: &sqlx::PgPool,
    r: &SessionRow,
    condition: &str,
) -> Result<bool, StorageError> {
    r.validate()?;
    let sql = format!(
        "INSERT INTO sessions ({SESSION_COLUMNS}) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17) \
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
        // validate() bounds the version to INTEGER.
        .bind(r.guide_version.and_then(pg_version))
        .bind(r.follow_latest)
        .bind(&r.q)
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

impl PostgresStorage {
    /// Connects to `postgres://…` (or `postgresql://…`) and runs the migrations (sqlx holds
    /// an advisory lock while migrating, so instances starting together do not race).
    pub async fn connect_url(url: &str) -> Result<Self, StorageError> {
        let opts = PgConnectOptions::from_str(url)?.application_name("vguide-server");
        let pool = PgPoolOptions::new()
            .max_connections(MAX_CONNECTIONS)
            .acquire_timeout(ACQUIRE_TIMEOUT)
            .connect_with(opts)
            .await
            .map_err(|e| classify(e.into()))?;
        sqlx::migrate!("./migrations/postgres")
            .run(&pool)
            .await
            .map_err(|e| classify(e.into()))?;
        Ok(Self { pool })
    }

    async fn insert_version(
        tx: &mut PgConnection,
        id: i64,
        version: i32,
        v: &NewVersion,
    ) -> Result<String, StorageError> {
        let created_at = truncate_to_ms(OffsetDateTime::now_utc());
        sqlx::query(
            "INSERT INTO guide_versions (guide_id, version, key_points, lever_arm_m, \
             parameterization, s_max, created_at, change, programming_time_s) \
             VALUES ($1, $2, $3::jsonb, $4, $5, $6, $7, $8::jsonb, $9)",
        )
        .bind(id)
        .bind(version)
        .bind(json(&v.spec.key_points)?)
        .bind(v.spec.lever_arm_m)
        .bind(v.spec.parameterization.as_str())
        .bind(v.s_max)
        .bind(created_at)
        .bind(json(&v.change)?)
        .bind(v.programming_time_s)
        .execute(&mut *tx)
        .await?;
        Ok(rfc3339(created_at))
    }
}

impl Storage for PostgresStorage {
    fn create_guide<'a>(&'a self, name: &'a str, v: NewVersion) -> Fut<'a, GuideVersion> {
        call(async move {
            let mut tx = self.pool.begin().await?;
            let id: i64 = sqlx::query_scalar(
                "INSERT INTO guides (name, created_at) VALUES ($1, $2) RETURNING id",
            )
            .bind(name)
            .bind(truncate_to_ms(OffsetDateTime::now_utc()))
            .fetch_one(&mut *tx)
            .await?;
            let created_at = Self::insert_version(&mut tx, id, 1, &v).await?;
            tx.commit().await?;
            Ok(to_version(id, name.to_string(), 1, created_at, v))
        })
    }

    fn append_version(&self, id: i64, base: u32, v: NewVersion) -> Fut<'_, GuideVersion> {
        call(async move {
            let next = pg_version(base)
                .and_then(|b| b.checked_add(1))
                .ok_or_else(|| StorageError::InvalidRow {
                    field: "version",
                    reason: format!("base version {base} is beyond the largest version"),
                })?;
            let mut tx = self.pool.begin().await?;
            // The row lock serializes appenders of this guide (and waits for a delete); it
            // does not block inserts that only reference the guide (recordings).
            let name: String =
                sqlx::query_scalar("SELECT name FROM guides WHERE id = $1 FOR NO KEY UPDATE")
                    .bind(id)
                    .fetch_optional(&mut *tx)
                    .await?
                    .ok_or(StorageError::NotFound { id })?;
            // Read committed: this statement sees every version committed before the lock
            // was granted.
            let latest: i32 = sqlx::query_scalar::<_, Option<i32>>(
                "SELECT MAX(version) FROM guide_versions WHERE guide_id = $1",
            )
            .bind(id)
            .fetch_one(&mut *tx)
            .await?
            .ok_or(StorageError::NotFound { id })?;
            if latest as i64 != base as i64 {
                return Err(StorageError::Conflict {
                    id,
                    expected: base,
                    latest: version_number(latest.into())?,
                });
            }
            let created_at = match Self::insert_version(&mut tx, id, next, &v).await {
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
            // Delivered to every listening instance when (and only if) the commit lands.
            sqlx::query("SELECT pg_notify($1, $2)")
                .bind(super::notify::CHANNEL)
                .bind(super::notify::payload(id, base + 1))
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(to_version(id, name, base + 1, created_at, v))
        })
    }

    fn latest(&self, id: i64) -> Fut<'_, Option<GuideVersion>> {
        call(async move {
            let q = format!(
                "SELECT {VERSION_COLUMNS} FROM guides g JOIN guide_versions v ON v.guide_id = g.id \
                 WHERE g.id = $1 ORDER BY v.version DESC LIMIT 1"
            );
            let row = sqlx::query(&q).bind(id).fetch_optional(&self.pool).await?;
            row.as_ref().map(version_row).transpose()
        })
    }

    fn latest_version_number(&self, id: i64) -> Fut<'_, Option<u32>> {
        call(async move {
            let n: Option<i32> =
                sqlx::query_scalar("SELECT MAX(version) FROM guide_versions WHERE guide_id = $1")
                    .bind(id)
                    .fetch_one(&self.pool)
                    .await?;
            n.map(|n| version_number(n.into())).transpose()
        })
    }

    fn version(&self, id: i64, version: u32) -> Fut<'_, Option<GuideVersion>> {
        call(async move {
            let Some(version) = pg_version(version) else {
                return Ok(None);
            };
            let q = format!(
                "SELECT {VERSION_COLUMNS} FROM guides g JOIN guide_versions v ON v.guide_id = g.id \
                 WHERE g.id = $1 AND v.version = $2"
            );
            let row = sqlx::query(&q)
                .bind(id)
                .bind(version)
                .fetch_optional(&self.pool)
                .await?;
            row.as_ref().map(version_row).transpose()
        })
    }

    fn list_guides(&self) -> Fut<'_, Vec<GuideSummary>> {
        call(async move {
            let rows = sqlx::query(
                "SELECT DISTINCT ON (g.id) g.id, g.name, v.version, \
                 jsonb_array_length(v.key_points) AS n, v.s_max, v.created_at \
                 FROM guides g JOIN guide_versions v ON v.guide_id = g.id \
                 ORDER BY g.id, v.version DESC",
            )
            .fetch_all(&self.pool)
            .await?;
            rows.iter()
                .map(|r| {
                    Ok(GuideSummary {
                        id: r.try_get("id")?,
                        name: r.try_get("name")?,
                        latest_version: version_number(r.try_get::<i32, _>("version")?.into())?,
                        key_points: r.try_get::<i32, _>("n")? as usize,
                        s_max: r.try_get("s_max")?,
                        updated_at: rfc3339(r.try_get("created_at")?),
                    })
                })
                .collect()
        })
    }

    fn list_versions(&self, id: i64) -> Fut<'_, Option<Vec<VersionSummary>>> {
        call(async move {
            let rows = sqlx::query(
                "SELECT version, created_at, change::text AS change, \
                 jsonb_array_length(key_points) AS n, programming_time_s \
                 FROM guide_versions WHERE guide_id = $1 ORDER BY version",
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
                        version: version_number(r.try_get::<i32, _>("version")?.into())?,
                        created_at: rfc3339(r.try_get("created_at")?),
                        change: parse(r.try_get::<&str, _>("change")?)?,
                        key_points: r.try_get::<i32, _>("n")? as usize,
                        programming_time_s: r.try_get("programming_time_s")?,
                    })
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some)
        })
    }

    fn delete_guide(&self, id: i64) -> Fut<'_, bool> {
        call(async move {
            let r = sqlx::query("DELETE FROM guides WHERE id = $1")
                .bind(id)
                .execute(&self.pool)
                .await?;
            Ok(r.rows_affected() > 0)
        })
    }

    fn save_recording(&self, r: RecordingRow) -> Fut<'_, i64> {
        call(async move {
            let guide_version = match r.guide {
                Some((_, v)) => Some(pg_version(v).ok_or_else(|| StorageError::InvalidRow {
                    field: "guide_version",
                    reason: format!("{v} is beyond the largest version"),
                })?),
                None => None,
            };
            let id: i64 = sqlx::query_scalar(
                "INSERT INTO recordings (session_id, kind, points, s, started_at_s, \
                 finished_at_s, outcome, guide_id, guide_version, created_at) \
                 VALUES ($1, $2, $3::jsonb, $4::jsonb, $5, $6, $7, $8, $9, $10) RETURNING id",
            )
            .bind(&r.session_id)
            .bind(kind_name(r.kind))
            .bind(json(&r.points)?)
            .bind(json(&r.s)?)
            .bind(r.started_at_s)
            .bind(r.finished_at_s)
            .bind(if r.finished { "finished" } else { "cancelled" })
            .bind(r.guide.map(|g| g.0))
            .bind(guide_version)
            .bind(truncate_to_ms(OffsetDateTime::now_utc()))
            .fetch_one(&self.pool)
            .await?;
            Ok(id)
        })
    }

    fn count_recordings(&self) -> Fut<'_, i64> {
        call(async move {
            Ok(sqlx::query_scalar("SELECT COUNT(*) FROM recordings")
                .fetch_one(&self.pool)
                .await?)
        })
    }

    fn upsert_session<'a>(&'a self, r: &'a SessionRow) -> Fut<'a, ()> {
        call(async move {
            write_session(&self.pool, r, "").await?;
            Ok(())
        })
    }

    fn claim_session<'a>(&'a self, r: &'a SessionRow) -> Fut<'a, bool> {
        call(async move { write_session(&self.pool, r, CLAIMABLE).await })
    }

    fn session<'a>(&'a self, id: &'a str) -> Fut<'a, Option<SessionRow>> {
        call(async move {
            let q = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = $1");
            let row = sqlx::query(&q).bind(id).fetch_optional(&self.pool).await?;
            row.as_ref().map(session_row).transpose()
        })
    }

    fn list_sessions(&self) -> Fut<'_, Vec<SessionRow>> {
        call(async move {
            let q = format!("SELECT {SESSION_COLUMNS} FROM sessions ORDER BY id");
            let rows = sqlx::query(&q).fetch_all(&self.pool).await?;
            rows.iter().map(session_row).collect()
        })
    }

    fn delete_session<'a>(&'a self, id: &'a str) -> Fut<'a, bool> {
        call(async move {
            let r = sqlx::query("DELETE FROM sessions WHERE id = $1")
                .bind(id)
                .execute(&self.pool)
                .await?;
            Ok(r.rows_affected() > 0)
        })
    }

    fn ping(&self) -> Fut<'_, ()> {
        call(async move {
            sqlx::query("SELECT 1").execute(&self.pool).await?;
            Ok(())
        })
    }

    fn upsert_instance<'a>(&'a self, r: &'a InstanceRow) -> Fut<'a, ()> {
        call(async move {
            sqlx::query(&format!(
                "INSERT INTO instances ({INSTANCE_COLUMNS}) VALUES ($1, $2, $3, $4, $5) \
                 ON CONFLICT (id) DO UPDATE SET {INSTANCE_UPDATE}"
            ))
            .bind(&r.id)
            .bind(&r.url)
            .bind(i32::try_from(r.sessions).unwrap_or(i32::MAX))
            .bind(r.lease_until_unix_ms)
            .bind(r.updated_at_unix_ms)
            .execute(&self.pool)
            .await?;
            Ok(())
        })
    }

    fn list_instances(&self) -> Fut<'_, Vec<InstanceRow>> {
        call(async move {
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
                        sessions: r.try_get::<i32, _>("sessions")?.max(0) as u32,
                        lease_until_unix_ms: r.try_get("lease_until_unix_ms")?,
                        updated_at_unix_ms: r.try_get("updated_at_unix_ms")?,
                    })
                })
                .collect()
        })
    }

    fn delete_instance<'a>(&'a self, id: &'a str) -> Fut<'a, ()> {
        call(async move {
            sqlx::query("DELETE FROM instances WHERE id = $1")
                .bind(id)
                .execute(&self.pool)
                .await?;
            Ok(())
        })
    }

    fn version_events(&self) -> Option<tokio::sync::mpsc::Receiver<VersionEvent>> {
        let (tx, rx) = tokio::sync::mpsc::channel(1024);
        tokio::spawn(super::notify::listen(self.pool.clone(), tx));
        Some(rx)
    }

    fn create_library<'a>(&'a self, l: NewLibrary<'a>) -> Fut<'a, LibraryRow> {
        call(self.insert_library(l))
    }

    fn library(&self, id: i64) -> Fut<'_, Option<LibraryRow>> {
        call(self.select_library(id))
    }

    fn list_libraries(&self) -> Fut<'_, Vec<LibraryRow>> {
        call(self.select_libraries())
    }

    fn update_library<'a>(&'a self, id: i64, l: NewLibrary<'a>) -> Fut<'a, Option<LibraryRow>> {
        call(self.replace_library(id, l))
    }

    fn delete_library(&self, id: i64) -> Fut<'_, bool> {
        call(self.remove_library(id))
    }

    fn close(&self) -> Fut<'_, ()> {
        call(async move {
            self.pool.close().await;
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn unreachable_codes() {
        for c in ["08006", "08001", "57P01", "57P03", "53300"] {
            assert!(super::unavailable_code(c), "{c}");
        }
        for c in ["23505", "40001", "42P01", "5"] {
            assert!(!super::unavailable_code(c), "{c}");
        }
    }
}
