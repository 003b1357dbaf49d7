//! Piecewise degree-7 polynomials in 3D: the trajectory type the controller
//! samples every tick.
//!
//! Each segment is stored in its own normalised time s = (t − t_k)/T_k ∈ [0, 1].
//! That keeps coefficients of similar magnitude whatever the durations (no
//! t⁷ blow-up on long segments), and makes uniform time scaling exact and free:
//! only the durations change, the coefficients do not.

use crate::planning::PlanError;
use nalgebra::Vector3;
use serde::Serialize;

/// Coefficients per axis of one segment (degree 7).
pub const COEFFS: usize = 8;

/// Per segment, per axis (x, y, z): p(s) = Σᵢ cᵢ sⁱ.
pub type SegmentCoeffs = [[f64; COEFFS]; 3];

/// Falling factorials i!/(i−k)! for derivative orders k = 0..=4 (0 for i < k).
const FALLING: [[f64; COEFFS]; 5] = {
    let mut t = [[0.0; COEFFS]; 5];
    let mut k = 0;
    while k < 5 {
        let mut i = k;
        while i < COEFFS {
            let mut f = 1.0;
            let mut m = 0;
            while m < k {
                f *= (i - m) as f64;
                m += 1;
            }
            t[k][i] = f;
            i += 1;
        }
        k += 1;
    }
    t
};

/// The differentially flat outputs the geometric controller needs (yaw is
/// held constant by the pipeline, so it is not part of the trajectory).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FlatOutput {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub acc: Vector3<f64>,
    pub jerk: Vector3<f64>,
    pub snap: Vector3<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PiecewisePolynomial {
    waypoints: Vec<Vector3<f64>>,
    durations_s: Vec<f64>,
    /// Time at each waypoint; `knots_s[0] == 0`.
    knots_s: Vec<f64>,
    coeffs: Vec<SegmentCoeffs>,
}

/// Checks the inputs every trajectory constructor shares.
/// Segment durations outside this range are refused: below a microsecond the
/// k-th time derivative scales by T^-k and overflows f64 (snap of a 1e-300 s
/// segment is infinite), and no flight lasts longer than the upper bound.
pub const SEGMENT_DURATION_RANGE_S: (f64, f64) = (1e-6, 1e7);
/// Waypoint coordinates beyond this magnitude (a million km) are refused, so
/// every intermediate product of the solve stays finite.
pub const MAX_COORDINATE_M: f64 = 1e9;

pub(crate) fn validate(waypoints: &[Vector3<f64>], durations_s: &[f64]) -> Result<(), PlanError> {
    if waypoints.len() < 2 {
        return Err(PlanError::TooFewWaypoints(waypoints.len()));
    }
    if durations_s.len() != waypoints.len() - 1 {
        return Err(PlanError::DurationCount {
            waypoints: waypoints.len(),
            expected: waypoints.len() - 1,
            got: durations_s.len(),
        });
    }
    if let Some((index, point)) = waypoints
        .iter()
        .enumerate()
        .find(|(_, p)| !p.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE_M))
    {
        return Err(PlanError::NonFiniteWaypoint { index, point: *point });
    }
    if let Some((index, &value)) = durations_s
        .iter()
        .enumerate()
        .find(|(_, &d)| !(SEGMENT_DURATION_RANGE_S.0..=SEGMENT_DURATION_RANGE_S.1).contains(&d))
    {
        return Err(PlanError::BadDuration { index, value });
    }
    Ok(())
}

/// Value of the k-th s-derivative of one axis' polynomial (Horner).
#[inline(always)]
fn eval(c: &[f64; COEFFS], s: f64, k: usize) -> f64 {
    let mut acc = 0.0;
    for i in (k..COEFFS).rev() {
        acc = acc * s + c[i] * FALLING[k][i];
    }
    acc
}

impl PiecewisePolynomial {
    /// Builds from per-segment coefficients in normalised time (see the
    /// module docs). `waypoints[k]` is recorded as the position at knot k; it
    /// is the caller's job that the coefficients pass through it.
    pub fn from_normalised(
        waypoints: Vec<Vector3<f64>>,
        durations_s: Vec<f64>,
        coeffs: Vec<SegmentCoeffs>,
    ) -> Result<Self, PlanError> {
        validate(&waypoints, &durations_s)?;
        if coeffs.len() != durations_s.len() {
            return Err(PlanError::DurationCount {
                waypoints: coeffs.len() + 1,
                expected: coeffs.len(),
                got: durations_s.len(),
            });
        }
        if let Some(index) = coeffs.iter().position(|c| !c.iter().flatten().all(|v| v.is_finite())) {
            return Err(PlanError::Singular { index, pivot: f64::NAN });
        }
        let knots_s = knots(&durations_s);
        Ok(Self {
            waypoints,
            durations_s,
            knots_s,
            coeffs,
        })
    }

