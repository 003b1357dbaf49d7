//! `swoop compare`: baseline and agent on the same nominal path and speed
//! scale, nominal and over disturbance seeds. The flying and the printing
//! take any `PrimitiveSource`, so a local file, a server and `demo` compare
//! the same way.

use super::primitives::Primitives;
use super::{closure, load};
use crate::args::CompareArgs;
use crate::output::{emit, emit_json};
use crate::plot::{self, flight_figure, Flown};
use anyhow::{Context, Result};
use serde::Serialize;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use swoop_core::agent::{AgentConfig, AgentPilot};
use swoop_core::library::{Closure, PrimitiveSource};
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, FlightReport, Mission, MissionConfig, TraceRow};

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
pub struct Comparison {
    course: String,
    speed_scale: f64,
    baseline: FlightReport,
    agent: FlightReport,
    improvement_pct: Option<f64>,
    turns: Vec<TurnComparison>,
    seeds: Vec<SeedRun>,
    baseline_over_seeds: Spread,
    agent_over_seeds: Spread,
    /// The nominal flights' traces (baseline, agent), kept when asked for.
    #[serde(skip)]
    traces: Option<(Vec<TraceRow>, Vec<TraceRow>)>,
}

impl Comparison {
    /// Draw the nominal flights (Figs 4–5) into `dir`; needs the traces.
    pub fn plot(&self, mission: &Mission, dir: &Path) -> Result<PathBuf> {
        let (baseline, agent) = self
            .traces
            .as_ref()
            .context("the comparison was flown without traces")?;
        let flights = [
            Flown {
                label: "baseline",
                color: "#555555",
                report: &self.baseline,
                trace: baseline,
            },
            Flown {
                label: "agent",
                color: "#2b6cb0",
                report: &self.agent,
                trace: agent,
            },
        ];
        plot::write(
            dir,
            &format!("{}-compare.svg", mission.course.name),
            &flight_figure(mission, &flights),
        )
    }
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
    let primitives = Primitives::open(&args.library, &args.server, "compare")?;
    let scale = args
        .speed_scale
        .unwrap_or_else(|| Mission::default_speed_scale(&course));
    let mission = Mission::plan(&course, &vehicle, scale, &MissionConfig::default())?;
    let comparison = compare(
        &mission,
        primitives.source(),
        &closure(&args.closure),
        args.agent.config(),
        args.seeds,
        args.plot.is_some(),
    );
    if let Some(dir) = &args.plot {
        let path = comparison.plot(&mission, dir)?;
        eprintln!("swoop: plot written to {}", path.display());
    }
    if args.json {
        emit_json(&comparison)?;
    } else {
        emit(&render(&comparison))?;
    }
    primitives.check()
}

/// Fly baseline and agent (with `source`) nominally and over seeds
/// 1..=`seeds`; `keep_traces` keeps the nominal flights' traces for a plot.
pub fn compare(
    mission: &Mission,
    source: &dyn PrimitiveSource,
    closure: &Closure,
    agent: AgentConfig,
    seeds: u64,
    keep_traces: bool,
) -> Comparison {
    let run_traced = |seed: Option<u64>, record_trace: bool| {
        let options = FlightOptions {
            seed,
            record_trace,
            ..FlightOptions::default()
        };
        let b = fly(mission, &mut BaselinePilot::new(mission), &options);
        let a = fly(
            mission,
            &mut AgentPilot::with_config(mission, source, closure, agent),
            &options,
        );
        (b, a)
    };
    let run = |seed: Option<u64>| {
        let ((b, _), (a, _)) = run_traced(seed, false);
        (b, a)
    };
    let ((baseline, baseline_trace), (agent, agent_trace)) = run_traced(None, keep_traces);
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
    let seeded: Vec<(u64, FlightReport, FlightReport)> = (1..=seeds)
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
    Comparison {
        course: mission.course.name.clone(),
        speed_scale: mission.speed_scale,
        improvement_pct: improvement(baseline.navigation_time_s, agent.navigation_time_s),
        baseline_over_seeds: spread(&seeded.iter().map(|(_, b, _)| b).collect::<Vec<_>>()),
        agent_over_seeds: spread(&seeded.iter().map(|(_, _, a)| a).collect::<Vec<_>>()),
        baseline,
        agent,
        turns,
        seeds,
        traces: keep_traces.then_some((baseline_trace, agent_trace)),
    }
}

/// The readable comparison: totals, one line per turn, the seeds' spread.
pub fn render(comparison: &Comparison) -> String {
    let mut out = String::new();
    let fmt = |v: Option<f64>| v.map_or("     -".to_string(), |v| format!("{v:>6.2}"));
    let outcome = |r: &FlightReport| match (&r.navigation_time_s, &r.crash_reason) {
        (Some(t), None) => format!("{t:.2} s"),
        (_, Some(why)) => format!("CRASHED ({why})"),
        _ => "did not finish".to_string(),
    };
    let _ = writeln!(
        out,
        "{} at speed scale {:.3}",
        comparison.course, comparison.speed_scale
    );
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
    if !comparison.seeds.is_empty() {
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
            comparison.seeds.len(),
            s(&comparison.baseline_over_seeds),
            s(&comparison.agent_over_seeds)
        );
    }
    out
}
