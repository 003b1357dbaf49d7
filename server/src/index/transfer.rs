//! How the trees' centroids, computed for [`TREE_SAMPLES`], still bound eq
//! (16) when a query uses another sample count n — so one tree serves every
//! closure. Two bounds, and the index takes the larger:
//!
//! (1) For a difference curve D = A − B (quartic, control points Dₖ) the tree
//! stores L(D) = Σₖ w̄ₖ Dₖ, w̄ the mean Bernstein weights at 20 samples. When
//! n ≥ 5 the values D(tᵢ) at the n parameters determine a quartic, so there
//! are αᵢ with Σᵢ αᵢ bₖ(tᵢ) = w̄ₖ for every k, i.e. L(D) = Σᵢ αᵢ D(tᵢ) for
//! *every* quartic D, and
//!
//!   ‖L(D)‖ ≤ maxᵢ|αᵢ| · Σᵢ‖D(tᵢ)‖ = γ · mean‖D(tᵢ)‖,  γ = n·maxᵢ|αᵢ|.
//!
//! We take the minimum-norm α (a 5×5 solve); at n = 20 it is 1/20 each,
//! γ = 1. The solve's residual r = Bα − w̄ is charged to the slack:
//! ‖L(D)‖ ≤ γ·mean‖D(tᵢ)‖ + Σ|rₖ|·maxₖ‖Dₖ‖. Below 5 samples there is no such
//! γ (a quartic can vanish at ≤ 4 points and not elsewhere): γ = ∞.
//!
//! (2) With cₙ the sample centroid at n and σ = Σₖ|wₖ(n) − w̄ₖ|: since both
//! weight sets sum to 1, cₙ(B) − c̄(B) = Σₖ (wₖ(n) − w̄ₖ)(Bₖ − c̄(B)), so
//! ‖cₙ(B) − c̄(B)‖ ≤ σ·ρ(B) with ρ(B) = maxₖ‖Bₖ − c̄(B)‖ (the tree's radius),
//! and by the centroid bound at n
//!
//!   mean‖D(tᵢ)‖ ≥ ‖cₙ(A) − cₙ(B)‖ ≥ ‖cₙ(A) − c̄(B)‖ − σ·ρ(B).
//!
//! (1) is tight for near states, (2) for far ones (where γ > 1 would
//! otherwise let in every state within γ times the nearest distance).

use super::centroid::{
    euclid_m, group, group_distance_m, mean_of_groups, slack_m, CentroidWeights, Features, GROUPS, TREE_SAMPLES,
};
use super::kdtree::{box_distance_m, spread_moves_m, LaneQuery, LowerBound, LANE_ROUNDING};
use swoop_core::bezier::bernstein;
use swoop_core::maneuver::SHAPE_POINTS;

/// Fewest samples that determine a quartic.
const MIN_TRANSFER_SAMPLES: usize = SHAPE_POINTS;

/// Allowance for the rounding in the Bernstein weights themselves, on top of the solve's residual.
const WEIGHT_ROUNDING: f64 = 1e-13;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TreeBound {
    /// Effective sample count of the query (at least 2).
    pub samples: usize,
    /// Tree distance ≤ γ · eq (16) distance (+ residual term); ∞ below 5 samples.
    pub gamma: f64,
    /// Σ|rₖ| of the solve, plus the weights' rounding allowance.
    pub residual: f64,
    /// σ = Σₖ|wₖ(n) − w̄ₖ| of bound (2).
    pub sigma: f64,
}

