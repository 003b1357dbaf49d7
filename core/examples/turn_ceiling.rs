//! How much the turns alone could give, whatever the switch and the rollout
//! decide: for each training seed, every turn flown by the fastest
//! positive-Q primitive course training found for it (over all the entry
//! states it learned for that turn, however few visits back the Q), against
//! the baseline's own time in that turn (nominal flight). Also with only the
//! primitives visited at least 10 times (a Q that is more than one lucky
//! episode), and the best single turn's speed-up.
//!
//! `cargo run --release -p swoop-core --example turn_ceiling -- racing`
//! (`SEEDS`: training seeds 0..SEEDS, 6 by default; `SPAN`: the turn span before and after
//! the corner, m; `FB=1` / `FB=0`: the training episodes fly primitives with feedback / open loop;
//! unset: the default).
use swoop_core::course::Course;
use swoop_core::learning::{train_course, LearningConfig};
use swoop_core::library::Closure;
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

/// Training labels a maneuver "<course> turn <k>" or "<course> turn <k> (pass …)".
fn turn_of(label: &str) -> Option<usize> {
    let rest = label.split(" turn ").nth(1)?;
    rest.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok()
}

/// The fastest positive-Q primitive per turn, among actions visited at least `visits` times.
fn fastest_per_turn(library: &swoop_core::library::Library, turns: usize, visits: u64) -> Vec<Option<f64>> {
    let mut fastest = vec![None::<f64>; turns];
    for m in &library.maneuvers {
        let Some(k) = turn_of(&m.label).filter(|k| *k < turns) else {
            continue;
        };
        for a in m.actions.iter().filter(|a| a.q > 0.0 && a.visits >= visits) {
            let t = a.primitive.duration_s;
            fastest[k] = Some(fastest[k].map_or(t, |f: f64| f.min(t)));
        }
    }
    fastest
}

fn main() {
    let seeds: u64 = std::env::var("SEEDS").ok().and_then(|v| v.parse().ok()).unwrap_or(6);
    let mut config = MissionConfig::default();
    if let Some(span_m) = std::env::var("SPAN").ok().and_then(|v| v.parse().ok()) {
        config.turn_rules.span_m = span_m;
    }
    for name in std::env::args().skip(1) {
        let course = Course::load(&name).unwrap();
        let m = Mission::plan(
            &course,
            &Vehicle::fpv250(),
            Mission::default_speed_scale(&course),
            &config,
        )
        .unwrap();
        let (baseline, _) = fly(&m, &mut BaselinePilot::new(&m), &FlightOptions::default());
        let total_s = baseline.navigation_time_s.expect("the baseline completes its course");
        let turn_s: Vec<f64> = baseline
            .turns
            .iter()
            .map(|t| t.execution_time_s.unwrap_or(0.0))
            .collect();
        println!(
            "{name}: baseline {total_s:.2} s, of it {:.2} s in {} turns",
            turn_s.iter().sum::<f64>(),
            turn_s.len()
        );
        let closure = Closure::default();
        let mut learning = LearningConfig::default();
        if let Ok(fb) = std::env::var("FB") {
            learning.episode.primitive_feedback = fb == "1";
        }
        for seed in 0..seeds {
            let library = train_course(&m, &learning, seed, 2, 5, &closure, &|_| {});
            let ceiling = |visits: u64| {
                let fastest = fastest_per_turn(&library, turn_s.len(), visits);
                let saved_s: f64 = turn_s
                    .iter()
                    .zip(&fastest)
                    .map(|(base, fast)| fast.map_or(0.0, |f| (base - f).max(0.0)))
                    .sum();
                let best_turn = turn_s
                    .iter()
                    .zip(&fastest)
                    .filter_map(|(base, fast)| fast.map(|f| (base - f) / base))
                    .fold(0.0f64, f64::max);
                (100.0 * saved_s / total_s, 100.0 * best_turn)
            };
            let (any, best_any) = ceiling(1);
            let (visited, _) = ceiling(10);
            println!(
                "  training seed {seed}: turns alone up to {any:.1} % (best turn {best_any:.0} %); \
                 with primitives visited ≥ 10 times {visited:.1} %"
            );
        }
    }
}
