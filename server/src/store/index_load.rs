//! What the in-memory index is built from at start: every maneuver's id,
//! state and nominal duration with its actions' ids, durations, Q and
//! visits, the two tables read at once through SQLite's C API (`raw`:
//! sqlx's per-row cost made this 10–16 s at a million maneuvers). Labels
//! and profiles are left in the store (the index answers by id).

use super::raw::{read_in_snapshot, Connection};
use super::rows::shape_from_bytes;
use super::{Store, StoreError, StoreResult};
use crate::index::{IndexedAction, IndexedManeuver};
use swoop_core::maneuver::ManeuverState;

impl Store {
    /// Every maneuver as the index takes it (`IndexedManeuver::without_details`), by id,
    /// its actions by ordinal.
    ///
    /// The two tables are read at once, each in its own snapshot on its own
    /// connection and blocking thread (the start's load is most of its
    /// wait). Two snapshots give one library because a maneuver and its
    /// primitives are only ever written and deleted together under the
    /// application's library write lock, which every caller holds or comes
    /// before (the start); what may land between the reads is a Q update,
    /// which changes a primitive's numbers only.
    pub async fn load_for_index(&self) -> StoreResult<Vec<IndexedManeuver>> {
        let (for_maneuvers, for_actions) = (self.read.acquire().await?, self.read.acquire().await?);
        let (mut out, mut actions) = tokio::try_join!(
            read_in_snapshot(for_maneuvers, maneuvers),
            read_in_snapshot(for_actions, actions),
        )?;
        // Table order is the order primitives were written, maneuver by
        // maneuver and by ordinal, unless a maneuver got an action later.
        if !actions.is_sorted_by_key(|a| (a.maneuver_id, a.ordinal)) {
            actions.sort_unstable_by_key(|a| (a.maneuver_id, a.ordinal));
        }
        attach(&mut out, actions)?;
        Ok(out)
    }
}

/// A primitive as the index needs it, with its place: whose and which.
struct ActionRow {
    maneuver_id: i64,
    ordinal: i64,
    id: i64,
    duration_s: f64,
    q: f64,
    visits: u64,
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

/// Every primitive, in table order.
fn actions(db: &Connection<'_>) -> StoreResult<Vec<ActionRow>> {
    let mut out = Vec::new();
    let mut rows = db.query(c"SELECT id, maneuver_id, ordinal, duration_s, q, visits FROM primitives")?;
    while let Some(row) = rows.next()? {
        out.push(ActionRow {
            id: row.i64(0, "primitives.id")?,
            maneuver_id: row.i64(1, "primitives.maneuver_id")?,
            ordinal: row.i64(2, "primitives.ordinal")?,
            duration_s: row.f64(3, "primitives.duration_s")?,
            q: row.f64(4, "primitives.q")?,
            visits: row.i64(5, "primitives.visits")? as u64,
        });
    }
    Ok(out)
}

/// Gives each maneuver of `out` (sorted by id) its actions (sorted by
/// maneuver and ordinal).
fn attach(out: &mut [IndexedManeuver], actions: Vec<ActionRow>) -> StoreResult<()> {
    // Actions come maneuver by maneuver: try where the last one went first.
    let mut at = 0;
    for a in actions {
        if out.get(at).is_none_or(|m| m.id != a.maneuver_id) {
            at = out.binary_search_by_key(&a.maneuver_id, |m| m.id).map_err(|_| {
                StoreError::Corrupt(format!("primitive {} belongs to no maneuver ({})", a.id, a.maneuver_id))
            })?;
        }
        out[at]
            .actions
            .push(IndexedAction::without_profiles(a.id, a.duration_s, a.q, a.visits));
    }
    Ok(())
}
