//! The server's hot-path state index: answers the confidence switch (eq 14)
//! for one state well within a 50 Hz control cycle over a million stored
//! maneuvers, with exactly the answer of core's brute-force
//! `<Library as PrimitiveSource>::decide` over the same maneuvers in id order.
//!
//! - Readers never lock: they load the current immutable snapshot
//!   (`snapshot::Snapshot`) through an `ArcSwap`. Inserts and replacements
//!   (serialised by a mutex only they take) build a new snapshot and swap it in.
//! - A snapshot is O(log n) immutable segments, LSM-style, each with its own
//!   k-d tree over (entry speed, shape centroid): an insert indexes only the
//!   new maneuvers plus the small segments it merges with.
//! - It holds only what a lookup reads, in per-segment columns (`entry`):
//!   states, nominal durations, and per action its id, duration, Q and
//!   visits. Labels and primitives stay in the store; answers name them by id.
//! - Q values and visits are written in place under per-maneuver sequence
//!   locks, so `update_action` is a store of two numbers, not a rebuild.
//! - The choice is a branch and bound on Q (`confident`, over per-node Q
//!   bounds in `qbound`): ε-closeness is tested only where an action could
//!   still win, so dense clusters of near states cost what sparse ones do.
//! - Where the library is sparse a lookup starts with the nearest-state
//!   search: a nearest state farther than ε_λ is the whole answer (`plan`
//!   learns from the lookups whether that pays).
//! - Pruning is exact: the distance of the curves' sample centroids is a
//!   lower bound of eq (16) (`centroid`), for any sample count from the same
//!   trees (`transfer`); survivors pass an allocation-free recomputation of
//!   eq (16) (`sampled`), each bound minus a rounding slack. Every answer is
//!   decided on `ManeuverState::distance` itself, with core's tie rules;
//!   states the bounds cannot handle (non-finite, huge) get core's loop.

mod centroid;
mod confident;
mod decide;
mod entry;
mod kdtree;
mod loaded;
mod parallel;
mod plan;
mod qbound;
mod query;
mod sampled;
mod segment;
mod snapshot;
mod synthetic;
mod transfer;
mod types;

#[cfg(test)]
mod tests;

pub use loaded::{LoadedAction, LoadedLibrary, LoadedManeuver, Orphan};
pub use synthetic::synthetic;
pub use types::{IndexedAction, IndexedManeuver, Lookup};

use arc_swap::ArcSwap;
use entry::unique;
use snapshot::Snapshot;
use std::sync::{Arc, Mutex, MutexGuard};
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;

/// The in-memory index of the stored library (`Send + Sync`; share it in an `Arc`).
///
/// Maneuver ids are unique in the index: inserting a maneuver with an id
/// already present replaces it, and within one batch the later one wins.
/// Answers carry ids, Q and visits; the maneuver's label and the primitive
/// itself are not held here (see [`Lookup`]).
pub struct StateIndex {
    current: ArcSwap<Snapshot>,
    /// Held by inserts and replacements only, so none is lost between load and swap.
    writer: Mutex<()>,
    /// Held by every Q update and by the swap of an insert: updates made
    /// while an insert copies the segments it merges are recorded and
    /// applied again to the new snapshot, so none is lost.
    updates: Mutex<UpdateLog>,
}

#[derive(Default)]
struct UpdateLog {
    recording: bool,
    /// (maneuver id, primitive id, Q, visits), in the order they were made.
    made: Vec<(i64, i64, f64, u64)>,
}

impl StateIndex {
    /// An empty index.
    pub fn new() -> Self {
        Self::of(Snapshot::default())
    }

    pub fn from_maneuvers(ms: Vec<IndexedManeuver>) -> Self {
        Self::of(Snapshot::of_maneuvers(&unique(ms)))
    }

    /// The index over a library loaded whole from the store.
    pub fn from_loaded(library: LoadedLibrary) -> Self {
        Self::of(Snapshot::of_loaded(&library))
    }

    fn of(snapshot: Snapshot) -> Self {
        Self {
            current: ArcSwap::from_pointee(snapshot),
            writer: Mutex::new(()),
            updates: Mutex::new(UpdateLog::default()),
        }
    }

