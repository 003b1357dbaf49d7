//! 26-connected A* over the free voxels of an [`OccupancyGrid`].
//!
//! Edges cost their Euclidean length (1, √2 or √3 voxels). A diagonal move is
//! allowed only when every voxel of the 2×2 or 2×2×2 block it crosses is free
//! (no corner cutting), so each edge of the result keeps half a voxel from
//! any occupied one and passes [`OccupancyGrid::segment_is_clear`] at the
//! line-of-sight clearance; the shortcut relies on that to always make
//! progress. The heuristic is the octile
//! distance in 3D — the exact cost on an empty lattice — which is admissible
//! and consistent, and much tighter than the Euclidean one.
//!
//! Costs are fixed-point integers (2⁻³² voxel units): sums are then exact, so
//! the many equal-cost paths of a lattice tie exactly and tie-breaking, not
//! rounding noise, decides which one is expanded first.

use super::{OccupancyGrid, PlanError};
use nalgebra::Vector3;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

/// A voxel path and its length.
#[derive(Debug, Clone, PartialEq)]
pub struct VoxelPath {
    /// Flat voxel ids from start to goal, both included.
    pub voxels: Vec<usize>,
    pub cost_m: f64,
}

/// Bit of a neighbour offset in a 3×3×3 neighbourhood mask.
const fn bit(o: [i32; 3]) -> u32 {
    1 << ((o[0] + 1) + 3 * (o[1] + 1) + 9 * (o[2] + 1))
}

/// Fixed-point cost units per voxel length.
const COST_SCALE: f64 = 4_294_967_296.0;

/// Fixed-point cost of a move changing `axes` coordinates (1, 2 or 3).
fn move_cost(axes: usize) -> u64 {
    ((axes as f64).sqrt() * COST_SCALE).round() as u64
}

/// The 26 moves as parallel arrays, so the expansion loop can build its
/// masks without branches.
#[derive(Debug, Clone)]
struct Moves {
    offset: [[i32; 3]; 26],
    /// Fixed-point Euclidean length.
    cost: [u64; 26],
    /// Coordinates the move changes (1, 2 or 3).
    axes: [usize; 26],
    /// Bit j: the moves that are not allowed when the target of move j is
    /// occupied — the move itself and the diagonals cutting past it (every
    /// voxel of the block a move crosses must be free).
    blocks: [u32; 26],
}

const ALL_MOVES: u32 = (1 << 26) - 1;

impl Moves {
    fn new() -> Self {
        let mut m = Self {
            offset: [[0; 3]; 26],
            cost: [0; 26],
            axes: [0; 26],
            blocks: [0; 26],
        };
        let mut target = [0u32; 26];
        let mut required = [0u32; 26];
        let mut k = 0;
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let d = [dx, dy, dz];
                    if d == [0, 0, 0] {
                        continue;
                    }
                    for ez in [0, dz] {
                        for ey in [0, dy] {
                            for ex in [0, dx] {
                                if [ex, ey, ez] != [0, 0, 0] {
                                    required[k] |= bit([ex, ey, ez]);
                                }
                            }
                        }
                    }
                    m.offset[k] = d;
                    m.axes[k] = d.iter().filter(|&&c| c != 0).count();
                    m.cost[k] = move_cost(m.axes[k]);
                    target[k] = bit(d);
                    k += 1;
                }
            }
        }
        for (blocks, &t) in m.blocks.iter_mut().zip(&target) {
            for (k, &r) in required.iter().enumerate() {
                if r & t != 0 {
                    *blocks |= 1 << k;
                }
            }
        }
        m
    }
}

/// Counts of 1-, 2- and 3-axis moves in the octile path over `d`.
#[inline]
fn octile_counts(d: [usize; 3]) -> [i64; 3] {
    let [a, b, c] = d.map(|c| c as i64);
    let (hi, lo) = (a.max(b), a.min(b));
    let (d0, mid) = (hi.max(c), hi.min(c));
    let (d1, d2) = (mid.max(lo), mid.min(lo));
    [d0 - d1, d1 - d2, d2]
}

/// Number of distinct f increments a move can cause, as indices of
/// `(Δn₁, Δn₂, Δn₃)` with each Δ in −4..=4 (the true range is −2..=3).
const INCREMENT_KINDS: usize = 9 * 9 * 9;
/// The increment of a move along a plateau of equal f.
const ZERO_INCREMENT: usize = 4 + 9 * 4 + 81 * 4;

