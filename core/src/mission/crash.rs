//! What ends a flight early: leaving the bounds, touching an obstacle, or a
//! state that is no longer finite.

use super::report::CrashReason;
use super::setup::Mission;
use nalgebra::Vector3;

/// A crash at `p`: out of the bounds, into an obstacle, or a diverged state.
pub fn check_crash(mission: &Mission, p: &Vector3<f64>) -> Option<CrashReason> {
    check_crash_with_margin(mission, p, 0.0)
}

/// [`check_crash`] with the collision sphere grown by `margin_m`.
pub fn check_crash_with_margin(mission: &Mission, p: &Vector3<f64>, margin_m: f64) -> Option<CrashReason> {
    if !p.iter().all(|c| c.is_finite()) {
        return Some(CrashReason::Diverged);
    }
    let r = mission.vehicle.collision_radius_m + margin_m;
    let b = &mission.course.bounds;
    if (0..3).any(|i| p[i] < b.min[i] + r || p[i] > b.max[i] - r) {
        return Some(CrashReason::OutOfBounds {
            position_m: [p.x, p.y, p.z],
        });
    }
    mission
        .solids
        .iter()
        .position(|o| o.distance_to(p) < r)
        .map(|obstacle| CrashReason::Collision {
            obstacle,
            position_m: [p.x, p.y, p.z],
        })
}
