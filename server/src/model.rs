//! The records the service stores and answers with, independent of any
//! transport. REST serialises these as JSON directly; gRPC converts them to
//! the generated messages.

use crate::rest::schema;
use serde::{Deserialize, Serialize};
use swoop_core::maneuver::ManeuverState;
use swoop_core::primitive::Primitive;
use utoipa::ToSchema;

/// A stored action of a maneuver.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct PrimitiveRecord {
    pub id: i64,
    /// The maneuver this action belongs to.
    pub maneuver_id: i64,
    /// Position among the maneuver's actions (exploration order).
    pub ordinal: u32,
    #[schema(value_type = schema::Primitive)]
    pub primitive: Primitive,
    /// Running mean of the rewards (eq 7).
    pub q: f64,
    /// Rewards folded into `q`.
    pub visits: u64,
}

/// A stored maneuver (a learned state).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[schema(as = Maneuver)]
pub struct ManeuverRecord {
    pub id: i64,
    pub label: String,
    #[schema(value_type = schema::ManeuverState)]
    pub state: ManeuverState,
    /// How long the nominal trajectory takes through the turn (s).
    pub nominal_duration_s: f64,
    /// Heading change from the shape's entry to its exit, left positive.
    pub turn_angle_deg: f64,
    /// Height gained from the shape's entry to its exit (m).
    pub altitude_change_m: f64,
    /// The training job that learned it; null for an imported maneuver.
    pub job_id: Option<i64>,
    pub primitive_count: u32,
    /// The highest Q among its actions; null when it has none.
    pub best_q: Option<f64>,
    /// Its actions, by ordinal: present when one maneuver is fetched and it
    /// has any, absent in listings.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub primitives: Vec<PrimitiveRecord>,
}

/// Where a training job is in its life; the last three are terminal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    Queued,
    Running,
    Succeeded,
    Failed,
    Canceled,
}

impl JobState {
    pub const ALL: [JobState; 5] = [
        JobState::Queued,
        JobState::Running,
        JobState::Succeeded,
        JobState::Failed,
        JobState::Canceled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Succeeded => "succeeded",
            JobState::Failed => "failed",
            JobState::Canceled => "canceled",
        }
    }

    pub fn parse(s: &str) -> Option<JobState> {
        JobState::ALL.into_iter().find(|st| st.as_str() == s)
    }

    pub fn is_terminal(self) -> bool {
        matches!(self, JobState::Succeeded | JobState::Failed | JobState::Canceled)
    }
}

/// What a training job learns.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrainingTarget {
    /// The turns of a built-in course.
    Course(String),
    /// A catalog of synthetic turns ("standard").
    Catalog(String),
}

/// A validated job specification, stored as JSON with the job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobSpec {
    /// `"course": name` or `"catalog": name`, at the top level as in requests.
    #[serde(flatten)]
    pub target: TrainingTarget,
    pub iterations: u32,
    pub epsilon: f64,
    pub seed: u64,
    pub passes: u32,
}

/// A training job.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[schema(as = Job)]
pub struct JobRecord {
    pub id: i64,
    pub state: JobState,
    pub spec: JobSpec,
    /// Maneuvers the job will learn (0 until a worker has started it).
    pub maneuvers_total: u32,
    pub maneuvers_done: u32,
    pub episodes_total: u64,
    pub episodes_done: u64,
    /// Primitives this job has written to the library so far.
    pub primitives_written: u64,
    /// Why it failed; empty otherwise.
    pub error: String,
    /// RFC 3339 UTC timestamp.
    #[schema(format = DateTime)]
    pub created_at: String,
    /// RFC 3339 UTC timestamp; null until a worker starts it.
    #[schema(format = DateTime)]
    pub started_at: Option<String>,
    /// RFC 3339 UTC timestamp; null until it ends.
    #[schema(format = DateTime)]
    pub finished_at: Option<String>,
    /// Times a worker has taken it (a lease lost to a crash is retried).
    pub attempts: u32,
    pub cancel_requested: bool,
}

/// An inclusive range of values, either end open (null).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Range {
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Range {
    pub fn contains(&self, v: f64) -> bool {
        self.min.is_none_or(|m| v >= m) && self.max.is_none_or(|m| v <= m)
    }
}

/// What the library holds.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct LibraryStats {
    pub maneuvers: u64,
    pub primitives: u64,
    /// Maneuvers with at least one positive-Q action.
    pub confident_maneuvers: u64,
    pub total_visits: u64,
    /// The span of the stored maneuvers' entry speeds (null ends when empty).
    pub entry_speed_mps: Range,
    pub turn_angle_deg: Range,
    pub altitude_change_m: Range,
    /// Maneuvers in the in-memory index (equal to `maneuvers` once loaded).
    pub index_maneuvers: u64,
}

/// One page of a listing; `next_page_token` is empty on the last page.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Page<T> {
    pub items: Vec<T>,
    pub next_page_token: String,
}

/// Which report an outcome is: the vehicle, its flight and the turn (the
/// idempotency key of `ReportOutcome`).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, ToSchema)]
pub struct OutcomeKey {
    pub vehicle_id: String,
    pub flight_id: String,
    pub turn: u32,
}

impl std::fmt::Display for OutcomeKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}, {}, turn {})", self.vehicle_id, self.flight_id, self.turn)
    }
}

/// A validated outcome report: eq 7 is applied with `reward` to the action.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportedOutcome {
    pub primitive_id: i64,
    pub reward: f64,
    pub measure: Option<swoop_core::learning::EpisodeMeasure>,
    pub key: Option<OutcomeKey>,
}

/// The answer to an outcome report.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct OutcomeReceipt {
    /// The primitive after the report (unchanged when it was not counted).
    pub primitive: PrimitiveRecord,
    /// `false` when a report with the same key was counted before: a retry.
    pub counted: bool,
}
