//! What a primitive really did in flight, measured as the learning measures
//! an episode (eqs 10–13): T, σ from the path it should have flown from the
//! real entry, δ from the local goal at its end. A vehicle reports it to the
//! service, which folds the reward into the action's Q (eq 7).

use crate::maneuver::Maneuver;
use crate::mission::PathTracker;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// One turn flown by a primitive, as the vehicle measured it from its own
/// state estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TurnOutcome {
    pub turn: usize,
    /// The primitive's id in the service's store (None for a local library).
    pub primitive_id: Option<i64>,
    /// T: the primitive's duration.
    pub time_s: f64,
    /// σ: mean deviation from the guide path of the real entry (eq 12).
    pub mean_deviation_m: f64,
    /// δ: distance from the local goal at the hand-back (eq 13).
    pub goal_deviation_m: f64,
}

/// Accumulates σ while a primitive flies.
#[derive(Debug, Clone)]
pub(super) struct Meter {
    turn: usize,
    primitive_id: Option<i64>,
    guide_m: Vec<Vector3<f64>>,
    goal_m: Vector3<f64>,
    tracker: PathTracker,
    deviation_sum_m: f64,
    samples: usize,
}

impl Meter {
    /// A meter for turn `turn`'s maneuver `m` entered in `entry` (world frame).
    pub fn start(turn: usize, primitive_id: Option<i64>, m: &Maneuver, entry: &crate::dynamics::State) -> Self {
        let entered = m.clone().entered_as(entry);
        Self {
            turn,
            primitive_id,
            guide_m: entered.guide_path().iter().map(|p| m.frame.to_world(p)).collect(),
            goal_m: m.frame.to_world(&m.local_goal_m()),
            tracker: PathTracker::new(),
            deviation_sum_m: 0.0,
            samples: 0,
        }
    }

    /// One control update's position during the primitive.
    pub fn sample(&mut self, position_m: &Vector3<f64>) {
        let (deviation_m, _, _) = self.tracker.nearest(&self.guide_m, position_m);
        self.deviation_sum_m += deviation_m;
        self.samples += 1;
    }

    /// The outcome once the primitive ended at `position_m` after `duration_s`.
    pub fn finish(self, duration_s: f64, position_m: &Vector3<f64>) -> TurnOutcome {
        TurnOutcome {
            turn: self.turn,
            primitive_id: self.primitive_id,
            time_s: duration_s,
            mean_deviation_m: if self.samples > 0 {
                self.deviation_sum_m / self.samples as f64
            } else {
                0.0
            },
            goal_deviation_m: (position_m - self.goal_m).norm(),
        }
    }
}
