//! `swoop fleet` against a real server holding a maze library that `swoop
//! train` learned: vehicles on a clock, outcomes reported and counted once,
//! a server that stops mid-run, a server that answers too late. Wall-clock
//! figures (overruns, latencies) are printed, never asserted.

mod support;

use std::time::Duration;
use support::svg::{assert_well_formed_svg, texts};
use support::{assert_one_line_error, json, proxy, server_with_maze, swoop};
use swoop_proto::v1 as pb;

fn fleet(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["fleet", "--course", "maze", "--json"];
    all.extend_from_slice(args);
    let v = json(&swoop(&all));
    eprintln!(
        "fleet {args:?}: cycles {} overruns {} deadline misses {} lookups {} latency {} errors {}",
        v["cycles"], v["cycle_overruns"], v["deadline_misses"], v["lookups"], v["lookup_latency_ms"], v["errors"]
    );
    v
}

fn count(v: &serde_json::Value, key: &str) -> u64 {
    v[key].as_u64().unwrap_or_else(|| panic!("{key} missing: {v}"))
}

#[test]
fn twenty_vehicles_fly_the_maze_in_real_time_and_each_outcome_counts_once() {
    let server = server_with_maze();
    let before = server.stats().total_visits;
    let plots = tempfile::tempdir().unwrap();
    let v = fleet(&[
        "--vehicles",
        "20",
        "--server",
        &server.url,
        "--time-scale",
        "1",
        "--report-outcomes",
        "--plot",
        plots.path().to_str().unwrap(),
    ]);
    for key in [
        "vehicles",
        "flights",
        "completed",
        "crashed",
        "cycle_overruns",
        "deadline_misses",
        "lookups",
        "lookup_latency_ms",
        "errors",
        "outcomes_reported",
        "navigation_time_s",
        "primitive_turns",
    ] {
        assert!(v.get(key).is_some(), "{key} missing: {v}");
    }
    assert_eq!((count(&v, "vehicles"), count(&v, "flights")), (20, 20), "{v}");
    assert_eq!(count(&v, "completed"), 20, "{v}");
    assert_eq!(count(&v, "crashed"), 0, "{v}");
    assert!(count(&v, "lookups") > 0, "{v}");
    let lookup_errors: u64 = v["errors"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(kind, _)| kind.starts_with("lookup.") && *kind != "lookup.deadline")
        .map(|(_, n)| n.as_u64().unwrap())
        .sum();
    assert_eq!(lookup_errors, 0, "lookups must succeed: {v}");
    assert!(count(&v, "primitive_turns") > 0, "the agent flew no primitive: {v}");
    let mean = v["navigation_time_s"]["mean"].as_f64().unwrap();
    assert!(v["navigation_time_s"]["min"].as_f64().unwrap() <= mean);

    // Every report sent was counted once, and the library's visits grew by exactly that.
    let outcomes = v["outcomes"].as_array().unwrap();
    assert!(!outcomes.is_empty(), "{v}");
    assert_eq!(count(&v, "outcomes_reported") as usize, outcomes.len(), "{v}");
    assert_eq!(count(&v, "outcomes_counted") as usize, outcomes.len(), "{v}");
    let after = server.stats().total_visits;
    assert_eq!(after, before + outcomes.len() as u64);

    // A duplicate of one report (a vehicle's retry) is answered, not counted.
    let o = &outcomes[0];
    let m = &o["measure"];
    let again = server.report_outcome(pb::ReportOutcomeRequest {
        primitive_id: o["primitive_id"].as_i64().unwrap(),
        reward: o["reward"].as_f64().unwrap(),
        measure: Some(pb::OutcomeMeasure {
            time_s: m["time_s"].as_f64().unwrap(),
            mean_deviation_m: m["mean_deviation_m"].as_f64().unwrap(),
            goal_deviation_m: m["goal_deviation_m"].as_f64().unwrap(),
            crashed: m["crashed"].as_bool().unwrap(),
        }),
        key: Some(pb::OutcomeKey {
            vehicle_id: o["vehicle_id"].as_str().unwrap().into(),
            flight_id: o["flight_id"].as_str().unwrap().into(),
            turn: o["turn"].as_u64().unwrap() as u32,
        }),
    });
    assert!(!again, "a duplicated report must not count");
    assert_eq!(server.stats().total_visits, after);

    // The fleet's plot.
    let svg = std::fs::read_to_string(plots.path().join("maze-fleet.svg")).unwrap();
    assert_well_formed_svg(&svg);
    let words = texts(&svg);
    for needle in [
        "Fleet of 20 on maze",
        "Navigation time per vehicle",
        "navigation time (s)",
        "Lookup latency (as the vehicle measured it)",
        "latency (ms)",
        "vehicle mean",
    ] {
        assert!(words.iter().any(|w| w.contains(needle)), "{needle:?} not in the plot");
    }
}