impl TreeBound {
    /// The bounds' constants for `samples` (as the closure gives it).
    pub fn new(samples: usize) -> TreeBound {
        let n = samples.max(2);
        let target = CentroidWeights::new(TREE_SAMPLES).weights();
        let own = CentroidWeights::new(n).weights();
        let sigma = own.iter().zip(&target).map(|(w, t)| (w - t).abs()).sum();
        let (gamma, residual) = if n == TREE_SAMPLES {
            (1.0, 0.0)
        } else {
            gamma_and_residual(n, &target).unwrap_or((f64::INFINITY, 0.0))
        };
        TreeBound {
            samples: n,
            gamma,
            residual,
            sigma: if n == TREE_SAMPLES { 0.0 } else { sigma },
        }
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

/// γ and the residual of bound (1), or `None` when n < 5 (or the solve fails).
fn gamma_and_residual(n: usize, target: &[f64; SHAPE_POINTS]) -> Option<(f64, f64)> {
    if n < MIN_TRANSFER_SAMPLES {
        return None;
    }
    // B (5 × n): bₖ(tᵢ), recomputed per pass rather than stored, so a huge
    // sample count costs time (as it does in `distance()`) but no memory.
    let basis = |i: usize| -> [f64; SHAPE_POINTS] {
        let t = i as f64 / (n - 1) as f64;
        std::array::from_fn(|k| bernstein(SHAPE_POINTS - 1, k, t))
    };
    let mut gram = [[0.0; SHAPE_POINTS]; SHAPE_POINTS];
    for b in (0..n).map(basis) {
        for (row, bj) in gram.iter_mut().zip(&b) {
            for (g, bk) in row.iter_mut().zip(&b) {
                *g += bj * bk;
            }
        }
    }
    // Minimum-norm α = Bᵀ y with (B Bᵀ) y = w̄.
    let y = solve(gram, *target)?;
    let mut max_alpha: f64 = 0.0;
    let mut reproduced = [0.0; SHAPE_POINTS];
    for b in (0..n).map(basis) {
        let alpha: f64 = b.iter().zip(&y).map(|(bk, yk)| bk * yk).sum();
        max_alpha = max_alpha.max(alpha.abs());
        for (r, bk) in reproduced.iter_mut().zip(&b) {
            *r += alpha * bk;
        }
    }
    let residual = WEIGHT_ROUNDING + reproduced.iter().zip(target).map(|(r, w)| (r - w).abs()).sum::<f64>();
    let gamma = n as f64 * max_alpha;
    (gamma.is_finite() && residual < 1e-9).then_some((gamma, residual))
}

/// Both bounds for one query against one segment, in the tree's terms.
///
/// At the trees' own sample count the runs' bound (`centroid::GROUPS`) is
/// used whole; at any other count the runs' mean (the 20-sample centroid,
/// and for a box the mean of the runs' boxes, which holds every point's
/// mean) feeds bounds (1) and (2) above.
pub(crate) struct ShapeBound {
    /// The query's features at [`TREE_SAMPLES`], for the runs' bound.
    tree_features: Features,
    /// Their mean, the query's centroid at [`TREE_SAMPLES`].
    tree_centroid_m: [f64; 3],
    own_centroid_m: [f64; 3],
    /// Whether the query samples as the trees do (γ = 1, σ = 0): the runs' bound applies.
    runs: bool,
    gamma: f64,
    sigma: f64,
    tree_slack_m: f64,
    own_slack_m: f64,
    /// The runs' bound in f32, when it applies.
    lanes: Option<LaneQuery>,
}

impl ShapeBound {
    /// `tree_features`: the query's features at 20 samples; `own_centroid_m`:
    /// its centroid at its own sample count; `magnitude_m`: largest
    /// |coordinate| of the query and the segment.
    pub fn new(tb: &TreeBound, tree_features: Features, own_centroid_m: [f64; 3], magnitude_m: f64) -> Self {
        // The trees hold boxes and features in f32 (`kdtree`, which charges
        // their spread and arithmetic itself): a margin of two roundings more.
        let rounding_m = 2.0 * LANE_ROUNDING * (1.0 + magnitude_m);
        let runs = tb.samples == TREE_SAMPLES;
        let tree_slack_m = tb.tree_slack_m(magnitude_m) + rounding_m;
        Self {
            tree_centroid_m: mean_of_groups(&tree_features),
            tree_features,
            own_centroid_m,
            runs,
            gamma: tb.gamma,
            sigma: tb.sigma,
            tree_slack_m,
            own_slack_m: slack_m(tb.samples, magnitude_m) + slack_m(TREE_SAMPLES, magnitude_m) + rounding_m,
            lanes: runs.then(|| LaneQuery::new(&tree_features, tree_slack_m, magnitude_m)),
        }
    }

    fn combine(&self, tree_distance_m: f64, own_distance_m: f64, radius_m: f64) -> f64 {
        // No γ below 5 samples: bound (1) says only that distances are ≥ 0.
        let first = if self.gamma.is_finite() {
            (tree_distance_m - self.tree_slack_m) / self.gamma
        } else {
            0.0
        };
        if self.sigma == 0.0 {
            return first;
        }
        first.max(own_distance_m - self.sigma * radius_m - self.own_slack_m)
    }
}

impl LowerBound for ShapeBound {
    fn of_node(&self, lo: &Features, hi: &Features, max_radius_m: f64) -> f64 {
        if self.runs {
            let sum: f64 = (0..GROUPS)
                .map(|g| box_distance_m(&group(&self.tree_features, g), &group(lo, g), &group(hi, g)))
                .sum();
            return self.combine(sum / GROUPS as f64, 0.0, max_radius_m);
        }
        let (lo, hi) = (mean_of_groups(lo), mean_of_groups(hi));
        let own = if self.sigma == 0.0 {
            0.0
        } else {
            box_distance_m(&self.own_centroid_m, &lo, &hi)
        };
        self.combine(box_distance_m(&self.tree_centroid_m, &lo, &hi), own, max_radius_m)
    }

    fn of_point(&self, features: &Features, radius_m: f64, spread_m: f64) -> f64 {
        // Features off by at most `spread_m` a coordinate (the tree's codes).
        let moved_m = spread_moves_m(spread_m);
        if self.runs {
            return self.combine(group_distance_m(&self.tree_features, features) - moved_m, 0.0, radius_m);
        }
        let centroid_m = mean_of_groups(features);
        let own = if self.sigma == 0.0 {
            0.0
        } else {
            euclid_m(&self.own_centroid_m, &centroid_m) - moved_m
        };
        self.combine(euclid_m(&self.tree_centroid_m, &centroid_m) - moved_m, own, radius_m)
    }

    fn lanes(&self) -> Option<&LaneQuery> {
        self.lanes.as_ref()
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
        let (done, rest) = a.split_at_mut(col + 1);
        let pivot_row = &done[col];
        let (b_done, b_rest) = b.split_at_mut(col + 1);
        for (row, b_row) in rest.iter_mut().zip(b_rest.iter_mut()) {
            let f = row[col] / pivot_row[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            *b_row -= f * b_done[col];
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
    use super::super::centroid::{euclid_m, magnitude_m, radius_m, shape_of, GroupWeights};
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use swoop_core::maneuver::ManeuverState;
    use swoop_core::Vector3;

    #[test]
    fn gamma_exists_from_five_samples_and_is_one_at_the_tree_count() {
        for n in 0..5 {
            let b = TreeBound::new(n);
            assert!(b.gamma.is_infinite() && b.sigma > 0.1, "{n}: {b:?}");
        }
        let at_tree = TreeBound::new(20);
        assert_eq!((at_tree.gamma, at_tree.sigma, at_tree.residual), (1.0, 0.0, 0.0));
        for n in [5, 6, 10, 19, 21, 40, 200] {
            let b = TreeBound::new(n);
            assert!(b.gamma >= 0.99 && b.gamma < 2.0 && b.residual < 1e-12, "{n}: {b:?}");
            assert!(b.sigma > 0.0 && b.sigma < 0.5, "{n}: {b:?}");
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
            let bound = TreeBound::new(n);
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
        let bound = TreeBound::new(n);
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

    #[test]
    fn the_combined_bound_never_exceeds_the_shape_distance_near_or_far() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let (tree, runs) = (CentroidWeights::new(TREE_SAMPLES), GroupWeights::new());
        for k in 0..6000 {
            let n = [0, 2, 3, 4, 5, 7, 10, 20, 33][k % 9];
            let tb = TreeBound::new(n);
            let own = CentroidWeights::new(n);
            let mut point = |scale: f64| {
                Vector3::new(
                    rng.random_range(-scale..scale),
                    rng.random_range(-scale..scale),
                    rng.random_range(-scale..scale),
                )
            };
            let a = ManeuverState {
                entry_speed_mps: 1.0,
                shape_m: std::array::from_fn(|_| point(2.0)),
            };
            let offset = point([1e-9, 1.0, 100.0][k % 3]);
            let mut b = a.clone();
            let small = [1e-9, 1e-3, 0.1, 1.0][k % 4];
            b.shape_m.iter_mut().for_each(|p| *p += offset + point(small));
            let (sa, sb) = (shape_of(&a), shape_of(&b));
            let magnitude = magnitude_m(&sa).max(magnitude_m(&sb));
            let bound = ShapeBound::new(&tb, runs.features(&sa), own.centroid_m(&sa), magnitude);
            let (fb, cb) = (runs.features(&sb), tree.centroid_m(&sb));
            let lower = bound.of_point(&fb, radius_m(&sb, &cb), 0.0);
            let d = a.distance(&b, n).dlambda_m;
            assert!(lower <= d, "n {n}: {lower} > {d}");
            // Features read off by up to a spread (the tree's codes) bound it too, given the spread.
            let spread_m = [1e-6, 1e-3, 0.05][k % 3];
            let off: Features = std::array::from_fn(|i| fb[i] + rng.random_range(-spread_m..=spread_m));
            let coded = bound.of_point(&off, radius_m(&sb, &cb), spread_m);
            assert!(coded <= d, "n {n}: {coded} > {d} with spread {spread_m}");
            // The box form is never above the point form for a box around the point.
            let node = bound.of_node(&fb, &fb, radius_m(&sb, &cb));
            assert!(node <= lower + 1e-12);
        }
    }
}
