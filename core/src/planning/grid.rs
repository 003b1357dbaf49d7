//! The planning grid: the course's bounds cut into cubic voxels, a voxel
//! occupied when the vehicle (a sphere of radius `inflate_m`) centred there
//! would touch an obstacle or a wall of the bounds. Planning then treats the
//! vehicle as a point in free voxels.

use super::PlanError;
use crate::course::Course;
use crate::geometry::Aabb;
use nalgebra::Vector3;

/// Above this the flat per-voxel arrays of the grid and of A* stop being a
/// reasonable amount of memory (and voxel ids must fit a `u32`).
pub const MAX_VOXELS: usize = 1 << 27;

#[derive(Clone, PartialEq)]
pub struct OccupancyGrid {
    origin: Vector3<f64>,
    resolution_m: f64,
    dims: [usize; 3],
    occupied: Vec<bool>,
    bounds: Aabb,
    inflate_m: f64,
}

// The voxel array is millions of entries; print a summary instead.
impl std::fmt::Debug for OccupancyGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OccupancyGrid")
            .field("origin", &self.origin)
            .field("resolution_m", &self.resolution_m)
            .field("dims", &self.dims)
            .field("inflate_m", &self.inflate_m)
            .field("occupied_count", &self.occupied_count())
            .finish()
    }
}

/// Voxels along one axis: enough to cover the extent, tolerant of the
/// rounding in `extent / resolution` when the extent is an exact multiple.
fn cells_along(extent_m: f64, resolution_m: f64) -> f64 {
    (extent_m / resolution_m - 1e-9).ceil().max(1.0)
}

impl OccupancyGrid {
    /// The grid of a course validated by [`Course::parse`]/[`Course::load`].
    ///
    /// A negative or non-finite `inflate_m` is treated as 0 (use
    /// [`OccupancyGrid::try_from_course`] to have it rejected).
    ///
    /// # Panics
    /// Only for a hand-built course that `Course::parse` would have rejected
    /// (invalid bounds or resolution, too many voxels).
    pub fn from_course(course: &Course, inflate_m: f64) -> Self {
        let inflate_m = if inflate_m.is_finite() && inflate_m >= 0.0 {
            inflate_m
        } else {
            0.0
        };
        match Self::try_from_course(course, inflate_m) {
            Ok(grid) => grid,
            Err(e) => panic!("course `{}`: {e}", course.name),
        }
    }

    /// Like [`OccupancyGrid::from_course`], but every bad input is an error.
    pub fn try_from_course(course: &Course, inflate_m: f64) -> Result<Self, PlanError> {
        if !(inflate_m >= 0.0 && inflate_m.is_finite()) {
            return Err(PlanError::BadInflation(inflate_m));
        }
        let bounds = course.bounds;
        let res = course.grid_resolution_m;
        if !bounds.is_valid() {
            return Err(PlanError::BadGrid(
                "bounds must be finite with min below max on every axis".into(),
            ));
        }
        if !(res.is_finite() && res > 0.0) {
            return Err(PlanError::BadGrid(format!(
                "grid resolution must be finite and positive, got {res} m"
            )));
        }
        let size = bounds.size();
        let cells = [0, 1, 2].map(|i| cells_along(size[i], res));
        if cells.iter().product::<f64>() > MAX_VOXELS as f64 {
            return Err(PlanError::BadGrid(format!(
                "{:.0} voxels exceed the limit of {MAX_VOXELS}; use a coarser resolution",
                cells.iter().product::<f64>()
            )));
        }
        let dims = cells.map(|c| c as usize);
        let mut grid = Self {
            origin: bounds.min,
            resolution_m: res,
            dims,
            occupied: vec![false; dims[0] * dims[1] * dims[2]],
            bounds,
            inflate_m,
        };
        grid.mark_walls();
        // Obstacles and the bars of gate frames alike.
        for solid in &course.solids() {
            grid.mark_obstacle(solid);
        }
        Ok(grid)
    }

