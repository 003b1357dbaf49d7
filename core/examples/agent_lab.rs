//! Experiment harness for the learning issue: train courses' turns and
//! compare agent and baseline, with settings from the environment.
//!
//! `cargo run --release -p swoop-core --example agent_lab -- maze racing lab`
//! Knobs: MARGIN (planning margin, m), SPAN (turn span, m), LEG (its largest fraction of a
//! leg), CLEAR / DEV / RECOV (the final agent's rollout checks; training passes ≥ 2 fly the
//! default agent), CAND (candidates per turn), RMASS (rollout mass fraction,
//! both sides; RMASSH / RMASSL each side), LOOK (rollout
//! lookahead depth), EPDEV / EPREC
//! (episode deviation and recovery bounds), REFINE (LM steps per prior), AMIN / AMAX (the
//! priors' acceleration budgets, m/s²), EPSU / EPSL (the
//! switch's ε_u, ε_λ), WT (the reward's weight on time, the rest split between σ and δ),
//! DMASS / DGUST / DJIT (the training episodes' mass fraction, gust force, entry jitter;
//! NODIST=1 trains without disturbances), ITER, PASSES, SEED (training seed), SEEDS (how many disturbance seeds to fly, from
//! SEED0 = 1; WHY explains agent crashes), FB (1: primitives flown with feedback, in the
//! training episodes and passes and by the final agent; 0: open loop; unset: the defaults), RETUNE (search the baseline limit for these
//! settings first; RETUNE=nominal with the nominal flight as the only scenario), SCALE (fly
//! at this speed scale), VERBOSE (per-turn decisions), TRACE (the nominal flights' deviation
//! and speed every 50 ms, baseline and agent side by side).
use swoop_core::agent::{AgentConfig, AgentPilot};
use swoop_core::course::Course;
use swoop_core::learning::{train_course, LearningConfig};
use swoop_core::library::Closure;
use swoop_core::mission::{find_speed_limit, fly, BaselinePilot, FlightOptions, LimitSearch, Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

/// A numeric setting from the environment: unset takes `default`; set to
/// something that is not a number stops the run naming it (a typo must not
/// quietly run the default experiment).
fn env(name: &str, default: f64) -> f64 {
    match std::env::var(name) {
        Err(_) => default,
        Ok(v) => v
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v:?} is not a number")),
    }
}