/// The open list: an exact monotone priority queue built from the structure
/// of the costs. f = g + h grows along a move by `cost + Δh`, and with
/// 1/√2/√3 move costs and the octile heuristic that increment is one of a
/// few dozen values, each an integer combination of the three move costs.
/// Entries are kept in one FIFO per increment: A* pops f in non-decreasing
/// order, so each FIFO is sorted by construction, pushes are O(1) and a pop
/// compares only the FIFO heads (in a tiny heap). This replaced a binary
/// heap and then a radix heap, whose sifts and redistributions cost more
/// than the rest of the search on maze courses.
///
/// The zero increment (a plateau of equal f) is kept as a stack instead:
/// everything in it has the current minimum f, and last-in first-out runs
/// straight along the plateau (depth first) instead of fanning out over every
/// equal-cost path. Ties between FIFOs go to the lowest index (the stack is
/// index 0; the rest are numbered in order of first use), so the search is
/// deterministic.
#[derive(Debug, Clone)]
struct OpenList {
    queues: Vec<VecDeque<(u64, u32)>>,
    /// Queue of each increment kind, `u16::MAX` before first use.
    queue_of: Vec<u16>,
    /// (f at the head, queue) of every non-empty queue.
    heads: BinaryHeap<Reverse<(u64, u16)>>,
}

impl Default for OpenList {
    fn default() -> Self {
        Self {
            queues: vec![VecDeque::new()],
            queue_of: vec![u16::MAX; INCREMENT_KINDS],
            heads: BinaryHeap::new(),
        }
    }
}

impl OpenList {
    fn clear(&mut self) {
        self.queues.iter_mut().for_each(VecDeque::clear);
        self.queue_of.fill(u16::MAX);
        self.queue_of[ZERO_INCREMENT] = 0;
        self.heads.clear();
    }

    #[inline]
    fn push(&mut self, f: u64, id: u32, increment: usize) {
        let mut q = self.queue_of[increment];
        if q == u16::MAX {
            q = self.queues.len() as u16;
            self.queue_of[increment] = q;
            self.queues.push(VecDeque::new());
        }
        let queue = &mut self.queues[q as usize];
        if queue.is_empty() {
            self.heads.push(Reverse((f, q)));
        }
        debug_assert!(queue.back().is_none_or(|&(last, _)| last <= f && (q != 0 || last == f)));
        queue.push_back((f, id));
    }

    #[inline]
    fn pop(&mut self) -> Option<(u64, u32)> {
        let mut top = self.heads.peek_mut()?;
        let q = top.0 .1 as usize;
        let queue = &mut self.queues[q];
        let item = if q == 0 { queue.pop_back() } else { queue.pop_front() }.expect("listed queues are non-empty");
        let next = if q == 0 { queue.back() } else { queue.front() };
        match next {
            Some(&(f, _)) => top.0 .0 = f,
            None => {
                std::collections::binary_heap::PeekMut::pop(top);
            }
        }
        Some(item)
    }
}

const UNSEEN: u64 = u64::MAX;
const OCCUPIED: u8 = 1;
const CLOSED: u8 = 2;

/// Reusable A* state. Its per-voxel arrays are allocated once and only the
/// voxels a search touched are reset before the next one, so planning many
/// legs on a large grid costs what the searches reach, not the grid size.
#[derive(Debug, Clone)]
pub struct AstarSearch {
    /// Best cost found so far (fixed point), `UNSEEN` when never reached.
    g: Vec<u64>,
    /// Move (index into `Moves`) that reached the voxel: a byte, not a
    /// voxel id, to keep the per-voxel working set small.
    via: Vec<u8>,
    /// Per voxel: `OCCUPIED` copied from the grid, `CLOSED` once expanded.
    /// One byte answers both questions the expansion asks of a neighbour.
    cells: Vec<u8>,
    touched: Vec<u32>,
    heap: OpenList,
    moves: Moves,
    expanded: usize,
}

impl AstarSearch {
    pub fn new(grid: &OccupancyGrid) -> Self {
        let n = grid.voxel_count();
        Self {
            g: vec![UNSEEN; n],
            via: vec![0; n],
            cells: Vec::new(),
            touched: Vec::new(),
            heap: OpenList::default(),
            moves: Moves::new(),
            expanded: 0,
        }
    }

    /// Voxels expanded by the last search.
    pub fn expanded(&self) -> usize {
        self.expanded
    }

    fn reset(&mut self, grid: &OccupancyGrid) {
        let voxels = grid.voxel_count();
        self.cells.clear();
        self.cells
            .extend(grid.occupancy().iter().map(|&o| u8::from(o) * OCCUPIED));
        if self.g.len() != voxels {
            self.g = vec![UNSEEN; voxels];
            self.via = vec![0; voxels];
        } else {
            for &id in &self.touched {
                self.g[id as usize] = UNSEEN;
            }
        }
        self.touched.clear();
        self.heap.clear();
        self.expanded = 0;
    }

