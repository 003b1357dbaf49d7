//! The human-readable summary of a flight.

use std::fmt::Write;
use swoop_core::mission::FlightReport;

pub fn flight_summary(r: &FlightReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} · {} · speed scale {:.3}{}",
        r.course,
        r.controller,
        r.speed_scale,
        r.seed.map(|s| format!(" · disturbance seed {s}")).unwrap_or_default()
    );
    match (&r.navigation_time_s, &r.crash_reason) {
        (Some(t), None) => {
            let _ = writeln!(
                out,
                "completed in {t:.2} s (nominal trajectory {:.2} s), no crash",
                r.nominal_time_s
            );
        }
        (_, Some(why)) => {
            let _ = writeln!(out, "CRASHED: {why}");
        }
        (None, None) => {
            let _ = writeln!(out, "did not reach the goal within the time limit");
        }
    }
    let _ = writeln!(
        out,
        "path {:.1} m · max speed {:.2} m/s · deviation from path mean {:.3} m, max {:.3} m",
        r.path_length_m, r.max_speed_mps, r.mean_deviation_m, r.max_deviation_m
    );
    if r.turns.is_empty() {
        return out;
    }
    let _ = writeln!(
        out,
        "turn  entry_s  time_s  angle_deg  dz_m  entry_mps  authority  confident"
    );
    for t in &r.turns {
        let fmt = |v: Option<f64>| v.map_or("     -".to_string(), |v| format!("{v:>6.2}"));
        let _ = writeln!(
            out,
            "{:>4}  {:>7}  {:>6}  {:>9.1}  {:>4.1}  {:>9.2}  {:>9}  {}",
            t.index,
            fmt(t.entry_time_s),
            fmt(t.execution_time_s),
            t.turn_angle_deg,
            t.altitude_change_m,
            t.nominal_entry_speed_mps,
            t.authority,
            match (&t.confident, t.decision.as_ref().and_then(|d| d.veto.as_ref())) {
                (Some(true), Some(veto)) => format!("yes, vetoed: {veto}"),
                (Some(true), None) => "yes".to_string(),
                (Some(false), _) => "no".to_string(),
                (None, _) => "-".to_string(),
            }
        );
    }
    out
}