    pub fn duration_s(&self) -> f64 {
        *self.knots_s.last().expect("at least one segment")
    }

    /// Time at each waypoint, starting at 0 and ending at [`Self::duration_s`].
    pub fn knot_times(&self) -> &[f64] {
        &self.knots_s
    }

    pub fn segment_durations_s(&self) -> &[f64] {
        &self.durations_s
    }

    pub fn segment_count(&self) -> usize {
        self.coeffs.len()
    }

    pub fn waypoints(&self) -> &[Vector3<f64>] {
        &self.waypoints
    }

    /// Normalised-time coefficients of every segment.
    pub fn coefficients(&self) -> &[SegmentCoeffs] {
        &self.coeffs
    }

    /// Segment containing `t` (clamped to [0, duration]; NaN reads as 0) and
    /// the normalised time in it. At a knot the later segment is used.
    #[inline]
    fn locate(&self, t: f64) -> (usize, f64) {
        let t = if t > 0.0 { t.min(self.duration_s()) } else { 0.0 };
        let interior = &self.knots_s[1..self.knots_s.len() - 1];
        let k = interior.partition_point(|&knot| knot <= t);
        let s = ((t - self.knots_s[k]) / self.durations_s[k]).clamp(0.0, 1.0);
        (k, s)
    }

    #[inline]
    fn eval_segment(&self, k: usize, s: f64) -> FlatOutput {
        let c = &self.coeffs[k];
        let inv_t = 1.0 / self.durations_s[k];
        let mut out = [Vector3::zeros(); 5];
        let mut scale = 1.0;
        for (order, v) in out.iter_mut().enumerate() {
            *v = Vector3::new(eval(&c[0], s, order), eval(&c[1], s, order), eval(&c[2], s, order)) * scale;
            scale *= inv_t;
        }
        let [pos, vel, acc, jerk, snap] = out;
        FlatOutput {
            pos,
            vel,
            acc,
            jerk,
            snap,
        }
    }

    /// All flat outputs at time `t` (clamped to [0, duration]). Allocation
    /// free: a binary search over the knots and five Horner evaluations.
    #[inline]
    pub fn sample(&self, t: f64) -> FlatOutput {
        let (k, s) = self.locate(t);
        self.eval_segment(k, s)
    }

    /// Position only, for dense collision checks.
    #[inline]
    pub fn position(&self, t: f64) -> Vector3<f64> {
        let (k, s) = self.locate(t);
        self.position_in_segment(k, s)
    }

    /// Position of one segment at normalised time `s` ∈ [0, 1] (not clamped).
    #[inline]
    pub(crate) fn position_in_segment(&self, segment: usize, s: f64) -> Vector3<f64> {
        let c = &self.coeffs[segment];
        Vector3::new(eval(&c[0], s, 0), eval(&c[1], s, 0), eval(&c[2], s, 0))
    }

    /// Flat outputs of one segment at a local time (clamped to the segment),
    /// whichever segment a global time would pick; used to compare the left
    /// and right limits at a knot.
    pub fn sample_in_segment(&self, segment: usize, local_t_s: f64) -> Option<FlatOutput> {
        let duration = *self.durations_s.get(segment)?;
        let s = if local_t_s > 0.0 {
            (local_t_s / duration).min(1.0)
        } else {
            0.0
        };
        Some(self.eval_segment(segment, s))
    }

    /// ∫|snap|² dt over the whole trajectory, exactly: per segment the snap
    /// is a cubic in s, and ∫₀^T |d⁴p/dt⁴|² dt = T⁻⁷ ∫₀¹ |d⁴p/ds⁴|² ds.
    pub fn snap_integral(&self) -> f64 {
        let mut total = 0.0;
        for (c, &t) in self.coeffs.iter().zip(&self.durations_s) {
            let mut seg = 0.0;
            for axis in c {
                let q: [f64; 4] = [0, 1, 2, 3].map(|a| axis[a + 4] * FALLING[4][a + 4]);
                for (a, qa) in q.iter().enumerate() {
                    for (b, qb) in q.iter().enumerate() {
                        seg += qa * qb / (a + b + 1) as f64;
                    }
                }
            }
            total += seg / t.powi(7);
        }
        total
    }

    /// The same path flown `speed_scale` times faster: every duration is
    /// divided by it, so velocities scale by `speed_scale`, accelerations by
    /// its square and so on, while the geometry is untouched.
    pub fn time_scaled(&self, speed_scale: f64) -> Result<Self, PlanError> {
        if !(speed_scale.is_finite() && speed_scale > 0.0) {
            return Err(PlanError::BadSpeedScale(speed_scale));
        }
        let durations_s: Vec<f64> = self.durations_s.iter().map(|d| d / speed_scale).collect();
        if let Some((index, &value)) = durations_s
            .iter()
            .enumerate()
            .find(|(_, &d)| !(SEGMENT_DURATION_RANGE_S.0..=SEGMENT_DURATION_RANGE_S.1).contains(&d))
        {
            return Err(PlanError::BadDuration { index, value });
        }
        Ok(Self {
            waypoints: self.waypoints.clone(),
            knots_s: knots(&durations_s),
            durations_s,
            coeffs: self.coeffs.clone(),
        })
    }
}

