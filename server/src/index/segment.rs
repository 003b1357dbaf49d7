//! An immutable run of stored maneuvers with its own k-d tree.
//!
//! Snapshots are made of segments so an insert builds a tree over the new
//! maneuvers only; segments never change after being built (Q values live in
//! the shared entries), so readers use them without any lock.
//!
//! Every candidate passes three filters, cheapest first, each a lower bound
//! of eq (16) that can only discard states it proves too far: the tree's
//! centroid bounds (`transfer`), the allocation-free recomputation of eq
//! (16) (`sampled`), and finally `ManeuverState::distance` itself, the only
//! distance any answer is decided on.

use super::centroid::{is_regular, magnitude_m, radius_m, shape_of, slack_m, CentroidWeights, Shape, TREE_SAMPLES};
use super::entry::Entry;
use super::kdtree::{KdTree, Point};
use super::qbound::{Kind, QBounds};
use super::query::{Found, Query};
use super::transfer::ShapeBound;
use std::sync::Arc;
use swoop_core::maneuver::StateDistance;

pub(crate) struct Segment {
    /// Over the regular entries: tree position i is `entries[i]`.
    tree: KdTree,
    /// The regular entries in tree order, then the irregular ones (non-finite
    /// or huge states, which only the brute-force path answers).
    entries: Vec<Arc<Entry>>,
    /// Control points of the regular entries in tree order, for the cheap
    /// distance without a pointer chase to the entry.
    shapes: Vec<Shape>,
    /// (id, index into `entries`), sorted by id.
    by_id: Vec<(i64, u32)>,
    /// Largest |coordinate| of the regular entries' control points, for the slack.
    magnitude_m: f64,
    primitive_count: usize,
    /// The best Q under each tree node, for the branch and bound.
    q_bounds: QBounds,
}

/// What a lookup computes once per segment: its bounds of eq (16).
pub(crate) struct Prepared {
    bound: ShapeBound,
    slack_m: f64,
}

impl Segment {
    pub fn build(entries: Vec<Arc<Entry>>) -> Segment {
        let weights = CentroidWeights::new(TREE_SAMPLES);
        let (regular, irregular): (Vec<_>, Vec<_>) = entries.into_iter().partition(|e| is_regular(&e.state));
        let points: Vec<(Point, f64)> = regular
            .iter()
            .map(|e| {
                let shape = shape_of(&e.state);
                let c = weights.centroid_m(&shape);
                ([e.state.entry_speed_mps, c[0], c[1], c[2]], radius_m(&shape, &c))
            })
            .collect();
        let (tree, order) = KdTree::build(points);
        let mut entries: Vec<Arc<Entry>> = order.iter().map(|&i| Arc::clone(&regular[i as usize])).collect();
        drop(regular);
        let shapes: Vec<Shape> = entries.iter().map(|e| shape_of(&e.state)).collect();
        let magnitude_m = shapes.iter().map(magnitude_m).fold(0.0, f64::max);
        entries.extend(irregular);
        let mut by_id: Vec<(i64, u32)> = entries.iter().zip(0..).map(|(e, i)| (e.id, i)).collect();
        by_id.sort_unstable();
        let primitive_count = entries.iter().map(|e| e.action_count).sum();
        let q_bounds = QBounds::build(&tree, &entries);
        Segment {
            tree,
            entries,
            shapes,
            by_id,
            magnitude_m,
            primitive_count,
            q_bounds,
        }
    }

    /// Tree positions hold regular entries only.
    pub fn tree_len(&self) -> usize {
        self.tree.len()
    }

    /// Regular entries with a NaN Q, which the branch and bound cannot order.
    pub fn nan_q_count(&self) -> usize {
        self.q_bounds.nan_points()
    }

    /// The entry with `id` and its index (its tree position, if regular).
    pub fn locate(&self, id: i64) -> Option<(usize, &Arc<Entry>)> {
        let k = self.by_id.binary_search_by_key(&id, |(i, _)| *i).ok()?;
        let index = self.by_id[k].1 as usize;
        Some((index, &self.entries[index]))
    }

    /// After the actions of the entry at `index` changed; callers serialise refreshes.
    pub fn refresh_q(&self, index: usize) {
        if index < self.tree.len() {
            self.q_bounds.refresh(&self.tree, index, &self.entries[index]);
        }
    }

    /// Every Q bound again from the entries' current actions.
    pub fn recompute_q(&self) {
        self.q_bounds.recompute(&self.tree, &self.entries);
    }

    pub fn prepare(&self, query: &Query) -> Prepared {
        Prepared {
            bound: query.shape_bound(self.magnitude_m),
            slack_m: self.slack_m(query),
        }
    }

