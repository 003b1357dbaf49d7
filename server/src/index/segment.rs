//! An immutable run of stored maneuvers with its own k-d tree, as columns.
//!
//! Snapshots are made of segments so an insert builds a tree over the new
//! maneuvers only; a segment's geometry never changes after it is built
//! (Q and visits are written in place under per-maneuver sequence locks),
//! so readers use it without any lock.
//!
//! Entry i of a segment: the regular entries (finite, not huge) come first,
//! in tree order (entry i is tree position i), then the irregular ones,
//! which only the exhaustive path answers.
//!
//! Every candidate passes three filters, cheapest first, each a lower bound
//! of eq (16) that can only discard states it proves too far: the tree's
//! centroid bounds (`transfer`), the allocation-free recomputation of eq
//! (16) (`sampled`), and finally `ManeuverState::distance` itself, the only
//! distance any answer is decided on.

use super::centroid::{
    is_regular, magnitude_m, radius_m, shape_of, slack_m, CentroidWeights, GroupWeights, Shape, TREE_SAMPLES,
};
use super::entry::{Action, SeqLock, Source};
use super::kdtree::{any_within, KdTree, LowerBound, Placed, LEAF_SIZE};
use super::parallel::{in_parallel, join, spawn_if};
use super::qbound::{best_q, eligible, Kind, QBounds};
use super::query::{Found, Query};
use super::transfer::ShapeBound;
use swoop_core::maneuver::{ManeuverState, StateDistance};
use swoop_core::Vector3;

pub(crate) struct Segment {
    /// Over the regular entries: tree position i is entry i.
    tree: KdTree,
    /// Control points of the regular entries (their speed is the tree's).
    shapes: Vec<Shape>,
    ids: Vec<i64>,
    nominal_duration_s: Vec<f64>,
    /// Entry i's actions are `actions[first_action[i]..first_action[i + 1]]`.
    first_action: Vec<u32>,
    actions: Vec<Action>,
    locks: Vec<SeqLock>,
    /// Entry indices in ascending id order.
    by_id: Vec<u32>,
    /// States of the irregular entries, from entry `tree.len()` on.
    irregular: Vec<ManeuverState>,
    /// Largest |coordinate| of the regular entries' control points, for the slack.
    magnitude_m: f64,
    /// The best Q under each tree node, for the branch and bound.
    q_bounds: QBounds,
}

/// What a lookup computes once per segment: its bounds of eq (16).
pub(crate) struct Prepared {
    bound: ShapeBound,
    slack_m: f64,
}

fn state_of(u_mps: f64, shape: &Shape) -> ManeuverState {
    ManeuverState {
        entry_speed_mps: u_mps,
        shape_m: shape.map(|p| Vector3::new(p[0], p[1], p[2])),
    }
}

/// The best positive Q of a maneuver's actions now (−∞ if none): where the
/// tree's Q split places it.
fn rank_q(source: &Source) -> f64 {
    match source {
        Source::New(m) => m
            .actions
            .iter()
            .filter(|a| eligible(a.q, a.primitive.duration_s, m.nominal_duration_s, Kind::Any))
            .map(|a| a.q)
            .fold(f64::NEG_INFINITY, f64::max),
        Source::Old(s, i) => s.best_q(*i as usize)[Kind::Any as usize],
        Source::Loaded(l, i) => {
            let nominal_s = l.maneuvers()[*i as usize].nominal_duration_s;
            l.actions(*i as usize)
                .iter()
                .filter(|a| eligible(a.q, a.duration_s, nominal_s, Kind::Any))
                .map(|a| a.q)
                .fold(f64::NEG_INFINITY, f64::max)
        }
    }
}

/// Sources from which a segment's build runs on every core.
const PARALLEL_SOURCES: usize = 16_384;

