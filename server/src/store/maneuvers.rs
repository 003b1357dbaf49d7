//! Maneuvers and their primitives: writes (import, a training job's result,
//! a reported outcome) and the reads behind the library endpoints.

use super::import::ImportBatch;
use super::rows::{primitive_of, profile_to_text, shape_to_text, state_of};
use super::time::now_rfc3339;
use super::{Store, StoreError, StoreResult};
use crate::index::{IndexedAction, IndexedManeuver};
use crate::model::{LibraryStats, ManeuverRecord, PrimitiveRecord, Range, ReportedOutcome};
use sqlx::sqlite::SqliteRow;
use sqlx::{AssertSqlSafe, Row, Sqlite, Transaction};
use swoop_core::library::Library;
use swoop_core::library::{ActionRecord, LearnedManeuver};

/// A maneuver to write, and the job item it is the result of (if any).
pub struct NewManeuver<'a> {
    pub learned: &'a LearnedManeuver,
    pub job: Option<(i64, u32)>,
}

/// Filters of a maneuver listing; ranges are inclusive.
#[derive(Debug, Clone, Default)]
pub struct ManeuverFilter {
    pub entry_speed_mps: Range,
    pub turn_angle_deg: Range,
    pub altitude_change_m: Range,
    pub job_id: Option<i64>,
}

const MANEUVER_COLUMNS: &str = "m.id, m.label, m.entry_speed_mps, m.shape_m, m.nominal_duration_s, \
     m.turn_angle_deg, m.altitude_change_m, m.job_id, \
     (SELECT COUNT(*) FROM primitives p WHERE p.maneuver_id = m.id) AS primitive_count, \
     (SELECT MAX(q) FROM primitives p WHERE p.maneuver_id = m.id) AS best_q";

fn maneuver_of(row: &SqliteRow) -> StoreResult<ManeuverRecord> {
    Ok(ManeuverRecord {
        id: row.try_get("id")?,
        label: row.try_get("label")?,
        state: state_of(row)?,
        nominal_duration_s: row.try_get("nominal_duration_s")?,
        turn_angle_deg: row.try_get("turn_angle_deg")?,
        altitude_change_m: row.try_get("altitude_change_m")?,
        job_id: row.try_get("job_id")?,
        primitive_count: row.try_get::<i64, _>("primitive_count")? as u32,
        best_q: row.try_get("best_q")?,
        primitives: Vec::new(),
    })
}

