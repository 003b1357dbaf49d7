//! `swoop fleet`: N vehicles flying a course at once against a server, on a
//! clock; then the report (text or `--json`) and, with `--plot`, a figure.

use super::{closure, load};
use crate::args::FleetArgs;
use crate::fleet::{fly_fleet, report, vehicle_id, FleetConfig};
use crate::output::{emit, emit_json};
use crate::plot::{self, fleet_figure, VehicleTimes};
use crate::remote;
use anyhow::Result;
use std::time::Duration;
use swoop_core::agent::AgentConfig;
use swoop_core::mission::{Mission, MissionConfig};

pub fn run(args: FleetArgs) -> Result<()> {
    let (course, vehicle) = load(&args.course)?;
    let scale = args
        .speed_scale
        .unwrap_or_else(|| Mission::default_speed_scale(&course));
    let mission = Mission::plan(&course, &vehicle, scale, &MissionConfig::default())?;
    let workers = args.workers.map_or_else(
        || std::thread::available_parallelism().map_or(2, |n| n.get()),
        |w| w as usize,
    );
    let config = FleetConfig {
        vehicles: args.vehicles as usize,
        flights_per_vehicle: args.flights_per_vehicle as usize,
        time_scale: args.time_scale,
        seed: args.seed,
        report_outcomes: args.report_outcomes,
        lookup_deadline: Duration::from_secs_f64(args.lookup_deadline_ms / 1e3),
        lead_s: args.lead_s,
        workers,
        closure: closure(&args.closure),
        // The workers run many vehicles' rollouts at once: one thread each.
        agent: AgentConfig {
            parallel_rollouts: false,
            ahead_entry_tolerance_m: args.entry_tolerance_m,
            ahead_entry_tolerance_mps: args.entry_tolerance_mps,
            ..args.agent.config()
        },
    };
    let runtime = remote::runtime()?;
    let run = fly_fleet(&mission, &args.server, &runtime, &config)?;
    if let Some(dir) = &args.plot {
        let ids: Vec<String> = (0..config.vehicles).map(vehicle_id).collect();
        let vehicles: Vec<VehicleTimes<'_>> = run
            .report
            .per_vehicle
            .iter()
            .zip(&ids)
            .map(|(v, id)| VehicleTimes {
                vehicle: id,
                times_s: &v.navigation_time_s,
            })
            .collect();
        let title = format!(
            "Fleet of {} on {} at time scale {}: {} flights, {} crashed",
            config.vehicles, mission.course.name, config.time_scale, run.report.flights, run.report.crashed
        );
        let path = plot::write(
            dir,
            &format!("{}-fleet.svg", mission.course.name),
            &fleet_figure(&title, &vehicles, &run.latencies_ms),
        )?;
        eprintln!("swoop: plot written to {}", path.display());
    }
    if args.json {
        emit_json(&run.report)
    } else {
        Ok(emit(&report::render(&run.report))?)
    }
}
