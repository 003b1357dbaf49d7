//! A static k-d tree over 4-D points (entry speed u, shape centroid x, y, z).
//!
//! Built once per segment (segments are immutable), so it can be a flat,
//! balanced tree: median splits on the widest dimension, every node keeping
//! the tight bounding box of its points, leaves holding a handful of points
//! stored contiguously. Two queries:
//! - [`KdTree::within`]: every point with |Δu| ≤ max_du and centroid distance
//!   ≤ max_dc (a box in u times a ball in the centroid), for ε-close candidates;
//! - [`KdTree::best_first`]: points in increasing order of their nodes'
//!   centroid distance, while a caller-maintained bound allows, for the
//!   nearest state by exact shape distance (centroid distance only bounds it).
//!
//! Comparisons use `>` on purpose: a NaN bound (a NaN ε) prunes nothing,
//! as in core's brute force, where a NaN ε rejects nothing.

use super::centroid::euclid_m;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// (u in m/s, centroid x, y, z in m).
pub(crate) type Point = [f64; 4];

/// Points per leaf: small enough to prune well, large enough that the
/// per-node overhead stays a fraction of the points' own memory.
const LEAF_SIZE: usize = 12;

/// When choosing a split, a spread in u counts this much per m/s against 1
/// per metre of centroid: the default closure's ε_λ/ε_u (0.05 m / 0.3 m/s),
/// so an ε-box is about equally wide in every weighted dimension.
const U_SPLIT_WEIGHT: f64 = 0.05 / 0.3;

