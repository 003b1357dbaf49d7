//! The lower bound that makes pruning exact.
//!
//! Eq (16) is the mean of ‖a(tᵢ) − b(tᵢ)‖ over n parameters tᵢ = i/(n−1). By
//! the triangle inequality ‖mean(aᵢ) − mean(bᵢ)‖ ≤ mean‖aᵢ − bᵢ‖, so the
//! distance between the curves' *sample centroids* never exceeds the shape
//! distance: a state whose centroid is farther than ε_λ cannot be ε-close,
//! and one whose centroid is farther than the best distance found cannot be
//! nearer. A Bézier curve's sample centroid is linear in its control points,
//! Σₖ wₖ(n) Pₖ with wₖ(n) = mean Bernstein weight, so it costs 15 multiply-adds
//! for any n once the weights are known.
//!
//! Floating point: the bound and `distance()` round differently, so pruning
//! compares against the bound minus [`slack_m`], which is orders of magnitude
//! larger than both rounding errors; the decision itself always uses
//! `ManeuverState::distance`.

use swoop_core::bezier::bernstein;
use swoop_core::maneuver::{ManeuverState, DEFAULT_CLOSURE_SAMPLES, SHAPE_POINTS};

/// The sample count the k-d trees' centroids are computed for (the
/// closure's default); `transfer` bounds other counts from the same trees.
pub(crate) const TREE_SAMPLES: usize = DEFAULT_CLOSURE_SAMPLES;

/// Largest |value| of an indexable state: far below overflow of the sums of
/// squares in f32 (the trees' features, `kdtree`), so bounds and slack stay
/// finite. Larger or non-finite states are kept but answered by brute force.
const MAX_REGULAR_MAGNITUDE: f64 = 1e15;

/// A state's shape control points, flat: what the centroid is linear in.
pub(crate) type Shape = [[f64; 3]; SHAPE_POINTS];

/// The trees' samples split into this many runs of consecutive samples:
/// the mean of the runs' centroid distances is a lower bound of eq (16)
/// (the triangle inequality in each run), as tight as the single centroid
/// at 1 run and exact at one run per sample. Four runs of five keep the
/// tree at 13 dimensions and let it tell shapes apart that share a centroid.
pub(crate) const GROUPS: usize = 4;
const _: () = assert!(TREE_SAMPLES % GROUPS == 0, "the runs split the tree's samples evenly");

/// The runs' centroids, run g at `[3g..3g + 3]`: what the trees index.
pub(crate) type Features = [f64; 3 * GROUPS];

/// The mean Bernstein weights of each run of [`GROUPS`] (see there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GroupWeights {
    weights: [[f64; SHAPE_POINTS]; GROUPS],
}

impl GroupWeights {
    pub fn new() -> Self {
        let per = TREE_SAMPLES / GROUPS;
        let mut weights = [[0.0; SHAPE_POINTS]; GROUPS];
        for i in 0..TREE_SAMPLES {
            let t = i as f64 / (TREE_SAMPLES - 1) as f64;
            for (k, w) in weights[i / per].iter_mut().enumerate() {
                *w += bernstein(SHAPE_POINTS - 1, k, t);
            }
        }
        Self {
            weights: weights.map(|g| g.map(|w| w / per as f64)),
        }
    }

    pub fn features(&self, shape: &Shape) -> Features {
        let mut f = [0.0; 3 * GROUPS];
        for (g, weights) in self.weights.iter().enumerate() {
            for (p, w) in shape.iter().zip(weights) {
                for c in 0..3 {
                    f[3 * g + c] += w * p[c];
                }
            }
        }
        f
    }
}

/// Run g's centroid of `features`.
pub(crate) fn group(features: &Features, g: usize) -> [f64; 3] {
    [features[3 * g], features[3 * g + 1], features[3 * g + 2]]
}

/// The mean of the runs' centroids: the curve's sample centroid at [`TREE_SAMPLES`], up to rounding.
pub(crate) fn mean_of_groups(features: &Features) -> [f64; 3] {
    let mut c = [0.0; 3];
    for g in 0..GROUPS {
        for (ci, v) in c.iter_mut().zip(group(features, g)) {
            *ci += v / GROUPS as f64;
        }
    }
    c
}

/// The lower bound of eq (16) at [`TREE_SAMPLES`] the runs give: the mean
/// of their centroid distances (before the rounding slack is taken off).
pub(crate) fn group_distance_m(a: &Features, b: &Features) -> f64 {
    (0..GROUPS).map(|g| euclid_m(&group(a, g), &group(b, g))).sum::<f64>() / GROUPS as f64
}

pub(crate) fn shape_of(state: &ManeuverState) -> Shape {
    state.shape_m.map(|p| [p.x, p.y, p.z])
}

/// True when the index may prune around this state: every number finite and
/// not absurdly large.
pub(crate) fn is_regular(state: &ManeuverState) -> bool {
    state.entry_speed_mps.is_finite()
        && state.entry_speed_mps.abs() <= MAX_REGULAR_MAGNITUDE
        && magnitude_m(&shape_of(state)) <= MAX_REGULAR_MAGNITUDE
}

/// Largest |coordinate| of the control points (a Bézier curve stays in their
/// hull, so it bounds every sampled point too); ∞ if any is not finite.
pub(crate) fn magnitude_m(shape: &Shape) -> f64 {
    shape.iter().flatten().fold(
        0.0,
        |m: f64, c| if c.is_finite() { m.max(c.abs()) } else { f64::INFINITY },
    )
}

/// The mean Bernstein weights of a quartic at `samples` evenly spaced
/// parameters, exactly as eq (16) samples them (at least 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CentroidWeights {
    weights: [f64; SHAPE_POINTS],
}

