//! Eq (16) recomputed without allocating, from a table of Bernstein weights.
//!
//! `ManeuverState::distance` builds two curves (two allocations) and runs
//! de Casteljau for both at every sample; at a million states most of a
//! lookup went there. A(t) − B(t) = Σₖ bₖ(t)(Aₖ − Bₖ) exactly in real
//! numbers, so evaluating the difference curve from tabulated weights gives
//! the same mean distance up to rounding, about ten times faster. Minus the
//! slack of [`super::centroid::slack_m`] it is a lower bound, a pre-filter
//! that leaves the exact `distance()` only for states that are really close
//! (or really nearest); the answer is still decided on `distance()` itself.

use super::centroid::Shape;
use swoop_core::bezier::bernstein;
use swoop_core::maneuver::SHAPE_POINTS;

/// Largest sample count given a table (40 bytes a sample); beyond it the
/// pre-filter is skipped, which costs speed, never correctness.
const MAX_TABLE_SAMPLES: usize = 4096;

pub(crate) struct SampleTable {
    /// bₖ(tᵢ) for each sample i, tᵢ = i/(n−1), n = max(2, samples).
    basis: Vec<[f64; SHAPE_POINTS]>,
}

impl SampleTable {
    /// The table for `samples` (as the closure gives it), or `None` above [`MAX_TABLE_SAMPLES`].
    pub fn new(samples: usize) -> Option<Self> {
        let n = samples.max(2);
        if n > MAX_TABLE_SAMPLES {
            return None;
        }
        let basis = (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                std::array::from_fn(|k| bernstein(SHAPE_POINTS - 1, k, t))
            })
            .collect();
        Some(Self { basis })
    }

    /// Mean distance of the two curves over the table's samples (eq 16, up to rounding).
    pub fn mean_distance_m(&self, a: &Shape, b: &Shape) -> f64 {
        let d: Shape = std::array::from_fn(|k| std::array::from_fn(|c| a[k][c] - b[k][c]));
        let mut total = 0.0;
        for w in &self.basis {
            let mut p = [0.0; 3];
            for (wk, dk) in w.iter().zip(&d) {
                for (pc, dc) in p.iter_mut().zip(dk) {
                    *pc += wk * dc;
                }
            }
            total += (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        }
        total / self.basis.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::super::centroid::{magnitude_m, shape_of, slack_m};
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use swoop_core::maneuver::ManeuverState;
    use swoop_core::Vector3;

    #[test]
    fn equals_core_distance_up_to_rounding_and_never_exceeds_it_beyond_the_slack() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let point = |rng: &mut ChaCha8Rng, scale: f64| {
            Vector3::new(
                rng.random_range(-scale..scale),
                rng.random_range(-scale..scale),
                rng.random_range(-scale..scale),
            )
        };
        for k in 0..3000 {
            let scale = [1.0, 10.0, 1e3][k % 3];
            let a = ManeuverState {
                entry_speed_mps: 1.0,
                shape_m: std::array::from_fn(|_| point(&mut rng, scale)),
            };
            let mut b = a.clone();
            let nudge = [0.0, 1e-12, 1e-6, 1.0][rng.random_range(0..4)];
            if nudge > 0.0 {
                b.shape_m.iter_mut().for_each(|p| *p += point(&mut rng, nudge));
            }
            let samples = [0, 2, 5, 20, 20, 37][k % 6];
            let table = SampleTable::new(samples).unwrap();
            let (sa, sb) = (shape_of(&a), shape_of(&b));
            let fast = table.mean_distance_m(&sa, &sb);
            let exact = a.distance(&b, samples).dlambda_m;
            let slack = slack_m(samples.max(2), magnitude_m(&sa).max(magnitude_m(&sb)));
            assert!(fast - slack <= exact, "{fast} vs {exact}");
            assert!((fast - exact).abs() <= 1e-12 * (1.0 + scale), "{fast} vs {exact}");
        }
        assert!(SampleTable::new(MAX_TABLE_SAMPLES).is_some());
        assert!(SampleTable::new(MAX_TABLE_SAMPLES + 1).is_none());
    }
}
