//! A lookup's state prepared once for every segment: its centroids for the
//! trees' sample count and for the closure's, how the trees' distances bound
//! the closure's, and what segments report back.

use super::centroid::{magnitude_m, shape_of, CentroidWeights, Shape, TREE_SAMPLES};
use super::entry::Entry;
use super::kdtree::Point;
use super::sampled::SampleTable;
use super::transfer::TreeBound;
use std::sync::{Arc, LazyLock};
use swoop_core::library::Closure;
use swoop_core::maneuver::{ManeuverState, StateDistance};

/// Built once per process for the default sample count, so a default lookup allocates no tables.
static TREE_TABLE: LazyLock<SampleTable> = LazyLock::new(|| SampleTable::new(TREE_SAMPLES));
static TREE_WEIGHTS: LazyLock<CentroidWeights> = LazyLock::new(|| CentroidWeights::new(TREE_SAMPLES));

pub(crate) struct Query<'s> {
    pub state: &'s ManeuverState,
    pub closure: &'s Closure,
    pub shape: Shape,
    /// The closure's sample table, when it is not the trees' (see [`Query::table`]).
    other_table: Option<SampleTable>,
    /// How tree distances bound eq (16) at the closure's sample count;
    /// `None` below 5 samples, where the segments scan instead.
    pub tree_bound: Option<TreeBound>,
    /// Centroid weights for the closure's sample count (at least 2).
    pub weights: CentroidWeights,
    /// (u, centroid at [`TREE_SAMPLES`]): the trees' coordinates of the query.
    pub tree_point: Point,
    /// Centroid at the closure's sample count.
    pub centroid_m: [f64; 3],
    pub magnitude_m: f64,
}

impl<'s> Query<'s> {
    pub fn new(state: &'s ManeuverState, closure: &'s Closure) -> Self {
        let shape = shape_of(state);
        let (weights, other_table) = if closure.samples.max(2) == TREE_SAMPLES {
            (*TREE_WEIGHTS, None)
        } else {
            (
                CentroidWeights::new(closure.samples),
                Some(SampleTable::new(closure.samples)),
            )
        };
        let tree_centroid = TREE_WEIGHTS.centroid_m(&shape);
        Self {
            state,
            closure,
            shape,
            other_table,
            tree_bound: TreeBound::new(closure.samples),
            weights,
            tree_point: [
                state.entry_speed_mps,
                tree_centroid[0],
                tree_centroid[1],
                tree_centroid[2],
            ],
            centroid_m: weights.centroid_m(&shape),
            magnitude_m: magnitude_m(&shape),
        }
    }

    pub fn table(&self) -> &SampleTable {
        self.other_table.as_ref().unwrap_or(&TREE_TABLE)
    }

    /// Eq (16) to `shape` up to rounding: a lower bound once the slack is taken off.
    pub fn approx_dlambda_m(&self, shape: &Shape) -> f64 {
        self.table().mean_distance_m(&self.shape, shape)
    }

    pub fn tree_centroid_m(&self) -> [f64; 3] {
        [self.tree_point[1], self.tree_point[2], self.tree_point[3]]
    }

    /// Eqs (15)–(16) exactly as core's brute force calls them.
    pub fn distance(&self, entry: &Entry) -> StateDistance {
        self.state.distance(&entry.state, self.closure.samples)
    }

    /// Core's ε-closure test, written the same way (so a NaN ε rejects nothing).
    pub fn is_close(&self, d: &StateDistance) -> bool {
        !(d.du_mps > self.closure.epsilon_u_mps || d.dlambda_m > self.closure.epsilon_lambda_m)
    }
}

/// A stored maneuver with its distance to the query.
#[derive(Clone, Copy)]
pub(crate) struct Found<'a> {
    pub entry: &'a Arc<Entry>,
    pub distance: StateDistance,
}

impl Found<'_> {
    /// The nearest-state order of the fast path: smaller shape distance, then
    /// smaller id — the first of the minima in core's id-ordered scan.
    pub fn is_nearer_than(&self, other: &Option<Found<'_>>) -> bool {
        match other {
            None => true,
            Some(o) => {
                self.distance.dlambda_m < o.distance.dlambda_m
                    || (self.distance.dlambda_m == o.distance.dlambda_m && self.entry.id < o.entry.id)
            }
        }
    }
}
