//! What learning produces for one maneuver and the library stores: the
//! maneuver's state with its explored actions, their Q values (eq 7) and
//! visit counts.

use crate::maneuver::ManeuverState;
use crate::primitive::Primitive;
use serde::{Deserialize, Serialize};

/// An explored action with its value estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionRecord {
    pub primitive: Primitive,
    /// Running mean of the rewards seen (eq 7).
    pub q: f64,
    pub visits: u64,
}

impl ActionRecord {
    /// Eq (7): Q_{n+1} = Q_n + (R_n − Q_n)/n, n counting this visit.
    pub fn update(&mut self, reward: f64) {
        self.visits += 1;
        self.q += (reward - self.q) / self.visits as f64;
    }
}

/// What learning produced for one maneuver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedManeuver {
    pub label: String,
    pub state: ManeuverState,
    /// Nominal duration of the maneuver, kept to judge learned speed-ups.
    pub nominal_duration_s: f64,
    pub actions: Vec<ActionRecord>,
}

impl LearnedManeuver {
    /// Index of the action with the highest Q (first on ties).
    pub fn best(&self) -> Option<usize> {
        let mut best: Option<usize> = None;
        for (i, a) in self.actions.iter().enumerate() {
            if best.is_none_or(|b| a.q > self.actions[b].q) {
                best = Some(i);
            }
        }
        best
    }

    pub fn episodes(&self) -> u64 {
        self.actions.iter().map(|a| a.visits).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitive::Profile;

    #[test]
    fn eq_7_is_the_running_mean() {
        let mut a = ActionRecord {
            primitive: Primitive {
                duration_s: 1.0,
                roll_rad: Profile(vec![0.0, 0.0]),
                pitch_rad: Profile(vec![0.0, 0.0]),
                yaw_rate_radps: Profile(vec![0.0, 0.0]),
            },
            q: 0.0,
            visits: 0,
        };
        let rewards = [3.0, -100.0, 2.5, 7.25, 0.5, 1.0];
        for (n, r) in rewards.iter().enumerate() {
            a.update(*r);
            let mean = rewards[..=n].iter().sum::<f64>() / (n + 1) as f64;
            assert!((a.q - mean).abs() < 1e-12, "after {} visits: {} vs {mean}", n + 1, a.q);
        }
        assert_eq!(a.visits, rewards.len() as u64);
    }
}
