//! What one flight measured, in the shape `swoop fly --json` prints.

use serde::Serialize;

#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CrashReason {
    /// The vehicle's collision sphere touched an obstacle (index into the
    /// course's obstacles, then its gate frames' bars).
    Collision { obstacle: usize, position_m: [f64; 3] },
    /// The collision sphere left the course bounds (floor, ceiling, walls).
    OutOfBounds { position_m: [f64; 3] },
    /// Deviation from the nominal path exceeded the stated bound.
    Deviation { deviation_m: f64, bound_m: f64 },
    /// The state stopped being finite (the simulation diverged).
    Diverged,
}

impl std::fmt::Display for CrashReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CrashReason::Collision {
                obstacle,
                position_m: p,
            } => {
                write!(
                    f,
                    "collision with obstacle {obstacle} at ({:.2}, {:.2}, {:.2}) m",
                    p[0], p[1], p[2]
                )
            }
            CrashReason::OutOfBounds { position_m: p } => {
                write!(f, "left the course bounds at ({:.2}, {:.2}, {:.2}) m", p[0], p[1], p[2])
            }
            CrashReason::Deviation { deviation_m, bound_m } => {
                write!(
                    f,
                    "deviation {deviation_m:.2} m from the path exceeded the {bound_m:.2} m bound"
                )
            }
            CrashReason::Diverged => write!(f, "the simulated state diverged"),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TurnReport {
    pub index: usize,
    /// When the vehicle passed the turn's entry point (null if it never did).
    pub entry_time_s: Option<f64>,
    /// From passing the entry point to passing the exit point.
    pub execution_time_s: Option<f64>,
    pub turn_angle_deg: f64,
    pub altitude_change_m: f64,
    /// Speed of the nominal trajectory at the entry point.
    pub nominal_entry_speed_mps: f64,
    /// Which controller had authority when the vehicle entered the turn.
    pub authority: String,
    /// The confidence switch's verdict (agent only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub confident: Option<bool>,
    /// Why: the stored state used, its distance, Q and visits (agent only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decision: Option<crate::decision::Decision>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlightReport {
    pub course: String,
    pub controller: String,
    pub completed: bool,
    pub crashed: bool,
    /// Human-readable reason; `crash` carries the same as data.
    pub crash_reason: Option<String>,
    pub crash: Option<CrashReason>,
    /// From take-off until the vehicle is within the goal tolerance (null if it never is).
    pub navigation_time_s: Option<f64>,
    /// Duration of the nominal trajectory at this speed scale.
    pub nominal_time_s: f64,
    pub max_speed_mps: f64,
    pub mean_deviation_m: f64,
    pub max_deviation_m: f64,
    pub speed_scale: f64,
    pub seed: Option<u64>,
    pub path_length_m: f64,
    pub turns: Vec<TurnReport>,
}

impl FlightReport {
    /// Completed without a crash: what "the baseline can fly this scale" means.
    pub fn succeeded(&self) -> bool {
        self.completed && !self.crashed
    }
}
