//! The fleet's report: what the issue asks `swoop fleet` to say, as text and
//! as one JSON object.

use super::outcomes::OutcomeSent;
use super::vehicle::FlightResult;
use crate::percentiles::Percentiles;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;

#[derive(Debug, Clone, Serialize)]
pub struct Spread {
    pub mean: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct VehicleSummary {
    pub vehicle: String,
    pub flights: usize,
    /// Each flight's id (the outcome keys' flight) and disturbance seed.
    pub flight_ids: Vec<String>,
    pub seeds: Vec<u64>,
    pub completed: usize,
    pub crashed: usize,
    /// Each crashed flight's id and what the crash was.
    pub crashes: Vec<String>,
    pub navigation_time_s: Vec<Option<f64>>,
    pub primitive_turns: u64,
    pub cycle_overruns: u64,
    pub late_decisions: u64,
    pub lookups: usize,
}

#[derive(Debug, Serialize)]
pub struct FleetReport {
    pub course: String,
    pub server: String,
    pub time_scale: f64,
    pub vehicles: usize,
    pub flights: usize,
    pub completed: usize,
    pub crashed: usize,
    pub cycles: u64,
    pub cycle_overruns: u64,
    /// Turns whose decision was not back by the entry, plus lookups not
    /// answered within their deadline.
    pub deadline_misses: u64,
    pub late_decisions: u64,
    pub lookups: usize,
    pub lookup_latency_ms: Percentiles,
    /// Failed lookups and reports by kind (`lookup.deadline`, `report.unavailable`, …).
    pub errors: BTreeMap<String, usize>,
    pub outcomes_reported: usize,
    pub outcomes_counted: usize,
    pub navigation_time_s: Spread,
    pub primitive_turns: u64,
    /// How far vehicles entered from the predicted entry their prepared
    /// primitive's rollout started at (m and m/s), and how many primitives
    /// were refused for entering beyond the agent's tolerance.
    pub entry_error_m: Percentiles,
    pub entry_error_mps: Percentiles,
    pub off_prediction: u64,
    /// What preparing a turn cost its worker: thread CPU time and wall time (ms).
    pub decision_cpu_ms: Percentiles,
    pub decision_wall_ms: Percentiles,
    /// CPU time of this process over the run (all threads).
    pub cpu_s: f64,
    pub wall_s: f64,
    pub per_vehicle: Vec<VehicleSummary>,
    pub outcomes: Vec<OutcomeSent>,
}

/// One vehicle's flights and lookups.
pub struct VehicleRun {
    pub vehicle: String,
    pub flights: Vec<FlightResult>,
    pub lookups: crate::remote::source::LookupStats,
}

pub struct RunFacts {
    pub course: String,
    pub server: String,
    pub time_scale: f64,
    pub cpu_s: f64,
    pub wall_s: f64,
}

pub fn build(facts: RunFacts, runs: &[VehicleRun], outcomes: Vec<OutcomeSent>) -> FleetReport {
    let all: Vec<&FlightResult> = runs.iter().flat_map(|r| &r.flights).collect();
    let mut latencies_ms: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.lookups.latencies_us.iter().map(|us| *us as f64 / 1e3))
        .collect();
    let mut errors = BTreeMap::new();
    for r in runs {
        for (kind, n) in &r.lookups.errors_by_kind {
            *errors.entry(format!("lookup.{kind}")).or_default() += n;
        }
    }
    for o in &outcomes {
        if let Some(kind) = &o.error_kind {
            *errors.entry(format!("report.{kind}")).or_default() += 1;
        }
    }
    let lookup_deadlines = errors.get("lookup.deadline").copied().unwrap_or(0) as u64;
    let times: Vec<f64> = all
        .iter()
        .filter(|f| f.report.succeeded())
        .filter_map(|f| f.report.navigation_time_s)
        .collect();
    let late: u64 = all.iter().map(|f| f.late_decisions).sum();
    FleetReport {
        course: facts.course,
        server: facts.server,
        time_scale: facts.time_scale,
        vehicles: runs.len(),
        flights: all.len(),
        completed: all.iter().filter(|f| f.report.succeeded()).count(),
        crashed: all.iter().filter(|f| f.report.crashed).count(),
        cycles: all.iter().map(|f| f.cycles).sum(),
        cycle_overruns: all.iter().map(|f| f.cycle_overruns).sum(),
        deadline_misses: late + lookup_deadlines,
        late_decisions: late,
        lookups: runs.iter().map(|r| r.lookups.calls).sum(),
        lookup_latency_ms: Percentiles::of(&mut latencies_ms),
        errors,
        outcomes_reported: outcomes.iter().filter(|o| o.counted.is_some()).count(),
        outcomes_counted: outcomes.iter().filter(|o| o.counted == Some(true)).count(),
        navigation_time_s: Spread {
            mean: (!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64),
            min: times.iter().copied().reduce(f64::min),
            max: times.iter().copied().reduce(f64::max),
        },
        primitive_turns: all.iter().map(|f| f.primitive_turns).sum(),
        entry_error_m: Percentiles::of(
            &mut all
                .iter()
                .flat_map(|f| f.entry_errors.iter().map(|e| e.off_m))
                .collect::<Vec<_>>(),
        ),
        entry_error_mps: Percentiles::of(
            &mut all
                .iter()
                .flat_map(|f| f.entry_errors.iter().map(|e| e.off_mps))
                .collect::<Vec<_>>(),
        ),
        off_prediction: all.iter().map(|f| f.off_prediction).sum(),
        decision_cpu_ms: Percentiles::of(
            &mut all
                .iter()
                .flat_map(|f| f.decision_costs.iter().map(|c| c.cpu_ms))
                .collect::<Vec<_>>(),
        ),
        decision_wall_ms: Percentiles::of(
            &mut all
                .iter()
                .flat_map(|f| f.decision_costs.iter().map(|c| c.wall_ms))
                .collect::<Vec<_>>(),
        ),
        cpu_s: facts.cpu_s,
        wall_s: facts.wall_s,
        per_vehicle: runs
            .iter()
            .map(|r| VehicleSummary {
                vehicle: r.vehicle.clone(),
                flights: r.flights.len(),
                flight_ids: r.flights.iter().map(|f| f.flight_id.clone()).collect(),
                seeds: r.flights.iter().map(|f| f.seed).collect(),
                completed: r.flights.iter().filter(|f| f.report.succeeded()).count(),
                crashed: r.flights.iter().filter(|f| f.report.crashed).count(),
                crashes: r
                    .flights
                    .iter()
                    .filter_map(|f| {
                        f.report
                            .crash_reason
                            .as_ref()
                            .map(|why| format!("{}: {why}", f.flight_id))
                    })
                    .collect(),
                navigation_time_s: r.flights.iter().map(|f| f.report.navigation_time_s).collect(),
                primitive_turns: r.flights.iter().map(|f| f.primitive_turns).sum(),
                cycle_overruns: r.flights.iter().map(|f| f.cycle_overruns).sum(),
                late_decisions: r.flights.iter().map(|f| f.late_decisions).sum(),
                lookups: r.lookups.calls,
            })
            .collect(),
        outcomes,
    }
}

