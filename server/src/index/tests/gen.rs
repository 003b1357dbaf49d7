//! Seeded random libraries and queries, shaped to hit the hard cases: clumps
//! of ε-close states, exact duplicates, equal Q values, non-positive Q,
//! primitives slower than nominal; and the reference answer from core.

use crate::index::{IndexedAction, IndexedManeuver, Lookup, StateIndex};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swoop_core::library::{ActionRecord, LearnedManeuver};
use swoop_core::library::{Closure, Library, PrimitiveSource};
use swoop_core::maneuver::ManeuverState;
use swoop_core::primitive::{Primitive, Profile};
use swoop_core::Vector3;

pub struct Gen {
    pub rng: ChaCha8Rng,
    next_id: i64,
    next_primitive_id: i64,
}

impl Gen {
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            next_id: 1,
            next_primitive_id: 1,
        }
    }

    /// A turn-like shape: starts at the origin, heads along +x, bends in y, climbs a little.
    pub fn state(&mut self) -> ManeuverState {
        let rng = &mut self.rng;
        let bend = rng.random_range(-2.0..2.0);
        let climb = rng.random_range(-0.5..0.5);
        let length = rng.random_range(1.0..3.0);
        let mut shape_m = [Vector3::zeros(); 5];
        for (k, p) in shape_m.iter_mut().enumerate().skip(1) {
            let f = k as f64 / 4.0;
            *p = Vector3::new(
                length * f + rng.random_range(-0.2..0.2),
                bend * f * f + rng.random_range(-0.2..0.2),
                climb * f + rng.random_range(-0.05..0.05),
            );
        }
        ManeuverState {
            entry_speed_mps: rng.random_range(0.5..4.0),
            shape_m,
        }
    }

    /// `base` moved by about `scale_m` per coordinate (and a u change of up to 4·scale).
    pub fn near(&mut self, base: &ManeuverState, scale_m: f64) -> ManeuverState {
        let mut s = base.clone();
        s.entry_speed_mps += self.rng.random_range(-4.0..4.0) * scale_m;
        for p in s.shape_m.iter_mut().skip(1) {
            for c in p.iter_mut() {
                *c += self.rng.random_range(-1.0..1.0) * scale_m;
            }
        }
        s
    }

    /// Q from a small set half the time, so that equal Q values meet.
    pub fn q(&mut self) -> f64 {
        const TIED: [f64; 7] = [-100.0, -1.0, 0.0, 0.5, 1.0, 2.0, 3.0];
        if self.rng.random_bool(0.5) {
            TIED[self.rng.random_range(0..TIED.len())]
        } else {
            self.rng.random_range(-1.0..5.0)
        }
    }

    fn profile(&mut self, first: f64, max: f64) -> Profile {
        let n = self.rng.random_range(2..=3);
        let mut values = vec![first];
        values.extend((1..n).map(|_| self.rng.random_range(-max..max)));
        Profile(values)
    }

    /// A valid primitive, unique by its first roll value (so a decision's
    /// primitive names its action), faster or slower than `nominal_s`.
    pub fn primitive(&mut self, unique: i64, nominal_s: f64) -> Primitive {
        let duration_s = if self.rng.random_bool(0.7) {
            self.rng.random_range(0.05..nominal_s)
        } else {
            self.rng.random_range(nominal_s..5.0)
        };
        let (pitch0, yaw0) = (self.rng.random_range(-0.5..0.5), self.rng.random_range(-3.0..3.0));
        let p = Primitive {
            duration_s,
            roll_rad: self.profile(unique as f64 * 1e-7, 1.2),
            pitch_rad: self.profile(pitch0, 0.5),
            yaw_rate_radps: self.profile(yaw0, 3.0),
        };
        debug_assert!(p.validate().is_ok(), "{p:?}");
        p
    }

    pub fn actions(&mut self, nominal_s: f64) -> Vec<IndexedAction> {
        let n = self.rng.random_range(0..=4);
        (0..n)
            .map(|_| {
                let primitive_id = self.next_primitive_id;
                self.next_primitive_id += 1;
                IndexedAction {
                    primitive_id,
                    primitive: self.primitive(primitive_id, nominal_s),
                    q: self.q(),
                    visits: self.rng.random_range(0..50),
                }
            })
            .collect()
    }

    pub fn maneuver(&mut self, state: ManeuverState) -> IndexedManeuver {
        self.next_id += self.rng.random_range(1..4);
        let id = self.next_id;
        let nominal_duration_s = self.rng.random_range(0.5..2.5);
        IndexedManeuver {
            id,
            label: format!("turn-{id}"),
            state,
            nominal_duration_s,
            actions: self.actions(nominal_duration_s),
        }
    }

    /// `n` maneuvers, ids increasing in generation order, states in clumps
    /// (ε-close to each other), exact duplicates, and loners.
    pub fn maneuvers(&mut self, n: usize) -> Vec<IndexedManeuver> {
        let centres: Vec<ManeuverState> = (0..n / 8 + 1).map(|_| self.state()).collect();
        let mut out: Vec<IndexedManeuver> = Vec::with_capacity(n);
        for _ in 0..n {
            let roll = self.rng.random_range(0.0..1.0);
            let state = if roll < 0.2 && !out.is_empty() {
                out[self.rng.random_range(0..out.len())].state.clone()
            } else if roll < 0.7 {
                let c = centres[self.rng.random_range(0..centres.len())].clone();
                let scale = [0.0, 0.005, 0.02, 0.05][self.rng.random_range(0..4)];
                self.near(&c, scale)
            } else {
                self.state()
            };
            out.push(self.maneuver(state));
        }
        out
    }

    /// A query: a stored state exactly or nearly, or somewhere else.
    pub fn query(&mut self, stored: &[IndexedManeuver]) -> ManeuverState {
        let roll = self.rng.random_range(0.0..1.0);
        if stored.is_empty() || roll < 0.15 {
            return self.state();
        }
        let base = stored[self.rng.random_range(0..stored.len())].state.clone();
        if roll < 0.3 {
            return base;
        }
        if roll < 0.35 {
            let mut far = base;
            far.shape_m.iter_mut().skip(1).for_each(|p| p.x += 100.0);
            return far;
        }
        let scale = [1e-9, 0.002, 0.01, 0.03, 0.1][self.rng.random_range(0..5)];
        self.near(&base, scale)
    }

    /// The default closure most of the time, otherwise other ε, sample
    /// counts (including 0, 1 and 2, which all mean 2) and speed-up rules.
    pub fn closure(&mut self) -> Closure {
        let mut c = Closure::default();
        if self.rng.random_bool(0.4) {
            return c;
        }
        c.epsilon_u_mps = [0.0, 0.1, 0.3, 1.0, 5.0][self.rng.random_range(0..5)];
        c.epsilon_lambda_m = [0.0, 0.01, 0.05, 0.2, 1.0][self.rng.random_range(0..5)];
        c.samples = [20, 20, 0, 1, 2, 7, 33][self.rng.random_range(0..7)];
        c.require_speedup = self.rng.random_bool(0.6);
        c
    }

    /// Maneuvers in a random order (the index must not depend on it).
    pub fn shuffled(&mut self, ms: &[IndexedManeuver]) -> Vec<IndexedManeuver> {
        let mut v = ms.to_vec();
        v.shuffle(&mut self.rng);
        v
    }
}