    /// Shortest voxel path between two voxel ids, or `None` when either is
    /// occupied or out of range, or the goal is unreachable.
    pub fn search(&mut self, grid: &OccupancyGrid, start: usize, goal: usize) -> Option<VoxelPath> {
        self.reset(grid);
        if !grid.is_free_id(start) || !grid.is_free_id(goal) {
            return None;
        }
        let dims = grid.dims();
        let goal_index = grid.index(goal);
        let unit = [move_cost(1), move_cost(2), move_cost(3)];
        let counts = |index: [usize; 3]| octile_counts([0, 1, 2].map(|a| index[a].abs_diff(goal_index[a])));
        let h_of = |c: [i64; 3]| c[0] as u64 * unit[0] + c[1] as u64 * unit[1] + c[2] as u64 * unit[2];
        let strides = [1isize, dims[0] as isize, (dims[0] * dims[1]) as isize];
        let moves = &self.moves;
        let deltas: [isize; 26] =
            std::array::from_fn(|k| (0..3).map(|a| moves.offset[k][a] as isize * strides[a]).sum());
        // u32 division is much cheaper than u64, and ids fit (MAX_VOXELS).
        let (nx, nxy) = (dims[0] as u32, (dims[0] * dims[1]) as u32);
        let index_of = |id: u32| {
            let z = id / nxy;
            let rest = id - z * nxy;
            [(rest % nx) as usize, (rest / nx) as usize, z as usize]
        };

        let Self {
            g: best,
            via,
            cells,
            touched,
            heap,
            moves,
            expanded,
        } = self;
        touched.push(start as u32);
        best[start] = 0;
        heap.push(h_of(counts(grid.index(start))), start as u32, ZERO_INCREMENT);
        // A voxel's entries are never removed when a cheaper one is pushed;
        // the cheaper one has the lower f, pops first and closes the voxel, so
        // every stale entry is recognised by the closed bit alone.
        while let Some((_, id32)) = heap.pop() {
            let id = id32 as usize;
            if cells[id] & CLOSED != 0 {
                continue;
            }
            let index = index_of(id32);
            let g = best[id];
            let here = counts(index);
            cells[id] |= CLOSED;
            *expanded += 1;
            if id == goal {
                return Some(reconstruct(best, via, &deltas, start, goal, grid.resolution_m()));
            }
            // Bit k: the target of move k is occupied (or outside the grid),
            // resp. not yet expanded.
            let mut occupied = 0u32;
            let mut open = 0u32;
            if (0..3).all(|a| index[a] > 0 && index[a] + 1 < dims[a]) {
                // Interior voxel: every neighbour exists; no branches.
                for k in 0..26 {
                    let c = cells[id.wrapping_add_signed(deltas[k])];
                    occupied |= u32::from(c & OCCUPIED) << k;
                    open |= u32::from(c & CLOSED == 0) << k;
                }
            } else {
                for k in 0..26 {
                    let o = moves.offset[k];
                    let inside = (0..3).all(|a| {
                        let c = index[a] as i64 + o[a] as i64;
                        c >= 0 && (c as usize) < dims[a]
                    });
                    let c = if inside {
                        cells[id.wrapping_add_signed(deltas[k])]
                    } else {
                        OCCUPIED
                    };
                    occupied |= u32::from(c & OCCUPIED) << k;
                    open |= u32::from(c & CLOSED == 0) << k;
                }
            }
            // Each occupied neighbour rules out the moves that need it free;
            // away from walls there are none, so this usually costs nothing.
            let mut allowed = ALL_MOVES;
            let mut blocked = occupied;
            while blocked != 0 {
                allowed &= !moves.blocks[blocked.trailing_zeros() as usize];
                blocked &= blocked - 1;
            }
            let mut candidates = allowed & open;
            while candidates != 0 {
                let k = candidates.trailing_zeros() as usize;
                candidates &= candidates - 1;
                let n = id.wrapping_add_signed(deltas[k]);
                let ng = g + moves.cost[k];
                let old = best[n];
                if ng >= old {
                    continue;
                }
                if old == UNSEEN {
                    touched.push(n as u32);
                }
                best[n] = ng;
                via[n] = k as u8;
                let o = moves.offset[k];
                let there = counts([0, 1, 2].map(|a| (index[a] as isize + o[a] as isize) as usize));
                let axes = moves.axes[k];
                let increment = [0, 1, 2].map(|a| (there[a] - here[a] + i64::from(a + 1 == axes) + 4) as usize);
                heap.push(
                    ng + h_of(there),
                    n as u32,
                    increment[0] + 9 * increment[1] + 81 * increment[2],
                );
            }
        }
        None
    }
}

