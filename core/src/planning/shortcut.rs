//! Line-of-sight shortening: the voxel staircase of A* becomes a few long
//! straight legs, which is what gives minimum-snap room to be smooth.

use super::OccupancyGrid;
use nalgebra::Vector3;

/// L∞ clearance, in voxels, a line-of-sight leg keeps from occupied voxels.
pub const SIGHT_CLEARANCE_VOXELS: f64 = 0.125;

/// Greedy shortening of a voxel path: from each kept point jump to the
/// farthest later path point still in sight: a straight segment with a
/// clearance of [`SIGHT_CLEARANCE_VOXELS`] from occupied voxels (see
/// [`OccupancyGrid::segment_is_clear`]), so that the trajectory fitted
/// through the waypoints has room to deviate from the straight legs and
/// collision repair, which pulls it toward them, can succeed.
///
/// The path's first and last voxel centres are replaced by the exact `start`
/// and `goal`, so the waypoints begin and end where the route does rather
/// than at voxel centres. Because A* edges never cut corners, the next path
/// point is always in sight (an edge between voxel centres keeps half a
/// voxel from the block it crosses) and the scan always makes progress; if it were
/// not (a path from elsewhere), the next point is kept anyway so the result
/// still follows the path.
pub fn shortcut(
    grid: &OccupancyGrid,
    path: &[Vector3<f64>],
    start: Vector3<f64>,
    goal: Vector3<f64>,
) -> Vec<Vector3<f64>> {
    let mut points: Vec<Vector3<f64>> = path.to_vec();
    match points.len() {
        0 | 1 => return vec![start, goal],
        n => {
            points[0] = start;
            points[n - 1] = goal;
        }
    }
    let last = points.len() - 1;
    let half = SIGHT_CLEARANCE_VOXELS * 2.0 * grid.resolution_m();
    let mut out = vec![start];
    let mut i = 0;
    while i < last {
        let mut j = last;
        while j > i + 1 && !grid.segment_is_clear(&points[i], &points[j], half) {
            j -= 1;
        }
        out.push(points[j]);
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::astar;

    #[test]
    fn shortcut_keeps_ends_and_only_visible_legs() {
        // 10×10×1 voxels with an L-shaped wall forcing two corners.
        let dims = [10, 10, 1];
        let occupied: Vec<bool> = (0..100)
            .map(|i| {
                let (x, y) = (i % 10, i / 10);
                (x == 4 && y <= 6) || (y == 6 && (4..=7).contains(&x))
            })
            .collect();
        let grid = OccupancyGrid::from_voxels(Vector3::zeros(), 1.0, dims, occupied).unwrap();
        let start = Vector3::new(1.2, 1.3, 0.5);
        let goal = Vector3::new(6.1, 1.4, 0.5);
        let path = astar(&grid, &start, &goal).unwrap();
        let short = shortcut(&grid, &path, start, goal);
        assert_eq!(short[0], start);
        assert_eq!(*short.last().unwrap(), goal);
        assert!(short.len() >= 3 && short.len() < path.len(), "{short:?}");
        for pair in short.windows(2) {
            assert!(grid.segment_is_free(&pair[0], &pair[1]), "{pair:?}");
        }
        // Inner legs keep their clearance (the first and last may not: the
        // exact start and goal can sit anywhere in their voxels).
        for pair in short[1..short.len() - 1].windows(2) {
            assert!(grid.segment_is_clear(&pair[0], &pair[1], 0.25), "{pair:?}");
        }
        let length = |p: &[Vector3<f64>]| p.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>();
        let mut snapped = path.clone();
        snapped[0] = start;
        *snapped.last_mut().unwrap() = goal;
        assert!(length(&short) < length(&snapped) - 0.1, "{short:?} {snapped:?}");
    }

    #[test]
    fn degenerate_paths_become_two_points() {
        let grid = OccupancyGrid::from_voxels(Vector3::zeros(), 1.0, [2, 2, 2], vec![false; 8]).unwrap();
        let (a, b) = (Vector3::new(0.2, 0.2, 0.2), Vector3::new(0.4, 0.4, 0.4));
        assert_eq!(shortcut(&grid, &[], a, b), vec![a, b]);
        assert_eq!(shortcut(&grid, &[Vector3::repeat(0.5)], a, b), vec![a, b]);
        let straight = astar(&grid, &a, &Vector3::repeat(1.7)).unwrap();
        assert_eq!(
            shortcut(&grid, &straight, a, Vector3::repeat(1.7)),
            vec![a, Vector3::repeat(1.7)]
        );
    }
}