/// The same maneuvers as core's library, in ascending id order.
pub struct Reference {
    pub sorted: Vec<IndexedManeuver>,
    pub library: Library,
}

impl Reference {
    pub fn new(ms: &[IndexedManeuver]) -> Self {
        let mut sorted = ms.to_vec();
        sorted.sort_by_key(|m| m.id);
        let library = Library {
            maneuvers: sorted
                .iter()
                .map(|m| LearnedManeuver {
                    label: m.label.clone(),
                    state: m.state.clone(),
                    nominal_duration_s: m.nominal_duration_s,
                    actions: m
                        .actions
                        .iter()
                        .map(|a| ActionRecord {
                            primitive: a.primitive.clone(),
                            q: a.q,
                            visits: a.visits,
                        })
                        .collect(),
                })
                .collect(),
        };
        Self { sorted, library }
    }

    /// Core's decision, with positions mapped to store ids.
    pub fn expected(&self, state: &ManeuverState, closure: &Closure) -> Lookup {
        self.expected_ranked(state, closure, 0)
    }

    /// Core's ranked decisions (`decide_ranked`), as one lookup with alternatives.
    pub fn expected_ranked(&self, state: &ManeuverState, closure: &Closure, alternatives: usize) -> Lookup {
        let mut used: Vec<i64> = Vec::new();
        let mut ranked = self
            .library
            .decide_ranked(state, closure, alternatives + 1)
            .into_iter()
            .map(|d| self.lookup_of(d, &mut used));
        let mut first = ranked.next().expect("decide_ranked answers at least once");
        first.alternatives = ranked.collect();
        without_details(first)
    }

    /// One core decision with store ids; an action already `used` (an
    /// identical primitive ranked earlier) is not named twice.
    fn lookup_of(&self, d: swoop_core::decision::Decision, used: &mut Vec<i64>) -> Lookup {
        let m = d.maneuver_index.map(|i| &self.sorted[i]);
        let primitive_id = d.primitive.as_ref().map(|p| {
            let id = m
                .expect("a chosen primitive has a maneuver")
                .actions
                .iter()
                .find(|a| {
                    &a.primitive == p
                        && d.q.is_some_and(|q| q.to_bits() == a.q.to_bits())
                        && !used.contains(&a.primitive_id)
                })
                .expect("the chosen primitive is one of its maneuver's actions")
                .primitive_id;
            used.push(id);
            id
        });
        Lookup {
            confident: d.confident,
            maneuver_id: m.map(|m| m.id),
            maneuver_label: d.maneuver_label,
            distance: d.distance,
            primitive_id,
            primitive: d.primitive,
            q: d.q,
            visits: d.visits,
            alternatives: Vec::new(),
        }
    }
}

/// What the index answers of core's decision: all but the label and the
/// primitive's profiles, which the application fills in from the store.
pub fn without_details(mut l: Lookup) -> Lookup {
    l.maneuver_label = None;
    l.primitive = None;
    l.alternatives = l.alternatives.into_iter().map(without_details).collect();
    l
}

/// How many lookups were confident and how many not, to show both paths ran.
#[derive(Debug, Default)]
pub struct Tally {
    pub confident: usize,
    pub not_confident: usize,
}

/// Checks `queries` random lookups on `index` against `reference`.
pub fn check_queries(gen: &mut Gen, index: &StateIndex, reference: &Reference, queries: usize) -> Tally {
    let mut tally = Tally::default();
    for k in 0..queries {
        let state = gen.query(&reference.sorted);
        let closure = gen.closure();
        // Every fourth query also asks for up to three alternatives.
        let alternatives = k % 4;
        let expected = reference.expected_ranked(&state, &closure, alternatives);
        let got = index.lookup_ranked(&state, &closure, alternatives);
        assert_eq!(
            got, expected,
            "query {k}: {state:?} with {closure:?}, {alternatives} alternatives"
        );
        if got.confident {
            tally.confident += 1;
        } else {
            tally.not_confident += 1;
        }
    }
    tally
}
