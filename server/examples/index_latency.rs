//! In-process lookup latency of the state index on a synthetic library:
//! the in-process half of `bench/fig7.sh` (the other half is `swoop bench
//! lookup` over gRPC). Prints one JSON object: build time, the process's
//! resident memory, and p50 / p99 / max of single exact lookups of states
//! the way vehicles ask: stored states moved by up to 3 ε, as
//! `swoop bench lookup --reach-eps 3` asks over gRPC.
//!
//! `cargo run --release --example index_latency -- MANEUVERS DISTRIBUTION [LOOKUPS] [SEED]`

use std::hint::black_box;
use std::time::Instant;
use swoop_core::library::Closure;
use swoop_core::synth::{vehicle_queries, Distribution};
use swoop_server::index::{synthetic, IndexedManeuver, StateIndex};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: index_latency MANEUVERS clustered|catalog|uniform [LOOKUPS] [SEED]";
    let maneuvers: usize = args.first().and_then(|a| a.parse().ok()).ok_or(usage)?;
    let distribution = Distribution::parse(args.get(1).ok_or(usage)?)?;
    let lookups: usize = args.get(2).map_or(Ok(20_000), |a| a.parse().map_err(|_| usage))?;
    let seed: u64 = args.get(3).map_or(Ok(1), |a| a.parse().map_err(|_| usage))?;
    if lookups == 0 {
        return Err("LOOKUPS must be at least 1".into());
    }
    let stored = synthetic(maneuvers, distribution, seed, 1)?;
    let primitives: usize = stored.iter().map(|m| m.actions.len()).sum();
    let closure = Closure::default();
    let queries = vehicle_queries(&states(&stored), &[], lookups, 3.0, &closure, seed + 2);
    let start = Instant::now();
    let index = StateIndex::from_maneuvers(stored);
    let build = start.elapsed();
    let resident_mib = resident_mib();
    // One pass to warm caches, one measured.
    for q in &queries {
        black_box(index.lookup(q, &closure));
    }
    let mut times_us: Vec<f64> = Vec::with_capacity(queries.len());
    let mut by_answer: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for q in &queries {
        let start = Instant::now();
        let confident = black_box(index.lookup(q, &closure)).confident;
        let us = start.elapsed().as_secs_f64() * 1e6;
        times_us.push(us);
        by_answer[usize::from(confident)].push(us);
    }
    let [not_confident, confident] = by_answer.map(|mut t| percentiles(&mut t));
    println!(
        "{{\"distribution\":\"{}\",\"maneuvers\":{maneuvers},\"primitives\":{primitives},\"lookups\":{lookups},\
         \"build_s\":{:.3},\"resident_mib\":{},\"latency_us\":{},\"confident\":{confident},\"not_confident\":{not_confident}}}",
        distribution.as_str(),
        build.as_secs_f64(),
        resident_mib.map_or("null".into(), |m| m.to_string()),
        percentiles(&mut times_us),
    );
    Ok(())
}

/// `{"count":…,"p50":…,…}` of `times_us` (µs, nearest rank).
fn percentiles(times_us: &mut [f64]) -> String {
    if times_us.is_empty() {
        return "{\"count\":0}".into();
    }
    times_us.sort_unstable_by(f64::total_cmp);
    let n = times_us.len();
    let at = |per_mille: usize| times_us[(per_mille * n).div_ceil(1000).clamp(1, n) - 1];
    format!(
        "{{\"count\":{n},\"p50\":{:.2},\"p90\":{:.2},\"p99\":{:.2},\"p999\":{:.2},\"max\":{:.2}}}",
        at(500),
        at(900),
        at(990),
        at(999),
        times_us[n - 1]
    )
}

fn resident_mib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? / 1024)
}

fn states(ms: &[IndexedManeuver]) -> Vec<&swoop_core::maneuver::ManeuverState> {
    ms.iter().map(|m| &m.state).collect()
}
