//! Train a course's turns, then fly baseline and agent on it.
//! `cargo run --release -p swoop-core --example compare_course -- maze [seeds]`
use swoop_core::agent::AgentPilot;
use swoop_core::course::Course;
use swoop_core::learning::{train_all, LearningConfig};
use swoop_core::library::Closure;
use swoop_core::maneuver::Maneuver;
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let course = Course::load(args.get(1).map_or("maze", |s| s.as_str())).unwrap();
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let mission = Mission::plan(
        &course,
        &Vehicle::fpv250(),
        Mission::default_speed_scale(&course),
        &MissionConfig::default(),
    )
    .unwrap();
    let ms: Vec<(String, Maneuver)> = mission
        .turns
        .iter()
        .map(|t| (format!("turn {}", t.index), Maneuver::of_turn(&mission, t).unwrap()))
        .collect();
    let t0 = std::time::Instant::now();
    let lib = train_all(&mission.quad, &ms, &LearningConfig::default(), 1, 2, &|_| {});
    println!("trained {} maneuvers in {:?}", ms.len(), t0.elapsed());
    for seed in std::iter::once(None).chain((1..=seeds).map(Some)) {
        let opts = FlightOptions {
            seed,
            ..FlightOptions::default()
        };
        let (b, _) = fly(&mission, &mut BaselinePilot::new(&mission), &opts);
        let mut agent = AgentPilot::new(&mission, &lib, &Closure::default());
        let (a, trace) = fly(
            &mission,
            &mut agent,
            &FlightOptions {
                record_trace: seed.is_none(),
                ..opts.clone()
            },
        );
        if seed.is_none() {
            let mut last = None;
            for r in trace.iter().step_by(20) {
                if r.t_s > 0.9 && r.t_s < 3.6 {
                    if last != Some(r.authority) || (r.t_s * 1000.0) as usize % 100 == 0 {
                        println!(
                            "    t {:.2} {:?} pos ({:.2},{:.2},{:.2}) ref ({:.2},{:.2},{:.2}) dev {:.3}",
                            r.t_s,
                            r.authority,
                            r.state.position_m.x,
                            r.state.position_m.y,
                            r.state.position_m.z,
                            r.reference_m.x,
                            r.reference_m.y,
                            r.reference_m.z,
                            r.deviation_m
                        );
                    }
                    last = Some(r.authority);
                }
            }
        }
        println!(
            "seed {:?}: baseline {:?} crash {:?} | agent {:?} crash {:?} dev {:.3}/{:.3}",
            seed,
            b.navigation_time_s,
            b.crash_reason,
            a.navigation_time_s,
            a.crash_reason,
            a.mean_deviation_m,
            a.max_deviation_m
        );
        if seed.is_none() {
            for (tb, ta) in b.turns.iter().zip(&a.turns) {
                println!(
                    "  turn {:>2} {:>7.1} confident {:?} base {:?} agent {:?}",
                    tb.index,
                    tb.turn_angle_deg,
                    ta.confident,
                    tb.execution_time_s.map(|x| (x * 1000.0).round() / 1000.0),
                    ta.execution_time_s.map(|x| (x * 1000.0).round() / 1000.0)
                );
            }
        }
    }
}

#[allow(dead_code)]
fn unused() {}