/// Marks a leaf's children.
const NO_CHILD: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: Point,
    hi: Point,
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

    /// Lower bound of the centroid distance to any point of the node.
    fn dc_bound_m(&self, c: &[f64; 3]) -> f64 {
        let mut sum = 0.0;
        for (k, ck) in c.iter().enumerate() {
            let g = gap(*ck, self.lo[k + 1], self.hi[k + 1]);
            sum += g * g;
        }
        sum.sqrt()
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

fn centroid_of(p: &Point) -> [f64; 3] {
    [p[1], p[2], p[3]]
}

#[derive(Debug, Default)]
pub(crate) struct KdTree {
    /// In tree order: each node's points are contiguous.
    points: Vec<Point>,
    /// `nodes[0]` is the root (when there are points).
    nodes: Vec<Node>,
}

impl KdTree {
    /// The tree over `points` (all finite), and `order`: `order[i]` is the
    /// input index of the point at tree position `i`, the position every
    /// query reports.
    pub fn build(points: Vec<Point>) -> (KdTree, Vec<u32>) {
        assert!(
            points.len() < NO_CHILD as usize,
            "a segment holds fewer than 2³² points"
        );
        let mut items: Vec<(Point, u32)> = points.into_iter().zip(0..).collect();
        let mut nodes = Vec::with_capacity(2 * items.len() / LEAF_SIZE + 1);
        if !items.is_empty() {
            build_node(&mut items, 0, &mut nodes);
        }
        let order = items.iter().map(|(_, i)| *i).collect();
        let points = items.into_iter().map(|(p, _)| p).collect();
        (KdTree { points, nodes }, order)
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn point(&self, position: usize) -> &Point {
        &self.points[position]
    }

    /// Calls `visit(position)` for every point with |u − q.u| ≤ `max_du_mps`
    /// and centroid distance ≤ `max_dc_m`, where |Δu| is computed exactly as
    /// `ManeuverState::distance` computes it (so the u test needs no slack).
    pub fn within(&self, q: &Point, max_du_mps: f64, max_dc_m: f64, mut visit: impl FnMut(usize)) {
        if self.nodes.is_empty() {
            return;
        }
        let qc = centroid_of(q);
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n as usize];
            if node.du_bound_mps(q[0]) > max_du_mps || node.dc_bound_m(&qc) > max_dc_m {
                continue;
            }
            if !node.is_leaf() {
                stack.extend_from_slice(&node.children);
                continue;
            }
            for position in node.start as usize..node.end as usize {
                let p = &self.points[position];
                if (q[0] - p[0]).abs() > max_du_mps || euclid_m(&qc, &centroid_of(p)) > max_dc_m {
                    continue;
                }
                visit(position);
            }
        }
    }

    /// Best-first search by centroid distance to `qc`: calls `visit(position)`
    /// for each point whose centroid distance minus `slack_m` does not exceed
    /// `scale` × the current bound, nodes nearest first, and stops once no
    /// remaining node can. `visit` returns the new bound (the best distance
    /// the caller has found so far, which the centroid distance never exceeds
    /// `scale` times). Points exactly at the bound are visited, so callers
    /// can break ties.
    pub fn best_first(
        &self,
        qc: &[f64; 3],
        slack_m: f64,
        scale: f64,
        bound_m: f64,
        mut visit: impl FnMut(usize) -> f64,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let mut bound_m = bound_m;
        let mut heap = BinaryHeap::new();
        heap.push(Pending {
            bound_m: self.nodes[0].dc_bound_m(qc),
            node: 0,
        });
        while let Some(Pending { bound_m: lower_m, node }) = heap.pop() {
            if lower_m - slack_m > scale * bound_m {
                break;
            }
            let node = &self.nodes[node as usize];
            if !node.is_leaf() {
                for child in node.children {
                    let lower_m = self.nodes[child as usize].dc_bound_m(qc);
                    if (lower_m - slack_m).partial_cmp(&(scale * bound_m)) != Some(Ordering::Greater) {
                        heap.push(Pending {
                            bound_m: lower_m,
                            node: child,
                        });
                    }
                }
                continue;
            }
            for position in node.start as usize..node.end as usize {
                if euclid_m(qc, &centroid_of(&self.points[position])) - slack_m > scale * bound_m {
                    continue;
                }
                bound_m = visit(position);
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

fn bounds(items: &[(Point, u32)]) -> (Point, Point) {
    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    for (p, _) in items {
        for k in 0..4 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// The dimension to split: the widest, u weighted by [`U_SPLIT_WEIGHT`].
fn widest(lo: &Point, hi: &Point) -> usize {
    let spread = |k: usize| (hi[k] - lo[k]) * if k == 0 { U_SPLIT_WEIGHT } else { 1.0 };
    (1..4).fold(0, |best, k| if spread(k) > spread(best) { k } else { best })
}

/// Builds the subtree over `items` (tree positions from `start`), returns its node index.
fn build_node(items: &mut [(Point, u32)], start: usize, nodes: &mut Vec<Node>) -> u32 {
    let (lo, hi) = bounds(items);
    let index = nodes.len() as u32;
    nodes.push(Node {
        lo,
        hi,
        start: start as u32,
        end: (start + items.len()) as u32,
        children: [NO_CHILD; 2],
    });
    if items.len() > LEAF_SIZE {
        let dim = widest(&lo, &hi);
        let mid = items.len() / 2;
        items.select_nth_unstable_by(mid, |a, b| a.0[dim].total_cmp(&b.0[dim]));
        let (left, right) = items.split_at_mut(mid);
        let l = build_node(left, start, nodes);
        let r = build_node(right, start + mid, nodes);
        nodes[index as usize].children = [l, r];
    }
    index
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Point> {
        (0..n)
            .map(|_| {
                // Clumps and exact duplicates, as libraries of similar turns have.
                let raw = [
                    rng.random_range(0.0..5.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-0.5..0.5),
                ];
                raw.map(|v: f64| {
                    if rng.random_bool(0.3) {
                        (v * 4.0).round() / 4.0
                    } else {
                        v
                    }
                })
            })
            .collect()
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
            assert_eq!(tree.point(position), &pts[i as usize]);
        }
    }

    #[test]
    fn within_finds_exactly_the_points_a_scan_finds() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for n in [0, 1, 5, 13, 700] {
            let (tree, _) = KdTree::build(random_points(&mut rng, n));
            for _ in 0..50 {
                let q = random_points(&mut rng, 1)[0];
                let (du, dc) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
                let mut found = Vec::new();
                tree.within(&q, du, dc, |p| found.push(p));
                found.sort_unstable();
                let expected: Vec<usize> = (0..tree.len())
                    .filter(|&p| {
                        let x = tree.point(p);
                        (q[0] - x[0]).abs() <= du && euclid_m(&centroid_of(&q), &centroid_of(x)) <= dc
                    })
                    .collect();
                assert_eq!(found, expected);
            }
        }
    }

    #[test]
    fn best_first_finds_the_nearest_centroid_and_its_ties() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for n in [1, 2, 40, 900] {
            let (tree, _) = KdTree::build(random_points(&mut rng, n));
            for _ in 0..50 {
                let qc = centroid_of(&random_points(&mut rng, 1)[0]);
                let dist = |p: usize| euclid_m(&qc, &centroid_of(tree.point(p)));
                let mut best = (f64::INFINITY, usize::MAX);
                tree.best_first(&qc, 0.0, 1.0, f64::INFINITY, |p| {
                    if (dist(p), p) < best {
                        best = (dist(p), p);
                    }
                    best.0
                });
                let expected = (0..tree.len())
                    .map(|p| (dist(p), p))
                    .fold((f64::INFINITY, usize::MAX), |a, b| if b < a { b } else { a });
                assert_eq!(best, expected);
            }
        }
    }
}
