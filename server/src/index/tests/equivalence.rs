//! Lookups equal core's brute force, field by field.

use super::gen::{check_queries, Gen, Reference};
use crate::index::{IndexedManeuver, LoadedAction, LoadedLibrary, LoadedManeuver, Lookup, StateIndex};
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;

#[test]
fn empty_index_answers_nothing() {
    let mut gen = Gen::new(1);
    let index = StateIndex::new();
    for _ in 0..20 {
        let (state, closure) = (gen.state(), gen.closure());
        assert_eq!(index.lookup(&state, &closure), Lookup::nothing());
    }
    assert_eq!((index.maneuver_count(), index.primitive_count()), (0, 0));
    assert_eq!(
        StateIndex::default().lookup(&gen.state(), &Closure::default()),
        Lookup::nothing()
    );
}

#[test]
fn matches_brute_force_on_random_libraries() {
    for (seed, size, queries) in [(10, 0, 50), (11, 1, 200), (12, 50, 600), (13, 5000, 400)] {
        let mut gen = Gen::new(seed);
        let ms = gen.maneuvers(size);
        let reference = Reference::new(&ms);
        let index = StateIndex::from_maneuvers(gen.shuffled(&ms));
        assert_eq!(index.maneuver_count(), size);
        assert_eq!(index.primitive_count(), reference.library.primitive_count());
        let tally = check_queries(&mut gen, &index, &reference, queries);
        if size >= 50 {
            assert!(tally.confident > queries / 10, "size {size}: {tally:?}");
            assert!(tally.not_confident > queries / 10, "size {size}: {tally:?}");
        }
    }
}

#[test]
fn ties_on_q_and_distance_go_to_the_earlier_maneuver_and_action() {
    let mut gen = Gen::new(20);
    // Few distinct states, each stored many times, all actions with Q 1 or 2.
    let states: Vec<_> = (0..5).map(|_| gen.state()).collect();
    let mut ms: Vec<IndexedManeuver> = Vec::new();
    for k in 0..300 {
        let mut m = gen.maneuver(states[k % states.len()].clone());
        for a in &mut m.actions {
            a.q = if k % 3 == 0 { 2.0 } else { 1.0 };
        }
        ms.push(m);
    }
    let reference = Reference::new(&ms);
    let index = StateIndex::from_maneuvers(gen.shuffled(&ms));
    for s in &states {
        for closure in [
            Closure::default(),
            Closure {
                require_speedup: false,
                ..Closure::default()
            },
            Closure {
                samples: 9,
                ..Closure::default()
            },
        ] {
            let got = index.lookup(s, &closure);
            assert!(got.confident);
            assert_eq!(got, reference.expected(s, &closure));
        }
    }
    check_queries(&mut gen, &index, &reference, 300);
}

#[test]
fn matches_brute_force_at_other_sample_counts() {
    let mut gen = Gen::new(30);
    let ms = gen.maneuvers(2000);
    let reference = Reference::new(&ms);
    let index = StateIndex::from_maneuvers(ms.clone());
    for k in 0..300 {
        let state = gen.query(&ms);
        let mut closure = gen.closure();
        closure.samples = [0, 1, 2, 3, 5, 19, 21, 50][k % 8];
        assert_eq!(
            index.lookup(&state, &closure),
            reference.expected(&state, &closure),
            "{closure:?}"
        );
    }
}

#[test]
fn sample_counts_too_large_for_a_table_still_match() {
    let mut gen = Gen::new(31);
    let ms = gen.maneuvers(60);
    let reference = Reference::new(&ms);
    let index = StateIndex::from_maneuvers(ms.clone());
    for _ in 0..20 {
        let state = gen.query(&ms);
        let closure = Closure {
            samples: 5000,
            ..gen.closure()
        };
        assert_eq!(index.lookup(&state, &closure), reference.expected(&state, &closure));
    }
}

#[test]
fn odd_closures_match_brute_force() {
    let mut gen = Gen::new(40);
    let ms = gen.maneuvers(300);
    let reference = Reference::new(&ms);
    let index = StateIndex::from_maneuvers(ms.clone());
    let odd = [f64::NAN, f64::INFINITY, -0.0, -1.0, 1e300];
    for k in 0..200 {
        let state = gen.query(&ms);
        let closure = Closure {
            epsilon_u_mps: odd[k % odd.len()],
            epsilon_lambda_m: odd[(k / odd.len()) % odd.len()],
            samples: [20, 4][k % 2],
            require_speedup: k % 3 == 0,
        };
        assert_eq!(
            index.lookup(&state, &closure),
            reference.expected(&state, &closure),
            "{closure:?}"
        );
    }
}

/// Compares with NaN equal to NaN (Debug prints floats exactly, and NaN as NaN).
fn same(a: &Lookup, b: &Lookup) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

