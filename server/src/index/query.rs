//! A lookup's state prepared once for every segment: its shape and
//! centroids, the constants by which tree distances bound eq (16) at the
//! closure's sample count, and what segments report back.

use super::centroid::{
    magnitude_m, mean_of_groups, shape_of, CentroidWeights, Features, GroupWeights, Shape, TREE_SAMPLES,
};
use super::sampled::SampleTable;
use super::transfer::{ShapeBound, TreeBound};
use std::sync::LazyLock;
use swoop_core::library::Closure;
use swoop_core::maneuver::{ManeuverState, StateDistance};

/// Built once per process for the default sample count, so a default lookup allocates no tables.
static TREE_TABLE: LazyLock<SampleTable> =
    LazyLock::new(|| SampleTable::new(TREE_SAMPLES).expect("20 samples get a table"));
static TREE_WEIGHTS: LazyLock<GroupWeights> = LazyLock::new(GroupWeights::new);
static TREE_BOUND: LazyLock<TreeBound> = LazyLock::new(|| TreeBound::new(TREE_SAMPLES));

pub(crate) struct Query<'s> {
    pub state: &'s ManeuverState,
    pub closure: &'s Closure,
    pub shape: Shape,
    /// The closure's sample table, if not the trees' shared one.
    table: Table,
    tree_bound: TreeBound,
    /// Features at [`TREE_SAMPLES`], and the centroid at the closure's sample count.
    tree_features: Features,
    own_centroid_m: [f64; 3],
    magnitude_m: f64,
}

impl<'s> Query<'s> {
    pub fn new(state: &'s ManeuverState, closure: &'s Closure) -> Self {
        let shape = shape_of(state);
        let tree_features = TREE_WEIGHTS.features(&shape);
        let (table, tree_bound, own_centroid_m) = if closure.samples.max(2) == TREE_SAMPLES {
            (Table::Tree, *TREE_BOUND, mean_of_groups(&tree_features))
        } else {
            let own = CentroidWeights::new(closure.samples).centroid_m(&shape);
            let table = SampleTable::new(closure.samples).map_or(Table::None, Table::Own);
            (table, TreeBound::new(closure.samples), own)
        };
        Self {
            state,
            closure,
            shape,
            table,
            tree_bound,
            tree_features,
            own_centroid_m,
            magnitude_m: magnitude_m(&shape),
        }
    }

    pub fn u_mps(&self) -> f64 {
        self.state.entry_speed_mps
    }

    /// The bound of eq (16) for a segment whose coordinates reach `segment_magnitude_m`.
    pub fn shape_bound(&self, segment_magnitude_m: f64) -> ShapeBound {
        ShapeBound::new(
            &self.tree_bound,
            self.tree_features,
            self.own_centroid_m,
            self.magnitude_m.max(segment_magnitude_m),
        )
    }

    /// Effective sample count (at least 2).
    pub fn samples(&self) -> usize {
        self.tree_bound.samples
    }

    pub fn magnitude_m(&self) -> f64 {
        self.magnitude_m
    }

    /// Eq (16) to `shape` up to rounding: a lower bound once the slack is
    /// taken off (0, the trivial bound, for sample counts without a table).
    pub fn approx_dlambda_m(&self, shape: &Shape) -> f64 {
        match &self.table {
            Table::Tree => TREE_TABLE.mean_distance_m(&self.shape, shape),
            Table::Own(table) => table.mean_distance_m(&self.shape, shape),
            Table::None => 0.0,
        }
    }

    /// Eqs (15)–(16) exactly as core's brute force calls them.
    pub fn distance(&self, stored: &ManeuverState) -> StateDistance {
        self.state.distance(stored, self.closure.samples)
    }

    /// Core's ε-closure test, written the same way (so a NaN ε rejects nothing).
    pub fn is_close(&self, d: &StateDistance) -> bool {
        !(d.du_mps > self.closure.epsilon_u_mps || d.dlambda_m > self.closure.epsilon_lambda_m)
    }
}

enum Table {
    Tree,
    Own(SampleTable),
    None,
}

/// A stored maneuver (by id) with its distance to the query.
#[derive(Clone, Copy)]
pub(crate) struct Found {
    pub id: i64,
    pub distance: StateDistance,
}

impl Found {
    /// The nearest-state order of the fast path: smaller shape distance, then
    /// smaller id — the first of the minima in core's id-ordered scan.
    pub fn is_nearer_than(&self, other: &Option<Found>) -> bool {
        match other {
            None => true,
            Some(o) => {
                self.distance.dlambda_m < o.distance.dlambda_m
                    || (self.distance.dlambda_m == o.distance.dlambda_m && self.id < o.id)
            }
        }
    }
}
