//! Writes: batched inserts, Q updates and replacement keep the index equal
//! to core's brute force over the library as written.

use super::gen::{check_queries, Gen, Reference};
use crate::index::{IndexedManeuver, StateIndex};
use rand::Rng;
use swoop_core::library::Closure;

/// Segment sizes must shrink geometrically, so there are O(log n) of them.
fn assert_logarithmic(index: &StateIndex) {
    let sizes = index.segment_sizes();
    let n: usize = sizes.iter().sum();
    let limit = (n.max(1) as f64).log2().floor() as usize + 1;
    assert!(
        sizes.len() <= limit,
        "{} segments for {n} maneuvers: {sizes:?}",
        sizes.len()
    );
    assert!(sizes.windows(2).all(|w| w[0] > 2 * w[1]), "{sizes:?}");
}

#[test]
fn inserting_in_batches_equals_building_at_once() {
    let mut gen = Gen::new(100);
    let ms = gen.maneuvers(3000);
    let index = StateIndex::new();
    let mut start = 0;
    let mut batches = 0;
    while start < ms.len() {
        let len = [1, 1, 3, 10, 50, 400][gen.rng.random_range(0..6)].min(ms.len() - start);
        index.insert(gen.shuffled(&ms[start..start + len]));
        start += len;
        batches += 1;
        assert_eq!(index.maneuver_count(), start);
        assert_logarithmic(&index);
        if batches % 25 == 0 {
            let reference = Reference::new(&ms[..start]);
            check_queries(&mut gen, &index, &reference, 20);
        }
    }
    let all = StateIndex::from_maneuvers(ms.clone());
    let reference = Reference::new(&ms);
    assert_eq!(index.primitive_count(), all.primitive_count());
    for _ in 0..300 {
        let (state, closure) = (gen.query(&ms), gen.closure());
        let got = index.lookup(&state, &closure);
        assert_eq!(got, all.lookup(&state, &closure));
        assert_eq!(got, reference.expected(&state, &closure));
    }
    index.insert(Vec::new());
    assert_eq!(index.maneuver_count(), ms.len());
}

#[test]
fn inserting_smaller_ids_later_keeps_core_id_order() {
    let mut gen = Gen::new(101);
    let ms = gen.maneuvers(1500);
    // Newest ids first, so each batch sorts before everything present:
    // ties between duplicated states must still go to the smaller id.
    let index = StateIndex::new();
    for chunk in ms.rchunks(100) {
        index.insert(chunk.to_vec());
    }
    check_queries(&mut gen, &index, &Reference::new(&ms), 300);
}

#[test]
fn inserting_an_existing_id_replaces_that_maneuver() {
    let mut gen = Gen::new(102);
    let ms = gen.maneuvers(400);
    let extra = gen.maneuvers(50);
    let mut added = gen.maneuvers(30);
    // Re-send stored ids (from both segments) with new states and actions, and one new id twice.
    added[0].id = ms[5].id;
    added[1].id = ms[100].id;
    added[2].id = extra[49].id;
    added[4].id = added[3].id;
    let index = StateIndex::from_maneuvers(ms.clone());
    index.insert(extra.clone());
    index.insert(added.clone());
    let mut expected: Vec<IndexedManeuver> = ms.into_iter().chain(extra).collect();
    expected.retain(|m| !added.iter().any(|a| a.id == m.id));
    expected.extend(added.into_iter().enumerate().filter(|(k, _)| *k != 3).map(|(_, m)| m));
    assert_eq!(index.maneuver_count(), 450 - 3 + 29);
    assert_eq!(expected.len(), 450 - 3 + 29);
    check_queries(&mut gen, &index, &Reference::new(&expected), 300);
    // Within one batch, too, the later maneuver wins.
    let (first, mut second) = (expected[0].clone(), expected[1].clone());
    second.id = first.id;
    let twice = StateIndex::from_maneuvers(vec![first, second.clone()]);
    assert_eq!(twice.maneuver_count(), 1);
    check_queries(&mut gen, &twice, &Reference::new(&[second]), 50);
}

#[test]
fn update_action_changes_the_answer_like_brute_force() {
    let mut gen = Gen::new(103);
    let mut ms = gen.maneuvers(800);
    let index = StateIndex::new();
    for chunk in ms.chunks(90) {
        index.insert(chunk.to_vec());
    }
    for round in 0..40 {
        // Update some actions of maneuvers near the queries, so answers move.
        for _ in 0..10 {
            let i = gen.rng.random_range(0..ms.len());
            if ms[i].actions.is_empty() {
                continue;
            }
            let j = gen.rng.random_range(0..ms[i].actions.len());
            let (q, visits) = (gen.q() * 3.0, gen.rng.random_range(0..1000));
            ms[i].actions[j].q = q;
            ms[i].actions[j].visits = visits;
            assert!(index.update_action(ms[i].id, ms[i].actions[j].primitive_id, q, visits));
        }
        let reference = Reference::new(&ms);
        let tally = check_queries(&mut gen, &index, &reference, 25);
        assert!(round > 0 || tally.confident > 0, "{tally:?}");
    }
    assert_eq!(index.primitive_count(), Reference::new(&ms).library.primitive_count());
}