    /// The best eligible Q under `node` (−∞ if none; no node when the tree is empty).
    pub fn node_q(&self, node: u32, kind: Kind) -> f64 {
        self.q_bounds.node(node, kind)
    }

    pub fn children(&self, node: u32) -> Option<[u32; 2]> {
        self.tree.children(node)
    }

    /// Whether `node` may hold an ε-close state.
    pub fn may_be_close(&self, query: &Query, prepared: &Prepared, node: u32) -> bool {
        let (eps_u, eps_l) = (query.closure.epsilon_u_mps, query.closure.epsilon_lambda_m);
        self.tree
            .node_may_hold(node, query.u_mps(), eps_u, &prepared.bound, eps_l)
    }

    /// Calls `offer` with every ε-close entry of the leaf `node` whose best
    /// eligible Q passes `wanted` (asked before any distance is computed).
    pub fn close_in_leaf<'a>(
        &'a self,
        query: &Query,
        prepared: &Prepared,
        node: u32,
        kind: Kind,
        wanted: impl Fn(f64) -> bool,
        mut offer: impl FnMut(&'a Entry, StateDistance),
    ) {
        let (eps_u, eps_l) = (query.closure.epsilon_u_mps, query.closure.epsilon_lambda_m);
        for position in self.tree.positions(node) {
            if !wanted(self.q_bounds.point(position, kind))
                || !self
                    .tree
                    .point_may_be(position, query.u_mps(), eps_u, &prepared.bound, eps_l)
                || query.approx_dlambda_m(&self.shapes[position]) - prepared.slack_m > eps_l
            {
                continue;
            }
            let entry = &self.entries[position];
            let distance = query.distance(entry);
            if query.is_close(&distance) {
                offer(entry, distance);
            }
        }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn irregular_count(&self) -> usize {
        self.entries.len() - self.tree.len()
    }

    pub fn primitive_count(&self) -> usize {
        self.primitive_count
    }

    pub fn entries(&self) -> &[Arc<Entry>] {
        &self.entries
    }

    /// The entries outside the tree (non-finite or huge states).
    pub fn irregular(&self) -> &[Arc<Entry>] {
        &self.entries[self.tree.len()..]
    }

    /// The entry with the smallest id.
    pub fn first_by_id(&self) -> Option<&Arc<Entry>> {
        self.by_id.first().map(|(_, i)| &self.entries[*i as usize])
    }

    pub fn find(&self, id: i64) -> Option<&Arc<Entry>> {
        let k = self.by_id.binary_search_by_key(&id, |(i, _)| *i).ok()?;
        Some(&self.entries[self.by_id[k].1 as usize])
    }

    /// Slack for the cheap distance against this segment.
    fn slack_m(&self, query: &Query) -> f64 {
        slack_m(query.samples(), self.magnitude_m.max(query.magnitude_m()))
    }

    /// Appends every ε-close regular entry (by core's own test on the exact
    /// distance) to `out`.
    pub fn collect_close<'a>(&'a self, query: &Query, out: &mut Vec<Found<'a>>) {
        let (eps_u, eps_l) = (query.closure.epsilon_u_mps, query.closure.epsilon_lambda_m);
        let slack = self.slack_m(query);
        let bound = query.shape_bound(self.magnitude_m);
        self.tree.within(query.u_mps(), eps_u, &bound, eps_l, |position| {
            if query.approx_dlambda_m(&self.shapes[position]) - slack > eps_l {
                return;
            }
            let entry = &self.entries[position];
            let distance = query.distance(entry);
            if query.is_close(&distance) {
                out.push(Found { entry, distance });
            }
        });
    }

    /// Improves `best` with this segment's nearest regular entry by shape
    /// distance (ties: smaller id), searching the tree best-first.
    pub fn improve_nearest<'a>(&'a self, query: &Query, best: &mut Option<Found<'a>>) {
        let slack = self.slack_m(query);
        let bound = query.shape_bound(self.magnitude_m);
        let best_m = |best: &Option<Found>| best.map_or(f64::INFINITY, |b| b.distance.dlambda_m);
        let start_m = best_m(best);
        self.tree.best_first(&bound, start_m, |position| {
            let known = best_m(best);
            if query.approx_dlambda_m(&self.shapes[position]) - slack > known {
                return known;
            }
            let entry = &self.entries[position];
            let found = Found {
                entry,
                distance: query.distance(entry),
            };
            if found.is_nearer_than(best) {
                *best = Some(found);
            }
            best_m(best)
        });
    }
}
