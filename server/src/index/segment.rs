//! An immutable run of stored maneuvers with its own k-d tree.
//!
//! Snapshots are made of segments so an insert builds a tree over the new
//! maneuvers only; segments never change after being built (Q values live in
//! the shared entries), so readers use them without any lock.

use super::centroid::{euclid_m, is_regular, magnitude_m, shape_of, slack_m, CentroidWeights, Shape, TREE_SAMPLES};
use super::entry::Entry;
use super::kdtree::{KdTree, Point};
use super::query::{Found, Query};
use super::transfer::TreeBound;
use std::sync::Arc;

pub(crate) struct Segment {
    /// Over the regular entries: tree position i is `entries[i]`.
    tree: KdTree,
    /// The regular entries in tree order, then the irregular ones (non-finite
    /// or huge states, which only the brute-force path answers).
    entries: Vec<Arc<Entry>>,
    /// Control points of the regular entries in tree order, for centroids at
    /// sample counts other than the tree's, read in one sequential pass.
    shapes: Vec<Shape>,
    /// (id, index into `entries`), sorted by id.
    by_id: Vec<(i64, u32)>,
    /// Largest |coordinate| of the regular entries' control points, for the slack.
    magnitude_m: f64,
    primitive_count: usize,
}

impl Segment {
    pub fn build(entries: Vec<Arc<Entry>>) -> Segment {
        let weights = CentroidWeights::new(TREE_SAMPLES);
        let (regular, irregular): (Vec<_>, Vec<_>) = entries.into_iter().partition(|e| is_regular(&e.state));
        let points: Vec<Point> = regular
            .iter()
            .map(|e| {
                let c = weights.centroid_m(&shape_of(&e.state));
                [e.state.entry_speed_mps, c[0], c[1], c[2]]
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
        Segment {
            tree,
            entries,
            shapes,
            by_id,
            magnitude_m,
            primitive_count,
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

    pub fn find(&self, id: i64) -> Option<&Arc<Entry>> {
        let k = self.by_id.binary_search_by_key(&id, |(i, _)| *i).ok()?;
        Some(&self.entries[self.by_id[k].1 as usize])
    }

    fn slack_m(&self, query: &Query) -> f64 {
        slack_m(query.weights.samples, self.magnitude_m.max(query.magnitude_m))
    }

    /// Appends every ε-close regular entry (by core's own test on the exact
    /// distance) to `out`; the tree and the cheap distance only discard
    /// entries whose lower bounds prove them far.
    pub fn collect_close<'a>(&'a self, query: &Query, out: &mut Vec<Found<'a>>) {
        let (eps_u, eps_l) = (query.closure.epsilon_u_mps, query.closure.epsilon_lambda_m);
        let slack = self.slack_m(query);
        let mut offer = |position: usize| {
            if query.approx_dlambda_m(&self.shapes[position]) - slack > eps_l {
                return;
            }
            let entry = &self.entries[position];
            let distance = query.distance(entry);
            if query.is_close(&distance) {
                out.push(Found { entry, distance });
            }
        };
        match query.tree_bound {
            Some(tb) => {
                let max_dc = tb.gamma * eps_l + tb.tree_slack_m(self.magnitude_m.max(query.magnitude_m));
                self.tree.within(&query.tree_point, eps_u, max_dc, offer);
            }
            None => {
                // Too few samples for the tree's centroids to bound anything:
                // prune on u in the tree, on this sample count's centroid per entry.
                self.tree.within(&query.tree_point, eps_u, f64::INFINITY, |position| {
                    let c = query.weights.centroid_m(&self.shapes[position]);
                    if euclid_m(&query.centroid_m, &c) - slack > eps_l {
                        return;
                    }
                    offer(position);
                });
            }
        }
    }

    /// Improves `best` with this segment's nearest regular entry by shape
    /// distance (ties: smaller id), searching the tree best-first.
    pub fn improve_nearest<'a>(&'a self, query: &Query, tb: &TreeBound, best: &mut Option<Found<'a>>) {
        let slack = self.slack_m(query);
        let tree_slack = tb.tree_slack_m(self.magnitude_m.max(query.magnitude_m));
        let bound = best.map_or(f64::INFINITY, |b| b.distance.dlambda_m);
        self.tree
            .best_first(&query.tree_centroid_m(), tree_slack, tb.gamma, bound, |position| {
                self.offer_nearest(position, query, slack, best);
                best.map_or(f64::INFINITY, |b| b.distance.dlambda_m)
            });
    }

    /// For sample counts without a tree bound: seeds `best` with the entry
    /// whose tree centroid is nearest (usually near the answer), so that
    /// [`Segment::scan_nearest`] computes few distances.
    pub fn seed_nearest<'a>(&'a self, query: &Query, best: &mut Option<Found<'a>>) {
        let qc = query.tree_centroid_m();
        let mut seed: Option<(f64, usize)> = None;
        self.tree.best_first(&qc, 0.0, 1.0, f64::INFINITY, |position| {
            let c = self.tree.point(position);
            let d = euclid_m(&qc, &[c[1], c[2], c[3]]);
            if seed.is_none_or(|(s, _)| d < s) {
                seed = Some((d, position));
            }
            seed.map_or(f64::INFINITY, |(s, _)| s)
        });
        if let Some((_, position)) = seed {
            self.offer_nearest(position, query, self.slack_m(query), best);
        }
    }

    /// Checks every regular entry against this sample count's centroid bound, in one sequential pass.
    pub fn scan_nearest<'a>(&'a self, query: &Query, best: &mut Option<Found<'a>>) {
        let slack = self.slack_m(query);
        for (position, shape) in self.shapes.iter().enumerate() {
            let bound = best.map_or(f64::INFINITY, |b| b.distance.dlambda_m);
            if euclid_m(&query.centroid_m, &query.weights.centroid_m(shape)) - slack > bound {
                continue;
            }
            self.offer_nearest(position, query, slack, best);
        }
    }

    /// Takes the entry at `position` as `best` if nearer (pre-filtered on the cheap distance).
    fn offer_nearest<'a>(&'a self, position: usize, query: &Query, slack: f64, best: &mut Option<Found<'a>>) {
        if best.is_some_and(|b| query.approx_dlambda_m(&self.shapes[position]) - slack > b.distance.dlambda_m) {
            return;
        }
        let entry = &self.entries[position];
        let found = Found {
            entry,
            distance: query.distance(entry),
        };
        if found.is_nearer_than(best) {
            *best = Some(found);
        }
    }
}
