//! Wall time of the agent's control calls in a nominal flight of each course
//! (library: `swoop train`'s defaults, training seed 0). Nearly every call
//! tracks the reference (microseconds); the slow ones are the decisions at
//! turn entries, where the switch's candidates are rolled out (up to 4
//! candidates × 3 airframes × up to 3 s of simulated flight, and the next
//! turn's choice inside each). Reported: the calls over 1 ms, in ms, sorted.
//!
//! `cargo run --release -p swoop-core --example decision_timing -- maze racing lab`
use std::time::Instant;
use swoop_core::agent::AgentPilot;
use swoop_core::course::Course;
use swoop_core::dynamics::State;
use swoop_core::learning::{train_course, LearningConfig};
use swoop_core::library::Closure;
use swoop_core::mission::{fly, Command, FlightOptions, Mission, MissionConfig, Pilot};
use swoop_core::vehicle::Vehicle;

struct Timed<'a> {
    inner: AgentPilot<'a>,
    slow: Vec<(f64, f64)>,
    total_s: f64,
    calls: usize,
}
impl Pilot for Timed<'_> {
    fn controller_name(&self) -> &str {
        "timed"
    }
    fn command(&mut self, mission: &Mission, t_s: f64, estimate: &State) -> Command {
        let t0 = Instant::now();
        let c = self.inner.command(mission, t_s, estimate);
        let dt = t0.elapsed().as_secs_f64();
        self.total_s += dt;
        self.calls += 1;
        if dt > 1e-3 {
            self.slow.push((t_s, dt));
        }
        c
    }
}

fn main() {
    for name in std::env::args().skip(1) {
        let course = Course::load(&name).unwrap();
        let m = Mission::plan(
            &course,
            &Vehicle::fpv250(),
            Mission::default_speed_scale(&course),
            &MissionConfig::default(),
        )
        .unwrap();
        let closure = Closure::default();
        let lib = train_course(&m, &LearningConfig::default(), 0, 2, 5, &closure, &|_| {});
        let mut p = Timed {
            inner: AgentPilot::new(&m, &lib, &closure),
            slow: vec![],
            total_s: 0.0,
            calls: 0,
        };
        let t0 = Instant::now();
        let (r, _) = fly(&m, &mut p, &FlightOptions::default());
        let wall = t0.elapsed().as_secs_f64();
        let mut ms: Vec<f64> = p.slow.iter().map(|s| s.1 * 1e3).collect();
        ms.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!(
            "{name}: flight {:.2} s simulated, wall {wall:.3} s, {} control calls, {} over 1 ms: {:?} ms",
            r.navigation_time_s.unwrap_or(f64::NAN),
            p.calls,
            ms.len(),
            ms.iter().map(|x| (x * 10.0).round() / 10.0).collect::<Vec<_>>()
        );
    }
}
