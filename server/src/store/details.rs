//! What lookup answers name but the index does not hold: maneuver labels
//! and primitives, by id (immutable for an id, and ids are never reused).

use super::rows::primitive_of;
use super::{Store, StoreResult};
use sqlx::sqlite::SqliteRow;
use sqlx::{AssertSqlSafe, Row};
use swoop_core::primitive::Primitive;

/// Ids per statement: far below SQLite's bound-parameter limit.
const IDS_PER_QUERY: usize = 500;

impl Store {
    /// (id, label) of those of `ids` that are stored.
    pub async fn labels(&self, ids: &[i64]) -> StoreResult<Vec<(i64, String)>> {
        let mut out = Vec::with_capacity(ids.len());
        for chunk in ids.chunks(IDS_PER_QUERY) {
            for row in self.by_ids("SELECT id, label FROM maneuvers", chunk).await? {
                out.push((row.try_get("id")?, row.try_get("label")?));
            }
        }
        Ok(out)
    }

    /// (id, primitive) of those of `ids` that are stored.
    pub async fn primitives(&self, ids: &[i64]) -> StoreResult<Vec<(i64, Primitive)>> {
        let mut out = Vec::with_capacity(ids.len());
        for chunk in ids.chunks(IDS_PER_QUERY) {
            for row in self.by_ids("SELECT * FROM primitives", chunk).await? {
                let p = primitive_of(&row)?;
                out.push((p.id, p.primitive));
            }
        }
        Ok(out)
    }

    /// `select` restricted to the rows whose id is one of `ids` (not empty).
    async fn by_ids(&self, select: &str, ids: &[i64]) -> StoreResult<Vec<SqliteRow>> {
        let marks = vec!["?"; ids.len()].join(", ");
        let sql = format!("{select} WHERE id IN ({marks})");
        let mut query = sqlx::query(AssertSqlSafe(sql));
        for id in ids {
            query = query.bind(id);
        }
        Ok(query.fetch_all(&self.read).await?)
    }
}
