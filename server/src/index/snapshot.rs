//! One immutable version of the index: a list of segments, and the lookup
//! over them.
//!
//! Segments are kept LSM-style, largest (oldest) first, each more than
//! [`MERGE_RATIO`] times the size of the next: an insert adds a segment and
//! merges it with its predecessors while they are not that much larger. So a
//! snapshot of n maneuvers has at most log₂ n + 1 segments, and a
//! maneuver is re-indexed only when its segment grows at least 1.5-fold,
//! so O(log n) times over its life — never on a Q update.

use super::centroid::is_regular;
use super::confident::best_close;
use super::decide::{choose, not_confident};
use super::entry::Entry;
use super::query::{Found, Query};
use super::segment::Segment;
use super::types::Lookup;
use std::collections::HashSet;
use std::sync::Arc;
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;

/// A segment survives an insert only if it is more than this many times larger than the one after it.
const MERGE_RATIO: usize = 2;

#[derive(Clone, Default)]
pub(crate) struct Snapshot {
    segments: Vec<Arc<Segment>>,
    maneuver_count: usize,
    primitive_count: usize,
    irregular_count: usize,
}

impl Snapshot {
    /// One segment over `entries` (ids unique).
    pub fn of_entries(entries: Vec<Arc<Entry>>) -> Snapshot {
        if entries.is_empty() {
            return Snapshot::default();
        }
        Snapshot::of_segments(vec![Arc::new(Segment::build(entries))])
    }

    fn of_segments(segments: Vec<Arc<Segment>>) -> Snapshot {
        Snapshot {
            maneuver_count: segments.iter().map(|s| s.len()).sum(),
            primitive_count: segments.iter().map(|s| s.primitive_count()).sum(),
            irregular_count: segments.iter().map(|s| s.irregular_count()).sum(),
            segments,
        }
    }

    pub fn maneuver_count(&self) -> usize {
        self.maneuver_count
    }

    pub fn primitive_count(&self) -> usize {
        self.primitive_count
    }

    #[cfg(test)]
    pub fn segment_sizes(&self) -> Vec<usize> {
        self.segments.iter().map(|s| s.len()).collect()
    }

    pub fn find(&self, id: i64) -> Option<&Arc<Entry>> {
        self.segments.iter().find_map(|s| s.find(id))
    }

    /// The segment holding `id` and the entry's index in it.
    pub fn locate(&self, id: i64) -> Option<(&Segment, usize)> {
        self.segments
            .iter()
            .find_map(|s| s.locate(id).map(|(index, _)| (&**s, index)))
    }

    /// Recomputes the Q bounds of the segments not shared with `before`
    /// (built from entries whose actions may have changed since).
    pub fn recompute_q_of_new(&self, before: &Snapshot) {
        for s in &self.segments {
            if !before.segments.iter().any(|b| Arc::ptr_eq(b, s)) {
                s.recompute_q();
            }
        }
    }

    /// This snapshot plus `batch` (ids unique within it). A batch that
    /// repeats a stored id replaces that maneuver, which rebuilds the whole
    /// index once (the store never does this in normal operation).
    pub fn with_inserted(&self, batch: Vec<Arc<Entry>>) -> Snapshot {
        if batch.is_empty() {
            return self.clone();
        }
        if batch.iter().any(|e| self.find(e.id).is_some()) {
            let replaced: HashSet<i64> = batch.iter().map(|e| e.id).collect();
            let mut all: Vec<Arc<Entry>> = self
                .segments
                .iter()
                .flat_map(|s| s.entries())
                .filter(|e| !replaced.contains(&e.id))
                .cloned()
                .collect();
            all.extend(batch);
            return Snapshot::of_entries(all);
        }
        let mut segments = self.segments.clone();
        let mut pending = batch;
        while let Some(last) = segments.last() {
            if last.len() > MERGE_RATIO * pending.len() {
                break;
            }
            pending.extend(last.entries().iter().cloned());
            segments.pop();
        }
        segments.push(Arc::new(Segment::build(pending)));
        Snapshot::of_segments(segments)
    }

