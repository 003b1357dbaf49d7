//! Segment time allocation: how long each leg between waypoints may take.
//!
//! Heuristic: each segment gets the time of a rest-to-rest trapezoidal
//! velocity profile over its straight length with cruise speed
//! [`NOMINAL_SPEED_MPS`] (1 m/s) and acceleration [`NOMINAL_ACCEL_MPS2`]
//! (1 m/s²) — `L/v + v/a` when the segment is long enough to reach cruise
//! speed, `2·√(L/a)` when it is not — and never less than
//! [`MIN_SEGMENT_DURATION_S`]. Compared with plain `L/v`, short segments get
//! proportionally more time, which keeps min-snap from overshooting around
//! the tight corners where short segments occur, and zero-length segments
//! still get a positive duration.
//!
//! Speed is then set by ONE global `speed_scale` dividing every duration.
//! Minimum snap is invariant under uniform time scaling: with all durations
//! divided by σ, every feasible trajectory p(t) maps to p(σt), which meets the
//! same waypoint, rest and continuity constraints, and its snap cost is
//! multiplied by the same σ⁷ for all candidates, so the optimum maps to the
//! optimum. The path in space is therefore identical at every speed scale; the
//! planner exploits that by solving (and repairing collisions) once at scale 1
//! and time-scaling the result with
//! [`PiecewisePolynomial::time_scaled`](super::PiecewisePolynomial::time_scaled).

use crate::planning::PlanError;
use nalgebra::Vector3;

pub const NOMINAL_SPEED_MPS: f64 = 1.0;
pub const NOMINAL_ACCEL_MPS2: f64 = 1.0;
pub const MIN_SEGMENT_DURATION_S: f64 = 0.1;

/// Nominal (speed scale 1) duration of a straight segment of `length_m`.
pub fn segment_duration_s(length_m: f64) -> f64 {
    let (v, a) = (NOMINAL_SPEED_MPS, NOMINAL_ACCEL_MPS2);
    let t = if length_m >= v * v / a {
        length_m / v + v / a
    } else {
        2.0 * (length_m.max(0.0) / a).sqrt()
    };
    t.max(MIN_SEGMENT_DURATION_S)
}

/// Nominal durations of every segment between consecutive waypoints.
pub fn nominal_durations(waypoints: &[Vector3<f64>]) -> Vec<f64> {
    waypoints
        .windows(2)
        .map(|w| segment_duration_s((w[1] - w[0]).norm()))
        .collect()
}

/// Durations at a speed scale: the nominal ones divided by `speed_scale`.
pub fn allocate_durations(waypoints: &[Vector3<f64>], speed_scale: f64) -> Result<Vec<f64>, PlanError> {
    if !(speed_scale.is_finite() && speed_scale > 0.0) {
        return Err(PlanError::BadSpeedScale(speed_scale));
    }
    Ok(nominal_durations(waypoints)
        .into_iter()
        .map(|t| t / speed_scale)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_durations() {
        assert!((segment_duration_s(3.0) - 4.0).abs() < 1e-12);
        assert!((segment_duration_s(1.0) - 2.0).abs() < 1e-12);
        assert!((segment_duration_s(0.25) - 1.0).abs() < 1e-12);
        assert_eq!(segment_duration_s(0.0), MIN_SEGMENT_DURATION_S);
        // Continuous at the switch and increasing.
        assert!((segment_duration_s(1.0 - 1e-9) - segment_duration_s(1.0)).abs() < 1e-8);
        let w = [
            Vector3::zeros(),
            Vector3::new(3.0, 0.0, 0.0),
            Vector3::new(3.0, 4.0, 0.0),
        ];
        assert_eq!(nominal_durations(&w), vec![4.0, 5.0]);
        assert_eq!(allocate_durations(&w, 2.0).unwrap(), vec![2.0, 2.5]);
        assert!(nominal_durations(&w[..1]).is_empty());
    }

    #[test]
    fn bad_speed_scale_is_an_error() {
        let w = [Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0)];
        for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = allocate_durations(&w, s).unwrap_err();
            assert!(e.to_string().contains("speed scale must be finite and positive"), "{e}");
        }
    }
}