/// A run of sources placed: the regular ones' tree points and control
/// points (and which sources they are), the irregular ones' states.
#[derive(Default)]
struct Placements {
    points: Vec<Placed>,
    shapes: Vec<Shape>,
    regular: Vec<u32>,
    irregular: Vec<(u32, ManeuverState)>,
}

impl Placements {
    /// `sources`, the first of which is source `first`.
    fn of(sources: &[Source], first: usize, weights: &CentroidWeights, runs: &GroupWeights) -> Placements {
        let mut out = Placements {
            points: Vec::with_capacity(sources.len()),
            shapes: Vec::with_capacity(sources.len()),
            regular: Vec::with_capacity(sources.len()),
            irregular: Vec::new(),
        };
        for (source, k) in sources.iter().zip(first as u32..) {
            let state = source.state();
            if !is_regular(&state) {
                out.irregular.push((k, state));
                continue;
            }
            let shape = shape_of(&state);
            let c = weights.centroid_m(&shape);
            let f = runs.features(&shape);
            out.points.push(Placed {
                point: std::array::from_fn(|k| if k == 0 { state.entry_speed_mps } else { f[k - 1] }),
                radius_m: radius_m(&shape, &c),
                rank_q: rank_q(source),
            });
            out.shapes.push(shape);
            out.regular.push(k);
        }
        out
    }
}

/// The actions of `entries` (`n` of them, `total` actions) in one column,
/// and where each one's start (a last item: the end). Sized once: a
/// doubling column would hold twice a million maneuvers' actions for a moment.
fn actions_of<'a, 's: 'a>(
    entries: impl Iterator<Item = &'a Source<'s>>,
    n: usize,
    total: usize,
) -> (Vec<u32>, Vec<Action>) {
    let mut first_action = Vec::with_capacity(n + 1);
    let mut actions = Vec::with_capacity(total);
    for source in entries {
        first_action.push(actions.len() as u32);
        source.push_actions(&mut actions);
    }
    assert!(
        actions.len() < u32::MAX as usize,
        "a segment holds fewer than 2³² actions"
    );
    first_action.push(actions.len() as u32);
    (first_action, actions)
}