fn reconstruct(g: &[u64], via: &[u8], deltas: &[isize; 26], start: usize, goal: usize, resolution_m: f64) -> VoxelPath {
    let mut voxels = vec![goal];
    let mut at = goal;
    while at != start {
        at = at.wrapping_add_signed(-deltas[via[at] as usize]);
        voxels.push(at);
    }
    voxels.reverse();
    VoxelPath {
        voxels,
        cost_m: g[goal] as f64 / COST_SCALE * resolution_m,
    }
}

/// A* between two world points: the voxel centres of the shortest path from
/// the voxel containing `start` to the one containing `goal`.
pub fn astar(grid: &OccupancyGrid, start: &Vector3<f64>, goal: &Vector3<f64>) -> Result<Vec<Vector3<f64>>, PlanError> {
    let free_id = |p: &Vector3<f64>, name: &str| {
        grid.voxel_id_of(p)
            .filter(|&id| grid.is_free_id(id))
            .ok_or_else(|| PlanError::NotFree {
                name: name.to_string(),
                point: *p,
            })
    };
    let (s, g) = (free_id(start, "A* start")?, free_id(goal, "A* goal")?);
    AstarSearch::new(grid)
        .search(grid, s, g)
        .map(|path| path.voxels.iter().map(|&id| grid.voxel_center_of_id(id)).collect())
        .ok_or_else(|| PlanError::NoPath {
            from_name: "start".into(),
            from: *start,
            to_name: "goal".into(),
            to: *goal,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::cmp::Ordering;
    use std::collections::BinaryHeap;

    /// Plain Dijkstra written independently of the A* code: neighbours and
    /// the no-corner-cutting rule are re-derived from voxel indices.
    fn dijkstra_cost(grid: &OccupancyGrid, start: usize, goal: usize) -> Option<f64> {
        #[derive(PartialEq)]
        struct Item(f64, usize);
        impl Eq for Item {}
        impl PartialOrd for Item {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for Item {
            fn cmp(&self, o: &Self) -> Ordering {
                o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
            }
        }
        if !grid.is_free_id(start) || !grid.is_free_id(goal) {
            return None;
        }
        let dims = grid.dims();
        let mut dist = vec![f64::INFINITY; grid.voxel_count()];
        let mut heap = BinaryHeap::new();
        dist[start] = 0.0;
        heap.push(Item(0.0, start));
        while let Some(Item(d, id)) = heap.pop() {
            if d > dist[id] {
                continue;
            }
            if id == goal {
                return Some(d);
            }
            let p = grid.index(id).map(|c| c as i64);
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let q = [p[0] + dx, p[1] + dy, p[2] + dz];
                        if q == p || (0..3).any(|a| q[a] < 0 || q[a] >= dims[a] as i64) {
                            continue;
                        }
                        // Every voxel of the block spanned by p and q must be free.
                        let lo = [0, 1, 2].map(|a| p[a].min(q[a]) as usize);
                        let hi = [0, 1, 2].map(|a| p[a].max(q[a]) as usize);
                        let block_free = (lo[2]..=hi[2])
                            .all(|z| (lo[1]..=hi[1]).all(|y| (lo[0]..=hi[0]).all(|x| grid.is_free_voxel([x, y, z]))));
                        if !block_free {
                            continue;
                        }
                        let step = ((dx * dx + dy * dy + dz * dz) as f64).sqrt() * grid.resolution_m();
                        let qid = grid.id(q.map(|c| c as usize));
                        if d + step < dist[qid] {
                            dist[qid] = d + step;
                            heap.push(Item(d + step, qid));
                        }
                    }
                }
            }
        }
        None
    }

    fn random_grid(rng: &mut ChaCha8Rng) -> OccupancyGrid {
        let dims = [rng.random_range(1..9), rng.random_range(1..9), rng.random_range(1..6)];
        let density = rng.random_range(0.0..0.5);
        let occupied = (0..dims[0] * dims[1] * dims[2])
            .map(|_| rng.random_bool(density))
            .collect();
        OccupancyGrid::from_voxels(Vector3::new(-1.0, 2.0, 0.5), 0.25, dims, occupied).unwrap()
    }

    #[test]
    fn astar_cost_equals_dijkstra_on_random_grids() {
        let mut rng = ChaCha8Rng::seed_from_u64(0x5300_0b1e);
        let mut search_counts = [0usize; 2]; // [found, unreachable]
        let mut reused: Option<AstarSearch> = None;
        for trial in 0..400 {
            let grid = random_grid(&mut rng);
            let n = grid.voxel_count();
            let (s, g) = (rng.random_range(0..n), rng.random_range(0..n));
            let expected = dijkstra_cost(&grid, s, g);
            // Alternate fresh and reused workspaces (resized between grids).
            let search = match (trial % 2, reused.as_mut()) {
                (1, Some(r)) => r,
                _ => reused.insert(AstarSearch::new(&grid)),
            };
            let got = search.search(&grid, s, g);
            match (&got, expected) {
                (Some(path), Some(cost)) => {
                    search_counts[0] += 1;
                    assert!(
                        (path.cost_m - cost).abs() <= 1e-9 * (1.0 + cost),
                        "trial {trial}: {} vs {cost}",
                        path.cost_m
                    );
                    assert_eq!((path.voxels[0], *path.voxels.last().unwrap()), (s, g));
                    let mut sum = 0.0;
                    for pair in path.voxels.windows(2) {
                        let (a, b) = (grid.voxel_center_of_id(pair[0]), grid.voxel_center_of_id(pair[1]));
                        assert!(grid.is_free_id(pair[1]));
                        assert!(
                            (a - b).amax() <= grid.resolution_m() * 1.0001,
                            "trial {trial}: not adjacent"
                        );
                        assert!(grid.segment_is_free(&a, &b), "trial {trial}: edge leaves free space");
                        let half = 0.25 * grid.resolution_m();
                        assert!(
                            grid.segment_is_clear(&a, &b, half),
                            "trial {trial}: edge without clearance"
                        );
                        sum += (a - b).norm();
                    }
                    assert!((sum - cost).abs() <= 1e-9 * (1.0 + cost));
                }
                (None, None) => search_counts[1] += 1,
                _ => panic!("trial {trial}: A* {got:?} but Dijkstra {expected:?}"),
            }
        }
        // The generator must exercise both outcomes, and not trivially.
        assert!(search_counts[0] > 100 && search_counts[1] > 50, "{search_counts:?}");
    }

    #[test]
    fn astar_is_deterministic_and_goes_straight_in_open_space() {
        let grid = OccupancyGrid::from_voxels(Vector3::zeros(), 0.1, [30, 20, 10], vec![false; 6000]).unwrap();
        let a = Vector3::new(0.05, 0.05, 0.05);
        let b = Vector3::new(2.95, 0.85, 0.45);
        let p1 = astar(&grid, &a, &b).unwrap();
        assert_eq!(p1, astar(&grid, &a, &b).unwrap());
        assert_eq!(p1.len(), 30);
        let mut search = AstarSearch::new(&grid);
        let path = search.search(&grid, 0, grid.voxel_id_of(&b).unwrap()).unwrap();
        // Tie-breaking toward deeper nodes expands little beyond the path.
        assert!(search.expanded() < 2 * p1.len(), "{}", search.expanded());
        let exact = 0.1 * (4.0 * 3f64.sqrt() + 4.0 * 2f64.sqrt() + 21.0);
        assert!((path.cost_m - exact).abs() < 1e-9);
    }

    #[test]
    fn astar_errors_name_the_problem() {
        let mut occupied = vec![false; 27];
        occupied[13] = true; // centre voxel
        let grid = OccupancyGrid::from_voxels(Vector3::zeros(), 1.0, [3, 3, 3], occupied).unwrap();
        let centre = Vector3::new(1.5, 1.5, 1.5);
        let corner = Vector3::new(0.5, 0.5, 0.5);
        let e = astar(&grid, &centre, &corner).unwrap_err().to_string();
        assert!(
            e.starts_with("A* start at (1.500, 1.500, 1.500) is not in free space"),
            "{e}"
        );
        let e = astar(&grid, &corner, &Vector3::new(9.0, 0.0, 0.0))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("A* goal"), "{e}");
        // A wall of occupied voxels splits the grid.
        let wall: Vec<bool> = (0..27).map(|i| i % 3 == 1).collect();
        let grid = OccupancyGrid::from_voxels(Vector3::zeros(), 1.0, [3, 3, 3], wall).unwrap();
        let e = astar(&grid, &corner, &Vector3::new(2.5, 0.5, 0.5)).unwrap_err();
        assert!(matches!(e, PlanError::NoPath { .. }), "{e}");
    }
}
