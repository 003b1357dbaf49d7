//! What the index keeps of a stored maneuver: only what a lookup reads.
//!
//! Labels and primitives' profiles stay in the store (the application
//! fills them into answers by id); the index holds a maneuver's id, state,
//! nominal duration and, per action, its id, duration, Q and visits — in
//! per-segment columns, not one allocation per maneuver. Q and visits are
//! atomics behind a per-maneuver sequence lock, so a Q update writes in
//! place and a reader always sees a Q with its own visit count.

use super::loaded::LoadedLibrary;
use super::types::IndexedManeuver;
use std::sync::atomic::{fence, AtomicU32, AtomicU64, Ordering};
use swoop_core::maneuver::ManeuverState;

/// One stored action as a lookup reads it.
pub(crate) struct Action {
    pub primitive_id: i64,
    pub duration_s: f64,
    q_bits: AtomicU64,
    visits: AtomicU64,
}

impl Action {
    pub fn new(primitive_id: i64, duration_s: f64, q: f64, visits: u64) -> Action {
        Action {
            primitive_id,
            duration_s,
            q_bits: AtomicU64::new(q.to_bits()),
            visits: AtomicU64::new(visits),
        }
    }

    /// Q alone (for bounds, which updates recompute after writing).
    pub fn q(&self) -> f64 {
        f64::from_bits(self.q_bits.load(Ordering::Acquire))
    }
}

/// A maneuver's sequence lock: odd while its actions are being written.
#[derive(Default)]
pub(crate) struct SeqLock(AtomicU32);

impl SeqLock {
    /// Q and visits of `action`, read together.
    pub fn read(&self, action: &Action) -> (f64, u64) {
        loop {
            let before = self.0.load(Ordering::Acquire);
            if before & 1 == 0 {
                let q = f64::from_bits(action.q_bits.load(Ordering::Relaxed));
                let visits = action.visits.load(Ordering::Relaxed);
                fence(Ordering::Acquire);
                if self.0.load(Ordering::Relaxed) == before {
                    return (q, visits);
                }
            }
            std::hint::spin_loop();
        }
    }

    /// Sets Q and visits of `action`; writers of one maneuver must be serialised.
    pub fn write(&self, action: &Action, q: f64, visits: u64) {
        let v = self.0.load(Ordering::Relaxed);
        self.0.store(v.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        action.q_bits.store(q.to_bits(), Ordering::Relaxed);
        action.visits.store(visits, Ordering::Relaxed);
        self.0.store(v.wrapping_add(2), Ordering::Release);
    }
}

/// Where a segment being built takes a maneuver from: a batch being
/// inserted, a segment being merged, or the library loaded whole.
#[derive(Clone, Copy)]
pub(crate) enum Source<'a> {
    New(&'a IndexedManeuver),
    Old(&'a super::segment::Segment, u32),
    Loaded(&'a LoadedLibrary, u32),
}

impl Source<'_> {
    pub fn id(&self) -> i64 {
        match self {
            Source::New(m) => m.id,
            Source::Old(s, i) => s.id(*i as usize),
            Source::Loaded(l, i) => l.maneuvers()[*i as usize].id,
        }
    }

    pub fn state(&self) -> ManeuverState {
        match self {
            Source::New(m) => m.state.clone(),
            Source::Old(s, i) => s.state(*i as usize),
            Source::Loaded(l, i) => l.maneuvers()[*i as usize].state.clone(),
        }
    }

    pub fn nominal_duration_s(&self) -> f64 {
        match self {
            Source::New(m) => m.nominal_duration_s,
            Source::Old(s, i) => s.nominal_duration_s(*i as usize),
            Source::Loaded(l, i) => l.maneuvers()[*i as usize].nominal_duration_s,
        }
    }

    pub fn action_count(&self) -> usize {
        match self {
            Source::New(m) => m.actions.len(),
            Source::Old(s, i) => s.actions(*i as usize).len(),
            Source::Loaded(l, i) => l.actions(*i as usize).len(),
        }
    }

    /// The maneuver's actions, copied (Q and visits as they are now).
    pub fn push_actions(&self, out: &mut Vec<Action>) {
        match self {
            Source::New(m) => out.extend(
                m.actions
                    .iter()
                    .map(|a| Action::new(a.primitive_id, a.primitive.duration_s, a.q, a.visits)),
            ),
            Source::Old(s, i) => {
                let i = *i as usize;
                out.extend(s.actions(i).iter().map(|a| {
                    let (q, visits) = s.read_action(i, a);
                    Action::new(a.primitive_id, a.duration_s, q, visits)
                }))
            }
            Source::Loaded(l, i) => out.extend(
                l.actions(*i as usize)
                    .iter()
                    .map(|a| Action::new(a.primitive_id, a.duration_s, a.q, a.visits)),
            ),
        }
    }
}

/// The batch with one maneuver per id: on a repeated id the later one wins
/// (as a later write to the store would); sorted by id.
pub(crate) fn unique(ms: Vec<IndexedManeuver>) -> Vec<IndexedManeuver> {
    let mut ms = ms;
    // Stable, so among equal ids the input order survives and the last is kept.
    ms.sort_by_key(|m| m.id);
    let mut out: Vec<IndexedManeuver> = Vec::with_capacity(ms.len());
    for m in ms {
        match out.last_mut() {
            Some(last) if last.id == m.id => *last = m,
            _ => out.push(m),
        }
    }
    out
}
