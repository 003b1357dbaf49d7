//! A static k-d tree over 13-D points (entry speed u, then the shape's
//! features: the centroids of its runs of samples, see `centroid::GROUPS`),
//! each point also carrying a radius (how far its shape's control points
//! reach from the centroid).
//!
//! Built once per segment (segments are immutable), so it can be a flat
//! tree: median splits on the widest shape feature, every node keeping the
//! tight bounding box of its points (speed included) and their largest
//! radius, leaves holding a handful of points stored contiguously. Near the
//! bottom, each node of at most [`Q_SPLIT_POINTS`] points first splits off
//! its highest-Q points (by the best Q each had at the build) as one leaf,
//! so the best-Q search (`confident`) finds a region's likely winners in one
//! leaf and can rule the rest of the region out by its lower Q bound.
//!
//! The tree knows nothing of eq (16): callers bring a [`LowerBound`] that
//! turns boxes and points into lower bounds of their distance. Two queries:
//! - [`KdTree::within`]: every point with |Δu| ≤ max_du and bound ≤ max_d,
//!   for ε-close candidates;
//! - [`KdTree::best_first_from`]: points in increasing order of their nodes'
//!   bounds, while a caller-maintained best distance allows, for the nearest
//!   state.
//!
//! It also exposes its shape (children, parents, each point's leaf) so that
//! per-node data kept beside it — the best Q under each node (`qbound`) —
//! can be searched and maintained by callers.
//!
//! Comparisons use `>` on purpose: a NaN limit (a NaN ε) prunes nothing,
//! as in core's brute force, where a NaN ε rejects nothing.

use super::centroid::{Features, GROUPS};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Coordinates of a point: u, then the features.
pub(crate) const DIM: usize = 1 + 3 * GROUPS;

/// (u in m/s, features in m).
pub(crate) type Point = [f64; DIM];

/// Points per leaf: a 13-D node costs about two points' memory, and a
/// point's bound is about as cheap as a node's; 32 measured a little faster
/// than 12 on the synthetic libraries (BENCHMARKS.md, "Scale").
const LEAF_SIZE: usize = 32;

/// A node of at most this many points (and more than a leaf) splits off
/// its `1 / Q_SPLIT_SHARE` highest-Q points — at most a leaf — before its
/// median split (BENCHMARKS.md, "Scale", 2026-12-21 late).
const Q_SPLIT_POINTS: usize = 32 * LEAF_SIZE;
const Q_SPLIT_SHARE: usize = 32;

/// Marks a leaf's children.
const NO_CHILD: u32 = u32::MAX;

/// A point to index: its coordinates, radius, and the best Q its maneuver
/// has now (the Q split's key; any order of NaN and infinities will do, as
/// it only places points and never decides an answer).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placed {
    pub point: Point,
    pub radius_m: f64,
    pub rank_q: f64,
}

/// A lower bound of the caller's distance from its query to stored points,
/// from what the tree knows about them. Both must never exceed the true
/// distance of any point they cover (callers build rounding slack in).
pub(crate) trait LowerBound {
    /// For any point of a node: features within the box `lo..=hi`, radii up to `max_radius_m`.
    fn of_node(&self, lo: &Features, hi: &Features, max_radius_m: f64) -> f64;
    fn of_point(&self, features: &Features, radius_m: f64) -> f64;
}

/// Euclidean distance from a point to the box `lo..=hi`.
pub(crate) fn box_distance_m<const N: usize>(c: &[f64; N], lo: &[f64; N], hi: &[f64; N]) -> f64 {
    let mut sum = 0.0;
    for k in 0..N {
        let g = gap(c[k], lo[k], hi[k]);
        sum += g * g;
    }
    sum.sqrt()
}

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: Point,
    hi: Point,
    max_radius_m: f64,
    /// The node's points are `points[start..end]`.
    start: u32,
    end: u32,
    children: [u32; 2],
}

impl Node {
    fn is_leaf(&self) -> bool {
        self.children[0] == NO_CHILD
    }

