//! Diagnostics for the learning issue: for every turn of a course, the
//! flatness prior at five acceleration budgets and both degrees, flown once
//! without disturbance, before and after refinement (T, σ, δ).
//! `cargo run --release -p swoop-core --example probe -- maze` (IT = LM steps)
use swoop_core::course::Course;
use swoop_core::learning::{course_turns, flatness_prior, refine_prior, run_episode, EpisodeConfig, RefineConfig};
use swoop_core::mission::{Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;
fn main() {
    let name = std::env::args().nth(1).unwrap();
    let course = Course::load(&name).unwrap();
    let v = Vehicle::fpv250();
    let m = Mission::plan(
        &course,
        &v,
        Mission::default_speed_scale(&course),
        &MissionConfig::default(),
    )
    .unwrap();
    let it: usize = std::env::var("IT").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    let t0 = std::time::Instant::now();
    for (label, man) in course_turns(&m) {
        println!(
            "{label} nominal {:.2}s u {:.2} entry offset {:.3} m, path {:.2} m, dz {:.2}:",
            man.nominal_duration_s,
            man.state.entry_speed_mps,
            man.entry.map_or(0.0, |e| (e.position_m - man.path_m[0]).norm()),
            man.path_m.len() as f64 * 0.01,
            man.state.altitude_change_m()
        );
        for acc in [4.0, 8.0, 12.0, 16.0, 20.0] {
            for deg in [1, 2] {
                if let Some(p) = flatness_prior(&man, acc, deg) {
                    let r = run_episode(&m.quad, &man, &p, None, &EpisodeConfig::default());
                    let q = refine_prior(
                        &m.quad,
                        &man,
                        &p,
                        acc,
                        &EpisodeConfig::default(),
                        &RefineConfig { iterations: it },
                    );
                    let s = run_episode(&m.quad, &man, &q, None, &EpisodeConfig::default());
                    print!(
                        "  [{acc}/{deg} T{:.2} σ{:.3} δ{:.3} -> σ{:.3} δ{:.3}{}]",
                        r.time_s,
                        r.mean_deviation_m,
                        r.goal_deviation_m,
                        s.mean_deviation_m,
                        s.goal_deviation_m,
                        if s.crashed { "X" } else { "" }
                    );
                }
            }
        }
        println!();
    }
    eprintln!("{:.2}s", t0.elapsed().as_secs_f64());
}
