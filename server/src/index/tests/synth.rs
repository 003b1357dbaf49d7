//! Exactness on the synthetic libraries of issue "Scale" (clustered, catalog,
//! uniform): where hundreds of states are ε-close to a query, the branch and
//! bound must still give core's answer, alternatives included, also after Q
//! updates move the best actions and inserts add segments.

use super::gen::{Gen, Reference};
use crate::index::{synthetic, IndexedManeuver, StateIndex};
use rand::Rng;
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;
use swoop_core::synth::Distribution;

/// Maneuvers per library: at 3,000 a clustered family holds ~90 states
/// within a few ε, so most queries have dozens of ε-close states.
const MANEUVERS: usize = 3000;
const QUERIES: usize = 10_000;

fn library(distribution: Distribution, seed: u64) -> Vec<IndexedManeuver> {
    // Gaps in the ids, as deletions leave them.
    synthetic(MANEUVERS, distribution, seed, 3).expect("the built-in courses plan")
}

/// A query the way vehicles ask: a stored state moved by up to a few ε
/// (most), a fresh draw of the same distribution, or exactly a stored state.
fn query(gen: &mut Gen, stored: &[IndexedManeuver], fresh: &[IndexedManeuver]) -> ManeuverState {
    let roll = gen.rng.random_range(0.0..1.0);
    if roll < 0.2 {
        return fresh[gen.rng.random_range(0..fresh.len())].state.clone();
    }
    let mut s = stored[gen.rng.random_range(0..stored.len())].state.clone();
    if roll < 0.3 {
        return s;
    }
    let c = Closure::default();
    let scale = [0.3, 1.0, 3.0][gen.rng.random_range(0..3)];
    s.entry_speed_mps += gen.rng.random_range(-1.0..1.0) * scale * c.epsilon_u_mps;
    for p in s.shape_m.iter_mut().skip(1) {
        for x in p.iter_mut() {
            *x += gen.rng.random_range(-1.0..1.0) * scale * c.epsilon_lambda_m;
        }
    }
    s
}

/// The default closure mostly; otherwise no speed-up rule, or other ε and samples.
fn closure(gen: &mut Gen) -> Closure {
    match gen.rng.random_range(0..10) {
        0..=5 => Closure::default(),
        6 | 7 => Closure {
            require_speedup: false,
            ..Closure::default()
        },
        _ => gen.closure(),
    }
}

fn check(distribution: Distribution, seed: u64) {
    let mut gen = Gen::new(seed);
    let mut ms = library(distribution, seed);
    let fresh = library(distribution, seed + 1000);
    // Built by inserts, so lookups search several segments.
    let index = StateIndex::new();
    for chunk in ms.chunks(700) {
        index.insert(chunk.to_vec());
    }
    let mut reference = Reference::new(&ms);
    let (mut confident, mut with_alternatives) = (0, 0);
    for k in 0..QUERIES {
        if k % 1000 == 999 {
            // Training lands: Q values move up and down, some past zero.
            for _ in 0..100 {
                let i = gen.rng.random_range(0..ms.len());
                let j = gen.rng.random_range(0..ms[i].actions.len());
                let id = ms[i].id;
                let a = &mut ms[i].actions[j];
                a.q = gen.rng.random_range(-2.0..12.0);
                a.visits += 1;
                assert!(index.update_action(id, a.primitive_id, a.q, a.visits));
            }
            reference = Reference::new(&ms);
        }
        let state = query(&mut gen, &ms, &fresh);
        let closure = closure(&mut gen);
        let alternatives = [0, 0, 1, 3][k % 4];
        let expected = reference.expected_ranked(&state, &closure, alternatives);
        let got = index.lookup_ranked(&state, &closure, alternatives);
        assert_eq!(
            got,
            expected,
            "{} query {k}: {state:?} with {closure:?}, {alternatives} alternatives",
            distribution.as_str()
        );
        confident += usize::from(got.confident);
        with_alternatives += usize::from(!got.alternatives.is_empty());
    }
    // Both of the switch's answers, and ranked ones, were compared.
    assert!(
        confident > QUERIES / 10,
        "{}: {confident} confident",
        distribution.as_str()
    );
    assert!(
        confident < QUERIES * 99 / 100,
        "{}: {confident} confident",
        distribution.as_str()
    );
    assert!(
        with_alternatives > QUERIES / 20,
        "{}: {with_alternatives}",
        distribution.as_str()
    );
}

#[test]
fn clustered_libraries_match_brute_force() {
    check(Distribution::Clustered, 501);
}

#[test]
fn catalog_libraries_match_brute_force() {
    check(Distribution::Catalog, 502);
}

#[test]
fn uniform_libraries_match_brute_force() {
    check(Distribution::Uniform, 503);
}
