//! Wall time of the agent's control calls in a nominal flight of each course
//! (library: `swoop train`'s defaults, training seed 0). Nearly every call
//! tracks the reference (microseconds); the slow ones are the decisions at
//! turn entries, where the switch's candidates are rolled out (up to 4
//! candidates × 3 airframes × up to 3 s of simulated flight, and the next
//! turn's choice inside each). Each flight is flown `RUNS` times (5) with the
//! airframes rolled out one by one and as many times in parallel
//! (`AgentConfig::parallel_rollouts`); the flight is deterministic, so the
//! k-th call is the same in every run, and each call's least time over the
//! runs is taken (the machine's noise only adds). Reported: how many calls
//! take over 1 ms (the decisions) and the slowest three, in ms.
//!
//! `cargo run --release -p swoop-core --example decision_timing -- maze racing lab`
//! (`FB=1`: primitives flown with feedback, in training and in flight; `FB=0` open loop;
//! unset: the defaults).
use std::time::Instant;
use swoop_core::agent::{AgentConfig, AgentPilot};
use swoop_core::course::Course;
use swoop_core::dynamics::State;
use swoop_core::learning::{train_course, LearningConfig};
use swoop_core::library::{Closure, Library};
use swoop_core::mission::{fly, Command, FlightOptions, Mission, MissionConfig, Pilot};
use swoop_core::vehicle::Vehicle;

struct Timed<'a> {
    inner: AgentPilot<'a>,
    /// Wall time of every call, in s.
    calls_s: Vec<f64>,
}
impl Pilot for Timed<'_> {
    fn controller_name(&self) -> &str {
        "timed"
    }
    fn command(&mut self, mission: &Mission, t_s: f64, estimate: &State) -> Command {
        let t0 = Instant::now();
        let c = self.inner.command(mission, t_s, estimate);
        self.calls_s.push(t0.elapsed().as_secs_f64());
        c
    }
}

/// Every call's wall time in ms, in flight order.
fn calls_ms(m: &Mission, lib: &Library, closure: &Closure, agent: AgentConfig, parallel_rollouts: bool) -> Vec<f64> {
    let config = AgentConfig {
        parallel_rollouts,
        ..agent
    };
    let mut p = Timed {
        inner: AgentPilot::with_config(m, lib, closure, config),
        calls_s: vec![],
    };
    fly(m, &mut p, &FlightOptions::default());
    p.calls_s.iter().map(|s| s * 1e3).collect()
}

/// Per call, the least over the runs.
fn least_per_call(runs: &[Vec<f64>]) -> Vec<f64> {
    let calls = runs[0].len();
    assert!(
        runs.iter().all(|r| r.len() == calls),
        "the runs made different numbers of calls: the flight is not deterministic"
    );
    (0..calls)
        .map(|i| runs.iter().map(|r| r[i]).fold(f64::INFINITY, f64::min))
        .collect()
}

fn main() {
    let runs: usize = std::env::var("RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5)
        .max(1);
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
        let mut learning = LearningConfig::default();
        let mut agent = AgentConfig::default();
        if let Ok(fb) = std::env::var("FB") {
            learning.episode.primitive_feedback = fb == "1";
            agent.primitive_feedback = fb == "1";
        }
        let lib = train_course(&m, &learning, 0, 2, 5, &closure, &|_| {});
        let (r, _) = fly(
            &m,
            &mut AgentPilot::with_config(&m, &lib, &closure, agent),
            &FlightOptions::default(),
        );
        let mut by_mode: [Vec<Vec<f64>>; 2] = [vec![], vec![]];
        // The modes take turns, so that both meet the same spells of load.
        for _ in 0..runs {
            for (mode, parallel) in [false, true].into_iter().enumerate() {
                by_mode[mode].push(calls_ms(&m, &lib, &closure, agent, parallel));
            }
        }
        println!(
            "{name}: flight {:.2} s simulated, {} control calls",
            r.navigation_time_s.unwrap_or(f64::NAN),
            by_mode[0][0].len()
        );
        for (parallel, all) in [false, true].into_iter().zip(&by_mode) {
            let mut least: Vec<f64> = least_per_call(all).into_iter().filter(|ms| *ms > 1.0).collect();
            least.sort_by(|a, b| a.total_cmp(b));
            let slowest: Vec<f64> = least.iter().rev().take(3).map(|x| (x * 10.0).round() / 10.0).collect();
            println!(
                "  airframes {}: {} calls over 1 ms; slowest (least of {runs} runs): {slowest:?} ms",
                if parallel { "in parallel" } else { "one by one " },
                least.len()
            );
        }
    }
}
