//! The state space's R*Tree (`maneuver_space`) filled in after a bulk import.
//!
//! An import writes none of its R*Tree rows: at a million maneuvers their
//! inserts were over a third of the import writer's time, and the R*Tree
//! serves only the maneuver list's range filters. Once the import is
//! committed a task fills them in, in chunks of one write transaction each
//! on the single writer, so other writes go on between them. Until every
//! maneuver has its row the list applies its ranges to the stored columns
//! alone: exact (they are what the R*Tree's bounds only narrow), a scan.
//! A server stopped meanwhile finds the rows missing at its next start and
//! fills them then.

use super::import::{DEFAULT_AUTOCHECKPOINT_PAGES, DEFAULT_CACHE_KIB, IMPORT_CACHE_KIB};
use super::raw::{with_locked, Connection};
use super::{Store, StoreError, StoreResult};
use std::ffi::CString;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::Arc;

/// Maneuvers given their R*Tree rows per write transaction: a few tenths
/// of a second of the writer, so a job's results wait at most that long.
const FILL_CHUNK: i64 = 16_384;

/// Whether some maneuver may lack its R*Tree row, from which id on, and the
/// lock that keeps one filler at a time.
pub(crate) struct Space {
    /// Set by an import before it writes (holding the writer), cleared by a
    /// filler that found nothing missing (holding the writer): a list that
    /// reads it false finds every committed maneuver in the R*Tree.
    pending: AtomicBool,
    /// Every maneuver with an id at or below this has its row (ids only
    /// grow, so an import's rows lie above the largest id it found): where
    /// the next filler starts, so a small import into a large library does
    /// not have the filler read the whole table.
    complete_through_id: AtomicI64,
    filling: tokio::sync::Mutex<()>,
}

impl Default for Space {
    fn default() -> Self {
        Space {
            pending: AtomicBool::new(false),
            complete_through_id: AtomicI64::new(i64::MAX),
            filling: tokio::sync::Mutex::new(()),
        }
    }
}

impl Space {
    pub fn is_pending(&self) -> bool {
        self.pending.load(Ordering::Acquire)
    }

    /// A fill that stopped with `error` after `after_id`: the next one
    /// starts there.
    fn stopped_at(&self, after_id: i64, error: StoreError) -> StoreError {
        self.complete_through_id.fetch_min(after_id, Ordering::AcqRel);
        error
    }

    /// Called by an import holding the writer, before its first row: rows
    /// of ids above `held_id` (the largest id it found) will be missing.
    pub fn rows_will_be_missing(&self, held_id: i64) {
        self.complete_through_id.fetch_min(held_id, Ordering::AcqRel);
        self.pending.store(true, Ordering::Release);
    }
}

impl Store {
    /// Whether the list's range filters must do without the R*Tree.
    pub fn space_pending(&self) -> bool {
        self.space.is_pending()
    }

    /// At open: whether any maneuver lacks its R*Tree row (an import's
    /// fill cut off by a stop). Rows of the R*Tree exist only for stored
    /// maneuvers (a replace deletes both), so equal counts mean none lacks one.
    /// Its rows are counted in its `_rowid` shadow table (one per entry, a
    /// plain b-tree: ~10 ms at a million, where the R*Tree's own scan takes ~100).
    pub(super) async fn space_rows_missing(&self) -> StoreResult<bool> {
        let (maneuvers, rows): (i64, i64) =
            sqlx::query_as("SELECT (SELECT count(*) FROM maneuvers), (SELECT count(*) FROM maneuver_space_rowid)")
                .fetch_one(&self.read)
                .await?;
        Ok(maneuvers != rows)
    }

    /// Gives every maneuver that lacks one its R*Tree row, in chunks, then
    /// lets the list use the R*Tree again; the rows it wrote. One filler
    /// runs at a time; a second one waits and then finds nothing to do.
    pub async fn fill_space(&self) -> StoreResult<u64> {
        let _one = self.space.filling.lock().await;
        let mut filled = 0u64;
        // An import that begins after this reads ids above every one the
        // fill has looked at, so the fill's own progress covers its rows.
        let mut after_id = self.space.complete_through_id.swap(i64::MAX, Ordering::AcqRel);
        while self.space.is_pending() {
            let conn = match self.write.acquire().await {
                Ok(conn) => conn,
                Err(e) => return Err(self.space.stopped_at(after_id, e.into())),
            };
            let space = Arc::clone(&self.space);
            let (mut conn, done) = with_locked(conn, move |db| {
                let rows = fill_chunk(db, after_id);
                if let Ok((written, _)) = rows {
                    // Still holding the writer: no import began since the
                    // chunk looked, so nothing is missing now.
                    if written < FILL_CHUNK as u64 {
                        space.pending.store(false, Ordering::Release);
                    }
                }
                rows
            })
            .await;
            let (written, last_id) = match done {
                Ok(done) => done,
                Err(e) => {
                    // It may have stopped inside its transaction or with the
                    // import's settings: not a connection to give back.
                    conn.close_on_drop();
                    return Err(self.space.stopped_at(after_id, e));
                }
            };
            filled += written;
            after_id = last_id;
        }
        if filled > 0 {
            self.checkpoint_in_background();
        }
        Ok(filled)
    }

