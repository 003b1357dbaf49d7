//! The records the service stores and answers with, independent of any
//! transport. REST serialises these as JSON directly; gRPC converts them to
//! the generated messages.

use serde::{Deserialize, Serialize};
use swoop_core::maneuver::ManeuverState;
use swoop_core::primitive::Primitive;

/// A stored action of a maneuver.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrimitiveRecord {
    pub id: i64,
    pub maneuver_id: i64,
    /// Position among the maneuver's actions (exploration order).
    pub ordinal: u32,
    pub primitive: Primitive,
    pub q: f64,
    pub visits: u64,
}

/// A stored maneuver (a learned state).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ManeuverRecord {
    pub id: i64,
    pub label: String,
    pub state: ManeuverState,
    pub nominal_duration_s: f64,
    pub turn_angle_deg: f64,
    pub altitude_change_m: f64,
    pub job_id: Option<i64>,
    pub primitive_count: u32,
    pub best_q: Option<f64>,
    /// Filled when one maneuver is fetched, empty in listings.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub primitives: Vec<PrimitiveRecord>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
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

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JobRecord {
    pub id: i64,
    pub state: JobState,
    pub spec: JobSpec,
    pub maneuvers_total: u32,
    pub maneuvers_done: u32,
    pub episodes_total: u64,
    pub episodes_done: u64,
    pub primitives_written: u64,
    pub error: String,
    pub created_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
    pub attempts: u32,
    pub cancel_requested: bool,
}

/// An inclusive range of values, either end open.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Range {
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Range {
    pub fn contains(&self, v: f64) -> bool {
        self.min.is_none_or(|m| v >= m) && self.max.is_none_or(|m| v <= m)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LibraryStats {
    pub maneuvers: u64,
    pub primitives: u64,
    pub confident_maneuvers: u64,
    pub total_visits: u64,
    pub entry_speed_mps: Range,
    pub turn_angle_deg: Range,
    pub altitude_change_m: Range,
    pub index_maneuvers: u64,
}

/// One page of a listing; `next_page_token` is empty on the last page.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Page<T> {
    pub items: Vec<T>,
    pub next_page_token: String,
}
