//! The durable training queue. A worker *claims* a job — a queued one, or a
//! running one whose lease ran out because its worker died — and holds it
//! by renewing the lease; every result it writes checks that it still holds
//! the lease, in the same transaction as the result, so a job's maneuvers
//! land exactly once however often workers are replaced.

use super::maneuvers::{insert_maneuver, NewManeuver};
use super::rows::job_of;
use super::time::{now_ms, now_rfc3339};
use super::{Store, StoreResult};
use crate::index::IndexedManeuver;
use crate::model::{JobRecord, JobSpec, JobState};
use sqlx::Row;
use std::collections::BTreeSet;
use swoop_core::library::LearnedManeuver;

/// A job a worker holds.
#[derive(Debug, Clone)]
pub struct ClaimedJob {
    pub job: JobRecord,
    pub owner: String,
}

#[derive(Debug, Clone, Default)]
pub struct JobListFilter {
    pub state: Option<JobState>,
}

/// What writing one job result did.
#[derive(Debug)]
pub enum ItemCommit {
    /// Written; the maneuver as stored.
    Written(IndexedManeuver),
    /// Already there (written before a restart): nothing changed.
    AlreadyWritten,
    /// The worker no longer holds the job (its lease ran out and another
    /// worker took it, or it was canceled): nothing was written.
    LeaseLost,
}

impl Store {
    pub async fn create_job(&self, spec: &JobSpec) -> StoreResult<JobRecord> {
        let spec = serde_json::to_string(spec).expect("a job spec serialises");
        let row = sqlx::query("INSERT INTO jobs (spec, state, created_at) VALUES (?, 'queued', ?) RETURNING *")
            .bind(spec)
            .bind(now_rfc3339())
            .fetch_one(&self.write)
            .await?;
        job_of(&row)
    }

