//! Minimum-snap trajectories (Mellinger & Kumar 2011) through fixed
//! waypoints with fixed segment durations, solved in closed form.
//!
//! Formulation: the free-derivative (unconstrained) form of Richter, Bry &
//! Roy 2013. Each degree-7 segment is written in terms of its endpoint
//! position, velocity, acceleration and jerk; sharing those values at every
//! interior waypoint makes the trajectory C³ by construction, positions and
//! the rest conditions at both ends are fixed, and the interior velocity,
//! acceleration and jerk are the unknowns. The snap cost is then a quadratic
//! in the unknowns whose Hessian is symmetric positive definite and
//! block-tridiagonal (half-bandwidth 5), solved by a banded Cholesky in
//! O(waypoints). The optimum is in fact C⁶ at interior knots (the variational
//! conditions force the snap, crackle and pop jumps to vanish), so snap
//! continuity needs no constraint of its own.
//!
//! The Hessian depends only on the durations, so one factorisation serves
//! all three axes. Jacobi (diagonal) scaling takes out the T^k unit spread
//! between velocity, acceleration and jerk unknowns before factorising.

use super::polynomial::{validate, PiecewisePolynomial, SegmentCoeffs, COEFFS};
use crate::planning::PlanError;
use nalgebra::Vector3;

/// Snap cost ∫₀¹ (d⁴p/ds⁴)² ds of one segment as a quadratic form in its
/// endpoint s-derivatives [p, p′, p″, p‴ at s = 0, then at s = 1]. Derived
/// exactly (rational arithmetic) from the monomial Hessian; all entries are
/// integers.
const ENDPOINT_SNAP_COST: [[f64; 8]; 8] = [
    [100800., 50400., 10080., 840., -100800., 50400., -10080., 840.],
    [50400., 25920., 5400., 480., -50400., 24480., -4680., 360.],
    [10080., 5400., 1200., 120., -10080., 4680., -840., 60.],
    [840., 480., 120., 16., -840., 360., -60., 4.],
    [-100800., -50400., -10080., -840., 100800., -50400., 10080., -840.],
    [50400., 24480., 4680., 360., -50400., 25920., -5400., 480.],
    [-10080., -4680., -840., -60., 10080., -5400., 1200., -120.],
    [840., 360., 60., 4., -840., 480., -120., 16.],
];

/// Inverse of the map from the high coefficients c₄..c₇ to the s-derivatives
/// 0..3 at s = 1 (rows: c₄..c₇; columns: derivative order).
const HIGH_COEFFS_FROM_END: [[f64; 4]; 4] = [
    [35.0, -15.0, 2.5, -1.0 / 6.0],
    [-84.0, 39.0, -7.0, 0.5],
    [70.0, -34.0, 6.5, -0.5],
    [-20.0, 10.0, -2.0, 1.0 / 6.0],
];

/// Half-bandwidth of the free-derivative Hessian: a segment couples the 3
/// unknowns of each of its two waypoints.
const BAND: usize = 5;

/// Degree-7 segment coefficients (normalised time) from physical endpoint
/// derivatives [p, v, a, j] at both ends of a segment of duration `t`.
pub(crate) fn segment_coeffs(start: [f64; 4], end: [f64; 4], t: f64) -> [f64; COEFFS] {
    let scale = [1.0, t, t * t, t * t * t];
    let d0: [f64; 4] = [0, 1, 2, 3].map(|j| start[j] * scale[j]);
    let d1: [f64; 4] = [0, 1, 2, 3].map(|j| end[j] * scale[j]);
    let mut c = [0.0; COEFFS];
    c[0] = d0[0];
    c[1] = d0[1];
    c[2] = d0[2] / 2.0;
    c[3] = d0[3] / 6.0;
    // What the low coefficients already contribute to each derivative at s = 1.
    let low = [
        c[0] + c[1] + c[2] + c[3],
        c[1] + 2.0 * c[2] + 3.0 * c[3],
        2.0 * c[2] + 6.0 * c[3],
        6.0 * c[3],
    ];
    for (i, row) in HIGH_COEFFS_FROM_END.iter().enumerate() {
        c[4 + i] = (0..4).map(|j| row[j] * (d1[j] - low[j])).sum();
    }
    c
}

/// Cholesky factor of a symmetric banded matrix stored as rows of
/// `a[i][d] = A[i][i - d]`.
struct BandedCholesky {
    l: Vec<[f64; BAND + 1]>,
}