/// The text report.
pub fn render(r: &FleetReport) -> String {
    let mut out = String::new();
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    let _ = writeln!(
        out,
        "fleet on {} against {} at time scale {}: {} vehicles, {} flights",
        r.course, r.server, r.time_scale, r.vehicles, r.flights
    );
    let _ = writeln!(
        out,
        "completed {} · crashed {} · navigation time mean {} s (min {}, max {}) · {} turns flown by primitives",
        r.completed,
        r.crashed,
        f(r.navigation_time_s.mean),
        f(r.navigation_time_s.min),
        f(r.navigation_time_s.max),
        r.primitive_turns
    );
    let _ = writeln!(
        out,
        "lookups {} · latency p50 {} ms, p99 {} ms, max {} ms",
        r.lookups,
        ms(r.lookup_latency_ms.p50),
        ms(r.lookup_latency_ms.p99),
        ms(r.lookup_latency_ms.max)
    );
    let _ = writeln!(
        out,
        "cycles {} · overruns {} · deadline misses {} ({} decisions late) · CPU {:.1} s over {:.1} s",
        r.cycles, r.cycle_overruns, r.deadline_misses, r.late_decisions, r.cpu_s, r.wall_s
    );
    let _ = writeln!(
        out,
        "entries off the prediction: p50 {} m / {} m/s, max {} m / {} m/s · {} primitives refused for it",
        ms(r.entry_error_m.p50),
        ms(r.entry_error_mps.p50),
        ms(r.entry_error_m.max),
        ms(r.entry_error_mps.max),
        r.off_prediction
    );
    let _ = writeln!(
        out,
        "a turn's decision on its worker: CPU p50 {} ms, p99 {} ms, max {} ms; wall p50 {} ms, p99 {} ms",
        ms(r.decision_cpu_ms.p50),
        ms(r.decision_cpu_ms.p99),
        ms(r.decision_cpu_ms.max),
        ms(r.decision_wall_ms.p50),
        ms(r.decision_wall_ms.p99)
    );
    let _ = writeln!(
        out,
        "outcomes reported {} (counted {})",
        r.outcomes_reported, r.outcomes_counted
    );
    if r.errors.is_empty() {
        let _ = writeln!(out, "errors: none");
    } else {
        let list: Vec<String> = r.errors.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let _ = writeln!(out, "errors: {}", list.join(", "));
    }
    out
}

fn ms(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.3}"))
}
