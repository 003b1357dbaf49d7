//! Collision repair: min-snap rounds the corners of the line-of-sight path and
//! can swing out of free space near them. The straight line between two
//! consecutive waypoints is free, with some clearance (that is how the
//! shortcut chose them), so adding the midpoint of an offending segment pulls
//! the trajectory toward that free line; repeated, this converges on the
//! polyline itself.

use super::allocation::nominal_durations;
use super::minsnap::min_snap;
use super::PiecewisePolynomial;
use crate::planning::{OccupancyGrid, PlanError};
use nalgebra::Vector3;

/// Rounds of midpoint insertion before giving up. Each round at least halves
/// the offending segments, so 12 rounds shrink a 10 m segment to ~2.5 mm.
pub const MAX_REPAIR_ITERATIONS: usize = 12;

/// Largest travel between collision-check samples (further capped at a
/// quarter voxel on coarse grids).
pub const CHECK_STEP_M: f64 = 0.01;

/// Segments of the trajectory that leave free space, in increasing order.
///
/// Samples are at most a step of travel apart and each must have the cube
/// of half a step around it in free voxels, so every point of the curve —
/// not only the samples — lies in a free voxel: any point is within half a
/// step of a sample. Point samples alone would let the curve clip a voxel
/// corner between two of them, and a denser check elsewhere (a test, the
/// simulator) would then disagree.
pub fn colliding_segments(trajectory: &PiecewisePolynomial, grid: &OccupancyGrid) -> Vec<usize> {
    let step = CHECK_STEP_M.min(0.25 * grid.resolution_m());
    (0..trajectory.segment_count())
        .filter(|&k| {
            // Arc length from a coarse polyline; a chordal estimate is short of
            // the true length, hence the margin on the sample count.
            const COARSE: usize = 32;
            let arc: f64 = (0..COARSE)
                .map(|i| {
                    let a = trajectory.position_in_segment(k, i as f64 / COARSE as f64);
                    let b = trajectory.position_in_segment(k, (i + 1) as f64 / COARSE as f64);
                    (b - a).norm()
                })
                .sum();
            let n = ((1.25 * arc / step).ceil() as usize).max(COARSE);
            (0..=n).any(|i| !grid.box_is_free(&trajectory.position_in_segment(k, i as f64 / n as f64), 0.5 * step))
        })
        .collect()
}

/// A collision-free trajectory at speed scale 1 and the waypoints it ended
/// up passing through.
#[derive(Debug, Clone, PartialEq)]
pub struct Repaired {
    pub waypoints: Vec<Vector3<f64>>,
    pub trajectory: PiecewisePolynomial,
    /// Rounds of midpoint insertion that were needed (0: none).
    pub iterations: usize,
}