fn knots(durations_s: &[f64]) -> Vec<f64> {
    let mut knots = Vec::with_capacity(durations_s.len() + 1);
    let mut t = 0.0;
    knots.push(t);
    for d in durations_s {
        t += d;
        knots.push(t);
    }
    knots
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x(t) = t² on a first segment of 2 s, then a line with matching slope.
    fn two_segments() -> PiecewisePolynomial {
        let mut a = [[0.0; COEFFS]; 3];
        a[0][2] = 4.0; // x = (2s)² = t²
        let mut b = [[0.0; COEFFS]; 3];
        b[0][0] = 4.0;
        b[0][1] = 4.0; // slope 4 m/s × 1 s
        b[2][7] = 1.0; // z = s⁷, t in [2, 3]
        PiecewisePolynomial::from_normalised(
            vec![
                Vector3::zeros(),
                Vector3::new(4.0, 0.0, 0.0),
                Vector3::new(8.0, 0.0, 1.0),
            ],
            vec![2.0, 1.0],
            vec![a, b],
        )
        .unwrap()
    }

    #[test]
    fn samples_derivatives_in_physical_time() {
        let p = two_segments();
        assert_eq!(p.duration_s(), 3.0);
        assert_eq!(p.knot_times(), &[0.0, 2.0, 3.0]);
        let f = p.sample(1.5);
        assert!((f.pos.x - 2.25).abs() < 1e-12);
        assert!((f.vel.x - 3.0).abs() < 1e-12);
        assert!((f.acc.x - 2.0).abs() < 1e-12);
        assert_eq!(f.jerk.x, 0.0);
        let f = p.sample(2.5); // s = 0.5 in the second segment
        assert!((f.pos.x - 6.0).abs() < 1e-12 && (f.vel.x - 4.0).abs() < 1e-12);
        assert!((f.pos.z - 0.5f64.powi(7)).abs() < 1e-15);
        assert!((f.snap.z - 840.0 * 0.5f64.powi(3)).abs() < 1e-9);
        assert_eq!(p.position(2.5), f.pos);
        // Clamping and NaN.
        assert_eq!(p.sample(-1.0), p.sample(0.0));
        assert_eq!(p.sample(f64::NAN), p.sample(0.0));
        assert_eq!(p.sample(99.0).pos, Vector3::new(8.0, 0.0, 1.0));
        assert!(p.sample_in_segment(2, 0.0).is_none());
        assert_eq!(p.sample_in_segment(0, 2.0).unwrap().pos.x, 4.0);
    }

    #[test]
    fn snap_integral_is_exact() {
        // Only z in segment 2 has snap: 840 s³ / T⁴ with T = 1, ∫ 840² s⁶ ds = 840²/7.
        let p = two_segments();
        assert!((p.snap_integral() - 840.0 * 840.0 / 7.0).abs() < 1e-6);
        // Against fine midpoint quadrature on a slower copy.
        let q = p.time_scaled(0.5).unwrap();
        let n = 200_000;
        let dt = q.duration_s() / n as f64;
        let quad: f64 = (0..n)
            .map(|i| q.sample((i as f64 + 0.5) * dt).snap.norm_squared() * dt)
            .sum();
        assert!(
            (q.snap_integral() - quad).abs() < 1e-6 * quad,
            "{} vs {quad}",
            q.snap_integral()
        );
    }

    #[test]
    fn bad_construction_is_an_error() {
        let c = vec![[[0.0; COEFFS]; 3]];
        let w = vec![Vector3::zeros(), Vector3::zeros()];
        assert!(PiecewisePolynomial::from_normalised(w.clone(), vec![0.0], c.clone()).is_err());
        assert!(PiecewisePolynomial::from_normalised(w.clone(), vec![1.0, 1.0], c.clone()).is_err());
        assert!(PiecewisePolynomial::from_normalised(w.clone(), vec![1.0], vec![]).is_err());
        let mut nan = c.clone();
        nan[0][1][3] = f64::NAN;
        assert!(PiecewisePolynomial::from_normalised(w.clone(), vec![1.0], nan).is_err());
        let p = PiecewisePolynomial::from_normalised(w, vec![1.0], c).unwrap();
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-320] {
            assert!(p.time_scaled(bad).is_err(), "{bad}");
        }
    }
}
