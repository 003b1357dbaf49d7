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
use super::entry::Source;
use super::loaded::LoadedLibrary;
use super::plan::NearestFirst;
use super::query::{Found, Query};
use super::segment::Segment;
use super::types::{IndexedManeuver, Lookup};
use std::collections::HashSet;
use std::sync::Arc;
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;

/// A segment survives an insert only if it is more than this many times larger than the one after it.
const MERGE_RATIO: usize = 2;

/// What [`Snapshot::nearest_beyond`] found.
enum Beyond {
    /// The nearest entry, farther than the distance asked about.
    Nearest(Found),
    /// Some entry may lie within it (or there is none): the nearest measured so far.
    Within(Option<Found>),
}

#[derive(Clone, Default)]
pub(crate) struct Snapshot {
    segments: Vec<Arc<Segment>>,
    nearest_first: NearestFirst,
    maneuver_count: usize,
    primitive_count: usize,
    irregular_count: usize,
}

impl Snapshot {
    /// One segment over `ms` (ids unique).
    pub fn of_maneuvers(ms: &[IndexedManeuver]) -> Snapshot {
        if ms.is_empty() {
            return Snapshot::default();
        }
        Snapshot::of_segments(vec![Arc::new(Segment::build(ms.iter().map(Source::New).collect()))])
    }

    /// One segment over the whole loaded library.
    pub fn of_loaded(library: &LoadedLibrary) -> Snapshot {
        if library.is_empty() {
            return Snapshot::default();
        }
        let sources = (0..library.len() as u32).map(|i| Source::Loaded(library, i)).collect();
        Snapshot::of_segments(vec![Arc::new(Segment::build(sources))])
    }

    fn of_segments(segments: Vec<Arc<Segment>>) -> Snapshot {
        Snapshot {
            nearest_first: NearestFirst::default(),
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

    /// The segment holding `id` and the entry's index in it.
    pub fn locate(&self, id: i64) -> Option<(&Segment, usize)> {
        self.segments.iter().find_map(|s| s.locate(id).map(|i| (&**s, i)))
    }

    /// Sets one action's Q and visits; false if the maneuver or the action
    /// is unknown. Callers serialise writes.
    pub fn update(&self, maneuver_id: i64, primitive_id: i64, q: f64, visits: u64) -> bool {
        self.locate(maneuver_id)
            .is_some_and(|(segment, i)| segment.update(i, primitive_id, q, visits))
    }

    /// Every entry as a build source.
    fn sources(&self) -> impl Iterator<Item = Source<'_>> {
        self.segments
            .iter()
            .flat_map(|s| (0..s.len() as u32).map(move |i| Source::Old(s, i)))
    }

    /// This snapshot plus `batch` (ids unique within it). A batch that
    /// repeats a stored id replaces that maneuver, which rebuilds the whole
    /// index once (the store never does this in normal operation).
    pub fn with_inserted(&self, batch: &[IndexedManeuver]) -> Snapshot {
        let mut next = self.inserted(batch);
        // Learned from this library's lookups: still true of it after an insert.
        next.nearest_first = self.nearest_first.clone();
        next
    }

    fn inserted(&self, batch: &[IndexedManeuver]) -> Snapshot {
        if batch.is_empty() {
            return self.clone();
        }
        if batch.iter().any(|m| self.locate(m.id).is_some()) {
            let replaced: HashSet<i64> = batch.iter().map(|m| m.id).collect();
            let mut all: Vec<Source> = self.sources().filter(|s| !replaced.contains(&s.id())).collect();
            all.extend(batch.iter().map(Source::New));
            return Snapshot::of_segments(vec![Arc::new(Segment::build(all))]);
        }
        let mut keep = self.segments.len();
        let mut pending = batch.len();
        while keep > 0 && self.segments[keep - 1].len() <= MERGE_RATIO * pending {
            keep -= 1;
            pending += self.segments[keep].len();
        }
        let mut sources: Vec<Source> = batch.iter().map(Source::New).collect();
        for s in &self.segments[keep..] {
            sources.extend((0..s.len() as u32).map(|i| Source::Old(s, i)));
        }
        let mut segments = self.segments[..keep].to_vec();
        segments.push(Arc::new(Segment::build(sources)));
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
            // Where states are sparse the nearest one is usually farther than
            // ε_λ, and then nothing is ε-close: the answer is that nearest
            // state, without the search among close states. The nearest-state
            // search gives up at the first state its bounds cannot prove
            // farther than ε_λ; what it measured is kept as a head start.
            // Whether to try is `plan`'s.
            let mut head_start = None;
            if !closure.epsilon_lambda_m.is_nan() && self.nearest_first.should_try() {
                let beyond = self.nearest_beyond(&query, closure.epsilon_lambda_m);
                self.nearest_first.record(matches!(beyond, Beyond::Nearest(_)));
                match beyond {
                    Beyond::Nearest(nearest) => return not_confident(Some(nearest)),
                    Beyond::Within(seen) => head_start = seen,
                }
            }
            let searched = best_close(&self.segments, &query, alternatives + 1);
            let seen = match head_start {
                Some(h) if h.is_nearer_than(&searched.nearest) => Some(h),
                _ => searched.nearest,
            };
            let mut chosen = searched.chosen.into_iter();
            return match chosen.next() {
                Some(first) => {
                    let mut lookup = first.into_lookup();
                    lookup.alternatives = chosen.map(|c| c.into_lookup()).collect();
                    lookup
                }
                // Every stored state lies under a node the search left or in a
                // leaf it searched for close states only: the nearest-state
                // search starts from those, not again from the roots.
                None => {
                    let mut best = seen;
                    for (segment, starts) in self.segments.iter().zip(&searched.unopened) {
                        segment.improve_nearest_from(&query, &mut best, starts);
                    }
                    not_confident(best)
                }
            };
        }
        // Irregular states and NaN Q values have no place in the bounds'
        // order: collect every ε-close state and fold as core does.
        let mut close = Vec::new();
        for segment in &self.segments {
            let mut found = Vec::new();
            segment.collect_close(&query, &mut found);
            close.extend(found.into_iter().map(|(i, d)| (&**segment, i, d)));
            for i in segment.irregular() {
                let distance = query.distance(&segment.state(i));
                if query.is_close(&distance) {
                    close.push((&**segment, i, distance));
                }
            }
        }
        // Ids are unique, so this is core's scan order.
        close.sort_unstable_by_key(|(s, i, _)| s.id(*i));
        choose(&close, closure, alternatives).unwrap_or_else(|| not_confident(self.nearest(&query)))
    }

