//! Library operations: the confidence switch, browsing, import/export and
//! fleet outcomes.

use super::input::{
    self, id, page, BatchLookupInput, ClosureInput, ImportInput, ListManeuversInput, ListPrimitivesInput, LookupInput,
    ReportOutcomeInput, MAX_ALTERNATIVES, MAX_BATCH_LOOKUPS,
};
use super::{App, AppError, AppResult};
use crate::index::Lookup;
use crate::metrics::Gauges;
use crate::model::{LibraryStats, ManeuverRecord, OutcomeReceipt, Page, PrimitiveRecord};
use crate::store::{ManeuverFilter, OutcomeStored};
use std::sync::Arc;
use std::time::Duration;

/// How long an outcome report waits for the library's other writes: far
/// longer than a job's results or another report take to write, far
/// shorter than an import of a large library.
const REPORT_WAIT: Duration = Duration::from_secs(2);

/// The switch's answer for one state (eq 14), with what explains it: the
/// index's own answer.
pub type LookupAnswer = Lookup;

fn next_token<T>(items: &[T], limit: u32, id_of: impl Fn(&T) -> i64) -> String {
    match items.last() {
        Some(last) if items.len() as u32 == limit => id_of(last).to_string(),
        _ => String::new(),
    }
}

/// What an import stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImportSummary {
    /// Maneuvers stored (the file's, less its duplicates).
    pub maneuvers: u64,
    /// Primitives those maneuvers carry.
    pub primitives: u64,
    /// Maneuvers skipped: the library already held them (same label and state).
    pub duplicates: u64,
    /// Per maneuver of the file, in file order: its id (a duplicate's is the id it duplicates).
    pub maneuver_ids: Vec<i64>,
}

impl App {
    pub async fn lookup(&self, req: &LookupInput) -> AppResult<LookupAnswer> {
        self.serving.note_request();
        let state = input::required("state", req.state.as_ref())?.parse("state")?;
        let closure = ClosureInput::parse(req.closure.as_ref(), "closure")?;
        let alternatives = req.alternatives.unwrap_or(0);
        if alternatives > MAX_ALTERNATIVES {
            return Err(AppError::invalid(
                "alternatives",
                format!("at most {MAX_ALTERNATIVES} per lookup, got {alternatives}"),
            ));
        }
        let mut answer = [self.index.lookup_ranked(&state, &closure, alternatives as usize)];
        self.fill_details(&mut answer).await?;
        let [answer] = answer;
        self.metrics
            .observe_lookups(answer.confident as u64, (!answer.confident) as u64);
        Ok(answer)
    }

    /// Many states at once: the lookups run on the blocking pool (a 10,000-
    /// state batch is milliseconds of CPU the async threads must not spend).
    pub async fn batch_lookup(self: &Arc<Self>, req: &BatchLookupInput) -> AppResult<Vec<LookupAnswer>> {
        self.serving.note_request();
        if req.states.is_empty() {
            return Err(AppError::invalid("states", "needs at least one state"));
        }
        if req.states.len() > MAX_BATCH_LOOKUPS {
            return Err(AppError::invalid(
                "states",
                format!("at most {MAX_BATCH_LOOKUPS} states per call, got {}", req.states.len()),
            ));
        }
        let closure = ClosureInput::parse(req.closure.as_ref(), "closure")?;
        let states = req
            .states
            .iter()
            .enumerate()
            .map(|(i, s)| s.parse(&format!("states[{i}]")))
            .collect::<AppResult<Vec<_>>>()?;
        let app = Arc::clone(self);
        let mut answers: Vec<LookupAnswer> = self
            .on_cpu(move || states.iter().map(|s| app.index.lookup(s, &closure)).collect())
            .await?;
        self.fill_details(&mut answers).await?;
        let confident = answers.iter().filter(|a| a.confident).count() as u64;
        self.metrics
            .observe_lookups(confident, answers.len() as u64 - confident);
        Ok(answers)
    }

    pub async fn get_maneuver(&self, raw_id: i64) -> AppResult<ManeuverRecord> {
        let mid = id("id", raw_id)?;
        self.store
            .get_maneuver(mid)
            .await?
            .ok_or_else(|| AppError::not_found("maneuver", mid))
    }

    pub async fn list_maneuvers(&self, req: &ListManeuversInput) -> AppResult<Page<ManeuverRecord>> {
        let (limit, after) = page(req.page_size, &req.page_token)?;
        let filter = ManeuverFilter {
            entry_speed_mps: req.entry_speed_mps.parse("entry_speed_mps")?,
            turn_angle_deg: req.turn_angle_deg.parse("turn_angle_deg")?,
            altitude_change_m: req.altitude_change_m.parse("altitude_change_m")?,
            job_id: req.job_id.map(|j| id("job_id", j)).transpose()?,
        };
        let items = self.store.list_maneuvers(&filter, after.unwrap_or(0), limit).await?;
        let next_page_token = next_token(&items, limit, |m| m.id);
        Ok(Page { items, next_page_token })
    }

