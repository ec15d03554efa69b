//! The `libraries` table on SQLite.

use super::SqliteStorage;
use crate::storage::{
    LIBRARY_COLUMNS, LibraryRow, NewLibrary, StorageError, json, now_rfc3339, parse,
};
use sqlx::Row;
use sqlx::sqlite::SqliteRow;

fn row(r: &SqliteRow) -> Result<LibraryRow, StorageError> {
    Ok(LibraryRow {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        guides: parse(&r.try_get::<String, _>("guide_ids")?)?,
        merge_threshold_m: r.try_get("merge_threshold_m")?,
        created_at: r.try_get("created_at")?,
        updated_at: r.try_get("updated_at")?,
    })
}

impl SqliteStorage {
    pub(super) async fn insert_library(
        &self,
        l: NewLibrary<'_>,
    ) -> Result<LibraryRow, StorageError> {
        let now = now_rfc3339();
        let r = sqlx::query(&format!(
            "INSERT INTO libraries (name, guide_ids, merge_threshold_m, created_at, updated_at) \
             VALUES (?, ?, ?, ?, ?) RETURNING {LIBRARY_COLUMNS}"
        ))
        .bind(l.name)
        .bind(json(&l.guides)?)
        .bind(l.merge_threshold_m)
        .bind(&now)
        .bind(&now)
        .fetch_one(&self.pool)
        .await?;
        row(&r)
    }

    pub(super) async fn select_library(&self, id: i64) -> Result<Option<LibraryRow>, StorageError> {
        let r = sqlx::query(&format!(
            "SELECT {LIBRARY_COLUMNS} FROM libraries WHERE id = ?"
        ))
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        r.as_ref().map(row).transpose()
    }

    pub(super) async fn select_libraries(&self) -> Result<Vec<LibraryRow>, StorageError> {
        let rows = sqlx::query(&format!(
            "SELECT {LIBRARY_COLUMNS} FROM libraries ORDER BY id"
        ))
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(row).collect()
    }

    pub(super) async fn replace_library(
        &self,
        id: i64,
        l: NewLibrary<'_>,
    ) -> Result<Option<LibraryRow>, StorageError> {
        let r = sqlx::query(&format!(
            "UPDATE libraries SET name = ?, guide_ids = ?, merge_threshold_m = ?, updated_at = ? \
             WHERE id = ? RETURNING {LIBRARY_COLUMNS}"
        ))
        .bind(l.name)
        .bind(json(&l.guides)?)
        .bind(l.merge_threshold_m)
        .bind(now_rfc3339())
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        r.as_ref().map(row).transpose()
    }

    pub(super) async fn remove_library(&self, id: i64) -> Result<bool, StorageError> {
        let r = sqlx::query("DELETE FROM libraries WHERE id = ?")
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(r.rows_affected() > 0)
    }
}
