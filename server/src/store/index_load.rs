//! What the in-memory index is built from at start: every maneuver's id,
//! state and nominal duration with its actions' ids, durations, Q and
//! visits, read row by row from one snapshot. Labels and profiles are left
//! in the store (the index answers by id), so a million maneuvers load in
//! seconds without holding their text.

use super::rows::state_of;
use super::{Store, StoreError, StoreResult};
use crate::index::{IndexedAction, IndexedManeuver};
use futures::TryStreamExt;
use sqlx::Row;

impl Store {
    /// Every maneuver as the index takes it (`IndexedManeuver::without_details`), by id.
    pub async fn load_for_index(&self) -> StoreResult<Vec<IndexedManeuver>> {
        // One read transaction, so both lists come from the same snapshot.
        let mut snapshot = self.read.begin().await?;
        let mut out: Vec<IndexedManeuver> = Vec::new();
        {
            let mut rows =
                sqlx::query("SELECT id, entry_speed_mps, shape_m, nominal_duration_s FROM maneuvers ORDER BY id")
                    .fetch(&mut *snapshot);
            while let Some(row) = rows.try_next().await? {
                out.push(IndexedManeuver {
                    id: row.try_get("id")?,
                    label: String::new(),
                    state: state_of(&row)?,
                    nominal_duration_s: row.try_get("nominal_duration_s")?,
                    actions: Vec::new(),
                });
            }
        }
        {
            let mut rows = sqlx::query(
                "SELECT id, maneuver_id, duration_s, q, visits FROM primitives ORDER BY maneuver_id, ordinal",
            )
            .fetch(&mut *snapshot);
            // Both lists are sorted by maneuver id: merge.
            let mut at = 0;
            while let Some(row) = rows.try_next().await? {
                let (id, maneuver_id): (i64, i64) = (row.try_get("id")?, row.try_get("maneuver_id")?);
                while at < out.len() && out[at].id < maneuver_id {
                    at += 1;
                }
                let Some(m) = out.get_mut(at).filter(|m| m.id == maneuver_id) else {
                    return Err(StoreError::Corrupt(format!(
                        "primitive {id} belongs to no maneuver ({maneuver_id})"
                    )));
                };
                m.actions.push(IndexedAction::without_profiles(
                    id,
                    row.try_get("duration_s")?,
                    row.try_get("q")?,
                    row.try_get::<i64, _>("visits")? as u64,
                ));
            }
        }
        snapshot.commit().await?;
        Ok(out)
    }
}
