//! What the in-memory index is built from at start: every maneuver's id,
//! state and nominal duration with its actions' ids, durations, Q and
//! visits, read from one snapshot through SQLite's C API (`raw`: sqlx's
//! per-row cost made this 10–16 s at a million maneuvers). Labels and
//! profiles are left in the store (the index answers by id).

use super::raw::{read_in_snapshot, Connection};
use super::rows::shape_from_bytes;
use super::{Store, StoreError, StoreResult};
use crate::index::{IndexedAction, IndexedManeuver};
use swoop_core::maneuver::ManeuverState;

impl Store {
    /// Every maneuver as the index takes it (`IndexedManeuver::without_details`), by id,
    /// its actions by ordinal.
    pub async fn load_for_index(&self) -> StoreResult<Vec<IndexedManeuver>> {
        let conn = self.read.acquire().await?;
        read_in_snapshot(conn, |db| {
            let mut out = maneuvers(db)?;
            // Table order is the order primitives were written, maneuver by
            // maneuver and by ordinal, unless a maneuver got an action later:
            // then read again in the unique index's order (slower: it visits
            // the table out of order).
            if !attach_actions(
                db,
                &mut out,
                c"SELECT id, maneuver_id, ordinal, duration_s, q, visits FROM primitives",
            )? {
                out.iter_mut().for_each(|m| m.actions.clear());
                let sorted = c"SELECT id, maneuver_id, ordinal, duration_s, q, visits FROM primitives \
                               ORDER BY maneuver_id, ordinal";
                attach_actions(db, &mut out, sorted)?;
            }
            Ok(out)
        })
        .await
    }
}

fn maneuvers(db: &Connection<'_>) -> StoreResult<Vec<IndexedManeuver>> {
    let mut out = Vec::new();
    let mut rows = db.query(c"SELECT id, entry_speed_mps, shape_m, nominal_duration_s FROM maneuvers ORDER BY id")?;
    while let Some(row) = rows.next()? {
        out.push(IndexedManeuver {
            id: row.i64(0, "maneuvers.id")?,
            label: String::new(),
            state: ManeuverState {
                entry_speed_mps: row.f64(1, "maneuvers.entry_speed_mps")?,
                shape_m: shape_from_bytes(row.text(2, "maneuvers.shape_m")?)?,
            },
            nominal_duration_s: row.f64(3, "maneuvers.nominal_duration_s")?,
            actions: Vec::new(),
        });
    }
    Ok(out)
}

/// Gives each maneuver of `out` (sorted by id) the primitives `sql` reads;
/// false, leaving the work unfinished, if a maneuver's rows come out of
/// ordinal order.
fn attach_actions(db: &Connection<'_>, out: &mut [IndexedManeuver], sql: &'static std::ffi::CStr) -> StoreResult<bool> {
    let mut last_ordinal = vec![i64::MIN; out.len()];
    let mut rows = db.query(sql)?;
    // Rows mostly come maneuver by maneuver: try where the last one went first.
    let mut at = 0;
    while let Some(row) = rows.next()? {
        let id = row.i64(0, "primitives.id")?;
        let maneuver_id = row.i64(1, "primitives.maneuver_id")?;
        let ordinal = row.i64(2, "primitives.ordinal")?;
        if out.get(at).is_none_or(|m| m.id != maneuver_id) {
            at = out
                .binary_search_by_key(&maneuver_id, |m| m.id)
                .map_err(|_| StoreError::Corrupt(format!("primitive {id} belongs to no maneuver ({maneuver_id})")))?;
        }
        if ordinal <= last_ordinal[at] {
            return Ok(false);
        }
        last_ordinal[at] = ordinal;
        out[at].actions.push(IndexedAction::without_profiles(
            id,
            row.f64(3, "primitives.duration_s")?,
            row.f64(4, "primitives.q")?,
            row.i64(5, "primitives.visits")? as u64,
        ));
    }
    Ok(true)
}
