//! A library import written in batches inside one transaction: multi-row
//! INSERTs (hundreds of rows per statement) instead of a statement per row,
//! so a million maneuvers land in seconds; all of it lands or none.

use super::rows::{profile_to_text, shape_to_text};
use super::time::now_rfc3339;
use super::{Store, StoreResult};
use crate::index::IndexedManeuver;
use sqlx::{AssertSqlSafe, Sqlite, Transaction};
use swoop_core::library::LearnedManeuver;

/// Maneuver rows per INSERT (7 parameters each).
const MANEUVER_ROWS_PER_STATEMENT: usize = 256;
/// Primitive rows per INSERT (8 parameters each); both stay far below
/// SQLite's limit of 32,766 bound parameters per statement.
const PRIMITIVE_ROWS_PER_STATEMENT: usize = 512;
/// The write connection's page cache during an import (KiB), and after it
/// (SQLite's default): a big transaction that spills a small cache writes
/// and rereads the same index pages over and over.
const IMPORT_CACHE_KIB: i64 = 64 * 1024;
const DEFAULT_CACHE_KIB: i64 = 2000;
/// Secondary indexes (as `migrations/` creates them) rebuilt once at the end
/// of an import into an empty library, instead of updated row by row in
/// random order: one sort instead of millions of scattered page writes.
const DEFERRED_INDEXES: &[(&str, &str)] = &[
    (
        "maneuvers_by_state",
        "CREATE INDEX maneuvers_by_state ON maneuvers (entry_speed_mps, shape_m)",
    ),
    ("primitives_by_q", "CREATE INDEX primitives_by_q ON primitives (q)"),
];

/// A maneuver with its columns' text already written (JSON of the shape and
/// the profiles), so that CPU work happens where the batch is prepared (a
/// blocking thread), not on the task that writes.
struct Prepared {
    learned: LearnedManeuver,
    shape_text: String,
    turn_angle_deg: f64,
    altitude_change_m: f64,
    /// Roll, pitch and yaw-rate profiles of each action, as text.
    profiles: Vec<[String; 3]>,
}

/// Maneuvers of a file ready to be written, in file order.
pub struct ImportBatch {
    maneuvers: Vec<Prepared>,
}

impl ImportBatch {
    /// Writes the columns' text: pure CPU, meant for a blocking thread.
    pub fn new(maneuvers: Vec<LearnedManeuver>) -> ImportBatch {
        let maneuvers = maneuvers
            .into_iter()
            .map(|m| Prepared {
                shape_text: shape_to_text(&m.state.shape_m),
                turn_angle_deg: m.state.turn_angle_deg(),
                altitude_change_m: m.state.altitude_change_m(),
                profiles: m
                    .actions
                    .iter()
                    .map(|a| {
                        [
                            profile_to_text(&a.primitive.roll_rad),
                            profile_to_text(&a.primitive.pitch_rad),
                            profile_to_text(&a.primitive.yaw_rate_radps),
                        ]
                    })
                    .collect(),
                learned: m,
            })
            .collect();
        ImportBatch { maneuvers }
    }

    pub fn len(&self) -> usize {
        self.maneuvers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.maneuvers.is_empty()
    }
}

/// What one batch did with its maneuvers.
#[derive(Debug, Default)]
pub struct BatchWritten {
    /// The maneuvers written, with their ids: what the index takes.
    pub stored: Vec<IndexedManeuver>,
    /// Per maneuver of the batch, in order: its id (a duplicate's is the id it duplicates).
    pub ids: Vec<i64>,
    /// Positions in the batch of the maneuvers the library held before the import.
    pub duplicates: Vec<usize>,
}

/// An import in progress: one write transaction, rolled back if dropped
/// before [`ImportTx::commit`].
pub struct ImportTx {
    tx: Transaction<'static, Sqlite>,
    /// The largest id held before the import (0: none); only maneuvers up
    /// to it can be duplicates, so a file's own repeats are stored.
    held_before: i64,
    created_at: String,
    /// The library was empty at the start: indexes dropped, rebuilt at commit.
    indexes_deferred: bool,
}