    pub async fn get_job(&self, id: i64) -> StoreResult<Option<JobRecord>> {
        sqlx::query("SELECT * FROM jobs WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.read)
            .await?
            .as_ref()
            .map(job_of)
            .transpose()
    }

    /// Newest first: jobs with id < `before_id`.
    pub async fn list_jobs(&self, filter: &JobListFilter, before_id: i64, limit: u32) -> StoreResult<Vec<JobRecord>> {
        sqlx::query("SELECT * FROM jobs WHERE id < ?1 AND (?2 IS NULL OR state = ?2) ORDER BY id DESC LIMIT ?3")
            .bind(before_id)
            .bind(filter.state.map(JobState::as_str))
            .bind(limit as i64)
            .fetch_all(&self.read)
            .await?
            .iter()
            .map(job_of)
            .collect()
    }

    pub async fn count_jobs_by_state(&self) -> StoreResult<Vec<(JobState, u64)>> {
        let rows = sqlx::query("SELECT state, COUNT(*) AS n FROM jobs GROUP BY state")
            .fetch_all(&self.read)
            .await?;
        let mut out: Vec<(JobState, u64)> = JobState::ALL.iter().map(|s| (*s, 0)).collect();
        for row in rows {
            let state: &str = row.try_get("state")?;
            if let Some(slot) = out.iter_mut().find(|(s, _)| s.as_str() == state) {
                slot.1 = row.try_get::<i64, _>("n")? as u64;
            }
        }
        Ok(out)
    }

    /// Ids of the jobs running now, oldest first.
    pub async fn running_job_ids(&self) -> StoreResult<Vec<i64>> {
        let rows = sqlx::query("SELECT id FROM jobs WHERE state = 'running' ORDER BY id")
            .fetch_all(&self.read)
            .await?;
        rows.iter().map(|r| Ok(r.try_get::<i64, _>("id")?)).collect()
    }

    /// How many jobs wait in the queue.
    pub async fn queued_job_count(&self) -> StoreResult<u64> {
        let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM jobs WHERE state = 'queued'")
            .fetch_one(&self.read)
            .await?;
        Ok(n as u64)
    }

    /// Take the oldest claimable job for `owner` for `lease_ms`.
    pub async fn claim_job(&self, owner: &str, lease_ms: i64) -> StoreResult<Option<ClaimedJob>> {
        let now = now_ms();
        let row = sqlx::query(
            "UPDATE jobs SET state = 'running', lease_owner = ?1, lease_expires_ms = ?2, attempts = attempts + 1, \
             started_at = COALESCE(started_at, ?3) \
             WHERE id = (SELECT id FROM jobs WHERE state = 'queued' OR (state = 'running' AND lease_expires_ms < ?4) \
                         ORDER BY id LIMIT 1) \
             RETURNING *",
        )
        .bind(owner)
        .bind(now + lease_ms)
        .bind(now_rfc3339())
        .bind(now)
        .fetch_optional(&self.write)
        .await?;
        row.as_ref().map(job_of).transpose().map(|j| {
            j.map(|job| ClaimedJob {
                job,
                owner: owner.into(),
            })
        })
    }

    /// Extend the lease; false if the worker no longer holds the job.
    pub async fn renew_lease(&self, job_id: i64, owner: &str, lease_ms: i64) -> StoreResult<bool> {
        let done =
            sqlx::query("UPDATE jobs SET lease_expires_ms = ? WHERE id = ? AND lease_owner = ? AND state = 'running'")
                .bind(now_ms() + lease_ms)
                .bind(job_id)
                .bind(owner)
                .execute(&self.write)
                .await?;
        Ok(done.rows_affected() == 1)
    }

    pub async fn set_job_totals(
        &self,
        job_id: i64,
        owner: &str,
        maneuvers_total: u32,
        episodes_total: u64,
    ) -> StoreResult<bool> {
        let done = sqlx::query(
            "UPDATE jobs SET maneuvers_total = ?, episodes_total = ? WHERE id = ? AND lease_owner = ? AND state = 'running'",
        )
        .bind(maneuvers_total as i64)
        .bind(episodes_total as i64)
        .bind(job_id)
        .bind(owner)
        .execute(&self.write)
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// The job items already written.
    pub async fn job_items_done(&self, job_id: i64) -> StoreResult<BTreeSet<u32>> {
        let items: Vec<i64> = sqlx::query_scalar("SELECT job_item FROM maneuvers WHERE job_id = ?")
            .bind(job_id)
            .fetch_all(&self.write)
            .await?;
        Ok(items.into_iter().map(|i| i as u32).collect())
    }

    /// Write one learned maneuver as item `item` of the job, with the job's
    /// progress, in one transaction, if `owner` still holds the job.
    pub async fn commit_job_item(
        &self,
        job_id: i64,
        owner: &str,
        item: u32,
        learned: &LearnedManeuver,
    ) -> StoreResult<ItemCommit> {
        let mut tx = self.write.begin().await?;
        let holds: Option<i64> =
            sqlx::query_scalar("SELECT id FROM jobs WHERE id = ? AND lease_owner = ? AND state = 'running'")
                .bind(job_id)
                .bind(owner)
                .fetch_optional(&mut *tx)
                .await?;
        if holds.is_none() {
            return Ok(ItemCommit::LeaseLost);
        }
        let new = NewManeuver {
            learned,
            job: Some((job_id, item)),
        };
        let Some(stored) = insert_maneuver(&mut tx, &new).await? else {
            return Ok(ItemCommit::AlreadyWritten);
        };
        sqlx::query(
            "UPDATE jobs SET maneuvers_done = maneuvers_done + 1, episodes_done = episodes_done + ?, \
             primitives_written = primitives_written + ? WHERE id = ?",
        )
        .bind(learned.episodes() as i64)
        .bind(learned.actions.len() as i64)
        .bind(job_id)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(ItemCommit::Written(stored))
    }

    /// End a held job in `state` (succeeded, failed or canceled).
    pub async fn finish_job(&self, job_id: i64, owner: &str, state: JobState, error: &str) -> StoreResult<bool> {
        let done = sqlx::query(
            "UPDATE jobs SET state = ?, error = ?, finished_at = ?, lease_owner = NULL, lease_expires_ms = NULL \
             WHERE id = ? AND lease_owner = ? AND state = 'running'",
        )
        .bind(state.as_str())
        .bind(error)
        .bind(now_rfc3339())
        .bind(job_id)
        .bind(owner)
        .execute(&self.write)
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Give a held job back to the queue (graceful shutdown): its written
    /// items stay, the next worker goes on from there.
    pub async fn release_job(&self, job_id: i64, owner: &str) -> StoreResult<bool> {
        let done = sqlx::query(
            "UPDATE jobs SET state = 'queued', lease_owner = NULL, lease_expires_ms = NULL \
             WHERE id = ? AND lease_owner = ? AND state = 'running'",
        )
        .bind(job_id)
        .bind(owner)
        .execute(&self.write)
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Cancel: a queued job ends at once; a running one is flagged and its
    /// worker stops after the current maneuver. `None` for an unknown id.
    pub async fn request_cancel(&self, job_id: i64) -> StoreResult<Option<JobRecord>> {
        let mut tx = self.write.begin().await?;
        sqlx::query(
            "UPDATE jobs SET state = 'canceled', cancel_requested = 1, finished_at = ?, lease_owner = NULL, \
             lease_expires_ms = NULL WHERE id = ? AND state = 'queued'",
        )
        .bind(now_rfc3339())
        .bind(job_id)
        .execute(&mut *tx)
        .await?;
        sqlx::query("UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND state = 'running'")
            .bind(job_id)
            .execute(&mut *tx)
            .await?;
        let row = sqlx::query("SELECT * FROM jobs WHERE id = ?")
            .bind(job_id)
            .fetch_optional(&mut *tx)
            .await?;
        tx.commit().await?;
        row.as_ref().map(job_of).transpose()
    }

    pub async fn cancel_requested(&self, job_id: i64) -> StoreResult<bool> {
        let flag: Option<i64> = sqlx::query_scalar("SELECT cancel_requested FROM jobs WHERE id = ?")
            .bind(job_id)
            .fetch_optional(&self.write)
            .await?;
        Ok(flag.unwrap_or(1) != 0)
    }
}
