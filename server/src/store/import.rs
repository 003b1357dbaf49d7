//! A library import written in batches inside one transaction, row by row
//! through prepared statements of SQLite's C API (`raw`: sqlx's per-value
//! copies and multi-row statements' journals cost more than SQLite's own
//! work); all of it lands or none.

use super::raw::{with_locked, Connection};
use super::rows::{write_profile, write_shape};
use super::time::now_rfc3339;
use super::{Store, StoreError, StoreResult};
use crate::index::IndexedManeuver;
use sqlx::{AssertSqlSafe, ConnectOptions, Connection as _, Sqlite, Transaction};
use std::ops::Range;
use swoop_core::library::LearnedManeuver;
use swoop_core::primitive::Profile;

/// The write connection's page cache during an import (KiB), and after it
/// (SQLite's default): a big transaction that spills a small cache writes
/// and rereads the same index pages over and over.
pub(super) const IMPORT_CACHE_KIB: i64 = 64 * 1024;
pub(super) const DEFAULT_CACHE_KIB: i64 = 2000;
/// WAL pages after which a commit copies the WAL into the database file
/// (SQLite's default). An import's own commit does not: a million
/// maneuvers' WAL is a gigabyte, copied and synced for seconds the import's
/// answer need not wait for; a checkpoint on a connection of its own does
/// it after the commit, while the index is built, and writes go on meanwhile.
pub(super) const DEFAULT_AUTOCHECKPOINT_PAGES: i64 = 1000;
/// About what a maneuver's columns' text takes (its shape ~330 bytes, each
/// action's profiles ~180): a batch's buffer rarely grows.
const TEXT_BYTES_PER_MANEUVER: usize = 1024;
/// Secondary indexes (as `migrations/` creates them) rebuilt once at the end
/// of an import into an empty library, instead of updated row by row in
/// random order: one sort instead of millions of scattered page writes.
const DEFERRED_INDEXES: &[(&str, &str)] = &[(
    "maneuvers_by_state",
    "CREATE INDEX maneuvers_by_state ON maneuvers (entry_speed_mps, turn_angle_deg)",
)];

/// A maneuver with its columns' text already written (JSON of the shape and
/// the profiles, into its batch's text), so that CPU work happens where the
/// batch is prepared (a blocking thread), not on the task that writes.
struct Prepared {
    /// Its actions' profiles emptied once written (the index takes none).
    learned: LearnedManeuver,
    turn_angle_deg: f64,
    altitude_change_m: f64,
    /// Its shape's span of the batch's text; then, per action, its roll,
    /// pitch and yaw-rate profiles'.
    first_span: usize,
}

/// Maneuvers of a file ready to be written, in file order, and their
/// columns' text in one buffer (one allocation a batch, not nine a maneuver).
pub struct ImportBatch {
    maneuvers: Vec<Prepared>,
    text: String,
    spans: Vec<Range<usize>>,
}

