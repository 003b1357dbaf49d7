//! `swoop fleet`: many simulated vehicles, each on its own thread and its
//! own connection, flying one course against one server in (scaled) real
//! time, their turn decisions prepared on a shared pool of workers, and
//! what they measure reported back to the server's library.

mod clock;
mod outcomes;
mod pool;
mod progress;
pub mod report;
mod vehicle;

pub use report::FleetReport;

use crate::remote::{Remote, RemoteLibrary};
use anyhow::{Context, Result};
use outcomes::Reporter;
use pool::Pool;
use progress::Progress;
use report::{RunFacts, VehicleRun};
use std::time::{Duration, Instant};
use swoop_core::agent::AgentConfig;
use swoop_core::library::Closure;
use swoop_core::mission::Mission;
use tokio::runtime::Runtime;
use vehicle::{fly_vehicle, VehicleSpec};

/// How a fleet flies.
#[derive(Debug, Clone)]
pub struct FleetConfig {
    pub vehicles: usize,
    pub flights_per_vehicle: usize,
    /// Simulated seconds per wall second.
    pub time_scale: f64,
    /// Seeds every vehicle's disturbances (each flight draws its own).
    pub seed: u64,
    pub report_outcomes: bool,
    /// How long a lookup may take before the turn goes to the baseline.
    pub lookup_deadline: Duration,
    /// How far ahead of a turn's entry its decision starts (simulated s).
    pub lead_s: f64,
    /// Threads preparing decisions for the whole fleet.
    pub workers: usize,
    pub closure: Closure,
    pub agent: AgentConfig,
}

/// The fleet's run: its report, and every lookup latency (ms) for a plot.
pub struct FleetRun {
    pub report: FleetReport,
    pub latencies_ms: Vec<f64>,
}

/// The disturbance seed of vehicle `v`'s flight `j`: distinct for every
/// flight of the fleet, and of fleets with other seeds.
pub fn flight_seed(seed: u64, v: usize, j: usize, flights_per_vehicle: usize) -> u64 {
    seed.wrapping_mul(1_000_003)
        .wrapping_add((v * flights_per_vehicle + j) as u64)
        .wrapping_add(1)
}

/// Vehicle `v`'s id: `v000`, `v001`, ….
pub fn vehicle_id(v: usize) -> String {
    format!("v{v:03}")
}

/// Fly the fleet over `mission` against the server at `url`. Call from a
/// plain thread: vehicles block on `runtime` for their calls.
pub fn fly_fleet(mission: &Mission, url: &str, runtime: &Runtime, config: &FleetConfig) -> Result<FleetRun> {
    let sources = runtime.block_on(async {
        let mut sources = Vec::with_capacity(config.vehicles);
        for v in 0..config.vehicles {
            let remote = Remote::connect(url)
                .await
                .with_context(|| format!("vehicle {}", vehicle_id(v)))?;
            sources.push(RemoteLibrary::new(remote, runtime.handle().clone()).with_timeout(config.lookup_deadline));
        }
        anyhow::Ok(sources)
    })?;
    let reporter = if config.report_outcomes {
        let remote = runtime.block_on(Remote::connect(url))?;
        Some(Reporter::new(remote, runtime.handle().clone()))
    } else {
        None
    };
    let started_ms = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis());
    let run_id = format!("r{started_ms}");
    let specs: Vec<VehicleSpec<'_>> = sources
        .iter()
        .enumerate()
        .map(|(v, source)| VehicleSpec {
            id: vehicle_id(v),
            mission,
            source,
            closure: config.closure,
            agent: config.agent,
            seeds: (0..config.flights_per_vehicle)
                .map(|j| flight_seed(config.seed, v, j, config.flights_per_vehicle))
                .collect(),
            time_scale: config.time_scale,
            lead_s: config.lead_s,
            run_id: run_id.clone(),
        })
        .collect();
    let pool = Pool::default();
    let progress = Progress::default();
    let flights = (config.vehicles * config.flights_per_vehicle) as u64;
    let bar = progress::bar(flights);
    let cpu_before_s = process_cpu_s();
    let wall = Instant::now();
    let flown: Vec<Vec<vehicle::FlightResult>> = std::thread::scope(|scope| {
        for w in 0..config.workers.max(1) {
            let pool = &pool;
            std::thread::Builder::new()
                .name(format!("swoop-decide-{w}"))
                .spawn_scoped(scope, move || pool.work())
                .expect("cannot start a decision worker thread");
        }
        let vehicles: Vec<_> = specs
            .iter()
            .map(|spec| {
                let (pool, reporter, progress) = (&pool, reporter.as_ref(), &progress);
                std::thread::Builder::new()
                    .name(format!("swoop-{}", spec.id))
                    .spawn_scoped(scope, move || fly_vehicle(spec, pool, reporter, progress))
                    .expect("cannot start a vehicle thread")
            })
            .collect();
        let lookups = || sources.iter().map(|s| s.stats().calls).sum();
        progress::follow(&bar, &progress, flights, lookups);
        let flown = vehicles
            .into_iter()
            .map(|v| v.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
            .collect();
        pool.close();
        flown
    });
    let wall_s = wall.elapsed().as_secs_f64();
    let outcomes = reporter.as_ref().map(Reporter::finish).unwrap_or_default();
    let cpu_s = process_cpu_s() - cpu_before_s;
    let runs: Vec<VehicleRun> = specs
        .iter()
        .zip(flown)
        .zip(&sources)
        .map(|((spec, flights), source)| VehicleRun {
            vehicle: spec.id.clone(),
            flights,
            lookups: source.stats(),
        })
        .collect();
    let latencies_ms = runs
        .iter()
        .flat_map(|r| r.lookups.latencies_us.iter().map(|us| *us as f64 / 1e3))
        .collect();
    let facts = RunFacts {
        course: mission.course.name.clone(),
        server: url.to_string(),
        time_scale: config.time_scale,
        cpu_s,
        wall_s,
    };
    Ok(FleetRun {
        report: report::build(facts, &runs, outcomes),
        latencies_ms,
    })
}

/// CPU time this process has used (user + system, all threads), from
/// /proc/self/stat in clock ticks of 1/100 s (Linux's fixed USER_HZ); 0
/// where that file does not exist.
fn process_cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // The command name (field 2) may hold spaces: count from its ')'.
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .map_or(Vec::new(), |(_, rest)| rest.split_whitespace().collect());
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // utime and stime are fields 14 and 15: 12 and 13 after the name.
    (ticks(11) + ticks(12)) / 100.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_flight_of_a_fleet_has_its_own_seed() {
        let mut seeds: Vec<u64> = (0..20)
            .flat_map(|v| (0..5).map(move |j| flight_seed(7, v, j, 5)))
            .collect();
        seeds.sort_unstable();
        seeds.dedup();
        assert_eq!(seeds.len(), 100);
        assert_ne!(flight_seed(0, 0, 0, 1), flight_seed(1, 0, 0, 1));
    }

    #[test]
    fn the_process_cpu_time_is_read_and_grows() {
        // Spin until the reading moves (it counts in 10 ms ticks); the wall
        // clock only bounds the wait, so a reading that never grows fails.
        let before = process_cpu_s();
        let started = Instant::now();
        let mut x = 0u64;
        while process_cpu_s() <= before && started.elapsed() < Duration::from_secs(30) {
            for i in 0..1_000_000u64 {
                x = std::hint::black_box(x.wrapping_add(i.wrapping_mul(i)));
            }
        }
        let after = process_cpu_s();
        assert!(after > before, "{before} -> {after} ({x})");
    }
}
