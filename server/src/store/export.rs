//! The whole library read for an export in pages by id (keyset: `id > last
//! ORDER BY id LIMIT n`) inside one read transaction, so an export is one
//! consistent snapshot and never all in memory.

use super::rows::{primitive_of, state_of};
use super::{Store, StoreError, StoreResult};
use sqlx::sqlite::SqliteRow;
use sqlx::Row;
use swoop_core::library::{ActionRecord, LearnedManeuver};
use tokio::sync::mpsc;

/// One page of maneuvers with their primitives, as rows: decoding them is
/// CPU work for the thread that writes the file, not the task that reads.
pub struct ExportPage {
    maneuvers: Vec<SqliteRow>,
    primitives: Vec<SqliteRow>,
}

impl ExportPage {
    /// The page's maneuvers in id order, actions by ordinal.
    pub fn decode(self) -> StoreResult<Vec<LearnedManeuver>> {
        let mut out: Vec<(i64, LearnedManeuver)> = Vec::with_capacity(self.maneuvers.len());
        for row in &self.maneuvers {
            out.push((
                row.try_get("id")?,
                LearnedManeuver {
                    label: row.try_get("label")?,
                    state: state_of(row)?,
                    nominal_duration_s: row.try_get("nominal_duration_s")?,
                    actions: Vec::new(),
                },
            ));
        }
        // Both lists are sorted by maneuver id: merge.
        let mut at = 0;
        for row in &self.primitives {
            let p = primitive_of(row)?;
            while at < out.len() && out[at].0 < p.maneuver_id {
                at += 1;
            }
            let Some((_, m)) = out.get_mut(at).filter(|(id, _)| *id == p.maneuver_id) else {
                return Err(StoreError::Corrupt(format!(
                    "primitive {} belongs to no maneuver ({})",
                    p.id, p.maneuver_id
                )));
            };
            m.actions.push(ActionRecord {
                primitive: p.primitive,
                q: p.q,
                visits: p.visits,
            });
        }
        Ok(out.into_iter().map(|(_, m)| m).collect())
    }
}

impl Store {
    /// Sends every maneuver, `page_maneuvers` at a time by id, into `pages`
    /// from one snapshot; stops early (without error) when the receiver is
    /// dropped, and sends the error when a read fails.
    pub async fn export_pages(&self, page_maneuvers: u32, pages: mpsc::Sender<StoreResult<ExportPage>>) {
        if let Err(e) = self.send_pages(page_maneuvers, &pages).await {
            let _ = pages.send(Err(e)).await;
        }
    }

    async fn send_pages(&self, page_maneuvers: u32, pages: &mpsc::Sender<StoreResult<ExportPage>>) -> StoreResult<()> {
        let mut snapshot = self.read.begin().await?;
        let mut last_id = 0i64;
        loop {
            let maneuvers = sqlx::query(
                "SELECT id, label, entry_speed_mps, shape_m, nominal_duration_s FROM maneuvers \
                 WHERE id > ? ORDER BY id LIMIT ?",
            )
            .bind(last_id)
            .bind(page_maneuvers as i64)
            .fetch_all(&mut *snapshot)
            .await?;
            let (Some(first), Some(last)) = (maneuvers.first(), maneuvers.last()) else {
                break;
            };
            let first_id: i64 = first.try_get("id")?;
            last_id = last.try_get("id")?;
            let primitives = sqlx::query(
                "SELECT * FROM primitives WHERE maneuver_id >= ? AND maneuver_id <= ? ORDER BY maneuver_id, ordinal",
            )
            .bind(first_id)
            .bind(last_id)
            .fetch_all(&mut *snapshot)
            .await?;
            let full = maneuvers.len() as u32 == page_maneuvers;
            if pages.send(Ok(ExportPage { maneuvers, primitives })).await.is_err() {
                break;
            }
            if !full {
                break;
            }
        }
        snapshot.commit().await?;
        Ok(())
    }
}
