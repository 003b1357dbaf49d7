//! What the learned primitives really do in flight, measured as the fleet
//! reports it (T, σ, δ of each turn a primitive flew), against the learned Q:
//! `cargo run --release -p swoop-core --example flown_outcomes -- LIBRARY [course] [seeds] [feedback]`
//! flies the nominal flight (seed 0 in the table) and disturbance seeds 1..=seeds,
//! with `feedback` the primitives flown with feedback (`AgentConfig::primitive_feedback`).
use std::path::Path;
use swoop_core::agent::{AgentConfig, AgentPilot};
use swoop_core::course::Course;
use swoop_core::learning::{EpisodeMeasure, RewardSpec};
use swoop_core::library::{Closure, Library};
use swoop_core::mission::{fly, FlightOptions, Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

fn main() {
    let mut args = std::env::args().skip(1);
    let library = Library::load(Path::new(&args.next().expect("a library file"))).expect("a library");
    let name = args.next().unwrap_or_else(|| "maze".into());
    let seeds: u64 = args.next().and_then(|v| v.parse().ok()).unwrap_or(5);
    let config = AgentConfig {
        primitive_feedback: args.next().as_deref() == Some("feedback"),
        ..AgentConfig::default()
    };
    let course = Course::load(&name).expect("a course");
    let m = Mission::plan(
        &course,
        &Vehicle::fpv250(),
        Mission::default_speed_scale(&course),
        &MissionConfig::default(),
    )
    .expect("a plan");
    let spec = RewardSpec::default();
    println!("seed turn label T_s sigma_m delta_m reward q visits");
    let (mut n, mut punished, mut crashed) = (0, 0, 0);
    let mut times = Vec::new();
    for seed in 0..=seeds {
        let options = FlightOptions {
            seed: (seed > 0).then_some(seed),
            ..FlightOptions::default()
        };
        let mut pilot = AgentPilot::with_config(&m, &library, &Closure::default(), config);
        let (report, _) = fly(&m, &mut pilot, &options);
        crashed += usize::from(report.crashed);
        times.extend(report.navigation_time_s);
        for o in pilot.take_outcomes() {
            let d = report.turns[o.turn]
                .decision
                .clone()
                .unwrap_or_else(swoop_core::decision::Decision::not_confident);
            let measure = EpisodeMeasure {
                time_s: o.time_s,
                mean_deviation_m: o.mean_deviation_m,
                goal_deviation_m: o.goal_deviation_m,
                crashed: false,
            };
            let reward = spec.reward(&measure).total;
            n += 1;
            punished += usize::from(reward < 0.0);
            println!(
                "{seed} {} {:?} {:.3} {:.4} {:.4} {reward:.2} {:.2} {}",
                o.turn,
                d.maneuver_label.unwrap_or_default(),
                o.time_s,
                o.mean_deviation_m,
                o.goal_deviation_m,
                d.q.unwrap_or(f64::NAN),
                d.visits.unwrap_or(0)
            );
        }
    }
    println!("{punished} of {n} primitive turns outside Table II's bounds; {crashed} of {} flights crashed, navigation time mean {:.3} s", seeds + 1, times.iter().sum::<f64>() / times.len().max(1) as f64);
}