    /// The nearest regular entry by shape distance when it lies farther
    /// than `within_m` (so no entry is within it); otherwise the search
    /// stops at the first entry the bounds cannot prove farther (the fast
    /// path only: no irregular entries).
    fn nearest_beyond(&self, query: &Query, within_m: f64) -> Beyond {
        let mut best = None;
        for segment in &self.segments {
            if !segment.improve_nearest(query, &mut best, within_m) {
                return Beyond::Within(best);
            }
        }
        match best {
            Some(b) if b.distance.dlambda_m > within_m => Beyond::Nearest(b),
            _ => Beyond::Within(best),
        }
    }

    /// The nearest entry by shape distance, first by id on ties, as core's
    /// scan finds it.
    fn nearest(&self, query: &Query) -> Option<Found> {
        let mut best = None;
        for segment in &self.segments {
            segment.improve_nearest(query, &mut best, f64::NEG_INFINITY);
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
            .filter_map(|s| s.first_by_id().map(|i| (s, i)))
            .min_by_key(|(s, i)| s.id(*i));
        if let Some((s, i)) = first.filter(|(s, i)| *i >= s.tree_len()) {
            let distance = query.distance(&s.state(i));
            if distance.dlambda_m.is_nan() {
                return Some(Found { id: s.id(i), distance });
            }
        }
        for s in &self.segments {
            for i in s.irregular() {
                let found = Found {
                    id: s.id(i),
                    distance: query.distance(&s.state(i)),
                };
                if !found.distance.dlambda_m.is_nan() && found.is_nearer_than(&best) {
                    best = Some(found);
                }
            }
        }
        best
    }

    /// Core's loop itself, over every entry in id order: the answer for a
    /// non-finite or huge query, where bounds prove nothing.
    fn brute_force(&self, state: &ManeuverState, closure: &Closure, alternatives: usize) -> Lookup {
        let mut all: Vec<(&Segment, usize)> = self
            .segments
            .iter()
            .flat_map(|s| (0..s.len()).map(move |i| (&**s, i)))
            .collect();
        all.sort_unstable_by_key(|(s, i)| s.id(*i));
        let mut candidates = Vec::new();
        let mut nearest: Option<Found> = None;
        for (s, i) in all {
            let d = state.distance(&s.state(i), closure.samples);
            if nearest.is_none_or(|n| d.dlambda_m < n.distance.dlambda_m) {
                nearest = Some(Found {
                    id: s.id(i),
                    distance: d,
                });
            }
            if d.du_mps > closure.epsilon_u_mps || d.dlambda_m > closure.epsilon_lambda_m {
                continue;
            }
            candidates.push((s, i, d));
        }
        choose(&candidates, closure, alternatives).unwrap_or_else(|| not_confident(nearest))
    }
}