    /// [`Store::fill_space`] on a task of its own, logging what it did.
    pub(super) fn fill_space_in_background(&self) {
        if !self.space.is_pending() {
            return;
        }
        let store = self.clone();
        tokio::spawn(async move {
            let started = std::time::Instant::now();
            match store.fill_space().await {
                Ok(0) => {}
                Ok(rows) => tracing::info!(
                    rows,
                    seconds = started.elapsed().as_secs_f64(),
                    "the state space's R*Tree filled in after an import"
                ),
                // The store was closed (a shutdown): the next start fills the rest.
                Err(_) if store.write.is_closed() => {}
                Err(e) => tracing::warn!(
                    error = %e,
                    "filling in the state space's R*Tree failed; lists scan instead until the next start retries"
                ),
            }
        });
    }
}

/// The next maneuvers after `after_id` that lack their R*Tree row, given
/// one (at most [`FILL_CHUNK`]) in one transaction: how many, and the last
/// id looked at. With an import's page cache (the R*Tree's inner nodes are
/// read on every insert) and no checkpoint at its commit (one runs once the
/// fill is done), as an import's own writes are.
fn fill_chunk(db: &Connection<'_>, after_id: i64) -> StoreResult<(u64, i64)> {
    let pragma = |sql: String| db.exec(&CString::new(sql).expect("no NUL in a pragma"));
    pragma(format!("PRAGMA cache_size = -{IMPORT_CACHE_KIB}"))?;
    pragma("PRAGMA wal_autocheckpoint = 0".into())?;
    db.exec(c"BEGIN IMMEDIATE")?;
    let written = insert_missing(db, after_id);
    db.exec(if written.is_ok() { c"COMMIT" } else { c"ROLLBACK" })?;
    pragma(format!("PRAGMA wal_autocheckpoint = {DEFAULT_AUTOCHECKPOINT_PAGES}"))?;
    pragma(format!("PRAGMA cache_size = -{DEFAULT_CACHE_KIB}"))?;
    written
}

/// [`fill_chunk`]'s reads and writes; the rows go in after the read, which
/// must not see its own writes.
fn insert_missing(db: &Connection<'_>, after_id: i64) -> StoreResult<(u64, i64)> {
    let mut missing = db.query(
        c"SELECT id, entry_speed_mps, turn_angle_deg, altitude_change_m FROM maneuvers m \
          WHERE id > ?1 AND NOT EXISTS (SELECT 1 FROM maneuver_space s WHERE s.id = m.id) \
          ORDER BY id LIMIT ?2",
    )?;
    missing.bind_i64(1, after_id)?;
    missing.bind_i64(2, FILL_CHUNK)?;
    let mut rows: Vec<(i64, f64, f64, f64)> = Vec::with_capacity(FILL_CHUNK as usize);
    while let Some(row) = missing.next()? {
        rows.push((
            row.i64(0, "maneuvers.id")?,
            row.f64(1, "maneuvers.entry_speed_mps")?,
            row.f64(2, "maneuvers.turn_angle_deg")?,
            row.f64(3, "maneuvers.altitude_change_m")?,
        ));
    }
    drop(missing);
    let mut insert = db.query(
        c"INSERT INTO maneuver_space (id, min_speed_mps, max_speed_mps, min_angle_deg, max_angle_deg, \
          min_climb_m, max_climb_m) VALUES (?1, ?2, ?2, ?3, ?3, ?4, ?4)",
    )?;
    for &(id, speed_mps, angle_deg, climb_m) in &rows {
        insert.bind_i64(1, id)?;
        insert.bind_f64(2, speed_mps)?;
        insert.bind_f64(3, angle_deg)?;
        insert.bind_f64(4, climb_m)?;
        insert.execute()?;
    }
    Ok((rows.len() as u64, rows.last().map_or(after_id, |r| r.0)))
}
