//! The switch's choice among ε-close states (eq 14), written as core's
//! brute force writes it, so every tie and every odd value (a NaN Q) is
//! resolved the same way: offered in id order, an action replaces the best
//! only when strictly better (higher Q, or equal Q and a smaller distance).
//! The alternatives are the same fold again with the chosen actions left out,
//! as core's `Library::decide_ranked` ranks them.

use super::entry::Entry;
use super::query::Found;
use super::types::{IndexedAction, Lookup};
use std::sync::Arc;
use swoop_core::library::Closure;
use swoop_core::maneuver::StateDistance;

pub(crate) struct Fold<'c, 'a> {
    closure: &'c Closure,
    /// (maneuver id, action position) of actions already chosen.
    taken: &'c [(i64, usize)],
    best: Option<Chosen<'a>>,
}

/// The winning action, with the action list it was read from (so its Q,
/// visits and primitive come from one consistent version).
pub(crate) struct Chosen<'a> {
    entry: &'a Entry,
    actions: Arc<Vec<IndexedAction>>,
    action: usize,
    distance: StateDistance,
}

impl<'c, 'a> Fold<'c, 'a> {
    pub fn new(closure: &'c Closure, taken: &'c [(i64, usize)]) -> Self {
        Self {
            closure,
            taken,
            best: None,
        }
    }

    /// Offers the actions of one ε-close maneuver; call in ascending id order.
    pub fn offer(&mut self, entry: &'a Entry, d: StateDistance) {
        let actions = entry.actions.load_full();
        for (j, a) in actions.iter().enumerate() {
            let swift = !self.closure.require_speedup || a.primitive.duration_s < entry.nominal_duration_s;
            if a.q <= 0.0 || !swift || self.taken.contains(&(entry.id, j)) {
                continue;
            }
            let better = match &self.best {
                None => true,
                Some(b) => {
                    let bq = b.actions[b.action].q;
                    a.q > bq || (a.q == bq && d.dlambda_m < b.distance.dlambda_m)
                }
            };
            if better {
                self.best = Some(Chosen {
                    entry,
                    actions: Arc::clone(&actions),
                    action: j,
                    distance: d,
                });
            }
        }
    }

    pub fn finish(self) -> Option<Chosen<'a>> {
        self.best
    }
}

impl<'a> Chosen<'a> {
    pub fn new(entry: &'a Entry, actions: Arc<Vec<IndexedAction>>, action: usize, distance: StateDistance) -> Self {
        Self {
            entry,
            actions,
            action,
            distance,
        }
    }

    pub fn q(&self) -> f64 {
        self.actions[self.action].q
    }

    /// The fold's order as one comparison: higher Q, then smaller distance,
    /// then earlier in core's scan (maneuver id, then action position) —
    /// the action the fold would keep of the two. Holds for the values the
    /// branch and bound sees (no NaN Q, finite distances).
    pub fn beats(&self, other: &Chosen<'_>) -> bool {
        let (q, oq) = (self.q(), other.q());
        let (d, od) = (self.distance.dlambda_m, other.distance.dlambda_m);
        q > oq || (q == oq && (d < od || (d == od && (self.entry.id, self.action) < (other.entry.id, other.action))))
    }

    /// Identifies the chosen action for [`Fold::new`]'s `taken`.
    pub fn key(&self) -> (i64, usize) {
        (self.entry.id, self.action)
    }

    pub fn into_lookup(self) -> Lookup {
        let a = &self.actions[self.action];
        Lookup {
            confident: true,
            maneuver_id: Some(self.entry.id),
            maneuver_label: Some(self.entry.label.clone()),
            distance: Some(self.distance),
            primitive_id: Some(a.primitive_id),
            primitive: Some(a.primitive.clone()),
            q: Some(a.q),
            visits: Some(a.visits),
            alternatives: Vec::new(),
        }
    }
}

/// The choice among `candidates` (ε-close, in id order), then up to
/// `alternatives` next-best choices among what is left; `None` when nothing qualifies.
pub(crate) fn choose(candidates: &[(&Entry, StateDistance)], closure: &Closure, alternatives: usize) -> Option<Lookup> {
    let pick = |taken: &[(i64, usize)]| {
        let mut fold = Fold::new(closure, taken);
        for &(entry, d) in candidates {
            fold.offer(entry, d);
        }
        fold.finish()
    };
    let first = pick(&[])?;
    let mut taken = vec![first.key()];
    let mut lookup = first.into_lookup();
    while lookup.alternatives.len() < alternatives {
        let Some(next) = pick(&taken) else {
            break;
        };
        taken.push(next.key());
        lookup.alternatives.push(next.into_lookup());
    }
    Some(lookup)
}

/// Not confident: the nearest maneuver (if any) and its distance, no action.
pub(crate) fn not_confident(nearest: Option<Found<'_>>) -> Lookup {
    Lookup {
        maneuver_id: nearest.map(|n| n.entry.id),
        maneuver_label: nearest.map(|n| n.entry.label.clone()),
        distance: nearest.map(|n| n.distance),
        ..Lookup::nothing()
    }
}