    /// Lower bound of |Δu| to any point of the node (exact: rounding is monotone).
    fn du_bound_mps(&self, u: f64) -> f64 {
        gap(u, self.lo[0], self.hi[0])
    }

    fn bound(&self, b: &impl LowerBound) -> f64 {
        b.of_node(features_of(&self.lo), features_of(&self.hi), self.max_radius_m)
    }
}

fn gap(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo - x
    } else if x > hi {
        x - hi
    } else {
        0.0
    }
}

fn features_of(p: &Point) -> &Features {
    p[1..].try_into().expect("a point is u and the features")
}

#[derive(Debug, Default)]
pub(crate) struct KdTree {
    /// In tree order: each node's points are contiguous.
    points: Vec<Point>,
    radii_m: Vec<f64>,
    /// `nodes[0]` is the root (when there are points).
    nodes: Vec<Node>,
    /// Per node, its parent (`NO_CHILD` for the root).
    parents: Vec<u32>,
    /// Per tree position, the leaf holding it.
    leaf_of: Vec<u32>,
}

impl KdTree {
    /// The tree over `points` (coordinates all finite), and `order`:
    /// `order[i]` is the input index of the point at tree position `i`, the
    /// position every query reports.
    #[cfg(test)]
    pub fn build(points: Vec<Placed>) -> (KdTree, Vec<u32>) {
        Self::build_runs(vec![points])
    }

    /// [`KdTree::build`] over the points of `runs` one after the other
    /// (input indices count through them), without joining them first.
    pub fn build_runs(runs: Vec<Vec<Placed>>) -> (KdTree, Vec<u32>) {
        Self::build_on(runs, std::thread::available_parallelism().map_or(1, |n| n.get()))
    }

