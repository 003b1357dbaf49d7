//! Geometric path planning: an inflated voxel grid of the course, 26-connected
//! A* through it, and line-of-sight shortening of the voxel path to the few
//! waypoints the minimum-snap trajectory is fitted through.
//!
//! [`PlanError`] lives here and is shared with [`crate::trajectory`], so the
//! whole pipeline from course to trajectory reports one error type.

pub mod astar;
pub mod grid;
pub mod shortcut;

pub use astar::{astar, AstarSearch, VoxelPath};
pub use grid::OccupancyGrid;
pub use shortcut::shortcut;

use crate::course::Course;
use nalgebra::Vector3;

/// Everything that can stop a course from being planned. Messages name the
/// offending input so a user can fix the course file or the command line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("inflation margin must be finite and non-negative, got {0} m")]
    BadInflation(f64),
    #[error("speed scale must be finite and positive, got {0}")]
    BadSpeedScale(f64),
    #[error("cannot build the planning grid: {0}")]
    BadGrid(String),
    #[error(
        "{name} at {} is not in free space: it is outside the bounds or within the inflation \
         margin of an obstacle or of the bounds' walls",
        fmt_point(.point)
    )]
    NotFree { name: String, point: Vector3<f64> },
    #[error(
        "no collision-free path from {from_name} at {} to {to_name} at {} on the inflated grid",
        fmt_point(.from),
        fmt_point(.to)
    )]
    NoPath {
        from_name: String,
        from: Vector3<f64>,
        to_name: String,
        to: Vector3<f64>,
    },
    #[error("a trajectory needs at least 2 waypoints, got {0}")]
    TooFewWaypoints(usize),
    #[error("{waypoints} waypoints need {expected} segment durations, got {got}")]
    DurationCount {
        waypoints: usize,
        expected: usize,
        got: usize,
    },
    #[error("waypoint {index} is not finite or beyond 1e9 m: {}", fmt_point(.point))]
    NonFiniteWaypoint { index: usize, point: Vector3<f64> },
    #[error("segment {index} duration must be between 1e-6 and 1e7 s, got {value} s")]
    BadDuration { index: usize, value: f64 },
    #[error(
        "minimum-snap system is singular or too ill-conditioned to solve \
         (relative pivot {pivot:e} at unknown {index}); check for extreme segment durations"
    )]
    Singular { index: usize, pivot: f64 },
    #[error(
        "trajectory still leaves free space in segment(s) {segments:?} after {iterations} \
         repair iterations ({waypoints} waypoints)"
    )]
    RepairFailed {
        iterations: usize,
        waypoints: usize,
        segments: Vec<usize>,
    },
}

pub(crate) fn fmt_point(p: &Vector3<f64>) -> String {
    format!("({:.3}, {:.3}, {:.3})", p.x, p.y, p.z)
}

/// The geometric plan of a whole course, before any timing is attached.
#[derive(Debug, Clone, PartialEq)]
pub struct RoutePlan {
    /// Voxel centres of every A* leg, joined (a leg's first voxel is dropped
    /// when it repeats the previous leg's last one).
    pub astar_path: Vec<Vector3<f64>>,
    /// Line-of-sight waypoints: the exact start, every gate and the exact goal,
    /// with the corners between them.
    pub waypoints: Vec<Vector3<f64>>,
}

/// Names the points of `course.route()` for error messages, mirroring how
/// the route is built (directed gates add a lead-in and lead-out point).
fn route_point_names(course: &Course, route_len: usize) -> Vec<String> {
    let mut names = vec!["start".to_string()];
    for (i, g) in course.gates.iter().enumerate() {
        let n = i + 1;
        if g.direction.is_some() {
            names.extend([
                format!("gate {n} lead-in"),
                format!("gate {n}"),
                format!("gate {n} lead-out"),
            ]);
        } else {
            names.push(format!("gate {n}"));
        }
    }
    names.push("goal".to_string());
    if names.len() != route_len {
        // The route gained points this naming does not know about.
        names = (0..route_len).map(|k| format!("route point {k}")).collect();
    }
    names
}

/// Plans every leg of the route (start, gates in order, goal) and keeps both
/// the raw voxel path and the shortened waypoints.
pub fn plan_route(course: &Course, grid: &OccupancyGrid) -> Result<RoutePlan, PlanError> {
    let route = course.route();
    let names = route_point_names(course, route.len());
    let ids = route
        .iter()
        .zip(&names)
        .map(|(p, name)| {
            grid.voxel_id_of(p)
                .filter(|&id| grid.is_free_id(id))
                .ok_or_else(|| PlanError::NotFree {
                    name: name.clone(),
                    point: *p,
                })
        })
        .collect::<Result<Vec<usize>, PlanError>>()?;
    // One search workspace for all legs: its arrays are as large as the grid.
    let mut search = AstarSearch::new(grid);
    let mut astar_path: Vec<Vector3<f64>> = Vec::new();
    let mut waypoints: Vec<Vector3<f64>> = vec![route[0]];
    for (leg, pair) in route.windows(2).enumerate() {
        let (from, to) = (pair[0], pair[1]);
        let path = search
            .search(grid, ids[leg], ids[leg + 1])
            .ok_or_else(|| PlanError::NoPath {
                from_name: names[leg].clone(),
                from,
                to_name: names[leg + 1].clone(),
                to,
            })?;
        let points: Vec<Vector3<f64>> = path.voxels.iter().map(|&id| grid.voxel_center_of_id(id)).collect();
        let skip = usize::from(astar_path.last() == points.first());
        astar_path.extend_from_slice(&points[skip..]);
        for p in shortcut(grid, &points, from, to).into_iter().skip(1) {
            // Coincident route points (a gate on the start, say) would make a
            // zero-length segment; one waypoint serves both.
            if waypoints.last().is_some_and(|q| (q - p).norm() > 1e-9) {
                waypoints.push(p);
            }
        }
    }
    if waypoints.len() == 1 {
        // Start and goal coincide: keep a two-point (hover) route so a
        // trajectory can still be built.
        waypoints.push(route[route.len() - 1]);
    }
    Ok(RoutePlan { astar_path, waypoints })
}