    pub async fn get_primitive(&self, raw_id: i64) -> AppResult<PrimitiveRecord> {
        let pid = id("id", raw_id)?;
        self.store
            .get_primitive(pid)
            .await?
            .ok_or_else(|| AppError::not_found("primitive", pid))
    }

    pub async fn list_primitives(&self, req: &ListPrimitivesInput) -> AppResult<Page<PrimitiveRecord>> {
        let (limit, after) = page(req.page_size, &req.page_token)?;
        let maneuver = req.maneuver_id.map(|m| id("maneuver_id", m)).transpose()?;
        let q = req.q.parse("q")?;
        if let Some(m) = maneuver {
            if !self.store.maneuver_exists(m).await? {
                return Err(AppError::not_found("maneuver", m));
            }
        }
        let items = self
            .store
            .list_primitives(maneuver, q, after.unwrap_or(0), limit)
            .await?;
        let next_page_token = next_token(&items, limit, |p| p.id);
        Ok(Page { items, next_page_token })
    }

    pub async fn stats(&self) -> AppResult<LibraryStats> {
        let mut stats = self.store.stats().await?;
        stats.index_maneuvers = self.index.maneuver_count() as u64;
        Ok(stats)
    }

    /// The library file of everything stored (byte-identical to an imported
    /// file when that file is all the store holds).
    pub async fn export(&self) -> AppResult<String> {
        Ok(self.store.export().await?.to_json())
    }

    /// Stores a library file's maneuvers; a state already stored is skipped
    /// and reported, never doubled.
    pub async fn import(&self, req: &ImportInput) -> AppResult<ImportSummary> {
        let library = req.library()?;
        let _writes = self.library_writes.lock().await;
        if req.replace {
            self.refuse_replace_while_jobs_run().await?;
        }
        let imported = self.store.import(&library, req.replace).await?;
        let summary = ImportSummary {
            maneuvers: imported.stored.len() as u64,
            primitives: imported.stored.iter().map(|m| m.actions.len() as u64).sum(),
            duplicates: imported.duplicates.len() as u64,
            maneuver_ids: imported.ids,
        };
        if req.replace {
            self.index.replace_all_loaded(self.store.load_for_index().await?);
        } else {
            self.index.insert(imported.stored);
        }
        tracing::info!(
            maneuvers = summary.maneuvers,
            duplicates = summary.duplicates,
            replace = req.replace,
            "library imported"
        );
        Ok(summary)
    }

    /// Eq 7 for a vehicle's report, counted once per idempotency key.
    /// A report waits at most `REPORT_WAIT` for the library's writes: a
    /// long one (an import) answers it `Unavailable` at once instead of
    /// holding the vehicle's request; the report is then not counted, and
    /// its retry (same key) counts once.
    pub async fn report_outcome(&self, req: &ReportOutcomeInput) -> AppResult<OutcomeReceipt> {
        let report = req.parse()?;
        let _writes = tokio::time::timeout(REPORT_WAIT, self.library_writes.lock())
            .await
            .map_err(|_| {
                AppError::Unavailable(
                    "the library is busy with a long write (such as an import): the outcome was not counted; \
                     retry it later (with its key it counts once)"
                        .into(),
                )
            })?;
        match self.store.report_outcome(&report).await? {
            OutcomeStored::Counted(p) => {
                self.index.update_action(p.maneuver_id, p.id, p.q, p.visits);
                Ok(OutcomeReceipt {
                    primitive: p,
                    counted: true,
                })
            }
            OutcomeStored::Repeated(p) => Ok(OutcomeReceipt {
                primitive: p,
                counted: false,
            }),
            OutcomeStored::KeyReused { primitive_id, reward } => Err(AppError::Conflict(format!(
                "key: the outcome {} was reported before for primitive {primitive_id} with reward {reward}; \
                 a retry must repeat the report exactly",
                report.key.as_ref().map(ToString::to_string).unwrap_or_default()
            ))),
            OutcomeStored::NotFound => Err(AppError::not_found("primitive", report.primitive_id)),
        }
    }

    /// The gauges `/metrics` shows beside the request counters.
    pub async fn gauges(&self) -> AppResult<Gauges> {
        let stats = self.store.stats().await?;
        let jobs = self.store.count_jobs_by_state().await?;
        Ok(Gauges {
            maneuvers: stats.maneuvers,
            primitives: stats.primitives,
            jobs_by_state: jobs.into_iter().map(|(s, n)| (s.as_str().to_string(), n)).collect(),
            index_maneuvers: self.index.maneuver_count() as u64,
        })
    }
}
