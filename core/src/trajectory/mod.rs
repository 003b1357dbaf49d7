//! Timed trajectories: minimum-snap polynomials through the planner's
//! waypoints, repaired until collision-free, then time-scaled to the
//! requested speed.

pub mod allocation;
pub mod minsnap;
pub mod polynomial;
pub mod repair;

pub use allocation::{allocate_durations, nominal_durations};
pub use minsnap::min_snap;
pub use polynomial::{FlatOutput, PiecewisePolynomial};
pub use repair::{colliding_segments, repair, Repaired};

use crate::course::Course;
use crate::planning::{plan_route, OccupancyGrid, PlanError};
use nalgebra::Vector3;

/// Everything the baseline pipeline produced for a course, kept for display
/// and analysis as well as for flying.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub grid: OccupancyGrid,
    /// Joined voxel-centre paths of every A* leg.
    pub astar_path: Vec<Vector3<f64>>,
    /// The waypoints the trajectory passes through: line-of-sight corners
    /// plus any midpoints collision repair inserted.
    pub waypoints: Vec<Vector3<f64>>,
    /// Already time-scaled to the requested speed scale.
    pub trajectory: PiecewisePolynomial,
}

/// The whole baseline planner: grid → A* per route leg → line-of-sight
/// shortening → minimum snap with nominal durations → collision repair, all
/// at speed scale 1, then time-scaled. Because min-snap is invariant under
/// uniform time scaling (see [`allocation`]), the path in space is the same
/// at every `speed_scale`, and so is its collision-freedom.
pub fn plan_course(course: &Course, inflate_m: f64, speed_scale: f64) -> Result<Plan, PlanError> {
    if !(speed_scale.is_finite() && speed_scale > 0.0) {
        return Err(PlanError::BadSpeedScale(speed_scale));
    }
    let grid = OccupancyGrid::try_from_course(course, inflate_m)?;
    let route = plan_route(course, &grid)?;
    let repaired = repair(&grid, &route.waypoints)?;
    let trajectory = repaired.trajectory.time_scaled(speed_scale)?;
    Ok(Plan {
        grid,
        astar_path: route.astar_path,
        waypoints: repaired.waypoints,
        trajectory,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Independent of the repair's own per-segment sampling: uniform in time,
    /// at most ~5 mm of travel apart.
    fn assert_collision_free(plan: &Plan, what: &str) {
        let t = &plan.trajectory;
        let coarse = 2000;
        let speed_estimate = (0..=coarse)
            .map(|i| t.sample(t.duration_s() * i as f64 / coarse as f64).vel.norm())
            .fold(0.0, f64::max);
        let n = ((speed_estimate * t.duration_s() / 0.004) as usize).max(10_000);
        let mut max_speed: f64 = 0.0;
        for i in 0..=n {
            let time = t.duration_s() * i as f64 / n as f64;
            let f = t.sample(time);
            max_speed = max_speed.max(f.vel.norm());
            assert!(
                plan.grid.is_free_point(&f.pos),
                "{what}: sample at t = {time} s, {:?}, is not free",
                f.pos
            );
        }
        // The sampling density above must really be below 5 mm of travel.
        assert!(
            max_speed * t.duration_s() / n as f64 <= 0.005,
            "{what}: sampling too sparse"
        );
    }

    #[test]
    fn builtin_courses_plan_collision_free() {
        for (name, _) in crate::course::BUILTIN {
            let course = Course::load(name).unwrap();
            let plan = plan_course(&course, 0.2, 1.0).unwrap_or_else(|e| panic!("{name}: {e}"));
            let w = &plan.waypoints;
            assert_eq!(w[0], course.start, "{name}");
            assert_eq!(*w.last().unwrap(), course.goal, "{name}");
            // Gates in order.
            let mut from = 0;
            for (i, g) in course.gates.iter().enumerate() {
                let at = w[from..].iter().position(|p| *p == g.position);
                from += at.unwrap_or_else(|| panic!("{name}: gate {i} missing or out of order"));
            }
            let knots = plan.trajectory.knot_times();
            for (k, p) in w.iter().enumerate() {
                assert!(
                    (plan.trajectory.sample(knots[k]).pos - p).norm() < 1e-9,
                    "{name}: waypoint {k}"
                );
            }
            assert_collision_free(&plan, name);
        }
    }

    #[test]
    fn speed_scale_changes_timing_not_geometry() {
        let course = Course::load("maze").unwrap();
        let slow = plan_course(&course, 0.2, 1.0).unwrap();
        let fast = plan_course(&course, 0.2, 2.5).unwrap();
        assert_eq!(slow.waypoints, fast.waypoints);
        let (ts, tf) = (&slow.trajectory, &fast.trajectory);
        assert!((ts.duration_s() / 2.5 - tf.duration_s()).abs() < 1e-9);
        for i in 0..=50 {
            let t = ts.duration_s() * i as f64 / 50.0;
            assert!((ts.sample(t).pos - tf.sample(t / 2.5).pos).norm() < 1e-9);
        }
    }

    #[test]
    fn bad_arguments_are_errors() {
        let course = Course::load("lab").unwrap();
        for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = plan_course(&course, 0.2, s).unwrap_err();
            assert!(matches!(e, PlanError::BadSpeedScale(_)), "{e}");
            assert!(
                e.to_string().starts_with("speed scale must be finite and positive"),
                "{e}"
            );
        }
        for m in [-0.1, f64::NAN, f64::INFINITY] {
            let e = plan_course(&course, m, 1.0).unwrap_err().to_string();
            assert!(e.starts_with("inflation margin must be finite and non-negative"), "{e}");
        }
        // A margin so wide nothing is free names the start.
        let e = plan_course(&course, 100.0, 1.0).unwrap_err().to_string();
        assert!(e.starts_with("start at"), "{e}");
    }
}
