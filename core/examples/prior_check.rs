//! How well the flatness prior flies each turn of a course, open loop.
//! `cargo run --release -p swoop-core --example prior_check -- maze`
use swoop_core::course::Course;
use swoop_core::learning::{flatness_profiles, run_episode, EpisodeConfig};
use swoop_core::maneuver::Maneuver;
use swoop_core::mission::{Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let course = Course::load(args.get(1).map_or("maze", |s| s.as_str())).expect("course");
    let mission = Mission::plan(
        &course,
        &Vehicle::fpv250(),
        Mission::default_speed_scale(&course),
        &MissionConfig::default(),
    )
    .unwrap();
    for turn in &mission.turns {
        let m = Maneuver::of_turn(&mission, turn).unwrap();
        let mut line = format!(
            "turn {:>2} {:>7.1} u {:.2} T {:.2}:",
            turn.index, turn.turn_angle_deg, m.state.entry_speed_mps, m.nominal_duration_s
        );
        for speedup in [6.0, 10.0, 15.0] {
            for degree in [2] {
                match flatness_profiles(&m, speedup, degree) {
                    Some(p) => {
                        let e = run_episode(&mission.quad, &m, &p, None, &EpisodeConfig::default());
                        line += &format!(
                            "  a{speedup}: T {:.2} s {:.3} d {:.3}",
                            p.duration_s, e.mean_deviation_m, e.goal_deviation_m
                        );
                    }
                    None => line += "  -",
                }
            }
        }
        println!("{line}");
    }
}
