//! Primitives flown with feedback: on the nominal airframe from the entry the
//! reference was flown from, the flight is the open-loop one; with the mass
//! pinned 5 % heavy, a primitive flown with feedback ends its turn closer to
//! the local goal than the same primitive flown open loop; a training episode
//! flies the primitive the same way.

use nalgebra::Vector3;
use swoop_core::control::PrimitiveFlyer;
use swoop_core::course::Course;
use swoop_core::dynamics::{allocate, Environment, Quadrotor, State};
use swoop_core::learning::{
    course_turns, entry_state, flatness_prior, refine_prior, run_episode, EpisodeConfig, RefineConfig,
};
use swoop_core::maneuver::Maneuver;
use swoop_core::mission::{Disturbance, DisturbanceLevel, Mission, MissionConfig};
use swoop_core::primitive::Primitive;
use swoop_core::vehicle::Vehicle;

const DT_S: f64 = 1e-3;
const EVERY: usize = 4;

fn maze_turns() -> (Quadrotor, Vec<Maneuver>) {
    let course = Course::load("maze").unwrap();
    let m = Mission::plan(
        &course,
        &Vehicle::fpv250(),
        Mission::default_speed_scale(&course),
        &MissionConfig::default(),
    )
    .unwrap();
    let turns = course_turns(&m).into_iter().map(|(_, t)| t).collect();
    (m.quad.clone(), turns)
}

fn refined(quad: &Quadrotor, man: &Maneuver) -> Option<Primitive> {
    let prior = flatness_prior(man, 8.0, 2)?;
    Some(refine_prior(
        quad,
        man,
        &prior,
        8.0,
        &EpisodeConfig::default(),
        &RefineConfig { iterations: 3 },
    ))
}

/// Fly `flyer` on `sim` from `entry` for its duration; the final position.
fn fly(sim: &Quadrotor, mut flyer: PrimitiveFlyer, entry: &State) -> Vector3<f64> {
    let steps = (flyer.duration_s() / DT_S).round() as usize;
    let (mut state, mut cmd) = (*entry, nalgebra::Vector4::zeros());
    for step in 0..steps {
        if step % EVERY == 0 {
            cmd = allocate(&sim.vehicle, &flyer.wrench(step as f64 * DT_S, &state));
        }
        state = sim.step(&state, &cmd, &Environment::default(), DT_S);
    }
    state.position_m
}

fn flyer(quad: &Quadrotor, man: &Maneuver, primitive: Primitive) -> PrimitiveFlyer {
    PrimitiveFlyer::new(
        &quad.vehicle,
        primitive,
        0.0,
        man.path_m.clone(),
        man.path_time_s.clone(),
    )
}

#[test]
fn on_the_nominal_airframe_the_feedback_changes_nothing() {
    let (quad, turns) = maze_turns();
    let man = &turns[0];
    let primitive = refined(&quad, man).expect("a prior for maze turn 0");
    let entry = entry_state(&quad, man);
    let open = fly(&quad, flyer(&quad, man, primitive.clone()), &entry);
    let closed = fly(
        &quad,
        flyer(&quad, man, primitive).with_feedback(&quad, &entry, DT_S, EVERY),
        &entry,
    );
    assert!((open - closed).norm() < 1e-6, "{open} vs {closed}");
}

#[test]
fn a_heavier_airframe_ends_closer_to_the_local_goal_with_feedback() {
    let (quad, turns) = maze_turns();
    let mut heavy = quad.vehicle.clone();
    heavy.mass_kg *= 1.05;
    let heavy = Quadrotor::new(heavy);
    let (mut better, mut tried) = (0, 0);
    for man in turns.iter().take(8) {
        let Some(primitive) = refined(&quad, man) else {
            continue;
        };
        let entry = entry_state(&quad, man);
        let goal = man.local_goal_m();
        let open = (fly(&heavy, flyer(&quad, man, primitive.clone()), &entry) - goal).norm();
        let closed = (fly(
            &heavy,
            flyer(&quad, man, primitive).with_feedback(&quad, &entry, DT_S, EVERY),
            &entry,
        ) - goal)
            .norm();
        eprintln!(
            "{}: open loop {open:.3} m, with feedback {closed:.3} m",
            man.state.entry_speed_mps
        );
        tried += 1;
        better += usize::from(closed < open);
    }
    assert!(tried >= 4, "too few turns with a prior: {tried}");
    assert_eq!(better, tried, "feedback must bring every heavy turn closer to its goal");
}

/// A disturbance of mass alone, pinned at `mass_scale`.
fn mass_only(mass_scale: f64) -> Disturbance {
    let level = DisturbanceLevel {
        gust_force_n: 0.0,
        position_noise_m: 0.0,
        velocity_noise_mps: 0.0,
        initial_jitter_m: 0.0,
        initial_speed_fraction: 0.0,
        ..DisturbanceLevel::default()
    };
    let mut d = Disturbance::new(1, level);
    d.mass_scale = mass_scale;
    d
}

#[test]
fn training_episodes_fly_the_primitive_the_way_the_agent_does() {
    let (quad, turns) = maze_turns();
    let open_loop = EpisodeConfig {
        primitive_feedback: false,
        ..EpisodeConfig::default()
    };
    let feedback = EpisodeConfig {
        primitive_feedback: true,
        ..EpisodeConfig::default()
    };
    let mut tried = 0;
    for man in turns.iter().take(6) {
        let Some(primitive) = refined(&quad, man) else {
            continue;
        };
        // Undisturbed, the episode is the open-loop one: the same measure.
        let a = run_episode(&quad, man, &primitive, None, &open_loop);
        let b = run_episode(&quad, man, &primitive, None, &feedback);
        assert!((a.goal_deviation_m - b.goal_deviation_m).abs() < 1e-6, "{a:?} vs {b:?}");
        assert!((a.mean_deviation_m - b.mean_deviation_m).abs() < 1e-6, "{a:?} vs {b:?}");
        // 5 % heavy, the episode's δ is what the feedback flight reaches:
        // the same as the flyer flown by hand, and closer than open loop.
        let heavy_open = run_episode(&quad, man, &primitive, Some(&mut mass_only(1.05)), &open_loop);
        let heavy_fb = run_episode(&quad, man, &primitive, Some(&mut mass_only(1.05)), &feedback);
        let mut v = quad.vehicle.clone();
        v.mass_kg *= 1.05;
        let entry = entry_state(&quad, man);
        let by_hand = fly(
            &Quadrotor::new(v),
            flyer(&quad, man, primitive).with_feedback(&quad, &entry, DT_S, EVERY),
            &entry,
        );
        let by_hand_m = (by_hand - man.local_goal_m()).norm();
        assert!(
            (heavy_fb.goal_deviation_m - by_hand_m).abs() < 1e-9,
            "episode δ {} vs the flight's {by_hand_m}",
            heavy_fb.goal_deviation_m
        );
        assert!(
            heavy_fb.goal_deviation_m < heavy_open.goal_deviation_m,
            "feedback δ {} not below open loop {}",
            heavy_fb.goal_deviation_m,
            heavy_open.goal_deviation_m
        );
        tried += 1;
    }
    assert!(tried >= 3, "too few turns with a prior: {tried}");
}
