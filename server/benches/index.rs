//! The in-process state index on each synthetic distribution (issue
//! "Scale"): one exact lookup of a state the way vehicles ask (a stored
//! state moved by up to a few ε, or a fresh draw). Size from
//! `SWOOP_BENCH_MANEUVERS` (default 100,000); besides criterion's mean it
//! prints each distribution's p50 / p99 / max over 20,000 single lookups.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::time::{Duration, Instant};
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;
use swoop_core::synth::{vehicle_queries, Distribution};
use swoop_server::index::{synthetic, IndexedManeuver, StateIndex};

fn percentiles(index: &StateIndex, queries: &[ManeuverState]) -> String {
    let closure = Closure::default();
    let mut times: Vec<Duration> = Vec::with_capacity(queries.len());
    let mut confident = 0;
    for q in queries {
        let start = Instant::now();
        confident += usize::from(black_box(index.lookup(q, &closure)).confident);
        times.push(start.elapsed());
    }
    times.sort_unstable();
    let at = |f: f64| times[((times.len() as f64 * f) as usize).min(times.len() - 1)];
    format!(
        "p50 {:?}, p99 {:?}, max {:?}; {confident}/{} confident",
        at(0.5),
        at(0.99),
        times[times.len() - 1],
        times.len()
    )
}

fn index(c: &mut Criterion) {
    let n: usize = std::env::var("SWOOP_BENCH_MANEUVERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000);
    for distribution in Distribution::ALL {
        let name = distribution.as_str();
        let stored = synthetic(n, distribution, 1, 1).expect("the built-in courses plan");
        let fresh = synthetic(1000, distribution, 2, 1).expect("the built-in courses plan");
        let start = Instant::now();
        let index = StateIndex::from_maneuvers(stored.clone());
        eprintln!("{name} {n}: built in {:?}", start.elapsed());
        let qs = vehicle_queries(&states(&stored), &states(&fresh), 20_000, 3.0, &Closure::default(), 3);
        percentiles(&index, &qs);
        eprintln!("{name} {n}: {}", percentiles(&index, &qs));
        let closure = Closure::default();
        let mut k = 0;
        c.bench_function(&format!("index/lookup/{name}/{n}"), |b| {
            b.iter(|| {
                k = (k + 1) % qs.len();
                index.lookup(black_box(&qs[k]), &closure)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(Duration::from_secs(5));
    targets = index
}
criterion_main!(benches);

fn states(ms: &[IndexedManeuver]) -> Vec<&swoop_core::maneuver::ManeuverState> {
    ms.iter().map(|m| &m.state).collect()
}
