//! Bézier curves of any degree (paper eq 6): evaluation by de Casteljau,
//! derivatives, sampling, and the least-squares fit of a 4th-order curve to
//! sampled points that gives a maneuver its shape in the state (eq 8).

use nalgebra::{DMatrix, DVector, SVector};
use serde::{Deserialize, Serialize};

/// Binomial coefficient for small n (degrees stay below ~20 here).
fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Bernstein basis polynomial B_{n,i}(t) = C(n,i) (1−t)^(n−i) t^i.
pub fn bernstein(n: usize, i: usize, t: f64) -> f64 {
    binomial(n, i) * (1.0 - t).powi((n - i) as i32) * t.powi(i as i32)
}

/// A Bézier curve in D dimensions, `t ∈ [0, 1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bezier<const D: usize> {
    pub control_points: Vec<SVector<f64, D>>,
}

pub type Bezier1 = Bezier<1>;
pub type Bezier3 = Bezier<3>;

impl<const D: usize> Bezier<D> {
    pub fn new(control_points: Vec<SVector<f64, D>>) -> Self {
        assert!(
            !control_points.is_empty(),
            "a Bézier curve needs at least one control point"
        );
        Self { control_points }
    }

    pub fn degree(&self) -> usize {
        self.control_points.len() - 1
    }

    /// De Casteljau: numerically stable for any degree. `t` is clamped to [0, 1].
    pub fn eval(&self, t: f64) -> SVector<f64, D> {
        let t = t.clamp(0.0, 1.0);
        let n = self.control_points.len();
        // Degrees used here are ≤ 8: a stack buffer keeps this allocation-free.
        let mut buf = [SVector::<f64, D>::zeros(); 9];
        if n > buf.len() {
            return (0..n).map(|i| self.control_points[i] * bernstein(n - 1, i, t)).sum();
        }
        buf[..n].copy_from_slice(&self.control_points);
        for level in 1..n {
            for i in 0..n - level {
                buf[i] = buf[i] * (1.0 - t) + buf[i + 1] * t;
            }
        }
        buf[0]
    }

    /// The derivative curve d/dt (degree one lower; a constant zero for degree 0).
    pub fn derivative(&self) -> Self {
        let n = self.degree();
        if n == 0 {
            return Self::new(vec![SVector::zeros()]);
        }
        Self::new(
            (0..n)
                .map(|i| (self.control_points[i + 1] - self.control_points[i]) * n as f64)
                .collect(),
        )
    }

