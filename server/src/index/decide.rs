//! The switch's choice among ε-close states (eq 14), written as core's
//! brute force writes it, so every tie and every odd value (a NaN Q) is
//! resolved the same way: offered in id order, an action replaces the best
//! only when strictly better (higher Q, or equal Q and a smaller distance).
//! The alternatives are the same fold again with the chosen actions left out,
//! as core's `Library::decide_ranked` ranks them.

use super::qbound::{eligible, Kind};
use super::query::Found;
use super::segment::Segment;
use super::types::Lookup;
use swoop_core::library::Closure;
use swoop_core::maneuver::StateDistance;

pub(crate) struct Fold<'c> {
    kind: Kind,
    /// (maneuver id, action position) of actions already chosen.
    taken: &'c [(i64, usize)],
    best: Option<Chosen>,
}

/// A chosen action, with the Q and visits read together from the index.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Chosen {
    maneuver_id: i64,
    /// Position among the maneuver's actions.
    action: usize,
    primitive_id: i64,
    q: f64,
    visits: u64,
    distance: StateDistance,
}

/// Calls `each(position, chosen)` for every action of `segment`'s entry `i`
/// the switch may take under `kind`, at `distance`.
pub(crate) fn eligible_actions(
    segment: &Segment,
    i: usize,
    distance: StateDistance,
    kind: Kind,
    mut each: impl FnMut(Chosen),
) {
    let nominal_s = segment.nominal_duration_s(i);
    for (j, a) in segment.actions(i).iter().enumerate() {
        let (q, visits) = segment.read_action(i, a);
        // NaN passes, as in core (`q <= 0` is false for it).
        let pass = if q.is_nan() {
            kind == Kind::Any || a.duration_s < nominal_s
        } else {
            eligible(q, a.duration_s, nominal_s, kind)
        };
        if pass {
            each(Chosen {
                maneuver_id: segment.id(i),
                action: j,
                primitive_id: a.primitive_id,
                q,
                visits,
                distance,
            });
        }
    }
}

impl<'c> Fold<'c> {
    pub fn new(closure: &Closure, taken: &'c [(i64, usize)]) -> Self {
        Self {
            kind: Kind::of(closure),
            taken,
            best: None,
        }
    }

    /// Offers the actions of one ε-close maneuver; call in ascending id order.
    pub fn offer(&mut self, segment: &Segment, i: usize, d: StateDistance) {
        let (taken, best) = (self.taken, &mut self.best);
        eligible_actions(segment, i, d, self.kind, |c| {
            if taken.contains(&c.key()) {
                return;
            }
            let better = match best {
                None => true,
                Some(b) => c.q > b.q || (c.q == b.q && d.dlambda_m < b.distance.dlambda_m),
            };
            if better {
                *best = Some(c);
            }
        });
    }

    pub fn finish(self) -> Option<Chosen> {
        self.best
    }
}

impl Chosen {
    pub fn q(&self) -> f64 {
        self.q
    }

    /// The fold's order as one comparison: higher Q, then smaller distance,
    /// then earlier in core's scan (maneuver id, then action position) —
    /// the action the fold would keep of the two. Holds for the values the
    /// branch and bound sees (no NaN Q, finite distances).
    pub fn beats(&self, other: &Chosen) -> bool {
        let (d, od) = (self.distance.dlambda_m, other.distance.dlambda_m);
        self.q > other.q || (self.q == other.q && (d < od || (d == od && self.key() < other.key())))
    }

    /// Identifies the chosen action for [`Fold::new`]'s `taken`.
    pub fn key(&self) -> (i64, usize) {
        (self.maneuver_id, self.action)
    }

    /// The answer naming this action; the label and the primitive itself
    /// are the application's to fill in from the store.
    pub fn into_lookup(self) -> Lookup {
        Lookup {
            confident: true,
            maneuver_id: Some(self.maneuver_id),
            distance: Some(self.distance),
            primitive_id: Some(self.primitive_id),
            q: Some(self.q),
            visits: Some(self.visits),
            ..Lookup::nothing()
        }
    }
}

/// The choice among `candidates` (ε-close, in id order), then up to
/// `alternatives` next-best choices among what is left; `None` when nothing qualifies.
pub(crate) fn choose(
    candidates: &[(&Segment, usize, StateDistance)],
    closure: &Closure,
    alternatives: usize,
) -> Option<Lookup> {
    let pick = |taken: &[(i64, usize)]| {
        let mut fold = Fold::new(closure, taken);
        for &(segment, i, d) in candidates {
            fold.offer(segment, i, d);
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
pub(crate) fn not_confident(nearest: Option<Found>) -> Lookup {
    Lookup {
        maneuver_id: nearest.map(|n| n.id),
        distance: nearest.map(|n| n.distance),
        ..Lookup::nothing()
    }
}
