//! The best Q the switch could take under each k-d tree node: what lets a
//! lookup search by Q first and test ε-closeness only where an action could
//! still win, so its cost does not grow with how many states sit near it.
//!
//! Two bounds per point and per node, one per closure kind: the largest
//! positive Q of any action (`Kind::Any`), and of actions faster than their
//! maneuver's nominal duration (`Kind::Swift`, for `require_speedup`);
//! −∞ when there is none. A node holds the maximum over its points. They are
//! atomics, so Q updates refresh one root path while readers go on; updates
//! are serialised by the index, so a path is never written by two at once.
//!
//! A point whose maneuver has a NaN Q is stored as NaN and counted: core's
//! fold gives a NaN Q an order no bound can express, so the index answers
//! such libraries by its exhaustive path.

use super::entry::Action;
use super::kdtree::KdTree;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use swoop_core::library::Closure;

/// Which actions a closure lets the switch take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Any = 0,
    Swift = 1,
}

impl Kind {
    pub fn of(closure: &Closure) -> Kind {
        if closure.require_speedup {
            Kind::Swift
        } else {
            Kind::Any
        }
    }
}

/// Whether the switch may take an action of Q `q` and duration `duration_s`
/// under `kind` (core's test, NaN aside).
pub(crate) fn eligible(q: f64, duration_s: f64, nominal_duration_s: f64, kind: Kind) -> bool {
    q > 0.0 && (kind == Kind::Any || duration_s < nominal_duration_s)
}

/// The best eligible Q of an action list per kind; NaN for both if any Q is NaN.
pub(crate) fn best_q(actions: &[Action], nominal_duration_s: f64) -> [f64; 2] {
    if actions.iter().any(|a| a.q().is_nan()) {
        return [f64::NAN; 2];
    }
    let best = |kind| {
        actions
            .iter()
            .filter(|a| eligible(a.q(), a.duration_s, nominal_duration_s, kind))
            .map(|a| a.q())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    [best(Kind::Any), best(Kind::Swift)]
}

#[derive(Default)]
pub(crate) struct QBounds {
    /// Per tree position.
    points: Vec<[AtomicU64; 2]>,
    /// Per tree node.
    nodes: Vec<[AtomicU64; 2]>,
    /// Points stored as NaN.
    nan_points: AtomicUsize,
}

fn cell(v: [f64; 2]) -> [AtomicU64; 2] {
    v.map(|q| AtomicU64::new(q.to_bits()))
}

fn read(c: &[AtomicU64; 2], kind: Kind) -> f64 {
    f64::from_bits(c[kind as usize].load(Ordering::Acquire))
}

fn write(c: &[AtomicU64; 2], v: [f64; 2]) {
    for (a, q) in c.iter().zip(v) {
        a.store(q.to_bits(), Ordering::Release);
    }
}

impl QBounds {
    /// Bounds for `tree`, with `best_q(position)` the best Q of each point.
    pub fn build(tree: &KdTree, best_q: impl Fn(usize) -> [f64; 2]) -> QBounds {
        let mut nan = 0;
        let points = (0..tree.len())
            .map(|position| {
                let q = best_q(position);
                nan += usize::from(q[0].is_nan());
                cell(q)
            })
            .collect();
        let bounds = QBounds {
            points,
            nodes: (0..tree.node_count()).map(|_| cell([f64::NEG_INFINITY; 2])).collect(),
            nan_points: AtomicUsize::new(nan),
        };
        // Children come after their parent in the node array, so a reverse
        // sweep sees every child before its parent.
        for node in (0..tree.node_count() as u32).rev() {
            write(&bounds.nodes[node as usize], bounds.node_value(tree, node));
        }
        bounds
    }

    /// The node's bound from its children (or, for a leaf, its points).
    fn node_value(&self, tree: &KdTree, node: u32) -> [f64; 2] {
        let max = |it: &mut dyn Iterator<Item = &[AtomicU64; 2]>| {
            it.fold([f64::NEG_INFINITY; 2], |m, c| {
                [m[0].max(read(c, Kind::Any)), m[1].max(read(c, Kind::Swift))]
            })
        };
        match tree.children(node) {
            Some(children) => max(&mut children.iter().map(|&c| &self.nodes[c as usize])),
            None => max(&mut self.points[tree.positions(node)].iter()),
        }
    }

    /// After the point at `position` changed its best Q to `q`: its cell and
    /// the nodes above it. Callers serialise refreshes.
    pub fn refresh(&self, tree: &KdTree, position: usize, q: [f64; 2]) {
        let c = &self.points[position];
        let was_nan = read(c, Kind::Any).is_nan();
        match (was_nan, q[0].is_nan()) {
            (false, true) => _ = self.nan_points.fetch_add(1, Ordering::AcqRel),
            (true, false) => _ = self.nan_points.fetch_sub(1, Ordering::AcqRel),
            _ => {}
        }
        write(c, q);
        let mut node = Some(tree.leaf_of(position));
        while let Some(n) = node {
            let cell = &self.nodes[n as usize];
            let value = self.node_value(tree, n);
            let same = |k| read(cell, k).to_bits() == value[k as usize].to_bits();
            if same(Kind::Any) && same(Kind::Swift) {
                // Every ancestor is the maximum of unchanged children.
                break;
            }
            write(cell, value);
            node = tree.parent(n);
        }
    }

    pub fn point(&self, position: usize, kind: Kind) -> f64 {
        read(&self.points[position], kind)
    }

    pub fn node(&self, node: u32, kind: Kind) -> f64 {
        read(&self.nodes[node as usize], kind)
    }

    pub fn nan_points(&self) -> usize {
        self.nan_points.load(Ordering::Acquire)
    }
}
