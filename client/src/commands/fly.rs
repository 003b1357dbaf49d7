//! `swoop fly`: one flight of one controller over one course.

use super::primitives::Primitives;
use super::{closure, load};
use crate::args::{Controller, FlyArgs};
use crate::output::{emit, emit_json};
use crate::plot::{self, flight_figure, Flown};
use crate::summary::flight_summary;
use anyhow::{Context, Result};
use std::io::{BufWriter, Write};
use swoop_core::agent::AgentPilot;
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, Mission, MissionConfig, TraceRow};

pub fn run(args: FlyArgs) -> Result<()> {
    let (course, vehicle) = load(&args.course)?;
    let speed_scale = args
        .speed_scale
        .unwrap_or_else(|| Mission::default_speed_scale(&course));
    // Open the trace file before flying so a bad path fails fast.
    let trace_file = match &args.trace {
        Some(path) => {
            Some(std::fs::File::create(path).with_context(|| format!("cannot create trace file {}", path.display()))?)
        }
        None => None,
    };
    let primitives = match args.controller {
        Controller::Agent => Some(Primitives::open(&args.library, &args.server, "--controller agent")?),
        Controller::Baseline => None,
    };
    let mission = Mission::plan(&course, &vehicle, speed_scale, &MissionConfig::default())?;
    let options = FlightOptions {
        seed: args.seed,
        record_trace: trace_file.is_some() || args.plot.is_some(),
        ..FlightOptions::default()
    };
    let (report, trace) = match &primitives {
        Some(primitives) => fly(
            &mission,
            &mut AgentPilot::with_config(
                &mission,
                primitives.source(),
                &closure(&args.closure),
                args.agent.config(),
            ),
            &options,
        ),
        None => fly(&mission, &mut BaselinePilot::new(&mission), &options),
    };
    if let (Some(file), Some(path)) = (trace_file, &args.trace) {
        write_trace(file, &trace).with_context(|| format!("writing trace file {}", path.display()))?;
    }
    if let Some(dir) = &args.plot {
        let flown = Flown {
            label: &report.controller,
            color: "#2b6cb0",
            report: &report,
            trace: &trace,
        };
        let name = format!("{}-{}.svg", mission.course.name, report.controller);
        let path = plot::write(dir, &name, &flight_figure(&mission, &[flown]))?;
        eprintln!("swoop: plot written to {}", path.display());
    }
    if args.json {
        emit_json(&report)?;
    } else {
        emit(&flight_summary(&report))?;
    }
    primitives.as_ref().map_or(Ok(()), Primitives::check)
}

fn write_trace(file: std::fs::File, rows: &[TraceRow]) -> std::io::Result<()> {
    let mut out = BufWriter::new(file);
    writeln!(out, "{}", TraceRow::CSV_HEADER)?;
    for row in rows {
        writeln!(out, "{}", row.csv_line())?;
    }
    out.flush()
}