/// The line-of-sight waypoints through the course's route; see [`plan_route`].
pub fn plan_path(course: &Course, grid: &OccupancyGrid) -> Result<Vec<Vector3<f64>>, PlanError> {
    plan_route(course, grid).map(|r| r.waypoints)
}

/// Test courses built through the course parser, so they keep working as
/// optional course fields are added.
#[cfg(test)]
pub(crate) mod test_courses {
    use crate::course::Course;
    use crate::geometry::Aabb;
    use nalgebra::Vector3;

    fn v(p: &Vector3<f64>) -> String {
        format!("[{}, {}, {}]", p.x, p.y, p.z)
    }

    pub(crate) fn course(
        bounds_max: Vector3<f64>,
        start: Vector3<f64>,
        goal: Vector3<f64>,
        gates: &[Vector3<f64>],
        obstacles: &[Aabb],
    ) -> Course {
        let mut text = format!(
            "name = \"test\"\nstart = {}\ngoal = {}\ngrid_resolution_m = 0.1\n",
            v(&start),
            v(&goal)
        );
        text += &format!("[bounds]\nmin = [0.0, 0.0, 0.0]\nmax = {}\n", v(&bounds_max));
        for g in gates {
            text += &format!("[[gates]]\nposition = {}\n", v(g));
        }
        for o in obstacles {
            text += &format!("[[obstacles]]\nmin = {}\nmax = {}\n", v(&o.min), v(&o.max));
        }
        Course::parse(&text, "test course").expect("test course is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Aabb;

    fn walled_course() -> Course {
        // A wall across x = 4..5 with a doorway at y 4..6, and a gate behind it.
        test_courses::course(
            Vector3::new(10.0, 10.0, 3.0),
            Vector3::new(1.0, 1.0, 1.5),
            Vector3::new(9.0, 9.0, 1.5),
            &[Vector3::new(7.0, 1.0, 1.5)],
            &[
                Aabb::new(Vector3::new(4.0, 0.0, 0.0), Vector3::new(5.0, 4.0, 3.0)),
                Aabb::new(Vector3::new(4.0, 6.0, 0.0), Vector3::new(5.0, 10.0, 3.0)),
            ],
        )
    }

    #[test]
    fn route_keeps_exact_route_points_in_order_and_every_leg_is_visible() {
        let course = walled_course();
        let grid = OccupancyGrid::from_course(&course, 0.2);
        let plan = plan_route(&course, &grid).unwrap();
        let w = &plan.waypoints;
        assert_eq!(w[0], course.start);
        assert_eq!(*w.last().unwrap(), course.goal);
        let gate_at = w.iter().position(|p| *p == course.gates[0].position);
        assert!(gate_at.is_some(), "gate is a waypoint: {w:?}");
        assert_eq!(w.iter().filter(|p| **p == course.gates[0].position).count(), 1);
        for pair in w.windows(2) {
            assert!(grid.segment_is_free(&pair[0], &pair[1]), "{pair:?}");
        }
        // It must go through the doorway, so there is at least one corner per leg.
        assert!(w.len() >= 4, "{w:?}");
        assert!(plan.astar_path.len() > w.len());
        assert_eq!(plan_path(&course, &grid).unwrap(), plan.waypoints);
    }

    #[test]
    fn blocked_or_occupied_route_names_the_problem() {
        let mut course = walled_course();
        course
            .obstacles
            .push(Aabb::new(Vector3::new(4.0, 3.9, 0.0), Vector3::new(5.0, 6.1, 3.0)));
        let grid = OccupancyGrid::from_course(&course, 0.2);
        let e = plan_path(&course, &grid).unwrap_err().to_string();
        assert!(e.contains("no collision-free path from start"), "{e}");
        assert!(e.contains("to gate 1"), "{e}");

        let mut course = walled_course();
        course.goal = Vector3::new(4.5, 1.0, 1.5);
        let grid = OccupancyGrid::from_course(&course, 0.2);
        let e = plan_path(&course, &grid).unwrap_err().to_string();
        assert!(
            e.starts_with("goal at (4.500, 1.000, 1.500) is not in free space"),
            "{e}"
        );

        let mut course = walled_course();
        course.start = Vector3::new(0.05, 1.0, 1.5);
        let grid = OccupancyGrid::from_course(&course, 0.2);
        let e = plan_path(&course, &grid).unwrap_err().to_string();
        assert!(e.starts_with("start at"), "{e}");
    }

    #[test]
    fn coincident_start_and_goal_give_a_two_point_route() {
        let mut course = walled_course();
        course.gates.clear();
        course.goal = course.start;
        let grid = OccupancyGrid::from_course(&course, 0.2);
        let w = plan_path(&course, &grid).unwrap();
        assert_eq!(w, vec![course.start, course.start]);
    }
}