#[test]
fn non_finite_and_huge_values_match_brute_force() {
    let mut gen = Gen::new(50);
    let mut ms = gen.maneuvers(200);
    // A NaN Q is not ≤ 0, so core lets it compete (and it never loses once best).
    for m in ms.iter_mut().step_by(7) {
        if let Some(a) = m.actions.first_mut() {
            a.q = f64::NAN;
        }
    }
    let clean = StateIndex::from_maneuvers(ms.clone());
    let clean_reference = Reference::new(&ms);
    for _ in 0..200 {
        let (state, closure) = (gen.query(&ms), gen.closure());
        let expected = clean_reference.expected(&state, &closure);
        assert!(same(&clean.lookup(&state, &closure), &expected), "{expected:?}");
    }
    // Stored states that defeat bounds: NaN (also in the first state by id,
    // which core's nearest scan then never leaves), infinite, astronomically far.
    type Spoil = fn(&mut ManeuverState);
    let spoils: [(usize, Spoil); 6] = [
        (3, |s| s.shape_m[2].x = f64::NAN),
        (40, |s| s.entry_speed_mps = f64::INFINITY),
        (77, |s| s.shape_m[4].y = 1e200),
        // Finite in f64, beyond what the trees' f32 features hold with their squares.
        (90, |s| s.shape_m[3].x = -1e20),
        (120, |s| s.entry_speed_mps = f64::NAN),
        (0, |s| s.shape_m[1].z = f64::NAN),
    ];
    for last in 1..=spoils.len() {
        let mut spoilt = ms.clone();
        for (i, spoil) in &spoils[..last] {
            spoil(&mut spoilt[*i].state);
        }
        let index = StateIndex::from_maneuvers(gen.shuffled(&spoilt));
        let reference = Reference::new(&spoilt);
        for k in 0..150 {
            let mut state = gen.query(&spoilt);
            if k % 10 == 0 {
                state.shape_m[1].z = f64::NAN;
            }
            let closure = gen.closure();
            let expected = reference.expected(&state, &closure);
            assert!(same(&index.lookup(&state, &closure), &expected), "{last}: {expected:?}");
        }
    }
    // Nothing regular at all: infinite speeds (shapes still comparable) and NaN shapes.
    let mut all_bad = gen.maneuvers(40);
    for (i, m) in all_bad.iter_mut().enumerate() {
        if i % 2 == 0 {
            m.state.entry_speed_mps = f64::INFINITY;
        } else {
            m.state.shape_m[3].x = f64::NAN;
        }
    }
    // Inserted newest first, so the segments do not hold them in id order.
    let index = StateIndex::new();
    for chunk in all_bad.rchunks(7) {
        index.insert(chunk.to_vec());
    }
    let reference = Reference::new(&all_bad);
    for _ in 0..50 {
        let (state, closure) = (gen.query(&all_bad), gen.closure());
        let expected = reference.expected(&state, &closure);
        assert!(same(&index.lookup(&state, &closure), &expected), "{expected:?}");
    }
    // A non-finite query on a clean index takes the same fallback.
    let mut state = gen.query(&ms);
    state.entry_speed_mps = f64::NAN;
    let expected = clean_reference.expected(&state, &Closure::default());
    assert!(same(&clean.lookup(&state, &Closure::default()), &expected));
}

/// The library as the store loads it (columns, by id) gives the index the
/// batch path gives, and a build that large runs on every core: the same
/// answers as core, irregular states included (compared as text: NaN).
#[test]
fn a_library_loaded_in_columns_and_built_on_every_core_matches_brute_force() {
    let mut gen = Gen::new(60);
    // Above the size from which a segment is built in parallel.
    let mut ms = gen.maneuvers(20_000);
    ms[5].state.entry_speed_mps = f64::NAN;
    ms[12_000].state.shape_m[3].y = 1e200;
    ms[19_999].state.shape_m[2].x = f64::INFINITY;
    let loaded = loaded(&ms);
    let index = StateIndex::from_loaded(loaded.clone());
    let reference = Reference::new(&ms);
    assert_eq!(index.maneuver_count(), ms.len());
    assert_eq!(index.primitive_count(), reference.library.primitive_count());
    let replaced = StateIndex::from_maneuvers(gen.maneuvers(10));
    replaced.replace_all_loaded(loaded);
    let mut confident = 0;
    for k in 0..200 {
        let (state, closure) = (gen.query(&ms), gen.closure());
        let expected = reference.expected_ranked(&state, &closure, k % 4);
        let got = index.lookup_ranked(&state, &closure, k % 4);
        assert!(same(&got, &expected), "query {k}: {got:?} != {expected:?}");
        if k % 4 == 0 {
            assert!(same(
                &replaced.lookup(&state, &closure),
                &reference.expected(&state, &closure)
            ));
        }
        confident += usize::from(got.confident);
    }
    assert!((20..180).contains(&confident), "{confident} of 200 confident");
    replaced.replace_all_loaded(LoadedLibrary::default());
    assert_eq!(replaced.maneuver_count(), 0);
}

/// `ms` as the store's index load gives them.
fn loaded(ms: &[IndexedManeuver]) -> LoadedLibrary {
    let mut ms = ms.to_vec();
    ms.sort_by_key(|m| m.id);
    let (mut owners, mut actions) = (Vec::new(), Vec::new());
    for m in &ms {
        for a in &m.actions {
            owners.push(m.id);
            actions.push(LoadedAction {
                primitive_id: a.primitive_id,
                duration_s: a.primitive.duration_s,
                q: a.q,
                visits: a.visits,
            });
        }
    }
    let maneuvers = ms
        .into_iter()
        .map(|m| LoadedManeuver {
            id: m.id,
            state: m.state,
            nominal_duration_s: m.nominal_duration_s,
        })
        .collect();
    LoadedLibrary::new(maneuvers, &owners, actions).expect("every action has its maneuver")
}