    fn update_log(&self) -> MutexGuard<'_, UpdateLog> {
        // The log is only ever appended to or drained whole, so a holder
        // that panicked left it usable.
        self.updates.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Adds maneuvers (typically with ids larger than all present) while
    /// readers go on with the previous snapshot.
    pub fn insert(&self, ms: Vec<IndexedManeuver>) {
        self.insert_when(ms, || true);
    }

    /// [`StateIndex::insert`], the new snapshot built first and swapped in
    /// only if `go_live()` (called once it is built; it may wait, e.g. for
    /// the store's commit of the same maneuvers) says so. Whether it did.
    pub fn insert_when(&self, ms: Vec<IndexedManeuver>, go_live: impl FnOnce() -> bool) -> bool {
        let batch = unique(ms);
        if batch.is_empty() {
            return go_live();
        }
        let _writer = lock(&self.writer);
        {
            let mut log = self.update_log();
            log.recording = true;
            log.made.clear();
        }
        let next = self.current.load().with_inserted(&batch);
        let live = go_live();
        let mut log = self.update_log();
        if live {
            for &(m, p, q, visits) in &log.made {
                next.update(m, p, q, visits);
            }
            self.current.store(Arc::new(next));
        }
        log.recording = false;
        log.made.clear();
        live
    }

    /// Sets one action's Q and visits; false if the maneuver or the action is unknown.
    ///
    /// Readers never wait: Q and visits are written in place (under the
    /// maneuver's sequence lock) and the Q bounds above it refreshed. (An
    /// update racing `replace_all`, or an insert that replaces its maneuver,
    /// is ordered before it and so overwritten, as it would be in the store.)
    pub fn update_action(&self, maneuver_id: i64, primitive_id: i64, q: f64, visits: u64) -> bool {
        let mut log = self.update_log();
        let updated = self.current.load().update(maneuver_id, primitive_id, q, visits);
        if updated && log.recording {
            log.made.push((maneuver_id, primitive_id, q, visits));
        }
        updated
    }

    /// Replaces the whole library (e.g. after an import); built before the swap.
    pub fn replace_all(&self, ms: Vec<IndexedManeuver>) {
        self.replace_with(Snapshot::of_maneuvers(&unique(ms)));
    }

    /// [`StateIndex::replace_all`], swapped in only if `go_live()` (called
    /// once the new snapshot is built; it may wait) says so. Whether it did.
    pub fn replace_all_when(&self, ms: Vec<IndexedManeuver>, go_live: impl FnOnce() -> bool) -> bool {
        let next = Snapshot::of_maneuvers(&unique(ms));
        let live = go_live();
        if live {
            self.replace_with(next);
        }
        live
    }

    /// [`StateIndex::replace_all`] with a library loaded whole from the store.
    pub fn replace_all_loaded(&self, library: LoadedLibrary) {
        self.replace_with(Snapshot::of_loaded(&library));
    }

    fn replace_with(&self, next: Snapshot) {
        let next = Arc::new(next);
        let _writer = lock(&self.writer);
        let _log = self.update_log();
        self.current.store(next);
    }

    /// The switch's answer for `state` under `closure`, as core's `Library::decide` gives it.
    pub fn lookup(&self, state: &ManeuverState, closure: &Closure) -> Lookup {
        self.lookup_ranked(state, closure, 0)
    }

    /// The answer with up to `alternatives` next-best choices, as core's
    /// `Library::decide_ranked` ranks them.
    pub fn lookup_ranked(&self, state: &ManeuverState, closure: &Closure, alternatives: usize) -> Lookup {
        self.current.load().lookup(state, closure, alternatives)
    }

    pub fn maneuver_count(&self) -> usize {
        self.current.load().maneuver_count()
    }

    pub fn primitive_count(&self) -> usize {
        self.current.load().primitive_count()
    }

    #[cfg(test)]
    fn segment_sizes(&self) -> Vec<usize> {
        self.current.load().segment_sizes()
    }
}

/// The mutexes guard no data, so a holder that panicked left nothing half-done.
fn lock(m: &Mutex<()>) -> MutexGuard<'_, ()> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Default for StateIndex {
    fn default() -> Self {
        Self::new()
    }
}