    /// A grid with given occupancy, mostly for tests and tools; its bounds are
    /// exactly the voxels' extent and its inflation is 0.
    pub fn from_voxels(
        origin: Vector3<f64>,
        resolution_m: f64,
        dims: [usize; 3],
        occupied: Vec<bool>,
    ) -> Result<Self, PlanError> {
        if !(resolution_m.is_finite() && resolution_m > 0.0 && origin.iter().all(|c| c.is_finite())) {
            return Err(PlanError::BadGrid(
                "origin and resolution must be finite, resolution positive".into(),
            ));
        }
        let count = dims
            .iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d))
            .filter(|&n| n > 0 && n <= MAX_VOXELS);
        if count != Some(occupied.len()) {
            return Err(PlanError::BadGrid(format!(
                "dims {dims:?} need between 1 and {MAX_VOXELS} voxels matching the {} occupancy values",
                occupied.len()
            )));
        }
        let extent = Vector3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) * resolution_m;
        Ok(Self {
            origin,
            resolution_m,
            dims,
            occupied,
            bounds: Aabb::new(origin, origin + extent),
            inflate_m: 0.0,
        })
    }

    /// Occupies every voxel whose centre is within the margin of a face of
    /// the bounds (or outside them, for the partial voxels at the max faces).
    fn mark_walls(&mut self) {
        let near_wall: Vec<Vec<bool>> = (0..3)
            .map(|axis| {
                (0..self.dims[axis])
                    .map(|i| {
                        let c = self.origin[axis] + (i as f64 + 0.5) * self.resolution_m;
                        let d = (c - self.bounds.min[axis]).min(self.bounds.max[axis] - c);
                        d <= self.inflate_m
                    })
                    .collect()
            })
            .collect();
        let [nx, ny, nz] = self.dims;
        for z in 0..nz {
            for y in 0..ny {
                let row = nx * (y + ny * z);
                let plane_or_row = near_wall[2][z] || near_wall[1][y];
                for (occ, &wall_x) in self.occupied[row..row + nx].iter_mut().zip(&near_wall[0]) {
                    *occ |= plane_or_row || wall_x;
                }
            }
        }
    }

    /// Rasterises the inflated box's voxel range and tests the exact distance
    /// only there, so the build costs the obstacles' volume, not
    /// voxels × obstacles.
    fn mark_obstacle(&mut self, obstacle: &Aabb) {
        let grown = obstacle.inflated(self.inflate_m);
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for axis in 0..3 {
            let to_index = |w: f64| (w - self.origin[axis]) / self.resolution_m - 0.5;
            // Floor/ceil make the range a superset; the distance test decides.
            let a = to_index(grown.min[axis]).floor();
            let b = to_index(grown.max[axis]).ceil();
            let last = (self.dims[axis] - 1) as f64;
            if b < 0.0 || a > last {
                return;
            }
            lo[axis] = a.max(0.0) as usize;
            hi[axis] = b.min(last) as usize;
        }
        // Squared distances: no square root per voxel.
        let limit2 = self.inflate_m * self.inflate_m;
        let gap2 = |axis: usize, i: usize| {
            let c = self.origin[axis] + (i as f64 + 0.5) * self.resolution_m;
            let d = (obstacle.min[axis] - c).max(0.0).max(c - obstacle.max[axis]);
            d * d
        };
        let gx: Vec<f64> = (lo[0]..=hi[0]).map(|x| gap2(0, x)).collect();
        for z in lo[2]..=hi[2] {
            let gz = gap2(2, z);
            for y in lo[1]..=hi[1] {
                let gyz = gz + gap2(1, y);
                if gyz > limit2 {
                    continue;
                }
                let row = self.id([lo[0], y, z]);
                for (occ, g) in self.occupied[row..=row + (hi[0] - lo[0])].iter_mut().zip(&gx) {
                    *occ |= gyz + g <= limit2;
                }
            }
        }
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    pub fn voxel_count(&self) -> usize {
        self.occupied.len()
    }

    pub fn occupied_count(&self) -> usize {
        self.occupied.iter().filter(|&&o| o).count()
    }

    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// World position of the min corner of voxel (0, 0, 0).
    pub fn origin(&self) -> Vector3<f64> {
        self.origin
    }

    pub fn bounds(&self) -> &Aabb {
        &self.bounds
    }

    pub fn inflate_m(&self) -> f64 {
        self.inflate_m
    }

    /// Flat id of a voxel index (x fastest). The index must be in range.
    #[inline]
    pub fn id(&self, index: [usize; 3]) -> usize {
        index[0] + self.dims[0] * (index[1] + self.dims[1] * index[2])
    }

    /// Voxel index of a flat id.
    #[inline]
    pub fn index(&self, id: usize) -> [usize; 3] {
        let [nx, ny, _] = self.dims;
        [id % nx, (id / nx) % ny, id / (nx * ny)]
    }

    /// World position of a voxel's centre.
    #[inline]
    pub fn center(&self, index: [usize; 3]) -> Vector3<f64> {
        self.origin
            + Vector3::new(index[0] as f64 + 0.5, index[1] as f64 + 0.5, index[2] as f64 + 0.5) * self.resolution_m
    }

    pub fn voxel_center_of_id(&self, id: usize) -> Vector3<f64> {
        self.center(self.index(id))
    }

    /// The voxel containing `p`, or `None` outside the bounds (or non-finite).
    /// A point on a shared face belongs to the voxel above it.
    #[inline]
    pub fn voxel_of(&self, p: &Vector3<f64>) -> Option<[usize; 3]> {
        if !self.bounds.contains(p) {
            return None;
        }
        let mut index = [0usize; 3];
        for axis in 0..3 {
            // Inside the bounds the quotient is non-negative, so truncation
            // is floor (and much cheaper than a libm call); points on the max
            // face belong to the last voxel.
            let f = (p[axis] - self.origin[axis]) / self.resolution_m;
            index[axis] = (f as usize).min(self.dims[axis] - 1);
        }
        Some(index)
    }

    pub fn voxel_id_of(&self, p: &Vector3<f64>) -> Option<usize> {
        self.voxel_of(p).map(|i| self.id(i))
    }

    /// Occupancy by flat id (true: occupied), for tight loops.
    pub(crate) fn occupancy(&self) -> &[bool] {
        &self.occupied
    }

    /// Free voxel by flat id; ids out of range are not free.
    #[inline]
    pub fn is_free_id(&self, id: usize) -> bool {
        self.occupied.get(id).is_some_and(|o| !o)
    }

    /// Free voxel by index; indices out of range are not free.
    #[inline]
    pub fn is_free_voxel(&self, index: [usize; 3]) -> bool {
        (0..3).all(|a| index[a] < self.dims[a]) && !self.occupied[self.id(index)]
    }

    /// Whether `p` lies in a free voxel; false outside the bounds.
    #[inline]
    pub fn is_free_point(&self, p: &Vector3<f64>) -> bool {
        self.voxel_of(p).is_some_and(|i| !self.occupied[self.id(i)])
    }

    /// Whether every voxel meeting the cube of half-edge `half_m` centred at
    /// `p` is free (false if the cube leaves the bounds). With `half_m`
    /// below a voxel that is at most 8 voxels: the ones holding its corners.
    #[inline]
    pub fn box_is_free(&self, p: &Vector3<f64>, half_m: f64) -> bool {
        let h = Vector3::repeat(half_m);
        let (Some(lo), Some(hi)) = (self.voxel_of(&(p - h)), self.voxel_of(&(p + h))) else {
            return false;
        };
        (lo[2]..=hi[2]).all(|z| {
            (lo[1]..=hi[1]).all(|y| {
                let row = self.id([0, y, z]);
                self.occupied[row + lo[0]..=row + hi[0]].iter().all(|o| !o)
            })
        })
    }

    /// Whether the straight segment keeps an L∞ clearance of `half_m / 2`
    /// from occupied voxels: [`Self::box_is_free`] with `half_m` at samples at
    /// most `half_m` apart, so every point of the segment has its own cube of
    /// half-edge `half_m / 2` inside a checked one. Unlike
    /// [`Self::segment_is_free`] this holds for the whole segment, not just
    /// at samples, and leaves a trajectory fitted near the segment some room.
    pub fn segment_is_clear(&self, a: &Vector3<f64>, b: &Vector3<f64>, half_m: f64) -> bool {
        if half_m.is_nan() || half_m <= 0.0 {
            return self.segment_is_free(a, b);
        }
        let d = b - a;
        let steps = (d.norm() / half_m).ceil();
        let steps = if steps.is_finite() {
            steps.max(1.0) as usize
        } else {
            return false;
        };
        let clear = |i: usize| self.box_is_free(&(a + d * (i as f64 / steps as f64)), half_m);
        // Coarse to fine (midpoint, quarters, ...): a blocked segment, the
        // common case in a line-of-sight scan, is found after a few samples.
        if !clear(0) || !clear(steps) {
            return false;
        }
        let mut stride = steps.next_power_of_two();
        while stride > 1 {
            let half = stride / 2;
            if !(half..steps).step_by(stride).all(clear) {
                return false;
            }
            stride = half;
        }
        true
    }

    /// Whether the straight segment stays in free voxels, checked at points
    /// no more than half a voxel apart (both ends included). A segment may
    /// still clip the corner of an occupied voxel between two samples; the
    /// inflation margin is what absorbs that.
    pub fn segment_is_free(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        if !self.is_free_point(a) || !self.is_free_point(b) {
            return false;
        }
        let d = b - a;
        let steps = (d.norm() / (0.5 * self.resolution_m)).ceil();
        let steps = if steps.is_finite() {
            steps.max(1.0) as usize
        } else {
            return false;
        };
        (1..steps).all(|i| self.is_free_point(&(a + d * (i as f64 / steps as f64))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn course(obstacles: Vec<Aabb>) -> Course {
        crate::planning::test_courses::course(
            Vector3::new(4.0, 3.0, 2.0),
            Vector3::new(1.0, 1.0, 1.0),
            Vector3::new(3.0, 1.0, 1.0),
            &[],
            &obstacles,
        )
    }

    #[test]
    fn occupancy_matches_brute_force_distance_test() {
        let obstacles = vec![
            Aabb::new(Vector3::new(1.0, 1.0, 0.0), Vector3::new(1.55, 2.0, 1.0)),
            Aabb::new(Vector3::new(2.5, -1.0, 0.7), Vector3::new(3.3, 0.8, 1.23)),
            Aabb::new(Vector3::new(3.9, 2.9, 1.9), Vector3::new(5.0, 5.0, 5.0)),
        ];
        let c = course(obstacles.clone());
        for inflate in [0.0, 0.13, 0.2, 0.5] {
            let g = OccupancyGrid::from_course(&c, inflate);
            assert_eq!(g.dims(), [40, 30, 20]);
            for id in 0..g.voxel_count() {
                let p = g.voxel_center_of_id(id);
                let b = c.bounds;
                let wall = (0..3).any(|i| (p[i] - b.min[i]).min(b.max[i] - p[i]) <= inflate);
                let obst = obstacles.iter().any(|o| o.distance_to(&p) <= inflate);
                assert_eq!(
                    !g.is_free_id(id),
                    wall || obst,
                    "voxel {:?} inflate {inflate}",
                    g.index(id)
                );
            }
        }
    }

    #[test]
    fn index_and_world_conversions_round_trip() {
        let g = OccupancyGrid::from_course(&course(vec![]), 0.0);
        for id in [0, 1, 39, 40, 1234, g.voxel_count() - 1] {
            let idx = g.index(id);
            assert_eq!(g.id(idx), id);
            assert_eq!(g.voxel_of(&g.center(idx)), Some(idx));
        }
        assert_eq!(g.voxel_of(&Vector3::new(4.0, 3.0, 2.0)), Some([39, 29, 19]));
        assert_eq!(g.voxel_of(&Vector3::new(4.01, 1.0, 1.0)), None);
        assert_eq!(g.voxel_of(&Vector3::new(f64::NAN, 1.0, 1.0)), None);
        assert!(!g.is_free_point(&Vector3::new(-0.01, 1.0, 1.0)));
        assert!(g.is_free_point(&Vector3::new(2.0, 1.0, 1.0)));
        assert!(!g.is_free_voxel([40, 0, 0]));
        assert!(!g.is_free_id(usize::MAX));
    }

    #[test]
    fn inflation_keeps_the_walls_of_the_bounds() {
        let g = OccupancyGrid::from_course(&course(vec![]), 0.2);
        assert!(!g.is_free_point(&Vector3::new(0.15, 1.5, 1.0)));
        assert!(g.is_free_point(&Vector3::new(0.25, 1.5, 1.0)));
        assert!(!g.is_free_point(&Vector3::new(2.0, 1.5, 1.85)));
    }

    #[test]
    fn segments_through_obstacles_are_not_free() {
        let c = course(vec![Aabb::new(
            Vector3::new(1.9, 0.0, 0.0),
            Vector3::new(2.1, 3.0, 1.0),
        )]);
        let g = OccupancyGrid::from_course(&c, 0.1);
        let a = Vector3::new(1.0, 1.0, 0.5);
        assert!(!g.segment_is_free(&a, &Vector3::new(3.0, 1.0, 0.5)));
        assert!(!g.segment_is_free(&a, &Vector3::new(3.0, 1.0, 1.5)));
        assert!(g.segment_is_free(&Vector3::new(1.0, 1.0, 1.5), &Vector3::new(3.0, 1.0, 1.5)));
        assert!(g.segment_is_free(&a, &a));
        assert!(!g.segment_is_free(&a, &Vector3::new(f64::INFINITY, 1.0, 0.5)));
    }

    #[test]
    fn gate_frames_are_solid() {
        let text = r#"
            name = "framed"
            start = [1.0, 1.5, 1.0]
            goal = [3.0, 1.5, 1.0]
            [bounds]
            min = [0.0, 0.0, 0.0]
            max = [4.0, 3.0, 2.0]
            [[gates]]
            position = [2.0, 1.5, 1.0]
            direction = [1.0, 0.0, 0.0]
            frame = { opening_m = 0.8, bar_m = 0.1 }
        "#;
        let c = Course::parse(text, "framed").unwrap();
        let g = OccupancyGrid::from_course(&c, 0.1);
        assert!(g.is_free_point(&Vector3::new(2.0, 1.5, 1.0)));
        assert!(!g.is_free_point(&Vector3::new(2.0, 1.5 + 0.45, 1.0)), "side bar");
        assert!(!g.is_free_point(&Vector3::new(2.0, 1.5, 1.0 - 0.45)), "bottom bar");
    }

    #[test]
    fn clear_segments_keep_their_distance() {
        let c = course(vec![Aabb::new(
            Vector3::new(1.9, 0.0, 0.0),
            Vector3::new(2.1, 1.0, 2.0),
        )]);
        let g = OccupancyGrid::from_course(&c, 0.0);
        // Occupied voxels span x 1.9..2.1 and y 0..1.0 (centres up to 0.95).
        let (a, b) = (Vector3::new(1.0, 1.04, 1.0), Vector3::new(3.0, 1.04, 1.0));
        assert!(g.segment_is_free(&a, &b));
        assert!(!g.segment_is_clear(&a, &b, 0.05), "4 cm from the occupied voxels");
        let (a, b) = (Vector3::new(1.0, 1.1, 1.0), Vector3::new(3.0, 1.1, 1.0));
        assert!(g.segment_is_clear(&a, &b, 0.05));
        assert!(g.box_is_free(&Vector3::new(2.0, 1.05, 1.0), 0.04));
        assert!(!g.box_is_free(&Vector3::new(2.0, 1.05, 1.0), 0.06));
        assert!(!g.box_is_free(&Vector3::new(0.01, 1.5, 1.0), 0.02), "leaves the bounds");
        assert!(!g.segment_is_clear(&a, &Vector3::new(f64::NAN, 0.0, 0.0), 0.05));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let c = course(vec![]);
        assert!(matches!(
            OccupancyGrid::try_from_course(&c, -1.0),
            Err(PlanError::BadInflation(_))
        ));
        assert!(matches!(
            OccupancyGrid::try_from_course(&c, f64::NAN),
            Err(PlanError::BadInflation(_))
        ));
        let mut fine = c.clone();
        fine.grid_resolution_m = 1e-4;
        assert!(matches!(
            OccupancyGrid::try_from_course(&fine, 0.1),
            Err(PlanError::BadGrid(_))
        ));
        let mut zero = c.clone();
        zero.grid_resolution_m = 0.0;
        assert!(matches!(
            OccupancyGrid::try_from_course(&zero, 0.1),
            Err(PlanError::BadGrid(_))
        ));
        assert!(OccupancyGrid::from_voxels(Vector3::zeros(), 1.0, [2, 2, 2], vec![false; 7]).is_err());
        assert!(OccupancyGrid::from_voxels(Vector3::zeros(), 1.0, [0, 2, 2], vec![]).is_err());
        assert!(OccupancyGrid::from_voxels(Vector3::zeros(), 1.0, [usize::MAX, 2, 2], vec![]).is_err());
        // NaN inflation is treated as none by the infallible constructor.
        assert_eq!(OccupancyGrid::from_course(&c, f64::NAN).inflate_m(), 0.0);
    }
}