impl Store {
    /// Begins an import (deleting every stored maneuver first, with
    /// `replace`); write batches with [`ImportTx::write`], then commit.
    pub async fn begin_import(&self, replace: bool) -> StoreResult<ImportTx> {
        let mut tx = self.write.begin().await?;
        if replace {
            sqlx::query("DELETE FROM primitives").execute(&mut *tx).await?;
            sqlx::query("DELETE FROM maneuver_space").execute(&mut *tx).await?;
            sqlx::query("DELETE FROM maneuvers").execute(&mut *tx).await?;
        }
        let held_before: i64 = sqlx::query_scalar("SELECT coalesce(max(id), 0) FROM maneuvers")
            .fetch_one(&mut *tx)
            .await?;
        // Only an empty library can do without the state index meanwhile
        // (the duplicate check reads it otherwise).
        let empty = sqlx::query_scalar::<_, i64>("SELECT count(*) FROM maneuvers")
            .fetch_one(&mut *tx)
            .await?
            == 0;
        sqlx::query(AssertSqlSafe(format!("PRAGMA cache_size = -{IMPORT_CACHE_KIB}")))
            .execute(&mut *tx)
            .await?;
        if empty {
            for (name, _) in DEFERRED_INDEXES {
                sqlx::query(AssertSqlSafe(format!("DROP INDEX IF EXISTS {name}")))
                    .execute(&mut *tx)
                    .await?;
            }
        }
        Ok(ImportTx {
            tx,
            held_before,
            created_at: now_rfc3339(),
            indexes_deferred: empty,
        })
    }
}

impl ImportTx {
    /// Writes a batch's maneuvers, skipping those the library held before
    /// the import (the same label and, exactly, the same state).
    pub async fn write(&mut self, batch: ImportBatch) -> StoreResult<BatchWritten> {
        let mut out = BatchWritten {
            stored: Vec::with_capacity(batch.len()),
            ids: Vec::with_capacity(batch.len()),
            duplicates: Vec::new(),
        };
        // Per maneuver: Some(id it duplicates), or None (to be written).
        let mut held = vec![None; batch.len()];
        if self.held_before > 0 {
            for (h, p) in held.iter_mut().zip(&batch.maneuvers) {
                *h = sqlx::query_scalar(
                    "SELECT id FROM maneuvers WHERE entry_speed_mps = ? AND shape_m = ? AND label = ? AND id <= ? \
                     ORDER BY id LIMIT 1",
                )
                .bind(p.learned.state.entry_speed_mps)
                .bind(&p.shape_text)
                .bind(&p.learned.label)
                .bind(self.held_before)
                .fetch_optional(&mut *self.tx)
                .await?;
            }
        }
        let new: Vec<Prepared> = batch
            .maneuvers
            .into_iter()
            .zip(&held)
            .filter(|(_, h)| h.is_none())
            .map(|(p, _)| p)
            .collect();
        let mut new_ids = Vec::with_capacity(new.len());
        for rows in new.chunks(MANEUVER_ROWS_PER_STATEMENT) {
            new_ids.extend(self.insert_maneuvers(rows).await?);
        }
        let written: Vec<(i64, &Prepared)> = new_ids.iter().copied().zip(&new).collect();
        let primitive_ids = self.insert_primitives(&written).await?;
        let mut next_primitive = primitive_ids.into_iter();
        let mut next_new = new_ids.iter().zip(new);
        for (at, h) in held.into_iter().enumerate() {
            if let Some(id) = h {
                out.ids.push(id);
                out.duplicates.push(at);
                continue;
            }
            let (&id, p) = next_new.next().expect("one id per maneuver written");
            out.ids.push(id);
            out.stored
                .push(IndexedManeuver::from_learned(id, next_primitive.by_ref(), p.learned));
        }
        Ok(out)
    }

