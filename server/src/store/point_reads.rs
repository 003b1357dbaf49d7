//! The few rows one lookup answer names (a maneuver's label, a primitive),
//! read inline on the calling thread through SQLite's C API (`raw`).
//!
//! Why: through sqlx each of those reads is a pool acquire and a round trip
//! to the connection's worker thread, which cost a vehicle's first lookup of
//! a state more than the index search; a read by primary key of a cached
//! page takes microseconds. Only small reads come here (an answer and its
//! alternatives), so the thread is held far less than the ~1 ms a runtime
//! worker may be. Whatever cannot be done at once — a lock held elsewhere, an
//! in-memory database, a failed read — gives `None`, and the caller reads
//! through sqlx, which waits or reports the error properly.

use super::export::action_of;
use super::raw::{Connection, OwnedConnection};
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};
use swoop_core::primitive::Primitive;

/// Ids one inline read takes at most (labels and primitives together): an
/// answer with its alternatives; more goes through sqlx.
pub const INLINE_IDS: usize = 32;

/// Idle handles kept for reuse; more are closed when given back. As many
/// are open at once as threads read inline at once (a read never awaits).
const IDLE_HANDLES: usize = 16;

/// Labels and primitives read inline, by id (ids not stored are absent).
pub type PointRows = (Vec<(i64, String)>, Vec<(i64, Primitive)>);

/// The store file's read-only handles for inline reads.
pub(crate) struct PointReaders {
    /// `None`: no file to open (an in-memory database), never read inline.
    path: Option<PathBuf>,
    idle: Mutex<Idle>,
}

#[derive(Default)]
struct Idle {
    handles: Vec<OwnedConnection>,
    /// The store was closed: no handle is opened or kept any more.
    closed: bool,
}

impl PointReaders {
    pub fn new(path: Option<PathBuf>) -> Self {
        Self {
            path,
            idle: Mutex::new(Idle::default()),
        }
    }

    fn idle(&self) -> MutexGuard<'_, Idle> {
        // Every operation leaves the list whole, so a holder that panicked left nothing half-done.
        self.idle.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Closes every idle handle; later reads go through sqlx.
    pub fn close(&self) {
        let mut idle = self.idle();
        idle.closed = true;
        idle.handles.clear();
    }

    /// The labels of `labels` and the primitives of `primitives`, read now,
    /// or `None` (see the module comment).
    pub fn read(&self, labels: &[i64], primitives: &[i64]) -> Option<PointRows> {
        if labels.len() + primitives.len() > INLINE_IDS {
            return None;
        }
        let path = self.path.as_ref()?;
        let handle = {
            let mut idle = self.idle();
            if idle.closed {
                return None;
            }
            idle.handles.pop()
        };
        let handle = match handle {
            Some(h) => h,
            None => OwnedConnection::open_read_only(path).ok()?,
        };
        let rows = read_rows(&handle.connection(), labels, primitives).ok();
        let mut idle = self.idle();
        if !idle.closed && idle.handles.len() < IDLE_HANDLES {
            idle.handles.push(handle);
        }
        rows
    }
}

/// Each row in its own statement's read (ids are immutable and never
/// reused, so the rows need no common snapshot).
fn read_rows(db: &Connection<'_>, labels: &[i64], primitives: &[i64]) -> super::StoreResult<PointRows> {
    let mut out: PointRows = (Vec::with_capacity(labels.len()), Vec::with_capacity(primitives.len()));
    if !labels.is_empty() {
        let mut rows = db.cached(c"SELECT label FROM maneuvers WHERE id = ?1")?;
        for &id in labels {
            rows.reset()?;
            rows.bind_i64(1, id)?;
            if let Some(row) = rows.next()? {
                let label = std::str::from_utf8(row.text(0, "maneuvers.label")?)
                    .map_err(|e| super::StoreError::Corrupt(format!("column `maneuvers.label` is not UTF-8: {e}")))?;
                out.0.push((id, label.to_owned()));
            }
        }
    }
    if !primitives.is_empty() {
        // The export's columns, so its decoder reads them.
        let mut rows = db.cached(
            c"SELECT maneuver_id, duration_s, roll_rad, pitch_rad, yaw_rate_radps, q, visits \
              FROM primitives WHERE id = ?1",
        )?;
        for &id in primitives {
            rows.reset()?;
            rows.bind_i64(1, id)?;
            if let Some(row) = rows.next()? {
                out.1.push((id, action_of(&row)?.primitive));
            }
        }
    }
    Ok(out)
}
