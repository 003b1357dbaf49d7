//! Learn every turn of a course and print what the best primitive achieves.
//! `cargo run --release -p swoop-core --example learn_turns -- maze [iterations]`

use swoop_core::course::Course;
use swoop_core::learning::{learn_maneuver, run_episode, LearningConfig};
use swoop_core::mission::{Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let course = Course::load(args.get(1).map_or("maze", |s| s.as_str())).expect("course");
    let iterations = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let scale = Mission::default_speed_scale(&course);
    let mission = Mission::plan(&course, &Vehicle::fpv250(), scale, &MissionConfig::default()).expect("plan");
    let config = LearningConfig {
        iterations,
        ..LearningConfig::default()
    };
    let t0 = std::time::Instant::now();
    for (turn, (_, m)) in mission.turns.iter().zip(swoop_core::learning::course_turns(&mission)) {
        let entry_offset = m.entry.map_or(0.0, |e| e.position_m.norm());
        let learned = learn_maneuver(&mission.quad, &m, &format!("turn {}", turn.index), &config, 7);
        let best = learned.best().map(|b| &learned.actions[b]).unwrap();
        let check = run_episode(&mission.quad, &m, &best.primitive, None, &config.episode);
        let positive = learned.actions.iter().filter(|a| a.q > 0.0).count();
        println!(
            "turn {:>2} off {:.2} angle {:>7.1} u {:.2}  nominal {:.3} s  best T {:.3} s ({:+.0}%) q {:.3} n {} sigma {:.3} delta {:.3}  positive {}/{}",
            turn.index, entry_offset, turn.turn_angle_deg, m.state.entry_speed_mps, m.nominal_duration_s, best.primitive.duration_s,
            100.0 * (best.primitive.duration_s / m.nominal_duration_s - 1.0), best.q, best.visits,
            check.mean_deviation_m, check.goal_deviation_m, positive, learned.actions.len()
        );
    }
    println!("{:?}", t0.elapsed());
}