impl BandedCholesky {
    fn factor(mut a: Vec<[f64; BAND + 1]>) -> Result<Self, PlanError> {
        let n = a.len();
        for i in 0..n {
            for d in (0..=BAND.min(i)).rev() {
                let j = i - d;
                let mut sum = a[i][d];
                // Σ_k L[i][k] L[j][k] over k < j within both bands.
                for k in i.saturating_sub(BAND)..j {
                    sum -= a[i][i - k] * a[j][j - k];
                }
                if d == 0 {
                    // Matrix is Jacobi-scaled to unit diagonal, so the pivot
                    // is relative: tiny means numerically singular.
                    if sum.is_nan() || sum <= 1e-13 {
                        return Err(PlanError::Singular { index: i, pivot: sum });
                    }
                    a[i][0] = sum.sqrt();
                } else {
                    a[i][d] = sum / a[j][0];
                }
            }
        }
        Ok(Self { l: a })
    }

    fn solve(&self, b: &mut [f64]) {
        let n = self.l.len();
        for i in 0..n {
            let lo = i.saturating_sub(BAND);
            let known: f64 = (lo..i).zip(&b[lo..i]).map(|(k, x)| self.l[i][i - k] * x).sum();
            b[i] = (b[i] - known) / self.l[i][0];
        }
        for i in (0..n).rev() {
            let hi = (i + BAND + 1).min(n);
            let known: f64 = (i + 1..hi).zip(&b[i + 1..hi]).map(|(k, x)| self.l[k][k - i] * x).sum();
            b[i] = (b[i] - known) / self.l[i][0];
        }
    }
}

