//! How the trees' centroids, computed for [`TREE_SAMPLES`], still bound eq
//! (16) when a query uses another sample count n — so one tree serves every
//! closure with n ≥ 5.
//!
//! For a difference curve D = A − B (quartic, control points Dₖ), the tree
//! stores L(D) = Σₖ w̄ₖ Dₖ with w̄ the mean Bernstein weights at 20 samples.
//! When n ≥ 5 the values D(tᵢ) at the n parameters determine a quartic, so
//! there are coefficients αᵢ with Σᵢ αᵢ bₖ(tᵢ) = w̄ₖ for every k, i.e.
//! L(D) = Σᵢ αᵢ D(tᵢ) for *every* quartic D. Then
//!
//! ‖L(D)‖ ≤ maxᵢ|αᵢ| · Σᵢ‖D(tᵢ)‖ = γ · mean‖D(tᵢ)‖,  γ = n·maxᵢ|αᵢ|,
//!
//! so the tree distance divided by γ is a lower bound of eq (16) at n. We
//! take the minimum-norm α (a 5×5 solve); at n = 20 it is 1/20 each, γ = 1.
//! The solve's residual r = Bα − w̄ is kept and charged to the slack:
//! ‖L(D)‖ ≤ γ·mean‖D(tᵢ)‖ + Σ|rₖ|·maxₖ‖Dₖ‖. Below 5 samples no such bound
//! exists (a quartic can vanish at ≤ 4 points and not elsewhere), and the
//! index scans instead.

use super::centroid::{slack_m, CentroidWeights, TREE_SAMPLES};
use swoop_core::bezier::bernstein;
use swoop_core::maneuver::SHAPE_POINTS;

/// Fewest samples that determine a quartic.
pub(crate) const MIN_TRANSFER_SAMPLES: usize = SHAPE_POINTS;

/// Allowance for the rounding in the Bernstein weights themselves, on top of the solve's residual.
const WEIGHT_ROUNDING: f64 = 1e-13;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TreeBound {
    /// Effective sample count of the query (at least 2).
    pub samples: usize,
    /// Tree distance ≤ γ · eq (16) distance (+ residual term).
    pub gamma: f64,
    /// Σ|rₖ| of the solve, plus the weights' rounding allowance.
    pub residual: f64,
}

impl TreeBound {
    /// The bound for `samples` (as the closure gives it), or `None` below 5.
    pub fn new(samples: usize) -> Option<TreeBound> {
        let n = samples.max(2);
        if n == TREE_SAMPLES {
            return Some(TreeBound {
                samples: n,
                gamma: 1.0,
                residual: 0.0,
            });
        }
        if n < MIN_TRANSFER_SAMPLES {
            return None;
        }
        let target = CentroidWeights::new(TREE_SAMPLES).weights();
        // B (5 × n): bₖ(tᵢ). Minimum-norm α = Bᵀ y with (B Bᵀ) y = w̄.
        let basis: Vec<[f64; SHAPE_POINTS]> = (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                std::array::from_fn(|k| bernstein(SHAPE_POINTS - 1, k, t))
            })
            .collect();
        let mut gram = [[0.0; SHAPE_POINTS]; SHAPE_POINTS];
        for b in &basis {
            for (row, bj) in gram.iter_mut().zip(b) {
                for (g, bk) in row.iter_mut().zip(b) {
                    *g += bj * bk;
                }
            }
        }
        let y = solve(gram, target)?;
        let alpha: Vec<f64> = basis
            .iter()
            .map(|b| b.iter().zip(&y).map(|(bk, yk)| bk * yk).sum())
            .collect();
        let mut residual = WEIGHT_ROUNDING;
        for (k, wk) in target.iter().enumerate() {
            let got: f64 = basis.iter().zip(&alpha).map(|(b, a)| a * b[k]).sum();
            residual += (got - wk).abs();
        }
        let gamma = n as f64 * alpha.iter().fold(0.0, |m: f64, a| m.max(a.abs()));
        (gamma.is_finite() && residual < 1e-9).then_some(TreeBound {
            samples: n,
            gamma,
            residual,
        })
    }

    /// What a tree distance may exceed γ × (computed eq 16 distance) by
    /// through rounding and the solve's residual, for coordinates up to
    /// `magnitude_m`: the slack of both centroid computations and of eq (16),
    /// and Σ|rₖ|·maxₖ‖Dₖ‖ with ‖Dₖ‖ ≤ 2√3·magnitude < 4·magnitude.
    pub fn tree_slack_m(&self, magnitude_m: f64) -> f64 {
        self.gamma * slack_m(self.samples, magnitude_m)
            + slack_m(TREE_SAMPLES, magnitude_m)
            + 4.0 * self.residual * magnitude_m
    }
}