#[test]
fn a_server_stopped_mid_run_leaves_every_turn_after_it_to_the_baseline() {
    let mut server = server_with_maze();
    let url = server.url.clone();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_swoop"))
        .args([
            "fleet",
            "--course",
            "maze",
            "--json",
            "--vehicles",
            "4",
            "--server",
            &url,
        ])
        .env_remove("SWOOP_SERVER")
        .env_remove("SWOOP_API_KEY")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The maze takes over 20 s: stop the server a few seconds in.
    std::thread::sleep(Duration::from_secs(6));
    server.stop();
    let out = child.wait_with_output().unwrap();
    let v = json(&out);
    eprintln!("after the stop: {}", v["errors"]);
    assert_eq!((count(&v, "flights"), count(&v, "completed")), (4, 4), "{v}");
    let failed: u64 = v["errors"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(kind, _)| kind.starts_with("lookup."))
        .map(|(_, n)| n.as_u64().unwrap())
        .sum();
    assert!(failed > 0, "the lookups after the stop must be counted as failed: {v}");
    assert!(count(&v, "lookups") >= failed, "{v}");
}

#[test]
fn lookups_answered_after_their_deadline_leave_every_turn_to_the_baseline() {
    let server = server_with_maze();
    let upstream = server.url.trim_start_matches("http://").to_string();
    let late = proxy::delaying(&server.runtime, upstream, Duration::from_millis(60));
    let v = fleet(&[
        "--vehicles",
        "3",
        "--server",
        &late,
        "--time-scale",
        "2",
        "--lookup-deadline-ms",
        "10",
    ]);
    assert_eq!(count(&v, "completed"), 3, "{v}");
    assert_eq!(count(&v, "primitive_turns"), 0, "no late answer may fly a turn: {v}");
    let lookups = count(&v, "lookups");
    assert!(lookups > 0, "{v}");
    assert_eq!(v["errors"]["lookup.deadline"].as_u64(), Some(lookups), "{v}");
    assert!(count(&v, "deadline_misses") >= lookups, "{v}");
    // The loop ran every cycle of the flights (overruns are printed above).
    assert!(count(&v, "cycles") > 3 * 1000, "{v}");
}

#[test]
fn bad_fleet_arguments_are_one_line_errors() {
    for (args, needle) in [
        (vec!["--course", "maze", "--vehicles", "0"], "--vehicles"),
        (
            vec!["--course", "maze", "--vehicles", "2", "--time-scale", "0"],
            "--time-scale",
        ),
        (
            vec!["--course", "maze", "--vehicles", "2", "--time-scale", "5000"],
            "--time-scale",
        ),
        (
            vec!["--course", "maze", "--vehicles", "2", "--lookup-deadline-ms", "-1"],
            "--lookup-deadline-ms",
        ),
        (vec!["--course", "nowhere", "--vehicles", "2"], "nowhere"),
    ] {
        let mut all = vec!["fleet", "--server", "http://127.0.0.1:9"];
        all.extend(args);
        let out = swoop(&all);
        let err = support::stderr(&out);
        assert!(!out.status.success(), "{all:?} succeeded");
        assert!(err.contains(needle), "{needle:?} not in: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = swoop(&[
        "fleet",
        "--course",
        "maze",
        "--vehicles",
        "2",
        "--server",
        &support::dead_url(),
    ]);
    assert_one_line_error(&out, "vehicle v000");
}
