//! Lookup time at a million maneuvers (run with `--release -- --ignored
//! --nocapture`; prints figures, asserts only answers, never wall-clock time).

use super::gen::{Gen, Reference};
use crate::index::StateIndex;
use std::time::{Duration, Instant};
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;

fn time_lookups(index: &StateIndex, queries: &[(ManeuverState, Closure)]) -> (Duration, Duration, usize) {
    let (mut total, mut worst, mut confident) = (Duration::ZERO, Duration::ZERO, 0);
    for (s, c) in queries {
        let start = Instant::now();
        let got = index.lookup(s, c);
        let took = start.elapsed();
        total += took;
        worst = worst.max(took);
        confident += usize::from(got.confident);
    }
    (total / queries.len() as u32, worst, confident)
}

#[test]
#[ignore = "builds a million maneuvers; run in release to measure"]
fn million_maneuver_lookup_time() {
    let mut gen = Gen::new(300);
    let ms = gen.maneuvers(1_000_000);
    let start = Instant::now();
    let index = StateIndex::from_maneuvers(ms.clone());
    println!("build of {} maneuvers: {:?}", index.maneuver_count(), start.elapsed());
    let near: Vec<_> = (0..2000).map(|_| (gen.query(&ms), Closure::default())).collect();
    let far: Vec<_> = (0..500)
        .map(|_| {
            let mut s = gen.state();
            s.entry_speed_mps += 20.0;
            (s, Closure::default())
        })
        .collect();
    let other_samples: Vec<_> = (0..200)
        .map(|_| {
            let c = Closure {
                samples: 10,
                ..Closure::default()
            };
            (gen.query(&ms), c)
        })
        .collect();
    for _ in 0..2 {
        for (name, queries) in [
            ("default closure", &near),
            ("nothing ε-close", &far),
            ("samples = 10", &other_samples),
        ] {
            let (mean, worst, confident) = time_lookups(&index, queries);
            println!(
                "{name}: mean {mean:?}, worst {worst:?}, confident {confident}/{}",
                queries.len()
            );
            let mut times: Vec<(Duration, usize)> = queries
                .iter()
                .enumerate()
                .map(|(k, (s, c))| {
                    let t = Instant::now();
                    index.lookup(s, c);
                    (t.elapsed(), k)
                })
                .collect();
            times.sort();
            let n = times.len();
            println!(
                "  p50 {:?} p90 {:?} p99 {:?} max {:?}",
                times[n / 2].0,
                times[n * 9 / 10].0,
                times[n * 99 / 100].0,
                times[n - 1].0
            );
            for (t, k) in times.iter().rev().take(3) {
                let (s, c) = &queries[*k];
                println!(
                    "   slow {t:?}: {:?} u {} conf {}",
                    c.samples,
                    s.entry_speed_mps,
                    index.lookup(s, c).confident
                );
            }
        }
    }
    let start = Instant::now();
    index.insert(gen.maneuvers(10));
    println!("insert of 10 into 1M: {:?}", start.elapsed());
    let reference = Reference::new(&ms);
    let index = StateIndex::from_maneuvers(ms);
    for (s, c) in near
        .iter()
        .take(3)
        .chain(far.iter().take(2))
        .chain(other_samples.iter().take(2))
    {
        assert_eq!(index.lookup(s, c), reference.expected(s, c));
    }
}