impl Segment {
    /// The segment over `sources` (ids unique). A large one is built on
    /// every core: the per-state work, the tree and the columns (a whole
    /// library at start is a million states).
    pub fn build(sources: Vec<Source<'_>>) -> Segment {
        let threads = if sources.len() >= PARALLEL_SOURCES {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            1
        };
        let (weights, runs) = (CentroidWeights::new(TREE_SAMPLES), GroupWeights::new());
        let mut placed = in_parallel(&sources, threads, |chunk, first| {
            Placements::of(chunk, first, &weights, &runs)
        });
        let n = sources.len();
        let (tree, order) = KdTree::build_runs(placed.iter_mut().map(|p| std::mem::take(&mut p.points)).collect());
        // The runs' regular entries one after the other, as the tree numbered them.
        let shape_runs: Vec<Vec<Shape>> = placed.iter_mut().map(|p| std::mem::take(&mut p.shapes)).collect();
        let regular: Vec<Vec<u32>> = placed.iter_mut().map(|p| std::mem::take(&mut p.regular)).collect();
        let run_starts: Vec<usize> = regular
            .iter()
            .scan(0, |start, run| {
                let at = *start;
                *start += run.len();
                Some(at)
            })
            .collect();
        let locate = |t: u32| {
            let run = run_starts.partition_point(|&s| s <= t as usize) - 1;
            (run, t as usize - run_starts[run])
        };
        // Entry e is source `entries[e]`: the regular ones in tree order, then the rest.
        let entries: Vec<u32> = order
            .iter()
            .map(|&t| {
                let (run, k) = locate(t);
                regular[run][k]
            })
            .chain(placed.iter().flat_map(|p| p.irregular.iter().map(|&(k, _)| k)))
            .collect();
        drop(regular);
        let total_actions = sources.iter().map(Source::action_count).sum();
        let sources_of = || entries.iter().map(|&k| &sources[k as usize]);
        let (order, sources_of) = (&order, &sources_of);
        let ((shapes, magnitude_m, ids, nominal_duration_s), (first_action, actions)) = std::thread::scope(|scope| {
            let geometry = spawn_if(scope, threads > 1, move || {
                let shapes: Vec<Shape> = order
                    .iter()
                    .map(|&t| {
                        let (run, k) = locate(t);
                        shape_runs[run][k]
                    })
                    .collect();
                // Gathered: the placed order's copy goes before the other columns grow.
                drop(shape_runs);
                let magnitude_m = shapes.iter().map(magnitude_m).fold(0.0, f64::max);
                let ids: Vec<i64> = sources_of().map(Source::id).collect();
                let nominal_duration_s: Vec<f64> = sources_of().map(Source::nominal_duration_s).collect();
                (shapes, magnitude_m, ids, nominal_duration_s)
            });
            let actions = actions_of(sources_of(), n, total_actions);
            (join(geometry), actions)
        });
        let mut segment = Segment {
            tree,
            shapes,
            ids,
            nominal_duration_s,
            first_action,
            actions,
            locks: (0..n).map(|_| SeqLock::default()).collect(),
            by_id: Vec::new(),
            irregular: placed
                .into_iter()
                .flat_map(|p| p.irregular.into_iter().map(|(_, state)| state))
                .collect(),
            magnitude_m,
            q_bounds: QBounds::default(),
        };
        let (by_id, q_bounds) = std::thread::scope(|scope| {
            let segment = &segment;
            let by_id = spawn_if(scope, threads > 1, || {
                let mut by_id: Vec<u32> = (0..n as u32).collect();
                by_id.sort_unstable_by_key(|&i| segment.ids[i as usize]);
                by_id
            });
            let q_bounds = QBounds::build(&segment.tree, |i| segment.best_q(i));
            (join(by_id), q_bounds)
        });
        (segment.by_id, segment.q_bounds) = (by_id, q_bounds);
        segment
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Tree positions hold the regular entries, `0..tree_len()`.
    pub fn tree_len(&self) -> usize {
        self.tree.len()
    }

    pub fn irregular_count(&self) -> usize {
        self.len() - self.tree.len()
    }

    pub fn primitive_count(&self) -> usize {
        self.actions.len()
    }

    pub fn id(&self, i: usize) -> i64 {
        self.ids[i]
    }

    pub fn state(&self, i: usize) -> ManeuverState {
        match i.checked_sub(self.tree.len()) {
            None => state_of(self.tree.u_mps(i), &self.shapes[i]),
            Some(k) => self.irregular[k].clone(),
        }
    }

    pub fn nominal_duration_s(&self, i: usize) -> f64 {
        self.nominal_duration_s[i]
    }

    pub fn actions(&self, i: usize) -> &[Action] {
        &self.actions[self.first_action[i] as usize..self.first_action[i + 1] as usize]
    }

    /// Q and visits of one of entry i's actions, read together.
    pub fn read_action(&self, i: usize, action: &Action) -> (f64, u64) {
        self.locks[i].read(action)
    }

    /// The entries outside the tree (non-finite or huge states).
    pub fn irregular(&self) -> std::ops::Range<usize> {
        self.tree.len()..self.len()
    }

    /// The entry with the smallest id.
    pub fn first_by_id(&self) -> Option<usize> {
        self.by_id.first().map(|&i| i as usize)
    }

    /// The entry with `id`.
    pub fn locate(&self, id: i64) -> Option<usize> {
        let k = self.by_id.binary_search_by_key(&id, |&i| self.ids[i as usize]).ok()?;
        Some(self.by_id[k] as usize)
    }

    /// Sets Q and visits of entry i's (first) action `primitive_id` and the
    /// bounds above it; false if it has no such action. Callers serialise writes.
    pub fn update(&self, i: usize, primitive_id: i64, q: f64, visits: u64) -> bool {
        let Some(action) = self.actions(i).iter().find(|a| a.primitive_id == primitive_id) else {
            return false;
        };
        self.locks[i].write(action, q, visits);
        if i < self.tree.len() {
            self.q_bounds.refresh(&self.tree, i, self.best_q(i));
        }
        true
    }

    fn best_q(&self, i: usize) -> [f64; 2] {
        best_q(self.actions(i), self.nominal_duration_s[i])
    }

    /// Regular entries with a NaN Q, which the branch and bound cannot order.
    pub fn nan_q_count(&self) -> usize {
        self.q_bounds.nan_points()
    }

    /// Slack for the cheap distance against this segment.
    fn slack_m(&self, query: &Query) -> f64 {
        slack_m(query.samples(), self.magnitude_m.max(query.magnitude_m()))
    }

    pub fn prepare(&self, query: &Query) -> Prepared {
        Prepared {
            bound: query.shape_bound(self.magnitude_m),
            slack_m: self.slack_m(query),
        }
    }

    /// The best eligible Q under `node` (−∞ if none).
    pub fn node_q(&self, node: u32, kind: Kind) -> f64 {
        self.q_bounds.node(node, kind)
    }

    pub fn children(&self, node: u32) -> Option<[u32; 2]> {
        self.tree.children(node)
    }

    /// See [`KdTree::prefetch_leaf`].
    pub fn prefetch_leaf(&self, node: u32) {
        self.tree.prefetch_leaf(node);
    }

    /// Whether `node` may hold an ε-close state.
    pub fn may_be_close(&self, query: &Query, prepared: &Prepared, node: u32) -> bool {
        let (eps_u, eps_l) = (query.closure.epsilon_u_mps, query.closure.epsilon_lambda_m);
        self.tree
            .node_may_hold(node, query.u_mps(), eps_u, &prepared.bound, eps_l)
    }

    /// Whether tree position `i` may be ε-close, by the cheap bounds alone.
    fn may_be_close_at(&self, query: &Query, prepared: &Prepared, i: usize) -> bool {
        let (eps_u, eps_l) = (query.closure.epsilon_u_mps, query.closure.epsilon_lambda_m);
        self.tree.point_may_be(i, query.u_mps(), eps_u, &prepared.bound, eps_l)
            && self.sampled_within(query, prepared, i)
    }

    /// Whether tree position `i`, its runs' bound passed, may be ε-close by
    /// its speed and the recomputed eq (16).
    fn close_after_runs(&self, query: &Query, prepared: &Prepared, i: usize) -> bool {
        // "Not greater than ε", like every test here: a NaN ε rejects nothing.
        let du_mps = (query.u_mps() - self.tree.u_mps(i)).abs();
        du_mps.partial_cmp(&query.closure.epsilon_u_mps) != Some(std::cmp::Ordering::Greater)
            && self.sampled_within(query, prepared, i)
    }

    /// Whether the recomputed eq (16) to tree position `i`, minus its slack, is within ε_λ.
    fn sampled_within(&self, query: &Query, prepared: &Prepared, i: usize) -> bool {
        let bound_m = query.approx_dlambda_m(&self.shapes[i]) - prepared.slack_m;
        bound_m.partial_cmp(&query.closure.epsilon_lambda_m) != Some(std::cmp::Ordering::Greater)
    }

    /// Eq (15)–(16) from the query to regular entry i, as core computes it.
    fn distance_at(&self, query: &Query, i: usize) -> StateDistance {
        query.distance(&state_of(self.tree.u_mps(i), &self.shapes[i]))
    }

    /// Calls `measured(entry, distance)` for every entry of the leaf `node`
    /// whose best eligible Q passes `wanted` and which the
    /// cheap bounds cannot prove farther than ε: the ones whose distance
    /// was computed, ε-close or not.
    pub fn measure_leaf(
        &self,
        query: &Query,
        prepared: &Prepared,
        node: u32,
        kind: Kind,
        wanted: impl Fn(f64) -> bool,
        mut measured: impl FnMut(usize, StateDistance),
    ) {
        let positions = self.tree.positions(node);
        let Some(lanes) = prepared.bound.lanes() else {
            for i in positions {
                if wanted(self.q_bounds.point(i, kind)) && self.may_be_close_at(query, prepared, i) {
                    measured(i, self.distance_at(query, i));
                }
            }
            return;
        };
        // The shape first, in SIMD over the whole leaf: few points pass it,
        // and only theirs are the Q and speed read (the leaf's own Q bound
        // already says some point may win).
        let mut out = [0.0; LEAF_SIZE];
        let limit = lanes.limit(query.closure.epsilon_lambda_m);
        let (positions, runs_m) = self.tree.leaf_runs_m(node, lanes, limit, &mut out);
        if !any_within(runs_m, limit) {
            return;
        }
        for (i, &d) in positions.zip(runs_m) {
            if d <= limit && wanted(self.q_bounds.point(i, kind)) && self.close_after_runs(query, prepared, i) {
                measured(i, self.distance_at(query, i));
            }
        }
    }

    /// Appends every ε-close regular entry (by core's own test on the exact
    /// distance) to `out`, as (entry, distance).
    pub fn collect_close(&self, query: &Query, out: &mut Vec<(usize, StateDistance)>) {
        let (eps_u, eps_l) = (query.closure.epsilon_u_mps, query.closure.epsilon_lambda_m);
        let prepared = self.prepare(query);
        self.tree.within(query.u_mps(), eps_u, &prepared.bound, eps_l, |i| {
            if query.approx_dlambda_m(&self.shapes[i]) - prepared.slack_m > eps_l {
                return;
            }
            let distance = self.distance_at(query, i);
            if query.is_close(&distance) {
                out.push((i, distance));
            }
        });
    }

    /// Improves `best` with this segment's nearest regular entry by shape
    /// distance (ties: smaller id), searching the tree best-first; gives up,
    /// returning false, at the first entry its bounds cannot prove farther
    /// than `stop_within_m`.
    pub fn improve_nearest(&self, query: &Query, best: &mut Option<Found>, stop_within_m: f64) -> bool {
        if self.tree.len() == 0 {
            return true;
        }
        self.improve_nearest_under(query, best, stop_within_m, &[0])
    }

    /// [`Segment::improve_nearest`] among the entries under the tree nodes
    /// `starts` (disjoint subtrees), with no stop: what a branch and bound
    /// on Q left unopened.
    pub fn improve_nearest_from(&self, query: &Query, best: &mut Option<Found>, starts: &[u32]) {
        self.improve_nearest_under(query, best, f64::NEG_INFINITY, starts);
    }

    fn improve_nearest_under(
        &self,
        query: &Query,
        best: &mut Option<Found>,
        stop_within_m: f64,
        starts: &[u32],
    ) -> bool {
        let prepared = self.prepare(query);
        let best_m = |best: &Option<Found>| best.map_or(f64::INFINITY, |b| b.distance.dlambda_m);
        let start_m = best_m(best);
        let mut stopped = false;
        self.tree.best_first_from(&prepared.bound, start_m, starts, |i| {
            let known = best_m(best);
            let bound_m = query.approx_dlambda_m(&self.shapes[i]) - prepared.slack_m;
            if bound_m <= stop_within_m {
                // It may lie within: give up (no bound is below −∞, so the search ends).
                stopped = true;
                return f64::NEG_INFINITY;
            }
            if bound_m > known {
                return known;
            }
            let found = Found {
                id: self.ids[i],
                distance: self.distance_at(query, i),
            };
            if found.is_nearer_than(best) {
                *best = Some(found);
            }
            best_m(best)
        });
        !stopped
    }
}