fn main() {
    let courses: Vec<String> = std::env::args().skip(1).collect();
    let mut mc = MissionConfig::default();
    mc.planning_margin_m = env("MARGIN", mc.planning_margin_m);
    mc.turn_rules.span_m = env("SPAN", mc.turn_rules.span_m);
    mc.turn_rules.max_leg_fraction = env("LEG", mc.turn_rules.max_leg_fraction);
    let mut ac = AgentConfig::default();
    ac.rollout_clearance_m = env("CLEAR", ac.rollout_clearance_m);
    ac.rollout_max_deviation_m = env("DEV", ac.rollout_max_deviation_m);
    ac.rollout_recovery_s = env("RECOV", ac.rollout_recovery_s);
    ac.rollout_candidates = env("CAND", ac.rollout_candidates as f64) as usize;
    let symmetric = env("RMASS", f64::NAN);
    if symmetric.is_finite() {
        ac.rollout_heavier_fraction = symmetric;
        ac.rollout_lighter_fraction = symmetric;
    }
    ac.rollout_heavier_fraction = env("RMASSH", ac.rollout_heavier_fraction);
    ac.rollout_lighter_fraction = env("RMASSL", ac.rollout_lighter_fraction);
    ac.rollout_lookahead_turns = env("LOOK", ac.rollout_lookahead_turns as f64) as usize;
    let mut lc = LearningConfig::default();
    lc.episode.max_deviation_m = env("EPDEV", lc.episode.max_deviation_m);
    lc.episode.recovery_max_deviation_m = env("EPREC", lc.episode.recovery_max_deviation_m);
    lc.iterations = env("ITER", 200.0) as usize;
    lc.sampler.refine_iterations = env("REFINE", lc.sampler.refine_iterations as f64) as usize;
    lc.sampler.accel_min_mps2 = env("AMIN", lc.sampler.accel_min_mps2);
    lc.sampler.accel_max_mps2 = env("AMAX", lc.sampler.accel_max_mps2);
    if let Ok(w_time) = std::env::var("WT").map(|v| v.parse::<f64>().expect("WT: a number")) {
        lc.reward.weights = [w_time, 0.5 * (1.0 - w_time), 0.5 * (1.0 - w_time)];
    }
    if let Some(level) = lc.disturbance.as_mut() {
        level.mass_fraction = env("DMASS", level.mass_fraction);
        level.gust_force_n = env("DGUST", level.gust_force_n);
        level.initial_jitter_m = env("DJIT", level.initial_jitter_m);
    }
    if env("NODIST", 0.0) != 0.0 {
        lc.disturbance = None;
    }
    if std::env::var("FB").is_ok() {
        let on = env("FB", 1.0) != 0.0;
        lc.episode.primitive_feedback = on;
        ac.primitive_feedback = on;
    }
    let passes = env("PASSES", 5.0) as usize;
    let seeds = env("SEEDS", 0.0) as u64;
    let vehicle = Vehicle::fpv250();
    for name in &courses {
        let course = Course::load(name).unwrap();
        let mut scale = Mission::default_speed_scale(&course);
        if let Ok(how) = std::env::var("RETUNE") {
            let m = Mission::plan(&course, &vehicle, scale, &mc).unwrap();
            let mut search = LimitSearch::default();
            if how == "nominal" {
                // The paper's "on its limits": the nominal flight alone.
                search.scenarios.retain(|s| s.seed.is_none() && s.mass_scale.is_none());
            }
            scale = find_speed_limit(&m, &search, &FlightOptions::default())
                .unwrap()
                .speed_scale;
        }
        scale = env("SCALE", scale);
        let m = Mission::plan(&course, &vehicle, scale, &mc).unwrap();
        let mut closure = Closure::default();
        closure.epsilon_u_mps = env("EPSU", closure.epsilon_u_mps);
        closure.epsilon_lambda_m = env("EPSL", closure.epsilon_lambda_m);
        let t0 = std::time::Instant::now();
        let train_seed = env("SEED", 0.0) as u64;
        let lib = train_course(&m, &lc, train_seed, 2, passes, &closure, &|_| {});
        let train_s = t0.elapsed().as_secs_f64();
        let run = |seed: Option<u64>| {
            let o = FlightOptions {
                seed,
                ..FlightOptions::default()
            };
            let (b, _) = fly(&m, &mut BaselinePilot::new(&m), &o);
            let (a, _) = fly(&m, &mut AgentPilot::with_config(&m, &lib, &closure, ac), &o);
            (b, a)
        };
        let (b, a) = run(None);
        let bt = b.navigation_time_s.unwrap_or(f64::NAN);
        let at = a.navigation_time_s.unwrap_or(f64::NAN);
        let flown = a.turns.iter().filter(|t| t.authority == "primitive").count();
        println!(
            "{name}: scale {scale:.3} baseline {bt:.2} agent {at:.2} impr {:.1}% flown {flown}/{} crash {:?} train {train_s:.1}s",
            100.0 * (bt - at) / bt,
            a.turns.len(),
            a.crash_reason
        );
        if std::env::var("VERBOSE").is_ok() {
            for (tb, ta) in b.turns.iter().zip(&a.turns) {
                let veto = ta.decision.as_ref().and_then(|d| d.veto.clone()).unwrap_or_default();
                println!(
                    "  turn {:2} {:7.1}° dz {:5.2} conf {:5} {:9} {:.3} -> {:.3}  {veto}",
                    tb.index,
                    tb.turn_angle_deg,
                    tb.altitude_change_m,
                    ta.confident.unwrap_or(false),
                    ta.authority,
                    tb.execution_time_s.unwrap_or(f64::NAN),
                    ta.execution_time_s.unwrap_or(f64::NAN)
                );
            }
        }
        if std::env::var("TRACE").is_ok() {
            let o = FlightOptions {
                record_trace: true,
                ..FlightOptions::default()
            };
            let (_, tb) = fly(&m, &mut BaselinePilot::new(&m), &o);
            let (_, ta) = fly(&m, &mut AgentPilot::with_config(&m, &lib, &closure, ac), &o);
            let entries: Vec<(usize, f64, f64)> = b
                .turns
                .iter()
                .zip(&a.turns)
                .map(|(x, y)| {
                    (
                        x.index,
                        x.entry_time_s.unwrap_or(f64::NAN),
                        y.entry_time_s.unwrap_or(f64::NAN),
                    )
                })
                .collect();
            println!("  turn entries (baseline / agent): {entries:.2?}");
            for k in (0..tb.len().max(ta.len())).step_by(50) {
                let row = |t: &[swoop_core::mission::TraceRow]| {
                    t.get(k).map_or(String::from("-"), |r| {
                        format!(
                            "{:?} dev {:.3} v {:.2}",
                            r.authority,
                            r.deviation_m,
                            r.state.velocity_mps.norm()
                        )
                    })
                };
                println!("  {:6.2}s  {:40}  {}", k as f64 * 1e-3, row(&tb), row(&ta));
            }
        }
        let mut crashes = (0, 0);
        let mut imps = Vec::new();
        let first = env("SEED0", 1.0) as u64;
        for s in first..first + seeds {
            let (b, a) = run(Some(s));
            crashes.0 += !b.succeeded() as u32;
            crashes.1 += !a.succeeded() as u32;
            if let (Some(x), Some(y)) = (b.navigation_time_s, a.navigation_time_s) {
                imps.push(100.0 * (x - y) / x);
            }
            if !a.succeeded() && std::env::var("WHY").is_ok() {
                let o = FlightOptions {
                    seed: Some(s),
                    record_trace: true,
                    ..FlightOptions::default()
                };
                let (_, trace) = fly(&m, &mut AgentPilot::with_config(&m, &lib, &closure, ac), &o);
                let last = trace.last().map(|r| r.t_s).unwrap_or(0.0);
                let turn = a.turns.iter().rfind(|t| t.entry_time_s.is_some_and(|e| e <= last));
                let since = trace
                    .iter()
                    .rev()
                    .take_while(|r| r.authority == swoop_core::mission::Authority::Geometric)
                    .count();
                println!(
                    "  seed {s}: agent {:?} at {last:.2}s, last turn entered {:?} ({:?}), {:.2}s since a primitive",
                    a.crash_reason,
                    turn.map(|t| t.index),
                    turn.map(|t| t.authority.clone()),
                    since as f64 * 1e-3
                );
            }
        }
        if seeds > 0 {
            let mean = imps.iter().sum::<f64>() / imps.len().max(1) as f64;
            println!(
                "  seeds {first}..{}: crashes b/a {:?}, mean impr {mean:.1}%",
                first + seeds - 1,
                crashes
            );
        }
    }
}
