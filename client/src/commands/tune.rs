//! `swoop tune`: find the baseline's limit speed scale and, with `--write`,
//! store it in the course file so every later run uses it.

use super::load;
use crate::args::TuneArgs;
use crate::course_file::store_baseline_limit;
use crate::output::{emit, emit_json};
use anyhow::Result;
use std::fmt::Write;
use swoop_core::mission::{find_speed_limit, FlightOptions, LimitSearch, Mission, MissionConfig};

pub fn run(args: TuneArgs) -> Result<()> {
    let (course, vehicle) = load(&args.course)?;
    let mission = Mission::plan(&course, &vehicle, 1.0, &MissionConfig::default())?;
    let search = LimitSearch::default();
    let result = find_speed_limit(&mission, &search, &FlightOptions::default())?;
    let found_by = format!(
        "swoop tune --course {} --write: geometric scan from {} by x{} until the first failure, then {} bisections; \
         a scale succeeds if all these flights complete without a crash: {}; first failure at {:.4}",
        course.name,
        search.start_scale,
        search.growth,
        search.bisections,
        search.describe(),
        result.first_failure_scale
    );
    if args.write {
        let path = store_baseline_limit(&args.course.course, result.speed_scale, &found_by)?;
        eprintln!(
            "stored baseline speed scale {} in {}",
            result.speed_scale,
            path.display()
        );
    }
    if args.json {
        emit_json(&result)?;
    } else {
        let mut out = String::new();
        for t in &result.trials {
            let outcome = match (&t.navigation_time_s, &t.crash_reason) {
                (Some(nav), _) if t.succeeded => format!("completed in {nav:.2} s"),
                (_, Some(why)) => format!("crashed: {why}"),
                _ => "did not reach the goal".to_string(),
            };
            let _ = writeln!(out, "scale {:>7.4}  {outcome}", t.speed_scale);
        }
        let _ = writeln!(
            out,
            "{}: baseline limit speed scale {} (first failure at {:.4})",
            course.name, result.speed_scale, result.first_failure_scale
        );
        emit(&out)?;
    }
    Ok(())
}