impl CentroidWeights {
    pub fn new(samples: usize) -> Self {
        let samples = samples.max(2);
        let mut weights = [0.0; SHAPE_POINTS];
        for i in 0..samples {
            let t = i as f64 / (samples - 1) as f64;
            for (k, w) in weights.iter_mut().enumerate() {
                *w += bernstein(SHAPE_POINTS - 1, k, t);
            }
        }
        Self {
            weights: weights.map(|w| w / samples as f64),
        }
    }

    pub fn weights(&self) -> [f64; SHAPE_POINTS] {
        self.weights
    }

    pub fn centroid_m(&self, shape: &Shape) -> [f64; 3] {
        let mut c = [0.0; 3];
        for (p, w) in shape.iter().zip(&self.weights) {
            for (ci, pi) in c.iter_mut().zip(p) {
                *ci += w * pi;
            }
        }
        c
    }
}

/// ρ: how far the control points reach from `centroid_m` (bound (2) of `transfer`).
pub(crate) fn radius_m(shape: &Shape, centroid_m: &[f64; 3]) -> f64 {
    shape.iter().map(|p| euclid_m(p, centroid_m)).fold(0.0, f64::max)
}

pub(crate) fn euclid_m(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (x, y, z) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    (x * x + y * y + z * z).sqrt()
}

/// How much a bound (a centroid distance, or eq (16) recomputed another
/// way) may exceed `distance()` through rounding, with a wide margin: both
/// carry errors of order (n + 50)·2⁻⁵³ times the coordinates' magnitude;
/// this allows about 10⁵ times that (and 1 nm even at the origin).
pub(crate) fn slack_m(samples: usize, magnitude_m: f64) -> f64 {
    (1.0 + magnitude_m) * (1e-9 + 1e-12 * samples as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use swoop_core::Vector3;

    fn random_state(rng: &mut ChaCha8Rng) -> ManeuverState {
        ManeuverState {
            entry_speed_mps: rng.random_range(0.0..5.0),
            shape_m: std::array::from_fn(|_| {
                Vector3::new(
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-1.0..1.0),
                )
            }),
        }
    }

    #[test]
    fn weights_sum_to_one_and_give_the_sampled_centroid() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for samples in [0, 1, 2, 3, 7, 20, 101] {
            let w = CentroidWeights::new(samples);
            assert!((w.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let s = random_state(&mut rng);
            let n = samples.max(2);
            let curve = s.curve();
            let mean = (0..n)
                .map(|i| curve.eval(i as f64 / (n - 1) as f64))
                .sum::<Vector3<f64>>()
                / n as f64;
            let c = w.centroid_m(&shape_of(&s));
            assert!((Vector3::from(c) - mean).norm() < 1e-12, "{samples}: {c:?} vs {mean:?}");
        }
    }

    #[test]
    fn centroid_distance_never_exceeds_the_shape_distance() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..2000 {
            let (a, mut b) = (random_state(&mut rng), random_state(&mut rng));
            if rng.random_bool(0.5) {
                // Nearly the same curve: where rounding matters most.
                b.shape_m = a
                    .shape_m
                    .map(|p| p + Vector3::new(1e-12, -1e-12, 0.0) * rng.random::<f64>());
            }
            let samples = rng.random_range(0..40);
            let w = CentroidWeights::new(samples);
            let bound = euclid_m(&w.centroid_m(&shape_of(&a)), &w.centroid_m(&shape_of(&b)));
            let d = a.distance(&b, samples).dlambda_m;
            let slack = slack_m(
                samples.max(2),
                magnitude_m(&shape_of(&a)).max(magnitude_m(&shape_of(&b))),
            );
            assert!(bound - slack <= d, "bound {bound} > distance {d}");
        }
    }

    #[test]
    fn the_runs_bound_never_exceeds_the_shape_distance_and_beats_the_centroid() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (groups, whole) = (GroupWeights::new(), CentroidWeights::new(TREE_SAMPLES));
        for _ in 0..2000 {
            let (a, mut b) = (random_state(&mut rng), random_state(&mut rng));
            if rng.random_bool(0.5) {
                b.shape_m = a
                    .shape_m
                    .map(|p| p + Vector3::new(1e-12, -1e-12, 1e-3) * rng.random::<f64>());
            }
            let (sa, sb) = (shape_of(&a), shape_of(&b));
            let (fa, fb) = (groups.features(&sa), groups.features(&sb));
            let d = a.distance(&b, TREE_SAMPLES).dlambda_m;
            let slack = slack_m(TREE_SAMPLES, magnitude_m(&sa).max(magnitude_m(&sb)));
            let runs = group_distance_m(&fa, &fb);
            assert!(runs - slack <= d, "runs {runs} > distance {d}");
            let centroid = euclid_m(&whole.centroid_m(&sa), &whole.centroid_m(&sb));
            assert!(runs + slack >= centroid, "runs {runs} < centroid {centroid}");
            let mean = mean_of_groups(&fa);
            assert!(euclid_m(&mean, &whole.centroid_m(&sa)) <= slack);
        }
    }

    #[test]
    fn non_finite_or_huge_states_are_not_regular() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = random_state(&mut rng);
        assert!(is_regular(&s));
        let mut t = s.clone();
        t.shape_m[2].y = f64::NAN;
        assert!(!is_regular(&t));
        let mut t = s.clone();
        t.entry_speed_mps = f64::INFINITY;
        assert!(!is_regular(&t));
        let mut t = s;
        t.shape_m[4].z = 1e200;
        assert!(!is_regular(&t));
    }
}