impl ImportBatch {
    /// Writes the columns' text: pure CPU, meant for a blocking thread.
    pub fn new(maneuvers: Vec<LearnedManeuver>) -> ImportBatch {
        let mut text = Vec::with_capacity(maneuvers.len() * TEXT_BYTES_PER_MANEUVER);
        let mut spans = Vec::new();
        let mut prepared = Vec::with_capacity(maneuvers.len());
        let span = |text: &mut Vec<u8>, spans: &mut Vec<Range<usize>>, write: &dyn Fn(&mut Vec<u8>)| {
            let start = text.len();
            write(text);
            spans.push(start..text.len());
        };
        for mut m in maneuvers {
            let first_span = spans.len();
            span(&mut text, &mut spans, &|t| write_shape(t, &m.state.shape_m));
            for a in &mut m.actions {
                for profile in [
                    &mut a.primitive.roll_rad,
                    &mut a.primitive.pitch_rad,
                    &mut a.primitive.yaw_rate_radps,
                ] {
                    span(&mut text, &mut spans, &|t| write_profile(t, profile));
                    // Freed here, by the thread that allocated it.
                    *profile = Profile(Vec::new());
                }
            }
            prepared.push(Prepared {
                turn_angle_deg: m.state.turn_angle_deg(),
                altitude_change_m: m.state.altitude_change_m(),
                first_span,
                learned: m,
            });
        }
        ImportBatch {
            maneuvers: prepared,
            text: String::from_utf8(text).expect("the columns' text is ASCII digits and punctuation"),
            spans,
        }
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
    /// Taken while a batch is written on a blocking thread; `None` after that failed hard.
    tx: Option<Transaction<'static, Sqlite>>,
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
        // Every primitive an import writes names the maneuver it wrote just
        // before, so the foreign key's lookup per primitive proves nothing;
        // off for the import's connection (the write pool's one, so
        // `end_import` turns it back on; SQLite takes this pragma only
        // outside a transaction). A replace deletes the primitives itself.
        sqlx::query("PRAGMA foreign_keys = OFF").execute(&self.write).await?;
        let mut tx = self.write.begin().await?;
        if replace {
            sqlx::query("DELETE FROM primitives").execute(&mut *tx).await?;
            sqlx::query("DELETE FROM maneuver_space").execute(&mut *tx).await?;
            sqlx::query("DELETE FROM maneuvers").execute(&mut *tx).await?;
        }
        let held_before: i64 = sqlx::query_scalar("SELECT coalesce(max(id), 0) FROM maneuvers")
            .fetch_one(&mut *tx)
            .await?;
        // Before any row: the R*Tree rows come after the commit (`space`),
        // for ids above every one held now.
        self.space.rows_will_be_missing(held_before);
        // Only an empty library can do without the state index meanwhile
        // (the duplicate check reads it otherwise).
        let empty = sqlx::query_scalar::<_, i64>("SELECT count(*) FROM maneuvers")
            .fetch_one(&mut *tx)
            .await?
            == 0;
        sqlx::query(AssertSqlSafe(format!("PRAGMA cache_size = -{IMPORT_CACHE_KIB}")))
            .execute(&mut *tx)
            .await?;
        sqlx::query("PRAGMA wal_autocheckpoint = 0").execute(&mut *tx).await?;
        if empty {
            for (name, _) in DEFERRED_INDEXES {
                sqlx::query(AssertSqlSafe(format!("DROP INDEX IF EXISTS {name}")))
                    .execute(&mut *tx)
                    .await?;
            }
        }
        Ok(ImportTx {
            tx: Some(tx),
            held_before,
            created_at: now_rfc3339(),
            indexes_deferred: empty,
        })
    }
}

impl ImportTx {
    /// Writes a batch's maneuvers, skipping those the library held before
    /// the import (the same label and, exactly, the same state). The rows
    /// go in through SQLite's C API (`raw`) inside the import's
    /// transaction, on a blocking thread.
    pub async fn write(&mut self, batch: ImportBatch) -> StoreResult<BatchWritten> {
        let tx = self.tx.take().ok_or_else(lost)?;
        let (held_before, created_at) = (self.held_before, self.created_at.clone());
        let (tx, written) = with_locked(tx, move |db| write_batch(db, batch, held_before, &created_at)).await;
        self.tx = Some(tx);
        written
    }

    /// Makes every batch written so far the library's, at once.
    pub async fn commit(self) -> StoreResult<()> {
        let mut tx = self.tx.ok_or_else(lost)?;
        if self.indexes_deferred {
            for (_, create) in DEFERRED_INDEXES {
                sqlx::query(AssertSqlSafe(*create)).execute(&mut *tx).await?;
            }
        }
        tx.commit().await?;
        Ok(())
    }
}

impl Store {
    /// The write connection's foreign keys, page cache and checkpoints back
    /// to their defaults after an import, committed or not (a rolled-back import's
    /// dropped indexes come back with the rollback), and the import's WAL
    /// copied into the database file in the background: its handle, to
    /// wait for it (`None` for a store in memory).
    pub async fn end_import(&self) -> StoreResult<Option<tokio::task::JoinHandle<()>>> {
        sqlx::query("PRAGMA foreign_keys = ON").execute(&self.write).await?;
        sqlx::query(AssertSqlSafe(format!("PRAGMA cache_size = -{DEFAULT_CACHE_KIB}")))
            .execute(&self.write)
            .await?;
        sqlx::query(AssertSqlSafe(format!(
            "PRAGMA wal_autocheckpoint = {DEFAULT_AUTOCHECKPOINT_PAGES}"
        )))
        .execute(&self.write)
        .await?;
        self.fill_space_in_background();
        Ok(self.checkpoint_in_background())
    }

    /// The write connection's setting `name` (an integer pragma), as the
    /// next write would find it.
    #[cfg(test)]
    pub async fn write_pragma(&self, name: &str) -> StoreResult<i64> {
        Ok(sqlx::query_scalar(AssertSqlSafe(format!("PRAGMA {name}")))
            .fetch_one(&self.write)
            .await?)
    }

