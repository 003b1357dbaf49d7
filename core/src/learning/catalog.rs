//! Training sets: the turns of a course, or the standard catalog of synthetic
//! turns (turn angle × side × altitude change × entry speed, 72 maneuvers —
//! the paper learned 60–70).

use crate::course::{Course, Gate};
use crate::geometry::Aabb;
use crate::maneuver::Maneuver;
use crate::mission::{fly, BaselinePilot, FlightOptions, Mission, MissionConfig, MissionError};
use crate::vehicle::Vehicle;
use nalgebra::Vector3;

/// The turns of `mission` as labelled maneuvers, each entered as the
/// baseline really enters it: one nominal baseline flight records the
/// vehicle's state as it passes every turn's entry point. That is the state
/// (eq 8: "the state of the quadcopter right before the maneuver") the agent
/// will meet, since it flies the same controller up to the turn.
pub fn course_turns(mission: &Mission) -> Vec<(String, Maneuver)> {
    let options = FlightOptions {
        record_trace: true,
        ..FlightOptions::default()
    };
    let (report, trace) = fly(mission, &mut BaselinePilot::new(mission), &options);
    mission
        .turns
        .iter()
        .zip(&report.turns)
        .filter_map(|(t, seen)| {
            let m = Maneuver::of_turn(mission, t)?;
            let m = match seen
                .entry_time_s
                .and_then(|at| trace.iter().find(|row| row.t_s >= at - 1e-9))
            {
                Some(row) => m.entered_as(&row.state),
                None => m,
            };
            Some((format!("{} turn {}", mission.course.name, t.index), m))
        })
        .collect()
}

pub const CATALOG_ANGLES_DEG: [f64; 6] = [30.0, 60.0, 90.0, 120.0, 150.0, 170.0];
pub const CATALOG_ALTITUDE_CHANGES_M: [f64; 3] = [-1.0, 0.0, 1.0];
pub const CATALOG_ENTRY_SPEEDS_MPS: [f64; 2] = [1.5, 3.0];

/// One synthetic turn: a 4 m leg, a corner, a 4 m leg, in open space,
/// planned like a course and flown at the speed scale that enters the turn
/// at `entry_speed_mps`.
pub fn synthetic_turn(
    vehicle: &Vehicle,
    angle_deg: f64,
    altitude_change_m: f64,
    entry_speed_mps: f64,
) -> Result<Option<Maneuver>, MissionError> {
    let a = angle_deg.to_radians();
    let start = Vector3::new(6.0, 10.0, 3.0 - altitude_change_m / 2.0);
    let corner = start + Vector3::new(4.0, 0.0, altitude_change_m / 2.0);
    let goal = corner + Vector3::new(4.0 * a.cos(), 4.0 * a.sin(), altitude_change_m / 2.0);
    let course = Course {
        name: format!("catalog {angle_deg:+.0}° {altitude_change_m:+.1} m"),
        description: String::new(),
        bounds: Aabb::new(Vector3::zeros(), Vector3::new(16.0, 20.0, 6.0)),
        start,
        goal,
        gates: vec![Gate {
            position: corner,
            direction: None,
            frame: None,
        }],
        obstacles: Vec::new(),
        grid_resolution_m: 0.2,
        baseline: None,
    };
    let unit = Mission::plan(&course, vehicle, 1.0, &MissionConfig::default())?;
    let Some(turn) = unit.turns.iter().min_by(|x, y| {
        (x.corner_m - corner)
            .norm()
            .partial_cmp(&(y.corner_m - corner).norm())
            .expect("finite corners")
    }) else {
        return Ok(None);
    };
    let u1 = unit.plan.trajectory.sample(turn.entry_ref_time_s).vel.norm();
    if u1 <= 1e-6 {
        return Ok(None);
    }
    let mission = unit.at_speed_scale(entry_speed_mps / u1)?;
    let turn = mission.turns.iter().find(|t| (t.corner_m - corner).norm() < 0.5);
    Ok(turn.and_then(|t| Maneuver::of_turn(&mission, t)))
}

/// The standard catalog: 6 angles × left/right × 3 altitude changes × 2 entry speeds.
pub fn standard_catalog(vehicle: &Vehicle) -> Result<Vec<(String, Maneuver)>, MissionError> {
    let mut out = Vec::new();
    for angle in CATALOG_ANGLES_DEG {
        for side in [1.0, -1.0] {
            for dz in CATALOG_ALTITUDE_CHANGES_M {
                for u in CATALOG_ENTRY_SPEEDS_MPS {
                    if let Some(m) = synthetic_turn(vehicle, side * angle, dz, u)? {
                        out.push((format!("catalog {:+.0}deg {dz:+.0}m {u:.1}mps", side * angle), m));
                    }
                }
            }
        }
    }
    Ok(out)
}
