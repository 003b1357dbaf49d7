//! The switch's choice by branch and bound on Q (eq 14): nodes of every
//! segment's tree are visited best Q first, and a node is opened only while
//! its best Q could still enter the answer and its box may hold an ε-close
//! state. Distances are computed only for states whose own best Q could win,
//! so the cost follows how many better-Q states lie *near* the ε-ball, not
//! how many states lie inside it.
//!
//! The answer is the top `1 + alternatives` actions in the fold's order
//! ([`Chosen::beats`]), which is what core's repeated pick gives.

use super::decide::{eligible_actions, Chosen};
use super::qbound::Kind;
use super::query::{Found, Query};
use super::segment::Segment;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::Arc;
use swoop_core::maneuver::StateDistance;

/// The best `limit` actions seen so far, best first.
struct Best {
    limit: usize,
    chosen: Vec<Chosen>,
}

impl Best {
    /// The least Q that could still enter (−∞ until `limit` are chosen).
    fn floor(&self) -> f64 {
        match self.chosen.last() {
            Some(last) if self.chosen.len() >= self.limit => last.q(),
            _ => f64::NEG_INFINITY,
        }
    }

    /// Whether an action with Q up to `q` could still enter.
    fn wants(&self, q: f64) -> bool {
        wanted(q, self.floor())
    }

    /// Offers the eligible actions of `segment`'s entry `i`, ε-close at `distance`.
    fn offer(&mut self, segment: &Segment, i: usize, distance: StateDistance, kind: Kind) {
        eligible_actions(segment, i, distance, kind, |c| {
            if !self.wants(c.q()) {
                return;
            }
            let at = self.chosen.iter().position(|b| c.beats(b)).unwrap_or(self.chosen.len());
            if at < self.limit {
                self.chosen.insert(at, c);
                self.chosen.truncate(self.limit);
            }
        });
    }
}

/// Whether Q up to `q` passes `floor`; −∞ (nothing eligible) and non-positive bounds never do.
fn wanted(q: f64, floor: f64) -> bool {
    q > 0.0 && q >= floor
}

/// A node waiting to be opened, highest Q bound first.
struct Pending {
    q: f64,
    segment: u32,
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
    fn cmp(&self, other: &Self) -> Ordering {
        self.q
            .total_cmp(&other.q)
            .then_with(|| other.segment.cmp(&self.segment))
            .then_with(|| other.node.cmp(&self.node))
    }
}

/// What the branch and bound found, and what it left for the nearest-state search.
pub(crate) struct Searched {
    /// The best `limit` ε-close eligible actions, best first.
    pub chosen: Vec<Chosen>,
    /// The nearest of the states whose distance the search computed.
    pub nearest: Option<Found>,
    /// Per segment, the tree nodes it did not open (pruned, or left on the
    /// heap) and the leaves it searched for close states only: disjoint
    /// subtrees that together hold every entry of the segment's tree, so
    /// the nearest-state search needs to start from nothing else.
    pub unopened: Vec<Vec<u32>>,
}

/// The best `limit` ε-close eligible actions of the segments' trees, and
/// what the search leaves for the nearest-state search (see [`Searched`]).
pub(crate) fn best_close(segments: &[Arc<Segment>], query: &Query, limit: usize) -> Searched {
    let kind = Kind::of(query.closure);
    let mut best = Best {
        limit,
        chosen: Vec::with_capacity(limit + 1),
    };
    let prepared: Vec<_> = segments.iter().map(|s| s.prepare(query)).collect();
    let mut nearest: Option<Found> = None;
    let mut unopened: Vec<Vec<u32>> = vec![Vec::new(); segments.len()];
    let mut heap = BinaryHeap::new();
    let push = |heap: &mut BinaryHeap<Pending>, unopened: &mut [Vec<u32>], best: &Best, segment: usize, node: u32| {
        let s = &segments[segment];
        let q = s.node_q(node, kind);
        if best.wants(q) && s.may_be_close(query, &prepared[segment], node) {
            heap.push(Pending {
                q,
                segment: segment as u32,
                node,
            });
        } else {
            unopened[segment].push(node);
        }
    };
    for (i, s) in segments.iter().enumerate() {
        if s.tree_len() > 0 {
            push(&mut heap, &mut unopened, &best, i, 0);
        }
    }
    while let Some(Pending { q, segment, node }) = heap.pop() {
        if !best.wants(q) {
            // The heap's largest bound cannot enter: neither can any other.
            unopened[segment as usize].push(node);
            break;
        }
        let s = &segments[segment as usize];
        if let Some(next) = heap.peek() {
            segments[next.segment as usize].prefetch_leaf(next.node);
        }
        match s.children(node) {
            Some(children) => {
                for child in children {
                    push(&mut heap, &mut unopened, &best, segment as usize, child);
                }
            }
            None => {
                unopened[segment as usize].push(node);
                // The floor only rises during the leaf, so the one read here
                // prunes a little less than it could, never too much.
                let floor = best.floor();
                let p = &prepared[segment as usize];
                s.measure_leaf(
                    query,
                    p,
                    node,
                    kind,
                    |q| wanted(q, floor),
                    |i, distance| {
                        let found = Found { id: s.id(i), distance };
                        if found.is_nearer_than(&nearest) {
                            nearest = Some(found);
                        }
                        if query.is_close(&distance) {
                            best.offer(s, i, distance, kind);
                        }
                    },
                );
            }
        }
    }
    for Pending { segment, node, .. } in heap {
        unopened[segment as usize].push(node);
    }
    Searched {
        chosen: best.chosen,
        nearest,
        unopened,
    }
}
