//! `swoop compare`: baseline and agent on the same nominal path and speed
//! scale, nominal and over disturbance seeds.

use super::{closure, load, load_library};
use crate::args::CompareArgs;
use crate::output::{emit, emit_json};
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write;
use swoop_core::agent::AgentPilot;
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, FlightReport, Mission, MissionConfig};

#[derive(Serialize)]
struct TurnComparison {
    index: usize,
    confident: bool,
    authority: String,
    baseline_time_s: Option<f64>,
    agent_time_s: Option<f64>,
    improvement_pct: Option<f64>,
}

#[derive(Serialize)]
struct SeedRun {
    seed: u64,
    baseline_time_s: Option<f64>,
    baseline_crash: Option<String>,
    agent_time_s: Option<f64>,
    agent_crash: Option<String>,
    improvement_pct: Option<f64>,
}

#[derive(Serialize)]
struct Spread {
    flights: usize,
    crashes: usize,
    mean_time_s: Option<f64>,
    min_time_s: Option<f64>,
    max_time_s: Option<f64>,
}

#[derive(Serialize)]
struct Comparison {
    course: String,
    speed_scale: f64,
    baseline: FlightReport,
    agent: FlightReport,
    improvement_pct: Option<f64>,
    turns: Vec<TurnComparison>,
    seeds: Vec<SeedRun>,
    baseline_over_seeds: Spread,
    agent_over_seeds: Spread,
}

fn improvement(base: Option<f64>, agent: Option<f64>) -> Option<f64> {
    match (base, agent) {
        (Some(b), Some(a)) if b > 0.0 => Some(100.0 * (b - a) / b),
        _ => None,
    }
}

fn spread(reports: &[&FlightReport]) -> Spread {
    let times: Vec<f64> = reports
        .iter()
        .filter(|r| r.succeeded())
        .filter_map(|r| r.navigation_time_s)
        .collect();
    Spread {
        flights: reports.len(),
        crashes: reports.iter().filter(|r| r.crashed).count(),
        mean_time_s: (!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64),
        min_time_s: times.iter().copied().reduce(f64::min),
        max_time_s: times.iter().copied().reduce(f64::max),
    }
}

pub fn run(args: CompareArgs) -> Result<()> {
    let (course, vehicle) = load(&args.course)?;
    let library = load_library(&args.library)?;
    let scale = args
        .speed_scale
        .unwrap_or_else(|| Mission::default_speed_scale(&course));
    let mission = Mission::plan(&course, &vehicle, scale, &MissionConfig::default())?;
    let closure = closure(&args.closure);
    let run = |seed: Option<u64>| {
        let options = FlightOptions {
            seed,
            ..FlightOptions::default()
        };
        let (b, _) = fly(&mission, &mut BaselinePilot::new(&mission), &options);
        let (a, _) = fly(&mission, &mut AgentPilot::new(&mission, &library, &closure), &options);
        (b, a)
    };
    let (baseline, agent) = run(None);
    let turns = baseline
        .turns
        .iter()
        .zip(&agent.turns)
        .map(|(b, a)| TurnComparison {
            index: b.index,
            confident: a.confident.unwrap_or(false),
            authority: a.authority.clone(),
            baseline_time_s: b.execution_time_s,
            agent_time_s: a.execution_time_s,
            improvement_pct: improvement(b.execution_time_s, a.execution_time_s),
        })
        .collect();
    let seeded: Vec<(u64, FlightReport, FlightReport)> = (1..=args.seeds)
        .map(|s| {
            let (b, a) = run(Some(s));
            (s, b, a)
        })
        .collect();
    let seeds = seeded
        .iter()
        .map(|(s, b, a)| SeedRun {
            seed: *s,
            baseline_time_s: b.navigation_time_s,
            baseline_crash: b.crash_reason.clone(),
            agent_time_s: a.navigation_time_s,
            agent_crash: a.crash_reason.clone(),
            improvement_pct: improvement(b.navigation_time_s, a.navigation_time_s),
        })
        .collect();
    let comparison = Comparison {
        course: course.name.clone(),
        speed_scale: scale,
        improvement_pct: improvement(baseline.navigation_time_s, agent.navigation_time_s),
        baseline_over_seeds: spread(&seeded.iter().map(|(_, b, _)| b).collect::<Vec<_>>()),
        agent_over_seeds: spread(&seeded.iter().map(|(_, _, a)| a).collect::<Vec<_>>()),
        baseline,
        agent,
        turns,
        seeds,
    };
    if args.json {
        return emit_json(&comparison);
    }
    let mut out = String::new();
    let fmt = |v: Option<f64>| v.map_or("     -".to_string(), |v| format!("{v:>6.2}"));
    let outcome = |r: &FlightReport| match (&r.navigation_time_s, &r.crash_reason) {
        (Some(t), None) => format!("{t:.2} s"),
        (_, Some(why)) => format!("CRASHED ({why})"),
        _ => "did not finish".to_string(),
    };
    let _ = writeln!(out, "{} at speed scale {:.3}", comparison.course, scale);
    let _ = writeln!(
        out,
        "baseline {}   agent {}   improvement {}%",
        outcome(&comparison.baseline),
        outcome(&comparison.agent),
        fmt(comparison.improvement_pct).trim()
    );
    let _ = writeln!(out, "turn  confident  authority   base_s  agent_s  improvement_%");
    for t in &comparison.turns {
        let _ = writeln!(
            out,
            "{:>4}  {:>9}  {:>9}  {}  {}  {}",
            t.index,
            t.confident,
            t.authority,
            fmt(t.baseline_time_s),
            fmt(t.agent_time_s),
            fmt(t.improvement_pct)
        );
    }
    if args.seeds > 0 {
        let s = |sp: &Spread| {
            format!(
                "{} crashes of {}, time mean {} min {} max {}",
                sp.crashes,
                sp.flights,
                fmt(sp.mean_time_s).trim(),
                fmt(sp.min_time_s).trim(),
                fmt(sp.max_time_s).trim()
            )
        };
        let _ = writeln!(
            out,
            "over seeds 1..={}: baseline {}; agent {}",
            args.seeds,
            s(&comparison.baseline_over_seeds),
            s(&comparison.agent_over_seeds)
        );
    }
    emit(&out)?;
    Ok(())
}