#[test]
fn update_action_of_unknown_ids_returns_false() {
    let mut gen = Gen::new(104);
    let ms = gen.maneuvers(100);
    let index = StateIndex::from_maneuvers(ms.clone());
    let with_action = ms
        .iter()
        .find(|m| !m.actions.is_empty())
        .expect("some maneuver has actions");
    let other = ms
        .iter()
        .find(|m| m.id != with_action.id && !m.actions.is_empty())
        .unwrap();
    assert!(!index.update_action(-7, with_action.actions[0].primitive_id, 1.0, 1));
    assert!(!index.update_action(with_action.id, -7, 1.0, 1));
    assert!(!index.update_action(with_action.id, other.actions[0].primitive_id, 1.0, 1));
    assert!(!StateIndex::new().update_action(1, 1, 1.0, 1));
    // Nothing changed.
    check_queries(&mut gen, &index, &Reference::new(&ms), 100);
}

#[test]
fn replace_all_answers_for_the_new_library_only() {
    let mut gen = Gen::new(105);
    let old = gen.maneuvers(500);
    let index = StateIndex::from_maneuvers(old.clone());
    index.insert(gen.maneuvers(20));
    let new = gen.maneuvers(700);
    index.replace_all(new.clone());
    assert_eq!(index.maneuver_count(), 700);
    assert_eq!(index.segment_sizes(), vec![700]);
    check_queries(&mut gen, &index, &Reference::new(&new), 300);
    // Old ids are gone.
    let old_action = old.iter().find(|m| !m.actions.is_empty()).unwrap();
    assert!(!index.update_action(old_action.id, old_action.actions[0].primitive_id, 1.0, 1));
    index.replace_all(Vec::new());
    assert_eq!((index.maneuver_count(), index.primitive_count()), (0, 0));
    assert!(!index.lookup(&gen.state(), &Closure::default()).confident);
}

/// An insert or replacement whose store commit failed (`go_live` says no)
/// changes nothing readers see; one whose commit succeeded is a plain
/// insert, with the Q updates made while it was built (into segments it
/// copied) kept.
#[test]
fn writes_waiting_on_a_commit_go_live_only_if_it_succeeded() {
    let mut gen = Gen::new(106);
    let old = gen.maneuvers(400);
    let index = StateIndex::from_maneuvers(old.clone());
    assert!(!index.insert_when(gen.maneuvers(50), || false));
    assert!(!index.replace_all_when(gen.maneuvers(60), || false));
    assert_eq!(index.maneuver_count(), 400);
    check_queries(&mut gen, &index, &Reference::new(&old), 100);
    // A Q update made while the insert waits for its commit survives it.
    let mut updated = old.clone();
    let target = updated.iter_mut().find(|m| !m.actions.is_empty()).unwrap();
    target.actions[0].q = 7.5;
    target.actions[0].visits += 1;
    let (maneuver_id, primitive_id, visits) = (target.id, target.actions[0].primitive_id, target.actions[0].visits);
    let at_target = target.state.clone();
    // As many as are held: the insert merges them with the old segment, a copy.
    let added = gen.maneuvers(500);
    let live = index.insert_when(added.clone(), || {
        assert!(std::thread::scope(|s| s
            .spawn(|| index.update_action(maneuver_id, primitive_id, 7.5, visits))
            .join()
            .unwrap()));
        true
    });
    assert!(live);
    updated.extend(added);
    assert_eq!(index.maneuver_count(), 900);
    assert_eq!(index.segment_sizes(), vec![900]);
    // At the updated state itself, the update (the highest Q there is) wins.
    let closure = Closure::default();
    let got = index.lookup(&at_target, &closure);
    assert_eq!((got.primitive_id, got.q), (Some(primitive_id), Some(7.5)));
    assert_eq!(got, Reference::new(&updated).expected(&at_target, &closure));
    check_queries(&mut gen, &index, &Reference::new(&updated), 200);
    let new = gen.maneuvers(300);
    assert!(index.replace_all_when(new.clone(), || true));
    check_queries(&mut gen, &index, &Reference::new(&new), 100);
}