    /// [`KdTree::build_runs`] on up to `threads` threads (the same tree for any count).
    fn build_on(runs: Vec<Vec<Placed>>, threads: usize) -> (KdTree, Vec<u32>) {
        let n: usize = runs.iter().map(Vec::len).sum();
        assert!(n < NO_CHILD as usize, "a segment holds fewer than 2³² points");
        let mut items: Vec<Item> = Vec::with_capacity(n);
        for run in runs {
            let first = items.len() as u32;
            items.extend(
                run.into_iter()
                    .zip(first..)
                    .map(|(placed, input)| Item { placed, input }),
            );
        }
        let mut nodes = Vec::with_capacity(if items.is_empty() {
            0
        } else {
            subtree_nodes(items.len(), true)
        });
        if !items.is_empty() {
            build_node(&mut items, 0, &mut nodes, 0, threads, true);
        }
        let mut parents = vec![NO_CHILD; nodes.len()];
        let mut leaf_of = vec![0; items.len()];
        for (n, node) in nodes.iter().enumerate() {
            if node.is_leaf() {
                leaf_of[node.start as usize..node.end as usize].fill(n as u32);
            } else {
                for child in node.children {
                    parents[child as usize] = n as u32;
                }
            }
        }
        let tree = KdTree {
            points: items.iter().map(|i| i.placed.point).collect(),
            radii_m: items.iter().map(|i| i.placed.radius_m).collect(),
            nodes,
            parents,
            leaf_of,
        };
        (tree, items.iter().map(|i| i.input).collect())
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// The entry speed of the point at `position`, exactly as given to `build`.
    pub fn u_mps(&self, position: usize) -> f64 {
        self.points[position][0]
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The node's two children, or `None` for a leaf.
    pub fn children(&self, node: u32) -> Option<[u32; 2]> {
        let n = &self.nodes[node as usize];
        (!n.is_leaf()).then_some(n.children)
    }

    /// The tree positions under `node`.
    pub fn positions(&self, node: u32) -> std::ops::Range<usize> {
        let n = &self.nodes[node as usize];
        n.start as usize..n.end as usize
    }

    pub fn parent(&self, node: u32) -> Option<u32> {
        let p = self.parents[node as usize];
        (p != NO_CHILD).then_some(p)
    }

    pub fn leaf_of(&self, position: usize) -> u32 {
        self.leaf_of[position]
    }

    /// Whether some point of `node` may have |Δu| ≤ `max_du_mps` and bound ≤ `max_d_m`.
    pub fn node_may_hold(&self, node: u32, u_mps: f64, max_du_mps: f64, bound: &impl LowerBound, max_d_m: f64) -> bool {
        let n = &self.nodes[node as usize];
        !(n.du_bound_mps(u_mps) > max_du_mps || n.bound(bound) > max_d_m)
    }

    /// Whether the point at `position` may have |Δu| ≤ `max_du_mps` and bound ≤ `max_d_m`
    /// (the test [`KdTree::within`] applies).
    pub fn point_may_be(
        &self,
        position: usize,
        u_mps: f64,
        max_du_mps: f64,
        bound: &impl LowerBound,
        max_d_m: f64,
    ) -> bool {
        let p = &self.points[position];
        !((u_mps - p[0]).abs() > max_du_mps || bound.of_point(features_of(p), self.radii_m[position]) > max_d_m)
    }

    #[cfg(test)]
    pub fn point(&self, position: usize) -> &Point {
        &self.points[position]
    }

    /// Calls `visit(position)` for every point with |u − q_u| ≤ `max_du_mps`
    /// and `bound` ≤ `max_d_m`, where |Δu| is computed exactly as
    /// `ManeuverState::distance` computes it (so the u test needs no slack).
    pub fn within(
        &self,
        u_mps: f64,
        max_du_mps: f64,
        bound: &impl LowerBound,
        max_d_m: f64,
        mut visit: impl FnMut(usize),
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            if !self.node_may_hold(n, u_mps, max_du_mps, bound, max_d_m) {
                continue;
            }
            if let Some(children) = self.children(n) {
                stack.extend_from_slice(&children);
                continue;
            }
            for position in self.positions(n) {
                if self.point_may_be(position, u_mps, max_du_mps, bound, max_d_m) {
                    visit(position);
                }
            }
        }
    }

    /// Best-first search over the points under the nodes `starts` (`[0]`,
    /// the root, for all; disjoint subtrees, or a point is visited twice):
    /// calls `visit(position)` for each point whose bound does not exceed the
    /// current best distance, nodes in increasing order of their bounds, and
    /// stops once no remaining node can hold a point at or below it. `visit`
    /// returns the new best distance (that of the nearest point the caller
    /// has found so far). Points exactly at the best distance are visited,
    /// so callers can break ties.
    pub fn best_first_from(
        &self,
        bound: &impl LowerBound,
        best_m: f64,
        starts: &[u32],
        mut visit: impl FnMut(usize) -> f64,
    ) {
        let mut best_m = best_m;
        let mut heap: BinaryHeap<Pending> = starts
            .iter()
            .map(|&node| Pending {
                bound_m: self.nodes[node as usize].bound(bound),
                node,
            })
            .filter(|p| p.bound_m.partial_cmp(&best_m) != Some(Ordering::Greater))
            .collect();
        while let Some(Pending { bound_m, node }) = heap.pop() {
            if bound_m > best_m {
                break;
            }
            let node = &self.nodes[node as usize];
            if !node.is_leaf() {
                for child in node.children {
                    let bound_m = self.nodes[child as usize].bound(bound);
                    if bound_m.partial_cmp(&best_m) != Some(Ordering::Greater) {
                        heap.push(Pending { bound_m, node: child });
                    }
                }
                continue;
            }
            for position in node.start as usize..node.end as usize {
                let p = &self.points[position];
                if bound.of_point(features_of(p), self.radii_m[position]) > best_m {
                    continue;
                }
                best_m = visit(position);
            }
        }
    }
}

/// A node waiting in the best-first queue, smallest bound first.
#[derive(Debug, Clone, Copy)]
struct Pending {
    bound_m: f64,
    node: u32,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Pending {}

impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Pending {
    /// Reversed, so `BinaryHeap` (a max-heap) pops the smallest bound first.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .bound_m
            .total_cmp(&self.bound_m)
            .then_with(|| other.node.cmp(&self.node))
    }
}

/// A point during the build, with where it came from.
struct Item {
    placed: Placed,
    input: u32,
}

fn extent(items: &[Item]) -> (Point, Point, f64) {
    let mut lo = [f64::INFINITY; DIM];
    let mut hi = [f64::NEG_INFINITY; DIM];
    let mut max_radius_m: f64 = 0.0;
    for Item { placed, .. } in items {
        for k in 0..DIM {
            lo[k] = lo[k].min(placed.point[k]);
            hi[k] = hi[k].max(placed.point[k]);
        }
        max_radius_m = max_radius_m.max(placed.radius_m);
    }
    (lo, hi, max_radius_m)
}

/// The dimension to split: the widest shape feature. Never u: the
/// nearest-state search (most of a not-confident lookup) ignores speed, and
/// splits on it multiplied the subtrees it must visit; the ε-search still
/// prunes on every node's and point's speed range.
fn widest(lo: &Point, hi: &Point) -> usize {
    let spread = |k: usize| hi[k] - lo[k];
    (2..DIM).fold(1, |best, k| if spread(k) > spread(best) { k } else { best })
}

/// Subtrees at least this large are built on two threads (their halves at once).
const PARALLEL_POINTS: usize = 50_000;

/// Where `build_node` splits `n` points (more than a leaf): the size of the
/// first part, and whether it is the Q split (`q_pending`: no ancestor made one).
fn split_of(n: usize, q_pending: bool) -> (usize, bool) {
    if q_pending && n <= Q_SPLIT_POINTS {
        (n / Q_SPLIT_SHARE, true)
    } else {
        (n / 2, false)
    }
}

/// How many nodes `build_node` makes for `n` points (n ≥ 1).
fn subtree_nodes(n: usize, q_pending: bool) -> usize {
    if n <= LEAF_SIZE {
        return 1;
    }
    let (first, q_split) = split_of(n, q_pending);
    let pending = q_pending && !q_split;
    1 + subtree_nodes(first, pending) + subtree_nodes(n - first, pending)
}

/// Builds the subtree over `items` (tree positions from `start`) and
/// returns its node index: nodes go to `nodes`, whose first is node `base`.
/// With `threads` > 1 a large subtree builds its right half on its own
/// thread, into its own vector, appended after the left half (whose node
/// count is known in advance), so the layout is the sequential one.
fn build_node(
    items: &mut [Item],
    start: usize,
    nodes: &mut Vec<Node>,
    base: usize,
    threads: usize,
    q_pending: bool,
) -> u32 {
    let (lo, hi, max_radius_m) = extent(items);
    let index = (base + nodes.len()) as u32;
    nodes.push(Node {
        lo,
        hi,
        max_radius_m,
        start: start as u32,
        end: (start + items.len()) as u32,
        children: [NO_CHILD; 2],
    });
    if items.len() > LEAF_SIZE {
        let (mid, q_split) = split_of(items.len(), q_pending);
        if q_split {
            // Highest Q first.
            items.select_nth_unstable_by(mid, |a, b| b.placed.rank_q.total_cmp(&a.placed.rank_q));
        } else {
            let dim = widest(&lo, &hi);
            items.select_nth_unstable_by(mid, |a, b| a.placed.point[dim].total_cmp(&b.placed.point[dim]));
        }
        let pending = q_pending && !q_split;
        let parallel = threads > 1 && items.len() >= PARALLEL_POINTS;
        let (left, right) = items.split_at_mut(mid);
        let children = if parallel {
            let right_base = index as usize + 1 + subtree_nodes(left.len(), pending);
            let mut right_nodes = Vec::with_capacity(subtree_nodes(right.len(), pending));
            let half = threads / 2;
            let (l, r) = std::thread::scope(|scope| {
                let r = scope.spawn(|| build_node(right, start + mid, &mut right_nodes, right_base, half, pending));
                let l = build_node(left, start, nodes, base, threads - half, pending);
                (l, r.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
            });
            nodes.extend(right_nodes);
            [l, r]
        } else {
            let l = build_node(left, start, nodes, base, 1, pending);
            let r = build_node(right, start + mid, nodes, base, 1, pending);
            [l, r]
        };
        nodes[index as usize - base].children = children;
    }
    index
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Placed> {
        (0..n)
            .map(|_| {
                // Clumps and exact duplicates, as libraries of similar turns have.
                let raw: Point = std::array::from_fn(|k| match k {
                    0 => rng.random_range(0.0..5.0),
                    k if k % 3 == 0 => rng.random_range(-0.5..0.5),
                    _ => rng.random_range(-2.0..2.0),
                });
                let point = raw.map(|v: f64| {
                    if rng.random_bool(0.3) {
                        (v * 4.0).round() / 4.0
                    } else {
                        v
                    }
                });
                // Q ties and maneuvers with no positive Q, too.
                let rank_q = match rng.random_range(0..4) {
                    0 => f64::NEG_INFINITY,
                    1 => 0.5,
                    _ => rng.random_range(0.0..1.0),
                };
                Placed {
                    point,
                    radius_m: rng.random_range(0.0..2.0),
                    rank_q,
                }
            })
            .collect()
    }

    fn euclid_m(a: &Features, b: &Features) -> f64 {
        box_distance_m(a, b, b)
    }

    /// Plain feature distance.
    struct CentroidDistance(Features);

    impl LowerBound for CentroidDistance {
        fn of_node(&self, lo: &Features, hi: &Features, _max_radius_m: f64) -> f64 {
            box_distance_m(&self.0, lo, hi)
        }

        fn of_point(&self, features: &Features, _radius_m: f64) -> f64 {
            euclid_m(&self.0, features)
        }
    }

    /// No bound at all: a u-only range query.
    struct Anywhere;

    impl LowerBound for Anywhere {
        fn of_node(&self, _lo: &Features, _hi: &Features, _max_radius_m: f64) -> f64 {
            0.0
        }

        fn of_point(&self, _features: &Features, _radius_m: f64) -> f64 {
            0.0
        }
    }

    /// Centroid distance minus the point's radius: exercises the radii.
    struct Shrunk(Features);

    impl LowerBound for Shrunk {
        fn of_node(&self, lo: &Features, hi: &Features, max_radius_m: f64) -> f64 {
            box_distance_m(&self.0, lo, hi) - 0.5 * max_radius_m
        }

        fn of_point(&self, c: &Features, radius_m: f64) -> f64 {
            euclid_m(&self.0, c) - 0.5 * radius_m
        }
    }

    #[test]
    fn a_tree_built_on_several_threads_is_the_sequential_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let pts = random_points(&mut rng, 3 * PARALLEL_POINTS + 77);
        let (one, one_order) = KdTree::build_on(vec![pts.clone()], 1);
        for threads in [2, 3, 4] {
            let (many, many_order) = KdTree::build_on(vec![pts.clone()], threads);
            assert_eq!(many_order, one_order);
            assert_eq!(format!("{:?}", many.nodes), format!("{:?}", one.nodes));
            assert_eq!((&many.parents, &many.leaf_of), (&one.parents, &one.leaf_of));
        }
        assert_eq!(one.nodes.len(), subtree_nodes(pts.len(), true));
    }

    #[test]
    fn nodes_of_a_thousand_points_split_off_their_highest_q_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        let pts = random_points(&mut rng, 5000);
        let (tree, order) = KdTree::build(pts.clone());
        let rank = |position: usize| pts[order[position] as usize].rank_q;
        let mut q_splits = 0;
        for (n, node) in tree.nodes.iter().enumerate() {
            let (len, parent_len) = (
                node.end - node.start,
                tree.parent(n as u32).map(|p| tree.positions(p).len()),
            );
            let first_small = len as usize <= Q_SPLIT_POINTS && parent_len.is_none_or(|p| p > Q_SPLIT_POINTS);
            if node.is_leaf() || !first_small {
                continue;
            }
            q_splits += 1;
            let [top, rest] = node.children.map(|c| tree.positions(c));
            assert_eq!(top.len(), len as usize / Q_SPLIT_SHARE);
            let least_top = top.map(rank).fold(f64::INFINITY, f64::min);
            assert!(
                rest.clone().all(|p| rank(p) <= least_top),
                "node {n}: a higher Q outside its top leaf"
            );
            // The top part is one leaf.
            assert!(tree.children(node.children[0]).is_none());
        }
        assert!(q_splits >= 4, "{q_splits} Q splits");
    }