    /// The maneuvers' rows and their R*Tree entries; their ids in row order.
    async fn insert_maneuvers(&mut self, rows: &[Prepared]) -> StoreResult<Vec<i64>> {
        let sql = multi_row_insert(
            "INSERT INTO maneuvers (label, entry_speed_mps, shape_m, nominal_duration_s, turn_angle_deg, \
             altitude_change_m, created_at) VALUES ",
            7,
            rows.len(),
            " RETURNING id",
        );
        let mut query = sqlx::query_scalar::<_, i64>(AssertSqlSafe(sql));
        for p in rows {
            query = query
                .bind(&p.learned.label)
                .bind(p.learned.state.entry_speed_mps)
                .bind(&p.shape_text)
                .bind(p.learned.nominal_duration_s)
                .bind(p.turn_angle_deg)
                .bind(p.altitude_change_m)
                .bind(&self.created_at);
        }
        let mut ids = query.fetch_all(&mut *self.tx).await?;
        // RETURNING gives the rows in no promised order; AUTOINCREMENT
        // numbers them in the order of VALUES.
        ids.sort_unstable();
        let sql = multi_row_insert(
            "INSERT INTO maneuver_space (id, min_speed_mps, max_speed_mps, min_angle_deg, max_angle_deg, \
             min_climb_m, max_climb_m) VALUES ",
            7,
            rows.len(),
            "",
        );
        let mut query = sqlx::query(AssertSqlSafe(sql));
        for (id, p) in ids.iter().zip(rows) {
            let u = p.learned.state.entry_speed_mps;
            query = query
                .bind(*id)
                .bind(u)
                .bind(u)
                .bind(p.turn_angle_deg)
                .bind(p.turn_angle_deg)
                .bind(p.altitude_change_m)
                .bind(p.altitude_change_m);
        }
        query.execute(&mut *self.tx).await?;
        Ok(ids)
    }

    /// The actions of these maneuvers (by maneuver id); their ids in order
    /// (maneuver by maneuver, actions by ordinal).
    async fn insert_primitives(&mut self, maneuvers: &[(i64, &Prepared)]) -> StoreResult<Vec<i64>> {
        let rows: Vec<(i64, usize, &Prepared)> = maneuvers
            .iter()
            .flat_map(|&(id, p)| (0..p.learned.actions.len()).map(move |j| (id, j, p)))
            .collect();
        let mut ids = Vec::with_capacity(rows.len());
        for chunk in rows.chunks(PRIMITIVE_ROWS_PER_STATEMENT) {
            let sql = multi_row_insert(
                "INSERT INTO primitives (maneuver_id, ordinal, duration_s, roll_rad, pitch_rad, yaw_rate_radps, \
                 q, visits) VALUES ",
                8,
                chunk.len(),
                " RETURNING id",
            );
            let mut query = sqlx::query_scalar::<_, i64>(AssertSqlSafe(sql));
            for &(id, j, p) in chunk {
                let a = &p.learned.actions[j];
                let [roll, pitch, yaw] = &p.profiles[j];
                query = query
                    .bind(id)
                    .bind(j as i64)
                    .bind(a.primitive.duration_s)
                    .bind(roll)
                    .bind(pitch)
                    .bind(yaw)
                    .bind(a.q)
                    .bind(a.visits as i64);
            }
            let mut chunk_ids = query.fetch_all(&mut *self.tx).await?;
            chunk_ids.sort_unstable();
            ids.extend(chunk_ids);
        }
        Ok(ids)
    }

    /// Makes every batch written so far the library's, at once.
    pub async fn commit(mut self) -> StoreResult<()> {
        if self.indexes_deferred {
            for (_, create) in DEFERRED_INDEXES {
                sqlx::query(AssertSqlSafe(*create)).execute(&mut *self.tx).await?;
            }
        }
        self.tx.commit().await?;
        Ok(())
    }
}

impl Store {
    /// The write connection's page cache back to its default size after an
    /// import, committed or not (a rolled-back import's dropped indexes come
    /// back with the rollback).
    pub async fn end_import(&self) -> StoreResult<()> {
        sqlx::query(AssertSqlSafe(format!("PRAGMA cache_size = -{DEFAULT_CACHE_KIB}")))
            .execute(&self.write)
            .await?;
        Ok(())
    }
}

/// `head (?, …), (?, …) … tail` with `rows` groups of `columns` parameters.
fn multi_row_insert(head: &str, columns: usize, rows: usize, tail: &str) -> String {
    let group = format!("({})", vec!["?"; columns].join(", "));
    let mut sql = String::with_capacity(head.len() + rows * (group.len() + 2) + tail.len());
    sql.push_str(head);
    for i in 0..rows {
        if i > 0 {
            sql.push_str(", ");
        }
        sql.push_str(&group);
    }
    sql.push_str(tail);
    sql
}
