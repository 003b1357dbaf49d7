//! Readers racing writers: every answer is the answer of some whole snapshot.

use super::gen::{Gen, Reference};
use crate::index::{Lookup, StateIndex};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::{AtomicBool, Ordering};
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;

#[test]
fn state_index_is_send_and_sync() {
    fn shareable<T: Send + Sync>() {}
    shareable::<StateIndex>();
}

#[test]
fn readers_during_inserts_see_whole_snapshots() {
    let mut gen = Gen::new(200);
    let ms = gen.maneuvers(4000);
    let cuts = [0, 1, 30, 500, 510, 1500, 2600, 2601, 4000];
    let queries: Vec<(ManeuverState, Closure)> = (0..60).map(|_| (gen.query(&ms), gen.closure())).collect();
    // expected[stage][k]: the answer to query k after the first `cuts[stage]` maneuvers.
    let expected: Vec<Vec<Lookup>> = cuts
        .iter()
        .map(|&n| {
            let reference = Reference::new(&ms[..n]);
            queries.iter().map(|(s, c)| reference.expected(s, c)).collect()
        })
        .collect();
    let index = StateIndex::new();
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        for reader in 0..3u64 {
            let (index, queries, expected, done) = (&index, &queries, &expected, &done);
            scope.spawn(move || {
                let mut rng = ChaCha8Rng::seed_from_u64(reader);
                let mut checked = 0;
                while !done.load(Ordering::Acquire) || checked < 200 {
                    let k = rng.random_range(0..queries.len());
                    let got = index.lookup(&queries[k].0, &queries[k].1);
                    assert!(
                        expected.iter().any(|stage| stage[k] == got),
                        "query {k}: {got:?} is no snapshot's answer"
                    );
                    checked += 1;
                }
            });
        }
        scope.spawn(|| {
            for w in cuts.windows(2) {
                index.insert(ms[w[0]..w[1]].to_vec());
                std::thread::yield_now();
            }
            done.store(true, Ordering::Release);
        });
    });
    let last = expected.last().unwrap();
    for (k, (s, c)) in queries.iter().enumerate() {
        assert_eq!(&index.lookup(s, c), &last[k]);
    }
}

#[test]
fn concurrent_updates_lose_nothing_even_during_inserts() {
    let mut gen = Gen::new(202);
    let mut ms = gen.maneuvers(300);
    for m in &mut ms {
        while m.actions.len() < 4 {
            let extra = gen.maneuver(m.state.clone()).actions;
            m.actions.extend(extra);
        }
        m.actions.truncate(4);
    }
    let index = StateIndex::from_maneuvers(ms.clone());
    let later = gen.maneuvers(2000);
    // Four threads each own one action ordinal of every maneuver and bump it
    // 20 times, while another inserts (merging segments) underneath.
    std::thread::scope(|scope| {
        for ordinal in 0..4usize {
            let (index, ms) = (&index, &ms);
            scope.spawn(move || {
                for round in 1..=20u64 {
                    for m in ms {
                        let a = &m.actions[ordinal];
                        assert!(index.update_action(m.id, a.primitive_id, round as f64, round));
                    }
                }
            });
        }
        scope.spawn(|| {
            for chunk in later.chunks(100) {
                index.insert(chunk.to_vec());
            }
        });
    });
    for m in &mut ms {
        for a in &mut m.actions {
            (a.q, a.visits) = (20.0, 20);
        }
    }
    ms.extend(later);
    let reference = Reference::new(&ms);
    for m in ms.iter().take(300) {
        let closure = Closure::default();
        assert_eq!(index.lookup(&m.state, &closure), reference.expected(&m.state, &closure));
    }
}

#[test]
fn readers_during_updates_see_consistent_answers() {
    let mut gen = Gen::new(201);
    let mut ms = gen.maneuvers(1500);
    let index = StateIndex::new();
    for chunk in ms.chunks(200) {
        index.insert(chunk.to_vec());
    }
    let queries: Vec<(ManeuverState, Closure)> = (0..40).map(|_| (gen.query(&ms), gen.closure())).collect();
    // The nearest state does not depend on Q: a not-confident answer is fixed.
    let geometry = Reference::new(&ms);
    let nearest: Vec<Option<i64>> = queries
        .iter()
        .map(|(s, c)| {
            let none_good = Closure {
                epsilon_u_mps: -1.0,
                ..*c
            };
            geometry.expected(s, &none_good).maneuver_id
        })
        .collect();
    const WRITTEN_Q: [f64; 4] = [-1.0, 0.25, 4.0, 9.0];
    let updates: Vec<(usize, usize, f64)> = (0..3000)
        .filter_map(|_| {
            let i = gen.rng.random_range(0..ms.len());
            let n = ms[i].actions.len();
            (n > 0).then(|| (i, gen.rng.random_range(0..n), WRITTEN_Q[gen.rng.random_range(0..4)]))
        })
        .collect();
    let done = AtomicBool::new(false);
    let original = ms.clone();
    std::thread::scope(|scope| {
        for reader in 0..2u64 {
            let (index, queries, nearest, done, original) = (&index, &queries, &nearest, &done, &original);
            scope.spawn(move || {
                let mut rng = ChaCha8Rng::seed_from_u64(reader);
                let mut checked = 0;
                while !done.load(Ordering::Acquire) || checked < 200 {
                    let k = rng.random_range(0..queries.len());
                    let (state, closure) = &queries[k];
                    let got = index.lookup(state, closure);
                    checked += 1;
                    if !got.confident {
                        assert_eq!(got.maneuver_id, nearest[k]);
                        continue;
                    }
                    let m = original.iter().find(|m| Some(m.id) == got.maneuver_id).unwrap();
                    let a = m
                        .actions
                        .iter()
                        .find(|a| Some(a.primitive_id) == got.primitive_id)
                        .unwrap();
                    // The index names the primitive by id; the store holds it.
                    assert_eq!(got.primitive, None);
                    assert_eq!(got.distance, Some(state.distance(&m.state, closure.samples)));
                    let q = got.q.unwrap();
                    assert!(q > 0.0 && (q == a.q || WRITTEN_Q.contains(&q)), "{q}");
                }
            });
        }
        scope.spawn(|| {
            for (n, &(i, j, q)) in updates.iter().enumerate() {
                let m = &ms[i];
                assert!(index.update_action(m.id, m.actions[j].primitive_id, q, n as u64));
                if n % 50 == 0 {
                    std::thread::yield_now();
                }
            }
            done.store(true, Ordering::Release);
        });
    });
    for (n, &(i, j, q)) in updates.iter().enumerate() {
        ms[i].actions[j].q = q;
        ms[i].actions[j].visits = n as u64;
    }
    let reference = Reference::new(&ms);
    for (s, c) in &queries {
        assert_eq!(index.lookup(s, c), reference.expected(s, c));
    }
}
