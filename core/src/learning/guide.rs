//! The fastest timing of the path a flatness prior flies through a maneuver
//! (`Maneuver::guide_path`) within an acceleration budget: shared by the
//! sampler (which turns it into profiles) and the refinement (which fits a
//! primitive to it).

use crate::maneuver::Maneuver;
use nalgebra::Vector3;

/// Time stamps for flying `m`'s path as fast as an acceleration budget allows:
/// the classic forward/backward pass over the path's curvature, entering at
/// the maneuver's entry speed and leaving no faster than `EXIT_SPEED_FACTOR`
/// times the nominal exit speed (the geometric controller takes over there and
/// brakes to the reference).
fn fast_timing(m: &Maneuver, pts: &[Vector3<f64>], accel_mps2: f64) -> Option<Vec<f64>> {
    let n = pts.len();
    if n < 12 {
        return None;
    }
    // Curvature from the circle through points k apart (k·1 cm smooths the samples).
    let k = 5usize;
    let mut kappa = vec![0.0; n];
    for i in 0..n {
        let (a, b, c) = (pts[i.saturating_sub(k)], pts[i], pts[(i + k).min(n - 1)]);
        let (ab, bc, ca) = ((b - a).norm(), (c - b).norm(), (a - c).norm());
        let area2 = (b - a).cross(&(c - a)).norm();
        if ab * bc * ca > 1e-12 {
            kappa[i] = 2.0 * area2 / (ab * bc * ca);
        }
    }
    // Half the budget along the path, the rest across it (a friction-circle split).
    let lateral = accel_mps2 * 0.85;
    let longitudinal = accel_mps2 * 0.5;
    let cap = 12.0f64;
    let mut v: Vec<f64> = kappa
        .iter()
        .map(|q| if *q > 1e-6 { (lateral / q).sqrt().min(cap) } else { cap })
        .collect();
    let u = m.state.entry_speed_mps.max(0.05);
    let exit_nominal = {
        let t = &m.path_time_s;
        ((pts[n - 1] - pts[n - 6]).norm() / (t[n - 1] - t[n - 6]).max(1e-6)).max(0.2)
    };
    v[0] = u.min(v[0].max(u));
    v[n - 1] = v[n - 1].min(EXIT_SPEED_FACTOR * exit_nominal);
    for i in 1..n {
        let ds = (pts[i] - pts[i - 1]).norm();
        v[i] = v[i].min((v[i - 1] * v[i - 1] + 2.0 * longitudinal * ds).sqrt());
    }
    for i in (0..n - 1).rev() {
        let ds = (pts[i + 1] - pts[i]).norm();
        v[i] = v[i].min((v[i + 1] * v[i + 1] + 2.0 * longitudinal * ds).sqrt());
    }
    if v[0] < u - 1e-9 {
        // Cannot slow from u in time for what comes: brake as hard as allowed from u.
        v[0] = u;
        for i in 1..n {
            let ds = (pts[i] - pts[i - 1]).norm();
            v[i] = v[i].max(
                (v[i - 1] * v[i - 1] - 2.0 * longitudinal * ds)
                    .max(0.01)
                    .sqrt()
                    .min(v[i - 1]),
            );
        }
    }
    let mut t = vec![0.0];
    for i in 1..n {
        let ds = (pts[i] - pts[i - 1]).norm();
        t.push(t[i - 1] + 2.0 * ds / (v[i] + v[i - 1]).max(1e-6));
    }
    Some(t)
}

/// The exit speed bound of [`fast_timing`], relative to the nominal exit speed.
///
/// Leaving faster than the nominal exit speed shortens the primitive and the
/// geometric controller brakes along the path after the hand-back; 1.5 was
/// chosen from 1.1, 1.5 and 1.75 by the `agent_lab` example's improvement and
/// held-out crashes (measurements: RESULTS.md, 'Tuning log').
pub const EXIT_SPEED_FACTOR: f64 = 1.5;

/// The path the prior flies and its re-timed stamps within `accel_mps2`.
pub(crate) fn timed_guide(m: &Maneuver, accel_mps2: f64) -> Option<(Vec<Vector3<f64>>, Vec<f64>)> {
    let guide = m.guide_path();
    let t = fast_timing(m, &guide, accel_mps2)?;
    Some((guide, t))
}
