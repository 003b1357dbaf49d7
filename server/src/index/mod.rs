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
//! - Q values and visits sit in per-maneuver `ArcSwap` cells shared by every
//!   snapshot, so `update_action` is a copy of one action list, not a rebuild.
//! - The choice is a branch and bound on Q (`confident`, over per-node Q
//!   bounds in `qbound`): ε-closeness is tested only where an action could
//!   still win, so dense clusters of near states cost what sparse ones do.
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
mod qbound;
mod query;
mod sampled;
mod segment;
mod snapshot;
mod transfer;
mod types;

#[cfg(test)]
mod tests;

pub use types::{IndexedAction, IndexedManeuver, Lookup};

use arc_swap::ArcSwap;
use entry::unique_entries;
use snapshot::Snapshot;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;

/// The in-memory index of the stored library (`Send + Sync`; share it in an `Arc`).
///
/// Maneuver ids are unique in the index: inserting a maneuver with an id
/// already present replaces it, and within one batch the later one wins.
pub struct StateIndex {
    current: ArcSwap<Snapshot>,
    /// Held by inserts and replacements only, so none is lost between load and swap.
    writer: Mutex<()>,
    /// Held while Q bounds are refreshed and while a snapshot is swapped in,
    /// so a Q update lands in the bounds of the snapshot that readers use.
    bounds: Mutex<()>,
    /// Counts Q updates, so an insert can tell one raced its build.
    updates: AtomicU64,
}

impl StateIndex {
    /// An empty index.
    pub fn new() -> Self {
        Self::of(Snapshot::default())
    }

    pub fn from_maneuvers(ms: Vec<IndexedManeuver>) -> Self {
        Self::of(Snapshot::of_entries(unique_entries(ms)))
    }

    fn of(snapshot: Snapshot) -> Self {
        Self {
            current: ArcSwap::from_pointee(snapshot),
            writer: Mutex::new(()),
            bounds: Mutex::new(()),
            updates: AtomicU64::new(0),
        }
    }

    fn write_lock(&self) -> MutexGuard<'_, ()> {
        lock(&self.writer)
    }

    /// Swaps `next` in; if a Q update ran while it was built from `before`,
    /// its new segments' bounds are computed again (the update refreshed
    /// only the snapshot it found).
    fn swap_in(&self, next: Snapshot, updates_before: u64) {
        let _bounds = lock(&self.bounds);
        let before = self.current.swap(Arc::new(next));
        if self.updates.load(Ordering::SeqCst) != updates_before {
            self.current.load().recompute_q_of_new(&before);
        }
    }

    /// Adds maneuvers (typically with ids larger than all present) while
    /// readers go on with the previous snapshot.
    pub fn insert(&self, ms: Vec<IndexedManeuver>) {
        let batch = unique_entries(ms);
        if batch.is_empty() {
            return;
        }
        let _writer = self.write_lock();
        let updates_before = self.updates.load(Ordering::SeqCst);
        let next = self.current.load().with_inserted(batch);
        self.swap_in(next, updates_before);
    }

    /// Sets one action's Q and visits; false if the maneuver or the action is unknown.
    ///
    /// Readers never wait: entries are shared by every snapshot, so the new
    /// action list lands in the current one even while an insert is
    /// rebuilding segments; then the Q bounds above it are refreshed under a
    /// lock only updates and swaps take. (An update racing `replace_all`, or
    /// an insert that replaces its maneuver, is ordered before it and so
    /// overwritten, as it would be in the store.)
    pub fn update_action(&self, maneuver_id: i64, primitive_id: i64, q: f64, visits: u64) -> bool {
        let updated = self
            .current
            .load()
            .find(maneuver_id)
            .is_some_and(|entry| entry.update_action(primitive_id, q, visits));
        if updated {
            self.updates.fetch_add(1, Ordering::SeqCst);
            let _bounds = lock(&self.bounds);
            if let Some((segment, index)) = self.current.load().locate(maneuver_id) {
                segment.refresh_q(index);
            }
        }
        updated
    }

    /// Replaces the whole library (e.g. after an import); built before the swap.
    pub fn replace_all(&self, ms: Vec<IndexedManeuver>) {
        let updates_before = self.updates.load(Ordering::SeqCst);
        let next = Snapshot::of_entries(unique_entries(ms));
        let _writer = self.write_lock();
        self.swap_in(next, updates_before);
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