    /// A passive checkpoint on a connection of its own: it takes no lock a
    /// reader or the writer needs, and what it leaves (frames a reader
    /// still sees) the next checkpoint takes. A failure only costs a larger WAL until then.
    pub(super) fn checkpoint_in_background(&self) -> Option<tokio::task::JoinHandle<()>> {
        let options = self.checkpointer.clone()?;
        Some(tokio::spawn(async move {
            let started = std::time::Instant::now();
            let done = async {
                let mut connection = options.connect().await?;
                sqlx::query("PRAGMA wal_checkpoint(PASSIVE)")
                    .execute(&mut connection)
                    .await?;
                connection.close().await
            }
            .await;
            match done {
                Ok(()) => tracing::info!(
                    seconds = started.elapsed().as_secs_f64(),
                    "an import's WAL checkpointed into the database file"
                ),
                Err(e) => tracing::warn!(error = %e, "the checkpoint after an import failed; a later one will do it"),
            }
        }))
    }
}

fn lost() -> StoreError {
    StoreError::Sqlite("the import's transaction ended with an earlier failure".into())
}

/// One batch's rows, one prepared statement per table (no statement
/// journal, no values copied twice), ids from SQLite's last rowid.
fn write_batch(
    db: &Connection<'_>,
    batch: ImportBatch,
    held_before: i64,
    created_at: &str,
) -> StoreResult<BatchWritten> {
    let mut out = BatchWritten {
        stored: Vec::with_capacity(batch.len()),
        ids: Vec::with_capacity(batch.len()),
        duplicates: Vec::new(),
    };
    let mut held = match held_before {
        0 => None,
        _ => Some(db.query(
            c"SELECT id FROM maneuvers WHERE entry_speed_mps = ?1 AND turn_angle_deg = ?5 AND shape_m = ?2 \
              AND label = ?3 AND id <= ?4 ORDER BY id LIMIT 1",
        )?),
    };
    let mut maneuver = db.query(
        c"INSERT INTO maneuvers (label, entry_speed_mps, shape_m, nominal_duration_s, turn_angle_deg, \
          altitude_change_m, created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
    )?;
    let mut primitive = db.query(
        c"INSERT INTO primitives (maneuver_id, ordinal, duration_s, roll_rad, pitch_rad, yaw_rate_radps, q, visits) \
          VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
    )?;
    let ImportBatch { maneuvers, text, spans } = batch;
    let span = |k: usize| &text[spans[k].clone()];
    for (at, p) in maneuvers.into_iter().enumerate() {
        let u = p.learned.state.entry_speed_mps;
        let shape_text = span(p.first_span);
        if let Some(held) = held.as_mut() {
            held.bind_f64(1, u)?;
            held.bind_text(2, shape_text)?;
            held.bind_text(3, &p.learned.label)?;
            held.bind_i64(4, held_before)?;
            held.bind_f64(5, p.turn_angle_deg)?;
            let duplicate = held.next()?.map(|row| row.i64(0, "maneuvers.id")).transpose()?;
            held.reset()?;
            if let Some(id) = duplicate {
                out.ids.push(id);
                out.duplicates.push(at);
                continue;
            }
        }
        maneuver.bind_text(1, &p.learned.label)?;
        maneuver.bind_f64(2, u)?;
        maneuver.bind_text(3, shape_text)?;
        maneuver.bind_f64(4, p.learned.nominal_duration_s)?;
        maneuver.bind_f64(5, p.turn_angle_deg)?;
        maneuver.bind_f64(6, p.altitude_change_m)?;
        maneuver.bind_text(7, created_at)?;
        maneuver.execute()?;
        let id = db.last_insert_rowid();
        let mut primitive_ids = Vec::with_capacity(p.learned.actions.len());
        for (j, a) in p.learned.actions.iter().enumerate() {
            let profiles = p.first_span + 1 + 3 * j;
            primitive.bind_i64(1, id)?;
            primitive.bind_i64(2, j as i64)?;
            primitive.bind_f64(3, a.primitive.duration_s)?;
            primitive.bind_text(4, span(profiles))?;
            primitive.bind_text(5, span(profiles + 1))?;
            primitive.bind_text(6, span(profiles + 2))?;
            primitive.bind_f64(7, a.q)?;
            primitive.bind_i64(8, a.visits as i64)?;
            primitive.execute()?;
            primitive_ids.push(db.last_insert_rowid());
        }
        out.ids.push(id);
        out.stored
            .push(IndexedManeuver::from_learned(id, primitive_ids.into_iter(), p.learned));
    }
    Ok(out)
}
