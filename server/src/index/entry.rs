//! One stored maneuver inside the index.
//!
//! Entries are shared (`Arc`) by every segment and snapshot that holds them,
//! so merging segments copies pointers, not maneuvers, and a Q update stored
//! in `actions` is seen by all of them at once without touching geometry.

use super::types::{IndexedAction, IndexedManeuver};
use arc_swap::ArcSwap;
use std::sync::Arc;
use swoop_core::maneuver::ManeuverState;

pub(crate) struct Entry {
    pub id: i64,
    pub label: String,
    pub state: ManeuverState,
    pub nominal_duration_s: f64,
    /// Replaced whole (copy-on-write) by `update_action`; readers load it once per lookup.
    pub actions: ArcSwap<Vec<IndexedAction>>,
    /// How many actions; fixed for the entry's life (updates change Q and visits only).
    pub action_count: usize,
}

impl Entry {
    pub fn new(m: IndexedManeuver) -> Arc<Entry> {
        Arc::new(Entry {
            id: m.id,
            label: m.label,
            state: m.state,
            nominal_duration_s: m.nominal_duration_s,
            action_count: m.actions.len(),
            actions: ArcSwap::from_pointee(m.actions),
        })
    }
}

impl Entry {
    /// Lock-free copy-on-write of one action (the first with that id);
    /// concurrent updates of one entry retry, so none is lost. The action
    /// ids of an entry never change, so the position found stays valid.
    pub fn update_action(&self, primitive_id: i64, q: f64, visits: u64) -> bool {
        let Some(j) = self.actions.load().iter().position(|a| a.primitive_id == primitive_id) else {
            return false;
        };
        self.actions.rcu(|current| {
            let mut next = Vec::clone(current);
            next[j].q = q;
            next[j].visits = visits;
            next
        });
        true
    }
}

/// Entries for a batch of maneuvers, one per id: on a repeated id the later
/// maneuver wins (as a later write to the store would).
pub(crate) fn unique_entries(ms: Vec<IndexedManeuver>) -> Vec<Arc<Entry>> {
    let mut ms = ms;
    // Stable, so among equal ids the input order survives and the last is kept.
    ms.sort_by_key(|m| m.id);
    let mut out: Vec<Arc<Entry>> = Vec::with_capacity(ms.len());
    for m in ms {
        match out.last_mut() {
            Some(last) if last.id == m.id => *last = Entry::new(m),
            _ => out.push(Entry::new(m)),
        }
    }
    out
}
