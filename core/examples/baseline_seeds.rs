//! How often the baseline at its limit crashes over many disturbance seeds:
//! `cargo run --release -p swoop-core --example baseline_seeds -- maze 100 [K]`
//! flies seeds 1001..=1000+N (seeds no limit search uses) at the stored limit,
//! or, with K, at the limit found anew with the default scenarios plus seeds 6..=K.
use swoop_core::course::Course;
use swoop_core::mission::{
    find_speed_limit, fly, BaselinePilot, FlightOptions, LimitSearch, Mission, MissionConfig, Scenario,
};
use swoop_core::vehicle::Vehicle;

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "maze".into());
    let n: u64 = args.next().and_then(|v| v.parse().ok()).unwrap_or(100);
    let course = Course::load(&name).expect("a course");
    let mut scale = Mission::default_speed_scale(&course);
    let mut m = Mission::plan(&course, &Vehicle::fpv250(), scale, &MissionConfig::default()).expect("a plan");
    if let Some(k) = args.next().and_then(|v| v.parse::<u64>().ok()) {
        let mut search = LimitSearch::default();
        search.scenarios.extend((6..=k).map(|s| Scenario {
            seed: Some(s),
            mass_scale: None,
        }));
        scale = find_speed_limit(&m, &search, &FlightOptions::default())
            .expect("a limit")
            .speed_scale;
        m = m.at_speed_scale(scale).expect("a plan");
    }
    let mut crashes = Vec::new();
    let mut worst: f64 = 0.0;
    for s in 1001..=1000 + n {
        let o = FlightOptions {
            seed: Some(s),
            ..FlightOptions::default()
        };
        let (r, _) = fly(&m, &mut BaselinePilot::new(&m), &o);
        worst = worst.max(r.max_deviation_m);
        if !r.succeeded() {
            crashes.push(s);
        }
        if std::env::var("MASS").is_ok() {
            let d = swoop_core::mission::Disturbance::new(s, o.disturbance);
            println!("{s} mass {:.4} crash {}", d.mass_scale, !r.succeeded());
        }
    }
    println!(
        "{name}: baseline at {scale}: {} of {n} seeds crash {crashes:?}; worst deviation {worst:.3} m",
        crashes.len()
    );
}
