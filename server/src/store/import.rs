//! A library import written in batches inside one transaction, through
//! prepared multi-row statements of SQLite's C API (`raw`: sqlx's per-value
//! copies cost more than SQLite's own work) under ids the import gives
//! itself; all of it lands or none.

use super::raw::{with_locked, Connection, Rows};
use super::rows::{write_profile, write_shape};
use super::time::now_rfc3339;
use super::{Store, StoreError, StoreResult};
use crate::index::IndexedManeuver;
use sqlx::{AssertSqlSafe, ConnectOptions, Connection as _, Sqlite, Transaction};
use std::ffi::{c_int, CStr, CString};
use std::ops::Range;
use std::sync::LazyLock;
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
    next: NextIds,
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
        let next = NextIds {
            maneuver: next_id(&mut tx, "maneuvers").await?,
            primitive: next_id(&mut tx, "primitives").await?,
        };
        Ok(ImportTx {
            next,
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
        let (held_before, created_at, mut next) = (self.held_before, self.created_at.clone(), self.next);
        let (tx, written) = with_locked(tx, move |db| {
            write_batch(db, batch, held_before, &created_at, &mut next).map(|written| (written, next))
        })
        .await;
        self.tx = Some(tx);
        let (written, next) = written?;
        self.next = next;
        Ok(written)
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

/// Rows per multi-row INSERT: SQLite reads and writes an AUTOINCREMENT
/// table's `sqlite_sequence` row once per statement, and starts each
/// statement's program once, so rows go in by the chunk; a batch's
/// remainder goes row by row.
const MANEUVER_ROWS: usize = 32;
const PRIMITIVE_ROWS: usize = 64;
const MANEUVER_COLUMNS: usize = 8;
const PRIMITIVE_COLUMNS: usize = 9;

/// `INSERT OR FAIL INTO table (columns) VALUES (?, …), …` for `rows` rows.
/// OR FAIL: a failed row fails the import (its transaction is rolled back
/// whole), so SQLite needs no statement journal to undo the statement's
/// earlier rows, which a plain multi-row INSERT would keep.
fn insert_sql(table_and_columns: &str, columns: usize, rows: usize) -> CString {
    let row = format!("({})", vec!["?"; columns].join(", "));
    let sql = format!(
        "INSERT OR FAIL INTO {table_and_columns} VALUES {}",
        vec![row; rows].join(", ")
    );
    CString::new(sql).expect("the statement has no NUL")
}

const MANEUVERS_INTO: &str =
    "maneuvers (id, label, entry_speed_mps, shape_m, nominal_duration_s, turn_angle_deg, altitude_change_m, created_at)";
const PRIMITIVES_INTO: &str =
    "primitives (id, maneuver_id, ordinal, duration_s, roll_rad, pitch_rad, yaw_rate_radps, q, visits)";
static MANEUVER_CHUNK: LazyLock<CString> =
    LazyLock::new(|| insert_sql(MANEUVERS_INTO, MANEUVER_COLUMNS, MANEUVER_ROWS));
static MANEUVER_ONE: LazyLock<CString> = LazyLock::new(|| insert_sql(MANEUVERS_INTO, MANEUVER_COLUMNS, 1));
static PRIMITIVE_CHUNK: LazyLock<CString> =
    LazyLock::new(|| insert_sql(PRIMITIVES_INTO, PRIMITIVE_COLUMNS, PRIMITIVE_ROWS));
static PRIMITIVE_ONE: LazyLock<CString> = LazyLock::new(|| insert_sql(PRIMITIVES_INTO, PRIMITIVE_COLUMNS, 1));

/// The next id AUTOINCREMENT would give in `table`: above its sequence
/// (every id it ever gave; a store whose tables have no AUTOINCREMENT yet,
/// as the first schema's, has none) and every id it holds.
async fn next_id(tx: &mut Transaction<'static, Sqlite>, table: &str) -> StoreResult<i64> {
    let sequenced: bool =
        sqlx::query_scalar("SELECT EXISTS (SELECT 1 FROM sqlite_master WHERE name = 'sqlite_sequence')")
            .fetch_one(&mut **tx)
            .await?;
    let given = if sequenced {
        sqlx::query_scalar(AssertSqlSafe(format!(
            "SELECT coalesce((SELECT seq FROM sqlite_sequence WHERE name = '{table}'), 0)"
        )))
        .fetch_one(&mut **tx)
        .await?
    } else {
        0
    };
    let held: i64 = sqlx::query_scalar(AssertSqlSafe(format!("SELECT coalesce(max(id), 0) FROM {table}")))
        .fetch_one(&mut **tx)
        .await?;
    held.max(given).checked_add(1).ok_or_else(|| exhausted(table))
}

/// One batch's rows, through prepared multi-row statements (no values
/// copied twice), under ids the import gives itself from `next`: the
/// maneuvers', then the primitives', each written after the whole batch is
/// numbered.
fn write_batch(
    db: &Connection<'_>,
    batch: ImportBatch,
    held_before: i64,
    created_at: &str,
    next: &mut NextIds,
) -> StoreResult<BatchWritten> {
    let mut out = BatchWritten {
        stored: Vec::with_capacity(batch.len()),
        ids: Vec::with_capacity(batch.len()),
        duplicates: Vec::new(),
    };
    let ImportBatch { maneuvers, text, spans } = batch;
    let span = |k: usize| &text[spans[k].clone()];
    // Which maneuvers are new, and their ids and their primitives'.
    let mut written: Vec<(i64, i64, Prepared)> = Vec::with_capacity(maneuvers.len());
    {
        let mut held = match held_before {
            0 => None,
            _ => Some(db.query(
                c"SELECT id FROM maneuvers WHERE entry_speed_mps = ?1 AND turn_angle_deg = ?5 AND shape_m = ?2 \
                  AND label = ?3 AND id <= ?4 ORDER BY id LIMIT 1",
            )?),
        };
        for (at, p) in maneuvers.into_iter().enumerate() {
            if let Some(held) = held.as_mut() {
                held.bind_f64(1, p.learned.state.entry_speed_mps)?;
                held.bind_text(2, span(p.first_span))?;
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
            let id = next.take_maneuver()?;
            let first_primitive = next.take_primitives(p.learned.actions.len())?;
            out.ids.push(id);
            written.push((id, first_primitive, p));
        }
    }
    let bind_maneuver = |s: &mut Rows<'_>, at: c_int, (id, _, p): &(i64, i64, Prepared)| -> StoreResult<()> {
        s.bind_i64(at, *id)?;
        s.bind_text(at + 1, &p.learned.label)?;
        s.bind_f64(at + 2, p.learned.state.entry_speed_mps)?;
        s.bind_text(at + 3, span(p.first_span))?;
        s.bind_f64(at + 4, p.learned.nominal_duration_s)?;
        s.bind_f64(at + 5, p.turn_angle_deg)?;
        s.bind_f64(at + 6, p.altitude_change_m)?;
        s.bind_text(at + 7, created_at)
    };
    in_chunks(
        db,
        &MANEUVER_CHUNK,
        &MANEUVER_ONE,
        MANEUVER_ROWS,
        MANEUVER_COLUMNS,
        &written,
        bind_maneuver,
    )?;
    let primitives: Vec<(i64, i64, usize, &Prepared)> = written
        .iter()
        .flat_map(|(id, first, p)| (0..p.learned.actions.len()).map(move |j| (*first + j as i64, *id, j, p)))
        .collect();
    let bind_primitive = |s: &mut Rows<'_>, at: c_int, &(id, maneuver_id, j, p): &(i64, i64, usize, &Prepared)| {
        let a = &p.learned.actions[j];
        let profiles = p.first_span + 1 + 3 * j;
        s.bind_i64(at, id)?;
        s.bind_i64(at + 1, maneuver_id)?;
        s.bind_i64(at + 2, j as i64)?;
        s.bind_f64(at + 3, a.primitive.duration_s)?;
        s.bind_text(at + 4, span(profiles))?;
        s.bind_text(at + 5, span(profiles + 1))?;
        s.bind_text(at + 6, span(profiles + 2))?;
        s.bind_f64(at + 7, a.q)?;
        s.bind_i64(at + 8, a.visits as i64)
    };
    in_chunks(
        db,
        &PRIMITIVE_CHUNK,
        &PRIMITIVE_ONE,
        PRIMITIVE_ROWS,
        PRIMITIVE_COLUMNS,
        &primitives,
        bind_primitive,
    )?;
    drop(primitives);
    for (id, first_primitive, p) in written {
        let ids = first_primitive..first_primitive + p.learned.actions.len() as i64;
        out.stored.push(IndexedManeuver::from_learned(id, ids, p.learned));
    }
    Ok(out)
}

/// Writes `rows` with the `chunk`-row statement while `per_chunk` rows are
/// left, then row by row with `one`; `bind(statement, first parameter, row)`.
fn in_chunks<T>(
    db: &Connection<'_>,
    chunk: &'static CStr,
    one: &'static CStr,
    per_chunk: usize,
    columns: usize,
    rows: &[T],
    bind: impl Fn(&mut Rows<'_>, c_int, &T) -> StoreResult<()>,
) -> StoreResult<()> {
    let mut whole = rows.chunks_exact(per_chunk);
    if whole.len() > 0 {
        let mut statement = db.query(chunk)?;
        for rows in whole.by_ref() {
            for (k, row) in rows.iter().enumerate() {
                bind(&mut statement, (k * columns + 1) as c_int, row)?;
            }
            statement.execute()?;
        }
    }
    let rest = whole.remainder();
    if !rest.is_empty() {
        let mut statement = db.query(one)?;
        for row in rest {
            bind(&mut statement, 1, row)?;
            statement.execute()?;
        }
    }
    Ok(())
}

/// The ids an import gives, counted on from what AUTOINCREMENT would give
/// next at its start (its transaction holds the only write connection, so
/// no other writer takes them); each statement moves the tables' sequences
/// up to the largest id it wrote.
#[derive(Debug, Clone, Copy)]
struct NextIds {
    maneuver: i64,
    primitive: i64,
}

impl NextIds {
    fn take_maneuver(&mut self) -> StoreResult<i64> {
        let id = self.maneuver;
        self.maneuver = id.checked_add(1).ok_or_else(|| exhausted("maneuvers"))?;
        Ok(id)
    }

    /// The first of `n` consecutive primitive ids.
    fn take_primitives(&mut self, n: usize) -> StoreResult<i64> {
        let first = self.primitive;
        self.primitive = i64::try_from(n)
            .ok()
            .and_then(|n| first.checked_add(n))
            .ok_or_else(|| exhausted("primitives"))?;
        Ok(first)
    }
}

fn exhausted(table: &str) -> StoreError {
    StoreError::Sqlite(format!("the {table} table has used every id"))
}
