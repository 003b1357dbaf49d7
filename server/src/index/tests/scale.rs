//! Lookup time at a million maneuvers. Run with
//! `cargo test --release -p swoop-server --lib index::tests::scale -- --ignored --nocapture`;
//! it prints figures and asserts only answers, never wall-clock time.

use super::gen::{Gen, Reference};
use crate::index::StateIndex;
use std::time::{Duration, Instant};
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;

/// Mean, 99th percentile and worst wall-clock lookup time, the mean CPU
/// time of this thread per lookup (unaffected by other processes taking
/// the CPU: wall-clock outliers on a busy machine are mostly preemption),
/// and how many lookups were confident.
fn time_lookups(index: &StateIndex, queries: &[(ManeuverState, Closure)]) -> String {
    let mut times = Vec::with_capacity(queries.len());
    let mut confident = 0;
    let cpu_before = thread_cpu_s();
    for (s, c) in queries {
        let start = Instant::now();
        confident += usize::from(index.lookup(s, c).confident);
        times.push(start.elapsed());
    }
    let cpu = thread_cpu_s()
        .zip(cpu_before)
        .map(|(after, before)| (after - before) / queries.len() as f64);
    times.sort_unstable();
    let mean = times.iter().sum::<Duration>() / times.len() as u32;
    let p99 = times[times.len() * 99 / 100];
    format!(
        "wall mean {mean:?}, p99 {p99:?}, worst {:?}; CPU mean {:?}; confident {confident}/{}",
        times[times.len() - 1],
        cpu.map(Duration::from_secs_f64),
        queries.len()
    )
}

/// User + system time of this thread, from /proc (10 ms ticks: use over many lookups).
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
}

fn resident_mib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? / 1024)
}

#[test]
#[ignore = "builds a million maneuvers; run in release to measure"]
fn million_maneuver_lookup_time() {
    let mut gen = Gen::new(300);
    let ms = gen.maneuvers(1_000_000);
    let before = resident_mib();
    let start = Instant::now();
    let index = StateIndex::from_maneuvers(ms.clone());
    println!(
        "build of {} maneuvers ({} primitives): {:?}; resident {before:?} → {:?} MiB",
        index.maneuver_count(),
        index.primitive_count(),
        start.elapsed(),
        resident_mib()
    );
    let with = |samples: usize, gen: &mut Gen, n: usize, far: bool| -> Vec<(ManeuverState, Closure)> {
        (0..n)
            .map(|_| {
                let mut s = gen.query(&ms);
                if far {
                    s.entry_speed_mps += 20.0;
                }
                let c = Closure {
                    samples,
                    ..Closure::default()
                };
                (s, c)
            })
            .collect()
    };
    let cases = [
        ("default closure, queries near and far", with(20, &mut gen, 5000, false)),
        (
            "default closure, nothing ε-close (u + 20 m/s)",
            with(20, &mut gen, 3000, true),
        ),
        ("samples = 10", with(10, &mut gen, 2000, false)),
        ("samples = 3 (no tree bound)", with(3, &mut gen, 100, false)),
    ];
    for (name, queries) in &cases {
        time_lookups(&index, queries); // warm up
        println!("{name}: {}", time_lookups(&index, queries));
    }
    let start = Instant::now();
    index.insert(gen.maneuvers(10));
    println!("insert of 10 into 1M: {:?}", start.elapsed());
    let m = ms.iter().find(|m| !m.actions.is_empty()).unwrap();
    let start = Instant::now();
    assert!(index.update_action(m.id, m.actions[0].primitive_id, 7.0, 9));
    println!("update_action: {:?}", start.elapsed());
    // A few answers against core's brute force (a second each at this size).
    let index = StateIndex::from_maneuvers(ms.clone());
    let reference = Reference::new(&ms);
    for (_, queries) in &cases {
        for (s, c) in queries.iter().take(2) {
            assert_eq!(index.lookup(s, c), reference.expected(s, c));
        }
    }
}
