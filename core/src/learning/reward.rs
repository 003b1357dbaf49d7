//! The reward of paper eqs (10)–(13) with the bounds of Table II.
//!
//! Each characteristic x ∈ {T, σ, δ} earns 10 below its minimum, k/x inside
//! its bounds and −100 above its maximum; k = 10·x_min makes the reward
//! continuous at the minimum (k_T = 0.5 s, k_σ = k_δ = 0.01 m).
//!
//! The paper leaves R = f(R_T, R_σ, R_δ) open. swoop takes
//! R = ½ R_T + ¼ R_σ + ¼ R_δ, and R = −100 if any of the three is −100 or the
//! episode crashed. Half the weight on time is what makes the learned
//! primitives *swift*: with equal weights the k/x shape rewards the last
//! millimetres of precision as much as halving the time, and the agent learns
//! slow, careful turns that the baseline already flies. Deviations still have
//! to stay under 0.1 m, or the action is punished as hard as a crash.

use serde::{Deserialize, Serialize};

/// −100: the harsh punishment of eqs (11)–(13).
pub const PUNISHMENT: f64 = -100.0;
/// The reward below a characteristic's minimum.
pub const BEST: f64 = 10.0;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    pub min: f64,
    pub max: f64,
}

impl Bounds {
    /// Eqs (11)–(13): 10 below min, k/x inside, −100 above max, k = 10·min.
    pub fn reward(&self, x: f64) -> f64 {
        if x.is_nan() || x > self.max {
            PUNISHMENT
        } else if x < self.min {
            BEST
        } else {
            BEST * self.min / x
        }
    }
}

/// Table II, and the weights of f.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardSpec {
    pub time_s: Bounds,
    pub deviation_m: Bounds,
    pub goal_deviation_m: Bounds,
    pub weights: [f64; 3],
}

impl Default for RewardSpec {
    fn default() -> Self {
        Self {
            time_s: Bounds { min: 0.05, max: 5.0 },
            deviation_m: Bounds { min: 0.001, max: 0.1 },
            goal_deviation_m: Bounds { min: 0.001, max: 0.1 },
            weights: [0.5, 0.25, 0.25],
        }
    }
}

/// What one episode measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMeasure {
    /// Execution time T.
    pub time_s: f64,
    /// Mean deviation from the nominal path σ (from an off-path entry, from
    /// the nominal path with the entry's offset faded out over the turn's
    /// first half: see `run_episode`).
    pub mean_deviation_m: f64,
    /// Final deviation from the local goal δ.
    pub goal_deviation_m: f64,
    pub crashed: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reward {
    pub r_time: f64,
    pub r_deviation: f64,
    pub r_goal: f64,
    pub total: f64,
}

impl RewardSpec {
    pub fn reward(&self, m: &EpisodeMeasure) -> Reward {
        let r_time = self.time_s.reward(m.time_s);
        let r_deviation = self.deviation_m.reward(m.mean_deviation_m);
        let r_goal = self.goal_deviation_m.reward(m.goal_deviation_m);
        let parts = [r_time, r_deviation, r_goal];
        let total = if m.crashed || parts.contains(&PUNISHMENT) {
            PUNISHMENT
        } else {
            parts.iter().zip(&self.weights).map(|(r, w)| r * w).sum()
        };
        Reward {
            r_time,
            r_deviation,
            r_goal,
            total,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_at_and_around_each_bound() {
        let spec = RewardSpec::default();
        let t = spec.time_s;
        assert_eq!(t.reward(0.01), 10.0);
        assert_eq!(t.reward(0.05), 10.0, "k_T/T_min = 10: continuous at the minimum");
        assert!((t.reward(0.050001) - 10.0).abs() < 1e-3);
        assert!((t.reward(1.0) - 0.5).abs() < 1e-12);
        assert!((t.reward(5.0) - 0.1).abs() < 1e-12);
        assert_eq!(t.reward(5.000001), PUNISHMENT);
        let s = spec.deviation_m;
        assert_eq!(s.reward(0.0005), 10.0);
        assert_eq!(s.reward(0.001), 10.0);
        assert!((s.reward(0.01) - 1.0).abs() < 1e-12);
        assert!((s.reward(0.1) - 0.1).abs() < 1e-12);
        assert_eq!(s.reward(0.1000001), PUNISHMENT);
        assert_eq!(s.reward(f64::NAN), PUNISHMENT);
    }

    #[test]
    fn continuous_and_decreasing_inside_the_bounds() {
        let b = RewardSpec::default().deviation_m;
        let mut prev = b.reward(b.min);
        let mut x = b.min;
        while x < b.max {
            x += 1e-5;
            let r = b.reward(x.min(b.max));
            assert!(r <= prev && prev - r < 0.1, "jump at {x}: {prev} -> {r}");
            prev = r;
        }
    }

    #[test]
    fn any_punishment_or_a_crash_is_minus_one_hundred() {
        let spec = RewardSpec::default();
        let ok = EpisodeMeasure {
            time_s: 0.5,
            mean_deviation_m: 0.02,
            goal_deviation_m: 0.04,
            crashed: false,
        };
        let r = spec.reward(&ok);
        assert!((r.total - (0.5 * 1.0 + 0.25 * 0.5 + 0.25 * 0.25)).abs() < 1e-12);
        assert_eq!(
            spec.reward(&EpisodeMeasure {
                goal_deviation_m: 0.2,
                ..ok
            })
            .total,
            PUNISHMENT
        );
        assert_eq!(spec.reward(&EpisodeMeasure { crashed: true, ..ok }).total, PUNISHMENT);
    }
}