    #[test]
    fn order_is_a_permutation_and_points_follow_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let pts = random_points(&mut rng, 1000);
        let (tree, order) = KdTree::build(pts.clone());
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..1000).collect::<Vec<u32>>());
        for (position, &i) in order.iter().enumerate() {
            assert_eq!(tree.point(position), &pts[i as usize].point);
            assert_eq!(tree.radii_m[position], pts[i as usize].radius_m);
        }
    }

    #[test]
    fn within_finds_exactly_the_points_a_scan_finds() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for n in [0, 1, 5, 13, 700] {
            let (tree, _) = KdTree::build(random_points(&mut rng, n));
            for k in 0..60 {
                let q = random_points(&mut rng, 1)[0].point;
                let (du, dc) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
                let qc = *features_of(&q);
                let mut found = Vec::new();
                let of_point: Box<dyn Fn(usize) -> f64> = match k % 3 {
                    0 => {
                        tree.within(q[0], du, &CentroidDistance(qc), dc, |p| found.push(p));
                        Box::new(|p| euclid_m(&qc, features_of(tree.point(p))))
                    }
                    1 => {
                        tree.within(q[0], du, &Shrunk(qc), dc, |p| found.push(p));
                        Box::new(|p| euclid_m(&qc, features_of(tree.point(p))) - 0.5 * tree.radii_m[p])
                    }
                    _ => {
                        tree.within(q[0], du, &Anywhere, dc, |p| found.push(p));
                        Box::new(|_| 0.0)
                    }
                };
                found.sort_unstable();
                let expected: Vec<usize> = (0..tree.len())
                    .filter(|&p| (q[0] - tree.point(p)[0]).abs() <= du && of_point(p) <= dc)
                    .collect();
                assert_eq!(found, expected);
            }
        }
    }

    #[test]
    fn best_first_finds_the_nearest_and_its_ties() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for n in [1, 2, 40, 900] {
            let (tree, _) = KdTree::build(random_points(&mut rng, n));
            for _ in 0..50 {
                let qc = *features_of(&random_points(&mut rng, 1)[0].point);
                // The "true" distance is the centroid distance; a shrunk bound must still find it.
                let dist = |p: usize| euclid_m(&qc, features_of(tree.point(p)));
                let expected = (0..tree.len())
                    .map(|p| (dist(p), p))
                    .fold((f64::INFINITY, usize::MAX), |a, b| if b < a { b } else { a });
                for shrunk in [false, true] {
                    let mut best = (f64::INFINITY, usize::MAX);
                    let mut offer = |p: usize| {
                        if (dist(p), p) < best {
                            best = (dist(p), p);
                        }
                        best.0
                    };
                    if shrunk {
                        tree.best_first_from(&Shrunk(qc), f64::INFINITY, &[0], &mut offer);
                    } else {
                        tree.best_first_from(&CentroidDistance(qc), f64::INFINITY, &[0], &mut offer);
                    }
                    assert_eq!(best, expected);
                }
                // From disjoint subtrees that cover the tree (the root's
                // children, or a leaf's root path's siblings), the same.
                let mut starts = Vec::new();
                let mut node = 0;
                while let Some([left, right]) = tree.children(node) {
                    starts.push(right);
                    node = left;
                }
                starts.push(node);
                let mut best = (f64::INFINITY, usize::MAX);
                tree.best_first_from(&CentroidDistance(qc), f64::INFINITY, &starts, |p| {
                    if (dist(p), p) < best {
                        best = (dist(p), p);
                    }
                    best.0
                });
                assert_eq!(best, expected, "from {starts:?}");
            }
        }
    }
}
