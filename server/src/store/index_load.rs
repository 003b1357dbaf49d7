//! What the in-memory index is built from at start: every maneuver's id,
//! state and nominal duration with its actions' ids, durations, Q and
//! visits, the two tables read at once through SQLite's C API (`raw`:
//! sqlx's per-row cost made this 10–16 s at a million maneuvers), into
//! columns (`LoadedLibrary`). Labels and profiles are left in the store
//! (the index answers by id).

use super::raw::{read_in_snapshot, Connection};
use super::rows::shape_from_bytes;
use super::{Store, StoreError, StoreResult};
use crate::index::{LoadedAction, LoadedLibrary, LoadedManeuver};
use swoop_core::maneuver::ManeuverState;

impl Store {
    /// Every maneuver as the index takes it, by id, its actions by ordinal.
    ///
    /// The two tables are read at once, each in its own snapshot on its own
    /// connection and blocking thread (the start's load is most of its
    /// wait). Two snapshots give one library because a maneuver and its
    /// primitives are only ever written and deleted together under the
    /// application's library write lock, which every caller holds or comes
    /// before (the start); what may land between the reads is a Q update,
    /// which changes a primitive's numbers only.
    pub async fn load_for_index(&self) -> StoreResult<LoadedLibrary> {
        let (for_maneuvers, for_actions) = (self.read.acquire().await?, self.read.acquire().await?);
        let (maneuvers, (owners, actions)) = tokio::try_join!(
            read_in_snapshot(for_maneuvers, maneuvers),
            read_in_snapshot(for_actions, actions),
        )?;
        LoadedLibrary::new(maneuvers, &owners, actions).map_err(|orphan| {
            StoreError::Corrupt(format!(
                "primitive {} belongs to no maneuver ({})",
                orphan.primitive_id, orphan.maneuver_id
            ))
        })
    }
}

/// A primitive as the index needs it, with its place: whose and which.
struct ActionRow {
    maneuver_id: i64,
    ordinal: i64,
    action: LoadedAction,
}

fn maneuvers(db: &Connection<'_>) -> StoreResult<Vec<LoadedManeuver>> {
    let mut out = Vec::new();
    let mut rows = db.query(c"SELECT id, entry_speed_mps, shape_m, nominal_duration_s FROM maneuvers ORDER BY id")?;
    while let Some(row) = rows.next()? {
        out.push(LoadedManeuver {
            id: row.i64(0, "maneuvers.id")?,
            state: ManeuverState {
                entry_speed_mps: row.f64(1, "maneuvers.entry_speed_mps")?,
                shape_m: shape_from_bytes(row.text(2, "maneuvers.shape_m")?)?,
            },
            nominal_duration_s: row.f64(3, "maneuvers.nominal_duration_s")?,
        });
    }
    Ok(out)
}

/// Every primitive grouped by maneuver, by ordinal: each one's maneuver
/// id, and the actions.
fn actions(db: &Connection<'_>) -> StoreResult<(Vec<i64>, Vec<LoadedAction>)> {
    let mut rows_out = Vec::new();
    let mut rows = db.query(c"SELECT id, maneuver_id, ordinal, duration_s, q, visits FROM primitives")?;
    while let Some(row) = rows.next()? {
        rows_out.push(ActionRow {
            maneuver_id: row.i64(1, "primitives.maneuver_id")?,
            ordinal: row.i64(2, "primitives.ordinal")?,
            action: LoadedAction {
                primitive_id: row.i64(0, "primitives.id")?,
                duration_s: row.f64(3, "primitives.duration_s")?,
                q: row.f64(4, "primitives.q")?,
                visits: row.i64(5, "primitives.visits")? as u64,
            },
        });
    }
    // Table order is the order primitives were written, maneuver by
    // maneuver and by ordinal, unless a maneuver got an action later.
    if !rows_out.is_sorted_by_key(|a| (a.maneuver_id, a.ordinal)) {
        rows_out.sort_unstable_by_key(|a| (a.maneuver_id, a.ordinal));
    }
    Ok(rows_out.into_iter().map(|a| (a.maneuver_id, a.action)).unzip())
}