/// Minimum-snap trajectory through `waypoints` (at least 2) with the given
/// segment durations (one per consecutive pair), at rest (zero velocity,
/// acceleration and jerk) at the first and last waypoint.
pub fn min_snap(waypoints: &[Vector3<f64>], durations_s: &[f64]) -> Result<PiecewisePolynomial, PlanError> {
    validate(waypoints, durations_s)?;
    let n = waypoints.len();
    // Unknown index of derivative order j ∈ 1..=3 at interior waypoint w.
    let unknown = |w: usize, j: usize| (j >= 1 && w >= 1 && w + 1 < n).then(|| 3 * (w - 1) + (j - 1));
    let unknowns = 3 * n.saturating_sub(2);
    let mut hessian = vec![[0.0; BAND + 1]; unknowns];
    let mut rhs = vec![[0.0; 3]; unknowns];
    for (k, &t) in durations_s.iter().enumerate() {
        let scale = [1.0, t, t * t, t * t * t];
        let weight = t.powi(-7);
        for (a, cost_row) in ENDPOINT_SNAP_COST.iter().enumerate() {
            let (wa, ja) = (k + a / 4, a % 4);
            let Some(ua) = unknown(wa, ja) else { continue };
            for (b, &cost) in cost_row.iter().enumerate() {
                let (wb, jb) = (k + b / 4, b % 4);
                let h = weight * cost * scale[ja] * scale[jb];
                match unknown(wb, jb) {
                    Some(ub) if ub <= ua => hessian[ua][ua - ub] += h,
                    Some(_) => {}
                    // Known values: positions, and zero end derivatives.
                    None if jb == 0 => {
                        for axis in 0..3 {
                            rhs[ua][axis] -= h * waypoints[wb][axis];
                        }
                    }
                    None => {}
                }
            }
        }
    }
    if !hessian
        .iter()
        .flatten()
        .chain(rhs.iter().flatten())
        .all(|v| v.is_finite())
    {
        return Err(PlanError::Singular {
            index: 0,
            pivot: f64::NAN,
        });
    }
    // Jacobi scaling: solve (D H D) y = D b, x = D y with D = diag(H)^-½.
    let jacobi: Vec<f64> = hessian.iter().map(|row| 1.0 / row[0].sqrt()).collect();
    for (i, row) in hessian.iter_mut().enumerate() {
        for (d, v) in row.iter_mut().enumerate().take(BAND.min(i) + 1) {
            *v *= jacobi[i] * jacobi[i - d];
        }
    }
    let factor = BandedCholesky::factor(hessian)?;
    let mut solution = vec![[0.0; 3]; unknowns];
    let mut column = vec![0.0; unknowns];
    for axis in 0..3 {
        for (i, c) in column.iter_mut().enumerate() {
            *c = rhs[i][axis] * jacobi[i];
        }
        factor.solve(&mut column);
        for (i, c) in column.iter().enumerate() {
            solution[i][axis] = c * jacobi[i];
        }
    }

    let derivs = |w: usize, axis: usize| -> [f64; 4] {
        let mut d = [waypoints[w][axis], 0.0, 0.0, 0.0];
        for (j, v) in d.iter_mut().enumerate().skip(1) {
            if let Some(u) = unknown(w, j) {
                *v = solution[u][axis];
            }
        }
        d
    };
    let coeffs: Vec<SegmentCoeffs> = durations_s
        .iter()
        .enumerate()
        .map(|(k, &t)| [0, 1, 2].map(|axis| segment_coeffs(derivs(k, axis), derivs(k + 1, axis), t)))
        .collect();
    PiecewisePolynomial::from_normalised(waypoints.to_vec(), durations_s.to_vec(), coeffs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_problem(rng: &mut ChaCha8Rng, n: usize) -> (Vec<Vector3<f64>>, Vec<f64>) {
        let w: Vec<Vector3<f64>> = (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                    rng.random_range(0.0..3.0),
                )
            })
            .collect();
        let d = (1..n).map(|_| rng.random_range(0.3..4.0)).collect();
        (w, d)
    }

    fn rel_close(a: &Vector3<f64>, b: &Vector3<f64>, scale: f64, tol: f64) -> bool {
        (a - b).norm() <= tol * scale.max(1.0)
    }

    #[test]
    fn segment_coeffs_meet_their_endpoint_derivatives() {
        let (s, e, t) = ([1.0, -2.0, 0.5, 3.0], [4.0, 1.0, -1.5, 0.25], 1.7);
        let mut c = [[0.0; COEFFS]; 3];
        c[0] = segment_coeffs(s, e, t);
        let p = PiecewisePolynomial::from_normalised(vec![Vector3::zeros(); 2], vec![t], vec![c]).unwrap();
        let (a, b) = (p.sample(0.0), p.sample(t));
        for (got, want) in [(a.pos.x, s[0]), (a.vel.x, s[1]), (a.acc.x, s[2]), (a.jerk.x, s[3])] {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        for (got, want) in [(b.pos.x, e[0]), (b.vel.x, e[1]), (b.acc.x, e[2]), (b.jerk.x, e[3])] {
            assert!((got - want).abs() < 1e-11, "{got} vs {want}");
        }
    }

    #[test]
    fn passes_waypoints_is_c4_and_rests_at_the_ends() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in 2..40 {
            let (w, d) = random_problem(&mut rng, n);
            let p = min_snap(&w, &d).unwrap();
            let knots = p.knot_times().to_vec();
            let scale = w.iter().map(|v| v.norm()).fold(0.0, f64::max);
            for (k, wp) in w.iter().enumerate() {
                assert!(
                    rel_close(&p.sample(knots[k]).pos, wp, scale, 1e-9),
                    "n {n} waypoint {k}"
                );
            }
            for k in 1..n - 1 {
                let left = p.sample_in_segment(k - 1, d[k - 1]).unwrap();
                let right = p.sample_in_segment(k, 0.0).unwrap();
                let pairs = [
                    (left.pos, right.pos),
                    (left.vel, right.vel),
                    (left.acc, right.acc),
                    (left.jerk, right.jerk),
                    (left.snap, right.snap),
                ];
                for (order, (l, r)) in pairs.iter().enumerate() {
                    let mag = l.norm().max(r.norm());
                    assert!(
                        rel_close(l, r, mag, 1e-7),
                        "n {n} knot {k} derivative {order}: {l:?} vs {r:?}"
                    );
                }
            }
            for t in [0.0, p.duration_s()] {
                let f = p.sample(t);
                assert!(
                    f.vel.norm() < 1e-9 && f.acc.norm() < 1e-9 && f.jerk.norm() < 1e-9,
                    "n {n} t {t}: {f:?}"
                );
            }
        }
    }

    /// Every segment rest-to-rest: feasible (C³, through the waypoints, same
    /// times) but stops at each waypoint.
    fn rest_to_rest(w: &[Vector3<f64>], d: &[f64]) -> PiecewisePolynomial {
        let coeffs = d
            .iter()
            .enumerate()
            .map(|(k, &t)| [0, 1, 2].map(|a| segment_coeffs([w[k][a], 0.0, 0.0, 0.0], [w[k + 1][a], 0.0, 0.0, 0.0], t)))
            .collect();
        PiecewisePolynomial::from_normalised(w.to_vec(), d.to_vec(), coeffs).unwrap()
    }

    #[test]
    fn snap_is_lower_than_any_perturbed_or_rest_to_rest_trajectory() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for n in 3..15 {
            let (w, d) = random_problem(&mut rng, n);
            let best = min_snap(&w, &d).unwrap();
            let j = best.snap_integral();
            let naive = rest_to_rest(&w, &d).snap_integral();
            assert!(j < naive * (1.0 - 1e-6), "n {n}: {j} vs rest-to-rest {naive}");
            // Moving any interior derivative off the optimum costs snap.
            for trial in 0..20 {
                let k = rng.random_range(1..n - 1);
                let order = rng.random_range(1..4);
                let axis = rng.random_range(0..3);
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                let delta = sign * rng.random_range(0.1..0.5) * 10f64.powi(1 - order as i32);
                let coeffs = (0..n - 1)
                    .map(|s| {
                        [0, 1, 2].map(|a| {
                            let end_point = |wp: usize| {
                                let mut v = [w[wp][a], 0.0, 0.0, 0.0];
                                if wp > 0 && wp + 1 < n {
                                    let f = best.sample(best.knot_times()[wp]);
                                    v = [w[wp][a], f.vel[a], f.acc[a], f.jerk[a]];
                                }
                                if wp == k && a == axis {
                                    v[order] += delta;
                                }
                                v
                            };
                            segment_coeffs(end_point(s), end_point(s + 1), d[s])
                        })
                    })
                    .collect();
                let perturbed = PiecewisePolynomial::from_normalised(w.clone(), d.clone(), coeffs).unwrap();
                assert!(perturbed.snap_integral() > j, "n {n} trial {trial}");
            }
        }
    }

    /// The textbook alternative: full KKT system over all monomial
    /// coefficients with explicit C⁴ continuity constraints, solved densely.
    fn kkt_reference(w: &[Vector3<f64>], d: &[f64]) -> Vec<SegmentCoeffs> {
        let m = d.len();
        let vars = 8 * m;
        let mut rows: Vec<(Vec<f64>, [f64; 3])> = Vec::new();
        let deriv_row = |seg: usize, s: f64, order: usize| {
            let mut r = vec![0.0; vars];
            for i in order..8 {
                let f: f64 = (0..order).map(|q| (i - q) as f64).product();
                r[8 * seg + i] = f * s.powi((i - order) as i32) / d[seg].powi(order as i32);
            }
            r
        };
        for k in 0..m {
            rows.push((deriv_row(k, 0.0, 0), [w[k].x, w[k].y, w[k].z]));
            rows.push((deriv_row(k, 1.0, 0), [w[k + 1].x, w[k + 1].y, w[k + 1].z]));
        }
        for order in 1..4 {
            rows.push((deriv_row(0, 0.0, order), [0.0; 3]));
            rows.push((deriv_row(m - 1, 1.0, order), [0.0; 3]));
        }
        for k in 0..m - 1 {
            for order in 1..5 {
                let (l, r) = (deriv_row(k, 1.0, order), deriv_row(k + 1, 0.0, order));
                rows.push((l.iter().zip(&r).map(|(a, b)| a - b).collect(), [0.0; 3]));
            }
        }
        let c = rows.len();
        let mut kkt = DMatrix::zeros(vars + c, vars + c);
        for k in 0..m {
            for i in 4..8 {
                for j in 4..8 {
                    let fi: f64 = (0..4).map(|q| (i - q) as f64).product();
                    let fj: f64 = (0..4).map(|q| (j - q) as f64).product();
                    kkt[(8 * k + i, 8 * k + j)] = 2.0 * fi * fj / (i + j - 7) as f64 / d[k].powi(7);
                }
            }
        }
        for (r, (row, _)) in rows.iter().enumerate() {
            for (v, &a) in row.iter().enumerate() {
                kkt[(vars + r, v)] = a;
                kkt[(v, vars + r)] = a;
            }
        }
        let lu = kkt.lu();
        let mut out = vec![[[0.0; COEFFS]; 3]; m];
        for axis in 0..3 {
            let mut b = DVector::zeros(vars + c);
            for (r, (_, val)) in rows.iter().enumerate() {
                b[vars + r] = val[axis];
            }
            let x = lu.solve(&b).expect("KKT system is nonsingular");
            for k in 0..m {
                for i in 0..8 {
                    out[k][axis][i] = x[8 * k + i];
                }
            }
        }
        out
    }

    #[test]
    fn matches_the_full_kkt_solution() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in 2..8 {
            let (w, d) = random_problem(&mut rng, n);
            let ours = min_snap(&w, &d).unwrap();
            let reference = kkt_reference(&w, &d);
            for (k, (a, b)) in ours.coefficients().iter().zip(&reference).enumerate() {
                for axis in 0..3 {
                    for i in 0..8 {
                        let tol = 1e-6 * (1.0 + b[axis][i].abs());
                        assert!(
                            (a[axis][i] - b[axis][i]).abs() < tol,
                            "n {n} seg {k} axis {axis} c{i}: {} vs {}",
                            a[axis][i],
                            b[axis][i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn time_scaling_halves_duration_and_doubles_velocity() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (w, d) = random_problem(&mut rng, 6);
        let slow = min_snap(&w, &d).unwrap();
        let fast = slow.time_scaled(2.0).unwrap();
        assert!((fast.duration_s() - slow.duration_s() / 2.0).abs() < 1e-12);
        // Uniform time scaling commutes with the optimisation.
        let direct = min_snap(&w, &d.iter().map(|t| t / 2.0).collect::<Vec<_>>()).unwrap();
        for i in 0..=100 {
            let t = slow.duration_s() * i as f64 / 100.0;
            let (a, b) = (slow.sample(t), fast.sample(t / 2.0));
            assert!((a.pos - b.pos).norm() < 1e-9);
            assert!((a.vel * 2.0 - b.vel).norm() < 1e-9 * (1.0 + b.vel.norm()));
            assert!((a.acc * 4.0 - b.acc).norm() < 1e-8 * (1.0 + b.acc.norm()));
            assert!((direct.sample(t / 2.0).pos - b.pos).norm() < 1e-9);
        }
    }

    fn any_f64() -> impl proptest::strategy::Strategy<Value = f64> {
        use proptest::prelude::*;
        prop_oneof![
            -1e3..1e3f64,
            Just(0.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(-f64::INFINITY),
            Just(1e-300),
            Just(1e300),
            proptest::num::f64::ANY,
        ]
    }

    proptest::proptest! {
        // A fixed seed: CI draws the same cases every run (a random seed once
        // failed a landing on a case no run before had drawn); failures found
        // by other seeds are kept in proptest-regressions/.
        #![proptest_config(proptest::test_runner::Config {
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5_7007),
            ..proptest::test_runner::Config::default()
        })]
        #[test]
        fn arbitrary_input_never_panics(
            points in proptest::collection::vec((any_f64(), any_f64(), any_f64()), 0..6),
            durations in proptest::collection::vec(any_f64(), 0..6),
        ) {
            let w: Vec<Vector3<f64>> = points.iter().map(|&(x, y, z)| Vector3::new(x, y, z)).collect();
            if let Ok(p) = min_snap(&w, &durations) {
                // Whatever succeeds is finite everywhere it is sampled.
                for i in 0..=10 {
                    let f = p.sample(p.duration_s() * i as f64 / 10.0);
                    proptest::prop_assert!(f.pos.iter().chain(f.snap.iter()).all(|c| c.is_finite()));
                }
            }
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let w = vec![
            Vector3::zeros(),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(2.0, 1.0, 0.0),
        ];
        let e = |w: &[Vector3<f64>], d: &[f64]| min_snap(w, d).unwrap_err();
        assert_eq!(e(&w[..1], &[]), PlanError::TooFewWaypoints(1));
        assert_eq!(e(&[], &[]), PlanError::TooFewWaypoints(0));
        assert!(matches!(
            e(&w, &[1.0]),
            PlanError::DurationCount {
                expected: 2,
                got: 1,
                ..
            }
        ));
        assert!(matches!(e(&w, &[1.0, 0.0]), PlanError::BadDuration { index: 1, .. }));
        assert!(matches!(e(&w, &[-1.0, 1.0]), PlanError::BadDuration { index: 0, .. }));
        assert!(matches!(
            e(&w, &[f64::NAN, 1.0]),
            PlanError::BadDuration { index: 0, .. }
        ));
        let mut bad = w.clone();
        bad[1].y = f64::INFINITY;
        assert!(matches!(
            e(&bad, &[1.0, 1.0]),
            PlanError::NonFiniteWaypoint { index: 1, .. }
        ));
        // Durations so extreme the system cannot be formed or solved.
        assert!(matches!(e(&w, &[1e-300, 1.0]), PlanError::BadDuration { index: 0, .. }));
        assert!(e(&w, &[1.0, 1e-300]).to_string().contains("between 1e-6 and 1e7 s"));
        bad[1].y = 1e300;
        assert!(matches!(
            e(&bad, &[1.0, 1.0]),
            PlanError::NonFiniteWaypoint { index: 1, .. }
        ));
        // Repeated waypoints are fine: the vehicle just passes through.
        let repeated = vec![Vector3::zeros(), Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0)];
        assert!(min_snap(&repeated, &[1.0, 1.0]).is_ok());
    }
}