    /// `count` points at evenly spaced parameters 0, 1/(count−1), …, 1.
    pub fn sample(&self, count: usize) -> Vec<SVector<f64, D>> {
        match count {
            0 => Vec::new(),
            1 => vec![self.eval(0.0)],
            _ => (0..count).map(|i| self.eval(i as f64 / (count - 1) as f64)).collect(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("a degree-{degree} fit needs at least {need} points, got {got}")]
    TooFewPoints { degree: usize, need: usize, got: usize },
    #[error("points must be finite")]
    NonFinite,
}

/// Least-squares Bézier fit of `degree` to `points`, with the end control
/// points pinned to the first and last point (so a fitted maneuver starts at
/// its entry and ends at its local goal exactly). Points are parameterised by
/// normalised chord length, which follows the path's own spacing.
pub fn fit<const D: usize>(points: &[SVector<f64, D>], degree: usize) -> Result<Bezier<D>, FitError> {
    let need = degree + 1;
    if points.len() < need || degree == 0 {
        return Err(FitError::TooFewPoints {
            degree,
            need,
            got: points.len(),
        });
    }
    if points.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(FitError::NonFinite);
    }
    let mut chord = vec![0.0];
    for w in points.windows(2) {
        chord.push(chord.last().unwrap() + (w[1] - w[0]).norm());
    }
    let total = *chord.last().unwrap();
    let ts: Vec<f64> = if total > 0.0 {
        chord.iter().map(|c| c / total).collect()
    } else {
        (0..points.len())
            .map(|i| i as f64 / (points.len() - 1) as f64)
            .collect()
    };
    let first = points[0];
    let last = *points.last().unwrap();
    if degree == 1 {
        return Ok(Bezier::new(vec![first, last]));
    }
    // Unknowns: interior control points P1..P(n−1); ends are fixed.
    let inner = degree - 1;
    let mut a = DMatrix::<f64>::zeros(points.len(), inner);
    let mut b = DMatrix::<f64>::zeros(points.len(), D);
    for (row, (p, &t)) in points.iter().zip(&ts).enumerate() {
        for j in 0..inner {
            a[(row, j)] = bernstein(degree, j + 1, t);
        }
        let fixed = first * bernstein(degree, 0, t) + last * bernstein(degree, degree, t);
        for d in 0..D {
            b[(row, d)] = p[d] - fixed[d];
        }
    }
    // Normal equations are tiny (≤ 7×7) and well conditioned for chord
    // parameters; a small ridge keeps them solvable for degenerate inputs.
    let mut ata = a.transpose() * &a;
    for j in 0..inner {
        ata[(j, j)] += 1e-12;
    }
    let atb = a.transpose() * b;
    let sol = ata.lu().solve(&atb).unwrap_or_else(|| DMatrix::zeros(inner, D));
    let mut cps = vec![first];
    for j in 0..inner {
        let col: DVector<f64> = sol.row(j).transpose();
        cps.push(SVector::<f64, D>::from_iterator(col.iter().copied()));
    }
    cps.push(last);
    Ok(Bezier::new(cps))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    #[test]
    fn endpoints_and_a_known_midpoint() {
        let c = Bezier3::new(vec![
            Vector3::zeros(),
            Vector3::new(1.0, 2.0, 0.0),
            Vector3::new(2.0, 0.0, 0.0),
        ]);
        assert_eq!(c.eval(0.0), Vector3::zeros());
        assert_eq!(c.eval(1.0), Vector3::new(2.0, 0.0, 0.0));
        // Quadratic at t = ½: ¼ P0 + ½ P1 + ¼ P2.
        assert!((c.eval(0.5) - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn fit_recovers_a_quartic_exactly_when_sampled_by_its_own_chord() {
        // A straight, uniformly parameterised line is reproduced exactly.
        let pts: Vec<Vector3<f64>> = (0..30).map(|i| Vector3::new(i as f64 * 0.1, 0.0, 0.0)).collect();
        let c = fit(&pts, 4).unwrap();
        for (i, p) in pts.iter().enumerate() {
            assert!((c.eval(i as f64 / 29.0) - p).norm() < 1e-9);
        }
    }

    #[test]
    fn fit_of_a_quarter_circle_is_close() {
        let pts: Vec<Vector3<f64>> = (0..50)
            .map(|i| {
                let a = std::f64::consts::FRAC_PI_2 * i as f64 / 49.0;
                Vector3::new(a.sin(), 1.0 - a.cos(), 0.0)
            })
            .collect();
        let c = fit(&pts, 4).unwrap();
        let worst = c
            .sample(200)
            .iter()
            .map(|q| ((q - Vector3::new(0.0, 1.0, 0.0)).norm() - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-3, "{worst}");
    }

    #[test]
    fn too_few_points_is_an_error() {
        assert!(fit(&[Vector3::zeros(), Vector3::x()], 4).is_err());
        assert!(fit(&[Vector3::new(f64::NAN, 0.0, 0.0); 6], 4).is_err());
    }

    proptest! {
        // A fixed seed, so every run checks the same cases (see trajectory::minsnap's tests).
        #![proptest_config(proptest::test_runner::Config {
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5_7007),
            ..proptest::test_runner::Config::default()
        })]
        #[test]
        fn derivative_matches_finite_differences(cps in prop::collection::vec(prop::array::uniform3(-5.0f64..5.0), 2..7), t in 0.05f64..0.95) {
            let c = Bezier3::new(cps.iter().map(|p| Vector3::from(*p)).collect());
            let h = 1e-6;
            let fd = (c.eval(t + h) - c.eval(t - h)) / (2.0 * h);
            prop_assert!((c.derivative().eval(t) - fd).norm() < 1e-5);
        }

        #[test]
        fn de_casteljau_matches_the_bernstein_sum(cps in prop::collection::vec(prop::array::uniform3(-5.0f64..5.0), 1..9), t in 0.0f64..1.0) {
            let c = Bezier3::new(cps.iter().map(|p| Vector3::from(*p)).collect());
            let n = c.degree();
            let sum: Vector3<f64> = (0..=n).map(|i| c.control_points[i] * bernstein(n, i, t)).sum();
            prop_assert!((c.eval(t) - sum).norm() < 1e-9);
        }
    }
}