/// Min-snap through `waypoints` with nominal durations, subdividing
/// offending segments until every sample is in a free voxel.
pub fn repair(grid: &OccupancyGrid, waypoints: &[Vector3<f64>]) -> Result<Repaired, PlanError> {
    // A waypoint in occupied space can never be repaired away.
    if let Some((i, p)) = waypoints.iter().enumerate().find(|(_, p)| !grid.is_free_point(p)) {
        return Err(PlanError::NotFree {
            name: format!("waypoint {i}"),
            point: *p,
        });
    }
    let mut waypoints = waypoints.to_vec();
    let mut iterations = 0;
    loop {
        let trajectory = min_snap(&waypoints, &nominal_durations(&waypoints))?;
        let bad = colliding_segments(&trajectory, grid);
        if bad.is_empty() {
            return Ok(Repaired {
                waypoints,
                trajectory,
                iterations,
            });
        }
        if iterations == MAX_REPAIR_ITERATIONS {
            return Err(PlanError::RepairFailed {
                iterations,
                waypoints: waypoints.len(),
                segments: bad,
            });
        }
        // From the back, so earlier indices stay valid.
        for &k in bad.iter().rev() {
            let mid = (waypoints[k] + waypoints[k + 1]) * 0.5;
            waypoints.insert(k + 1, mid);
        }
        iterations += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::course::Course;
    use crate::geometry::Aabb;
    use crate::planning::test_courses;

    fn box_course() -> Course {
        test_courses::course(
            Vector3::new(10.0, 10.0, 2.0),
            Vector3::new(1.0, 2.7, 1.0),
            Vector3::new(7.3, 9.0, 1.0),
            &[],
            &[Aabb::new(Vector3::new(3.0, 3.0, 0.0), Vector3::new(7.0, 7.0, 2.0))],
        )
    }

    /// A wall at x = 4..5 with a doorway at y = 4..6; start low on the left,
    /// goal high on the right, so the line-of-sight path runs diagonally
    /// through the doorway, grazing the lower jamb, and the curve bowing off
    /// that line cuts across the jamb's corner.
    fn doorway_course() -> Course {
        test_courses::course(
            Vector3::new(10.0, 10.0, 2.0),
            Vector3::new(1.0, 1.0, 1.0),
            Vector3::new(6.0, 9.0, 1.0),
            &[],
            &[
                Aabb::new(Vector3::new(4.0, 0.0, 0.0), Vector3::new(5.0, 4.0, 2.0)),
                Aabb::new(Vector3::new(4.0, 6.0, 0.0), Vector3::new(5.0, 10.0, 2.0)),
            ],
        )
    }

    #[test]
    fn repair_fixes_a_trajectory_that_cuts_the_corner() {
        let course = doorway_course();
        let grid = OccupancyGrid::from_course(&course, 0.2);
        let waypoints = crate::planning::plan_path(&course, &grid).unwrap();
        for pair in waypoints.windows(2) {
            assert!(grid.segment_is_free(&pair[0], &pair[1]));
        }
        let initial = min_snap(&waypoints, &nominal_durations(&waypoints)).unwrap();
        assert!(
            !colliding_segments(&initial, &grid).is_empty(),
            "the test needs a colliding start"
        );
        // It is an obstacle (the lower jamb's corner), not a wall, that is hit.
        let closest = (0..=4000)
            .map(|i| course.obstacle_distance(&initial.position(initial.duration_s() * i as f64 / 4000.0)))
            .fold(f64::INFINITY, f64::min);
        assert!(
            closest < 0.2,
            "the initial trajectory should cut a jamb's corner: {closest} m"
        );

        let fixed = repair(&grid, &waypoints).unwrap();
        assert!(fixed.iterations > 0 && fixed.waypoints.len() > waypoints.len());
        let mut from = 0;
        for p in &waypoints {
            from += fixed.waypoints[from..]
                .iter()
                .position(|q| q == p)
                .expect("original waypoints kept in order");
        }
        let t = &fixed.trajectory;
        let n = 20_000;
        for i in 0..=n {
            let p = t.position(t.duration_s() * i as f64 / n as f64);
            assert!(grid.is_free_point(&p), "sample {i} at {p:?} is not free");
        }
        assert!(colliding_segments(t, &grid).is_empty());
    }

    #[test]
    fn repair_reports_failure_and_occupied_waypoints() {
        let course = box_course();
        let grid = OccupancyGrid::from_course(&course, 0.2);
        let e = repair(&grid, &[course.start, Vector3::new(5.0, 5.0, 1.0)]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("waypoint 1 at (5.000, 5.000, 1.000) is not in free space"),
            "{e}"
        );
        // A straight leg through the box cannot be repaired by subdivision.
        let through = [Vector3::new(2.0, 5.0, 1.0), Vector3::new(8.0, 5.0, 1.0)];
        let e = repair(&grid, &through).unwrap_err();
        assert!(
            matches!(
                e,
                PlanError::RepairFailed {
                    iterations: MAX_REPAIR_ITERATIONS,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("after 12 repair iterations"), "{e}");
    }
}