/// Insert one maneuver with its actions; `None` if the job item was already
/// written (its primitives are then not written again).
pub(super) async fn insert_maneuver(
    tx: &mut Transaction<'_, Sqlite>,
    new: &NewManeuver<'_>,
) -> StoreResult<Option<IndexedManeuver>> {
    let m = new.learned;
    let angle = m.state.turn_angle_deg();
    let climb = m.state.altitude_change_m();
    let id: Option<i64> = sqlx::query_scalar(
        "INSERT INTO maneuvers (label, entry_speed_mps, shape_m, nominal_duration_s, turn_angle_deg, \
         altitude_change_m, job_id, job_item, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) \
         ON CONFLICT (job_id, job_item) WHERE job_id IS NOT NULL DO NOTHING RETURNING id",
    )
    .bind(&m.label)
    .bind(m.state.entry_speed_mps)
    .bind(shape_to_text(&m.state.shape_m))
    .bind(m.nominal_duration_s)
    .bind(angle)
    .bind(climb)
    .bind(new.job.map(|(j, _)| j))
    .bind(new.job.map(|(_, i)| i as i64))
    .bind(now_rfc3339())
    .fetch_optional(&mut **tx)
    .await?;
    let Some(id) = id else { return Ok(None) };
    sqlx::query(
        "INSERT INTO maneuver_space (id, min_speed_mps, max_speed_mps, min_angle_deg, max_angle_deg, \
         min_climb_m, max_climb_m) VALUES (?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(id)
    .bind(m.state.entry_speed_mps)
    .bind(m.state.entry_speed_mps)
    .bind(angle)
    .bind(angle)
    .bind(climb)
    .bind(climb)
    .execute(&mut **tx)
    .await?;
    let mut actions = Vec::with_capacity(m.actions.len());
    for (ordinal, a) in m.actions.iter().enumerate() {
        let pid: i64 = sqlx::query_scalar(
            "INSERT INTO primitives (maneuver_id, ordinal, duration_s, roll_rad, pitch_rad, yaw_rate_radps, q, visits) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
        )
        .bind(id)
        .bind(ordinal as i64)
        .bind(a.primitive.duration_s)
        .bind(profile_to_text(&a.primitive.roll_rad))
        .bind(profile_to_text(&a.primitive.pitch_rad))
        .bind(profile_to_text(&a.primitive.yaw_rate_radps))
        .bind(a.q)
        .bind(a.visits as i64)
        .fetch_one(&mut **tx)
        .await?;
        actions.push(IndexedAction {
            primitive_id: pid,
            primitive: a.primitive.clone(),
            q: a.q,
            visits: a.visits,
        });
    }
    Ok(Some(IndexedManeuver {
        id,
        label: m.label.clone(),
        state: m.state.clone(),
        nominal_duration_s: m.nominal_duration_s,
        actions,
    }))
}

/// What an import did with each of a file's maneuvers.
#[derive(Debug, Default)]
pub struct Imported {
    /// The maneuvers written, with the ids they were given.
    pub stored: Vec<IndexedManeuver>,
    /// Per maneuver of the file, in file order: its id in the store (for a
    /// duplicate, the id of the stored maneuver it duplicates).
    pub ids: Vec<i64>,
    /// Positions in the file of the maneuvers skipped because the store
    /// already held them.
    pub duplicates: Vec<usize>,
}

impl Store {
    /// Add a library file's maneuvers (after deleting every stored one, with
    /// `replace`), in one transaction: all of it lands or none.
    ///
    /// Without `replace`, a maneuver the store already held before this
    /// import (the same label and, exactly, the same state) is skipped, so
    /// importing a file twice changes nothing and the stored copy keeps the
    /// Q values it has learned since. The file itself is stored as it is:
    /// distinct turns of one course can share a state, and a library's own
    /// repeats are its content.
    pub async fn import(&self, library: &Library, replace: bool) -> StoreResult<Imported> {
        let written = async {
            let mut tx = self.begin_import(replace).await?;
            let written = tx.write(ImportBatch::new(library.maneuvers.clone())).await?;
            tx.commit().await?;
            Ok::<_, StoreError>(written)
        }
        .await;
        self.end_import().await?;
        let written = written?;
        Ok(Imported {
            duplicates: written.duplicates,
            ids: written.ids,
            stored: written.stored,
        })
    }

    pub async fn get_maneuver(&self, id: i64) -> StoreResult<Option<ManeuverRecord>> {
        let sql = format!("SELECT {MANEUVER_COLUMNS} FROM maneuvers m WHERE m.id = ?");
        let Some(row) = sqlx::query(AssertSqlSafe(sql))
            .bind(id)
            .fetch_optional(&self.read)
            .await?
        else {
            return Ok(None);
        };
        let mut m = maneuver_of(&row)?;
        m.primitives = sqlx::query("SELECT * FROM primitives WHERE maneuver_id = ? ORDER BY ordinal")
            .bind(id)
            .fetch_all(&self.read)
            .await?
            .iter()
            .map(primitive_of)
            .collect::<StoreResult<_>>()?;
        Ok(Some(m))
    }

    /// Maneuvers with id > `after_id` matching `filter`, by id. The ranges
    /// go to the R*Tree (whose 32-bit bounds are rounded outward, so it
    /// never misses a row) and are then applied exactly to the stored values;
    /// while an import's R*Tree rows are still being filled in, to the
    /// stored values alone.
    pub async fn list_maneuvers(
        &self,
        filter: &ManeuverFilter,
        after_id: i64,
        limit: u32,
    ) -> StoreResult<Vec<ManeuverRecord>> {
        let mut sql = format!("SELECT {MANEUVER_COLUMNS} FROM maneuvers m");
        let mut conditions = vec!["m.id > ?".to_string()];
        let mut binds: Vec<f64> = Vec::new();
        let ranges = [
            (&filter.entry_speed_mps, "speed_mps", "entry_speed_mps"),
            (&filter.turn_angle_deg, "angle_deg", "turn_angle_deg"),
            (&filter.altitude_change_m, "climb_m", "altitude_change_m"),
        ];
        let use_space = ranges.iter().any(|(r, _, _)| r.min.is_some() || r.max.is_some()) && !self.space_pending();
        if use_space {
            sql.push_str(" JOIN maneuver_space s ON s.id = m.id");
        }
        for (range, space, column) in ranges {
            if let Some(lo) = range.min {
                if use_space {
                    conditions.push(format!("s.max_{space} >= ?"));
                    binds.push(lo);
                }
                conditions.push(format!("m.{column} >= ?"));
                binds.push(lo);
            }
            if let Some(hi) = range.max {
                if use_space {
                    conditions.push(format!("s.min_{space} <= ?"));
                    binds.push(hi);
                }
                conditions.push(format!("m.{column} <= ?"));
                binds.push(hi);
            }
        }
        if filter.job_id.is_some() {
            conditions.push("m.job_id = ?".into());
        }
        sql.push_str(&format!(" WHERE {} ORDER BY m.id LIMIT ?", conditions.join(" AND ")));
        let mut query = sqlx::query(AssertSqlSafe(sql)).bind(after_id);
        for b in binds {
            query = query.bind(b);
        }
        if let Some(job) = filter.job_id {
            query = query.bind(job);
        }
        query
            .bind(limit as i64)
            .fetch_all(&self.read)
            .await?
            .iter()
            .map(maneuver_of)
            .collect()
    }

    pub async fn get_primitive(&self, id: i64) -> StoreResult<Option<PrimitiveRecord>> {
        sqlx::query("SELECT * FROM primitives WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.read)
            .await?
            .as_ref()
            .map(primitive_of)
            .transpose()
    }

    pub async fn list_primitives(
        &self,
        maneuver_id: Option<i64>,
        q: Range,
        after_id: i64,
        limit: u32,
    ) -> StoreResult<Vec<PrimitiveRecord>> {
        sqlx::query(
            "SELECT * FROM primitives WHERE id > ?1 AND (?2 IS NULL OR maneuver_id = ?2) \
             AND (?3 IS NULL OR q >= ?3) AND (?4 IS NULL OR q <= ?4) ORDER BY id LIMIT ?5",
        )
        .bind(after_id)
        .bind(maneuver_id)
        .bind(q.min)
        .bind(q.max)
        .bind(limit as i64)
        .fetch_all(&self.read)
        .await?
        .iter()
        .map(primitive_of)
        .collect()
    }

    pub async fn maneuver_exists(&self, id: i64) -> StoreResult<bool> {
        Ok(
            sqlx::query_scalar::<_, i64>("SELECT COUNT(*) FROM maneuvers WHERE id = ?")
                .bind(id)
                .fetch_one(&self.read)
                .await?
                > 0,
        )
    }

    pub async fn stats(&self) -> StoreResult<LibraryStats> {
        let row = sqlx::query(
            "SELECT COUNT(*) AS n, MIN(entry_speed_mps) AS u0, MAX(entry_speed_mps) AS u1, \
             MIN(turn_angle_deg) AS a0, MAX(turn_angle_deg) AS a1, \
             MIN(altitude_change_m) AS z0, MAX(altitude_change_m) AS z1 FROM maneuvers",
        )
        .fetch_one(&self.read)
        .await?;
        let prims = sqlx::query(
            // Visits summed in two 32-bit halves, so a library of huge
            // counts cannot overflow SQLite's 64-bit SUM.
            "SELECT COUNT(*) AS n, COALESCE(SUM(visits >> 32), 0) AS visits_hi, \
             COALESCE(SUM(visits & 4294967295), 0) AS visits_lo, \
             COUNT(DISTINCT CASE WHEN q > 0 THEN maneuver_id END) AS confident FROM primitives",
        )
        .fetch_one(&self.read)
        .await?;
        let range = |lo: &str, hi: &str| -> StoreResult<Range> {
            Ok(Range {
                min: row.try_get(lo)?,
                max: row.try_get(hi)?,
            })
        };
        Ok(LibraryStats {
            maneuvers: row.try_get::<i64, _>("n")? as u64,
            primitives: prims.try_get::<i64, _>("n")? as u64,
            confident_maneuvers: prims.try_get::<i64, _>("confident")? as u64,
            total_visits: {
                let hi = prims.try_get::<i64, _>("visits_hi")? as i128;
                let lo = prims.try_get::<i64, _>("visits_lo")? as i128;
                u64::try_from((hi << 32) + lo).unwrap_or(u64::MAX)
            },
            entry_speed_mps: range("u0", "u1")?,
            turn_angle_deg: range("a0", "a1")?,
            altitude_change_m: range("z0", "z1")?,
            index_maneuvers: 0,
        })
    }

    /// Every maneuver with its actions, by id (actions by ordinal): what the
    /// in-memory index is built from.
    pub async fn load_all(&self) -> StoreResult<Vec<IndexedManeuver>> {
        // One read transaction, so both lists come from the same snapshot: a
        // maneuver written between the two reads would otherwise leave its
        // primitives without their maneuver.
        let mut snapshot = self.read.begin().await?;
        let maneuvers =
            sqlx::query("SELECT id, label, entry_speed_mps, shape_m, nominal_duration_s FROM maneuvers ORDER BY id")
                .fetch_all(&mut *snapshot)
                .await?;
        let primitives = sqlx::query("SELECT * FROM primitives ORDER BY maneuver_id, ordinal")
            .fetch_all(&mut *snapshot)
            .await?;
        snapshot.commit().await?;
        let mut out: Vec<IndexedManeuver> = Vec::with_capacity(maneuvers.len());
        for row in &maneuvers {
            out.push(IndexedManeuver {
                id: row.try_get("id")?,
                label: row.try_get("label")?,
                state: state_of(row)?,
                nominal_duration_s: row.try_get("nominal_duration_s")?,
                actions: Vec::new(),
            });
        }
        // Both lists are sorted by maneuver id: merge.
        let mut at = 0;
        for row in &primitives {
            let p = primitive_of(row)?;
            while at < out.len() && out[at].id < p.maneuver_id {
                at += 1;
            }
            let Some(m) = out.get_mut(at).filter(|m| m.id == p.maneuver_id) else {
                return Err(StoreError::Corrupt(format!(
                    "primitive {} belongs to no maneuver ({})",
                    p.id, p.maneuver_id
                )));
            };
            m.actions.push(IndexedAction {
                primitive_id: p.id,
                primitive: p.primitive,
                q: p.q,
                visits: p.visits,
            });
        }
        Ok(out)
    }

    /// The whole library in file form, maneuvers by id.
    pub async fn export(&self) -> StoreResult<Library> {
        let all = self.load_all().await?;
        Ok(Library {
            maneuvers: all.into_iter().map(learned_of).collect(),
        })
    }

    /// The maneuvers a job wrote, by job item: a job's library so far.
    pub async fn job_results(&self, job_id: i64) -> StoreResult<Vec<(u32, LearnedManeuver)>> {
        let ids: Vec<(i64, i64)> =
            sqlx::query_as("SELECT id, job_item FROM maneuvers WHERE job_id = ? ORDER BY job_item")
                .bind(job_id)
                .fetch_all(&self.read)
                .await?;
        let mut out = Vec::with_capacity(ids.len());
        for (id, item) in ids {
            let m = self
                .get_maneuver(id)
                .await?
                .ok_or_else(|| StoreError::Corrupt(format!("maneuver {id} vanished")))?;
            out.push((
                item as u32,
                LearnedManeuver {
                    label: m.label,
                    state: m.state,
                    nominal_duration_s: m.nominal_duration_s,
                    actions: m
                        .primitives
                        .into_iter()
                        .map(|p| ActionRecord {
                            primitive: p.primitive,
                            q: p.q,
                            visits: p.visits,
                        })
                        .collect(),
                },
            ));
        }
        Ok(out)
    }

    /// Eq (7) for one more observed reward of a primitive, once per key: the
    /// key's row and the new Q commit in one transaction, so a retried
    /// report can never count twice, even across a crash.
    pub async fn report_outcome(&self, report: &ReportedOutcome) -> StoreResult<OutcomeStored> {
        let mut tx = self.write.begin().await?;
        if let Some(key) = &report.key {
            let previous = sqlx::query(
                "SELECT primitive_id, reward FROM outcome_reports WHERE vehicle_id = ? AND flight_id = ? AND turn = ?",
            )
            .bind(&key.vehicle_id)
            .bind(&key.flight_id)
            .bind(key.turn as i64)
            .fetch_optional(&mut *tx)
            .await?;
            if let Some(row) = previous {
                let primitive_id: i64 = row.try_get("primitive_id")?;
                let reward: f64 = row.try_get("reward")?;
                if primitive_id != report.primitive_id || reward.to_bits() != report.reward.to_bits() {
                    return Ok(OutcomeStored::KeyReused { primitive_id, reward });
                }
                let current = sqlx::query("SELECT * FROM primitives WHERE id = ?")
                    .bind(primitive_id)
                    .fetch_optional(&mut *tx)
                    .await?;
                return Ok(match current {
                    Some(row) => OutcomeStored::Repeated(primitive_of(&row)?),
                    None => OutcomeStored::NotFound,
                });
            }
        }
        let Some(row) = sqlx::query("SELECT * FROM primitives WHERE id = ?")
            .bind(report.primitive_id)
            .fetch_optional(&mut *tx)
            .await?
        else {
            return Ok(OutcomeStored::NotFound);
        };
        let mut p = primitive_of(&row)?;
        let mut record = ActionRecord {
            primitive: p.primitive.clone(),
            q: p.q,
            visits: p.visits,
        };
        record.update(report.reward);
        sqlx::query("UPDATE primitives SET q = ?, visits = ? WHERE id = ?")
            .bind(record.q)
            .bind(record.visits as i64)
            .bind(report.primitive_id)
            .execute(&mut *tx)
            .await?;
        if let Some(key) = &report.key {
            let m = report.measure.as_ref();
            sqlx::query(
                "INSERT INTO outcome_reports (vehicle_id, flight_id, turn, primitive_id, reward, time_s, \
                 mean_deviation_m, goal_deviation_m, crashed, reported_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            )
            .bind(&key.vehicle_id)
            .bind(&key.flight_id)
            .bind(key.turn as i64)
            .bind(report.primitive_id)
            .bind(report.reward)
            .bind(m.map(|m| m.time_s))
            .bind(m.map(|m| m.mean_deviation_m))
            .bind(m.map(|m| m.goal_deviation_m))
            .bind(m.map(|m| m.crashed))
            .bind(now_rfc3339())
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        p.q = record.q;
        p.visits = record.visits;
        Ok(OutcomeStored::Counted(p))
    }

    /// How many outcome reports the store has counted (with a key).
    pub async fn outcome_report_count(&self) -> StoreResult<u64> {
        let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM outcome_reports")
            .fetch_one(&self.read)
            .await?;
        Ok(n as u64)
    }
}

/// What became of an outcome report.
#[derive(Debug, Clone, PartialEq)]
pub enum OutcomeStored {
    /// Folded into the primitive's Q: the primitive after it.
    Counted(PrimitiveRecord),
    /// A retry of a report counted before: the primitive as it stands.
    Repeated(PrimitiveRecord),
    /// The key was counted before for another primitive or reward.
    KeyReused {
        primitive_id: i64,
        reward: f64,
    },
    NotFound,
}

fn learned_of(m: IndexedManeuver) -> LearnedManeuver {
    LearnedManeuver {
        label: m.label,
        state: m.state,
        nominal_duration_s: m.nominal_duration_s,
        actions: m
            .actions
            .into_iter()
            .map(|a| ActionRecord {
                primitive: a.primitive,
                q: a.q,
                visits: a.visits,
            })
            .collect(),
    }
}
