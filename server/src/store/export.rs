//! The whole library read for an export in pages by id (keyset: `id > last
//! ORDER BY id LIMIT n`) inside one read transaction, so an export is one
//! consistent snapshot and never all in memory. Read through SQLite's C API
//! (`raw`) on a blocking thread, which also decodes the rows: sqlx's per-row
//! cost made this most of an export's time.

use super::raw::{read_in_snapshot, Connection, Row};
use super::rows::{profile_from_bytes, shape_from_bytes};
use super::{Store, StoreError, StoreResult};
use swoop_core::library::{ActionRecord, LearnedManeuver};
use swoop_core::maneuver::ManeuverState;
use swoop_core::primitive::Primitive;
use tokio::sync::mpsc;

/// One page of maneuvers in id order, their actions by ordinal, decoded.
pub type ExportPage = Vec<LearnedManeuver>;

impl Store {
    /// Sends every maneuver, `page_maneuvers` at a time by id, into `pages`
    /// from one snapshot; stops early (without error) when the receiver is
    /// dropped, and sends the error when a read fails.
    pub async fn export_pages(&self, page_maneuvers: u32, pages: mpsc::Sender<StoreResult<ExportPage>>) {
        let conn = match self.read.acquire().await {
            Ok(conn) => conn,
            Err(e) => {
                let _ = pages.send(Err(e.into())).await;
                return;
            }
        };
        let sender = pages.clone();
        if let Err(e) = read_in_snapshot(conn, move |db| send_pages(db, page_maneuvers, &sender)).await {
            let _ = pages.send(Err(e)).await;
        }
    }
}

fn send_pages(
    db: &Connection<'_>,
    page_maneuvers: u32,
    pages: &mpsc::Sender<StoreResult<ExportPage>>,
) -> StoreResult<()> {
    let mut maneuvers = db.query(
        c"SELECT id, label, entry_speed_mps, shape_m, nominal_duration_s FROM maneuvers \
          WHERE id > ?1 ORDER BY id LIMIT ?2",
    )?;
    let mut primitives = db.query(
        c"SELECT maneuver_id, duration_s, roll_rad, pitch_rad, yaw_rate_radps, q, visits, id FROM primitives \
          WHERE maneuver_id >= ?1 AND maneuver_id <= ?2 ORDER BY maneuver_id, ordinal",
    )?;
    let mut last_id = 0i64;
    loop {
        maneuvers.bind_i64(1, last_id)?;
        maneuvers.bind_i64(2, i64::from(page_maneuvers))?;
        let mut page: Vec<(i64, LearnedManeuver)> = Vec::with_capacity(page_maneuvers as usize);
        while let Some(row) = maneuvers.next()? {
            page.push(maneuver_of(&row)?);
        }
        maneuvers.reset()?;
        let (Some(&(first_id, _)), Some(&(last, _))) = (page.first(), page.last()) else {
            break;
        };
        last_id = last;
        primitives.bind_i64(1, first_id)?;
        primitives.bind_i64(2, last_id)?;
        // Both lists are sorted by maneuver id: merge.
        let mut at = 0;
        while let Some(row) = primitives.next()? {
            let maneuver_id = row.i64(0, "primitives.maneuver_id")?;
            while at < page.len() && page[at].0 < maneuver_id {
                at += 1;
            }
            let Some((_, m)) = page.get_mut(at).filter(|(id, _)| *id == maneuver_id) else {
                return Err(StoreError::Corrupt(format!(
                    "primitive {} belongs to no maneuver ({maneuver_id})",
                    row.i64(7, "primitives.id")?
                )));
            };
            m.actions.push(action_of(&row)?);
        }
        primitives.reset()?;
        let full = page.len() as u32 == page_maneuvers;
        let page: ExportPage = page.into_iter().map(|(_, m)| m).collect();
        if pages.blocking_send(Ok(page)).is_err() || !full {
            break;
        }
    }
    Ok(())
}

fn maneuver_of(row: &Row<'_>) -> StoreResult<(i64, LearnedManeuver)> {
    let label = std::str::from_utf8(row.text(1, "maneuvers.label")?)
        .map_err(|e| StoreError::Corrupt(format!("column `maneuvers.label` is not UTF-8: {e}")))?;
    Ok((
        row.i64(0, "maneuvers.id")?,
        LearnedManeuver {
            label: label.to_owned(),
            state: ManeuverState {
                entry_speed_mps: row.f64(2, "maneuvers.entry_speed_mps")?,
                shape_m: shape_from_bytes(row.text(3, "maneuvers.shape_m")?)?,
            },
            nominal_duration_s: row.f64(4, "maneuvers.nominal_duration_s")?,
            actions: Vec::new(),
        },
    ))
}

pub(super) fn action_of(row: &Row<'_>) -> StoreResult<ActionRecord> {
    Ok(ActionRecord {
        primitive: Primitive {
            duration_s: row.f64(1, "primitives.duration_s")?,
            roll_rad: profile_from_bytes(row.text(2, "primitives.roll_rad")?)?,
            pitch_rad: profile_from_bytes(row.text(3, "primitives.pitch_rad")?)?,
            yaw_rate_radps: profile_from_bytes(row.text(4, "primitives.yaw_rate_radps")?)?,
        },
        q: row.f64(5, "primitives.q")?,
        visits: row.i64(6, "primitives.visits")? as u64,
    })
}