    pub fn lookup(&self, state: &ManeuverState, closure: &Closure, alternatives: usize) -> Lookup {
        if self.maneuver_count == 0 {
            return Lookup::nothing();
        }
        if !is_regular(state) {
            return self.brute_force(state, closure, alternatives);
        }
        let query = Query::new(state, closure);
        if self.irregular_count == 0 && self.segments.iter().all(|s| s.nan_q_count() == 0) {
            let mut chosen = best_close(&self.segments, &query, alternatives + 1).into_iter();
            return match chosen.next() {
                Some(first) => {
                    let mut lookup = first.into_lookup();
                    lookup.alternatives = chosen.map(|c| c.into_lookup()).collect();
                    lookup
                }
                None => not_confident(self.nearest(&query)),
            };
        }
        // Irregular states and NaN Q values have no place in the bounds'
        // order: collect every ε-close state and fold as core does.
        let mut close = Vec::new();
        for segment in &self.segments {
            segment.collect_close(&query, &mut close);
        }
        for entry in self.irregular() {
            let distance = query.distance(entry);
            if query.is_close(&distance) {
                close.push(Found { entry, distance });
            }
        }
        // Ids are unique, so this is core's scan order.
        close.sort_unstable_by_key(|f| f.entry.id);
        let candidates: Vec<_> = close.iter().map(|f| (&**f.entry, f.distance)).collect();
        choose(&candidates, closure, alternatives).unwrap_or_else(|| not_confident(self.nearest(&query)))
    }

    /// Entries outside the trees, which every lookup checks one by one.
    fn irregular(&self) -> impl Iterator<Item = &Arc<Entry>> {
        self.segments.iter().flat_map(|s| s.irregular())
    }

    /// The nearest entry by shape distance, first by id on ties, as core's
    /// scan finds it.
    fn nearest<'a>(&'a self, query: &Query) -> Option<Found<'a>> {
        let mut best = None;
        for segment in &self.segments {
            segment.improve_nearest(query, &mut best);
        }
        if self.irregular_count == 0 {
            return best;
        }
        // Against a regular query only irregular states can be at a NaN
        // distance. Nothing compares below NaN, so core's scan keeps its
        // first state if that one is at NaN, and otherwise never takes one.
        let first = self
            .segments
            .iter()
            .filter_map(|s| s.first_by_id())
            .min_by_key(|e| e.id);
        if let Some(first) = first.filter(|e| !is_regular(&e.state)) {
            let distance = query.distance(first);
            if distance.dlambda_m.is_nan() {
                return Some(Found { entry: first, distance });
            }
        }
        for entry in self.irregular() {
            let found = Found {
                entry,
                distance: query.distance(entry),
            };
            if !found.distance.dlambda_m.is_nan() && found.is_nearer_than(&best) {
                best = Some(found);
            }
        }
        best
    }

    /// Core's loop itself, over every entry in id order: the answer for a
    /// non-finite or huge query, where bounds prove nothing.
    fn brute_force(&self, state: &ManeuverState, closure: &Closure, alternatives: usize) -> Lookup {
        let mut all: Vec<&Arc<Entry>> = self.segments.iter().flat_map(|s| s.entries()).collect();
        all.sort_unstable_by_key(|e| e.id);
        let mut candidates = Vec::new();
        let mut nearest: Option<Found> = None;
        for entry in all {
            let d = state.distance(&entry.state, closure.samples);
            if nearest.is_none_or(|n| d.dlambda_m < n.distance.dlambda_m) {
                nearest = Some(Found { entry, distance: d });
            }
            if d.du_mps > closure.epsilon_u_mps || d.dlambda_m > closure.epsilon_lambda_m {
                continue;
            }
            candidates.push((&**entry, d));
        }
        choose(&candidates, closure, alternatives).unwrap_or_else(|| not_confident(nearest))
    }
}