/// Gaussian elimination with partial pivoting; `None` if singular.
fn solve(mut a: [[f64; SHAPE_POINTS]; SHAPE_POINTS], mut b: [f64; SHAPE_POINTS]) -> Option<[f64; SHAPE_POINTS]> {
    const N: usize = SHAPE_POINTS;
    for col in 0..N {
        let pivot = (col..N).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < 1e-300 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..N {
            let f = a[row][col] / a[col][col];
            for k in col..N {
                a[row][k] -= f * a[col][k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; N];
    for row in (0..N).rev() {
        let s: f64 = (row + 1..N).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::super::centroid::{euclid_m, magnitude_m, shape_of};
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use swoop_core::maneuver::ManeuverState;
    use swoop_core::Vector3;

    #[test]
    fn exists_from_five_samples_and_is_one_at_the_tree_count() {
        for n in 0..5 {
            assert_eq!(TreeBound::new(n), None, "{n}");
        }
        assert_eq!(TreeBound::new(20).unwrap().gamma, 1.0);
        for n in [5, 6, 10, 19, 21, 40, 200] {
            let b = TreeBound::new(n).unwrap();
            assert!(b.gamma >= 0.99 && b.gamma < 20.0 && b.residual < 1e-12, "{n}: {b:?}");
        }
    }

    #[test]
    fn tree_distance_over_gamma_never_exceeds_the_shape_distance() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let tree = CentroidWeights::new(TREE_SAMPLES);
        let mut point = |scale: f64| {
            Vector3::new(
                rng.random_range(-scale..scale),
                rng.random_range(-scale..scale),
                rng.random_range(-scale..scale),
            )
        };
        for k in 0..4000 {
            let n = [5, 6, 7, 9, 13, 21, 30, 64][k % 8];
            let bound = TreeBound::new(n).unwrap();
            let a = ManeuverState {
                entry_speed_mps: 1.0,
                shape_m: std::array::from_fn(|_| point(2.0)),
            };
            // Differences that nearly vanish at the sample points are the hard case.
            let mut b = a.clone();
            let small = [1e-9, 1e-3, 0.1, 1.0][k % 4];
            b.shape_m.iter_mut().for_each(|p| *p += point(small));
            let (sa, sb) = (shape_of(&a), shape_of(&b));
            let lower = euclid_m(&tree.centroid_m(&sa), &tree.centroid_m(&sb));
            let d = a.distance(&b, n).dlambda_m;
            let slack = bound.tree_slack_m(magnitude_m(&sa).max(magnitude_m(&sb)));
            assert!(
                lower - slack <= bound.gamma * d,
                "n {n}: {lower} > {} · {d}",
                bound.gamma
            );
        }
    }

    #[test]
    fn gamma_is_attained_at_five_samples_by_a_lagrange_quartic() {
        // At n = 5 the quartic vanishing at all sample points but tᵢ exists;
        // for the i with the largest |αᵢ| it makes the bound an equality.
        let n = 5;
        let bound = TreeBound::new(n).unwrap();
        let tree = CentroidWeights::new(TREE_SAMPLES).weights();
        let collocation: [[f64; SHAPE_POINTS]; SHAPE_POINTS] = std::array::from_fn(|j| {
            let t = j as f64 / (n - 1) as f64;
            std::array::from_fn(|k| bernstein(SHAPE_POINTS - 1, k, t))
        });
        let mut tightest: f64 = 0.0;
        for i in 0..n {
            let unit: [f64; SHAPE_POINTS] = std::array::from_fn(|j| if j == i { 1.0 } else { 0.0 });
            let control = solve(collocation, unit).unwrap();
            let lower = control.iter().zip(&tree).map(|(d, w)| d * w).sum::<f64>().abs();
            let a = ManeuverState {
                entry_speed_mps: 1.0,
                shape_m: [Vector3::zeros(); SHAPE_POINTS],
            };
            let b = ManeuverState {
                entry_speed_mps: 1.0,
                shape_m: control.map(|d| Vector3::new(d, 0.0, 0.0)),
            };
            let d = a.distance(&b, n).dlambda_m;
            assert!((d - 1.0 / n as f64).abs() < 1e-12, "{d}");
            assert!(lower <= bound.gamma * d + 1e-12);
            tightest = tightest.max(lower / (bound.gamma * d));
        }
        assert!(tightest > 1.0 - 1e-9, "{tightest}");
    }
}
