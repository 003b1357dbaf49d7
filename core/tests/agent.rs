//! The agent in a course: with nothing learned it is the baseline, and a
//! primitive that would hit a wall is vetoed before it gets authority.

use swoop_core::agent::AgentPilot;
use swoop_core::course::Course;
use swoop_core::learning::{course_turns, ActionRecord, LearnedManeuver};
use swoop_core::library::{Closure, Library};
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, Mission, MissionConfig};
use swoop_core::primitive::{Primitive, Profile};
use swoop_core::vehicle::Vehicle;

fn maze() -> Mission {
    let course = Course::load("maze").unwrap();
    Mission::plan(
        &course,
        &Vehicle::fpv250(),
        Mission::default_speed_scale(&course),
        &MissionConfig::default(),
    )
    .unwrap()
}

#[test]
fn with_an_empty_library_the_agent_flies_exactly_the_baseline() {
    let m = maze();
    let options = FlightOptions::default();
    let (base, _) = fly(&m, &mut BaselinePilot::new(&m), &options);
    let empty = Library::default();
    let (agent, _) = fly(&m, &mut AgentPilot::new(&m, &empty, &Closure::default()), &options);
    assert_eq!(agent.navigation_time_s, base.navigation_time_s);
    assert_eq!(agent.mean_deviation_m, base.mean_deviation_m);
    assert!(agent
        .turns
        .iter()
        .all(|t| t.confident == Some(false) && t.authority == "geometric"));
}

#[test]
fn a_confident_primitive_that_would_crash_is_vetoed_and_the_flight_is_safe() {
    let m = maze();
    // Every turn "learned" with a primitive that ignores it: fly level and
    // straight for most of the turn's nominal time. Q is positive, so the
    // switch is confident; the rollout must see it run into the maze.
    let library = Library {
        maneuvers: course_turns(&m)
            .into_iter()
            .map(|(label, man)| LearnedManeuver {
                label,
                state: man.state.clone(),
                nominal_duration_s: man.nominal_duration_s,
                actions: vec![ActionRecord {
                    primitive: Primitive {
                        duration_s: 0.9 * man.nominal_duration_s,
                        roll_rad: Profile(vec![0.0, 0.0]),
                        pitch_rad: Profile(vec![0.0, 0.0]),
                        yaw_rate_radps: Profile(vec![0.0, 0.0]),
                    },
                    q: 1.0,
                    visits: 1,
                }],
            })
            .collect(),
    };
    let (report, _) = fly(
        &m,
        &mut AgentPilot::new(&m, &library, &Closure::default()),
        &FlightOptions::default(),
    );
    assert!(report.succeeded(), "{:?}", report.crash_reason);
    let vetoed = report
        .turns
        .iter()
        .filter(|t| t.confident == Some(true) && t.decision.as_ref().is_some_and(|d| d.veto.is_some()))
        .count();
    assert!(vetoed >= 4, "only {vetoed} vetoes");
    assert!(report
        .turns
        .iter()
        .filter(|t| t.turn_angle_deg.abs() >= 90.0)
        .all(|t| t.authority == "geometric"));
}
