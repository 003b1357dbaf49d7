//! Learning, the library file and the confidence switch, end to end.

use swoop_core::dynamics::Quadrotor;
use swoop_core::learning::{learn_maneuver, synthetic_turn, train_all, LearningConfig};
use swoop_core::library::{Closure, Library, PrimitiveSource};
use swoop_core::maneuver::Maneuver;
use swoop_core::vehicle::Vehicle;

fn turn(angle_deg: f64, dz: f64, u: f64) -> Maneuver {
    synthetic_turn(&Vehicle::fpv250(), angle_deg, dz, u)
        .unwrap()
        .expect("the synthetic turn has a turn")
}

fn config(iterations: usize) -> LearningConfig {
    LearningConfig {
        iterations,
        ..LearningConfig::default()
    }
}

#[test]
fn same_seed_gives_a_byte_identical_library_file_and_another_seed_does_not() {
    let quad = Quadrotor::new(Vehicle::fpv250());
    let set = vec![
        ("a".to_string(), turn(-30.0, -1.0, 1.5)),
        ("b".to_string(), turn(60.0, 0.0, 3.0)),
    ];
    let one = train_all(&quad, &set, &config(40), 11, 2, &|_| {}).to_json();
    let two = train_all(&quad, &set, &config(40), 11, 1, &|_| {}).to_json();
    let other = train_all(&quad, &set, &config(40), 12, 2, &|_| {}).to_json();
    assert_eq!(one, two, "same seed, different thread counts");
    assert_ne!(one, other);
}

#[test]
fn library_file_round_trips_and_rejects_bad_files_by_name() {
    let quad = Quadrotor::new(Vehicle::fpv250());
    let lib = Library {
        maneuvers: vec![learn_maneuver(
            &quad,
            &turn(90.0, 0.0, 1.5),
            "right angle",
            &config(20),
            3,
        )],
    };
    let text = lib.to_json();
    assert_eq!(Library::from_json(&text, "mem").unwrap(), lib);
    let e = Library::from_json("{", "x.json").unwrap_err().to_string();
    assert!(e.contains("malformed library x.json"), "{e}");
    let e = Library::from_json(&text.replace("\"swoop-library\"", "\"other\""), "x.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("`format`"), "{e}");
    let e = Library::from_json(&text.replace("\"version\": 1", "\"version\": 9"), "x.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("`version`"), "{e}");
}

#[test]
fn the_switch_flies_a_trained_turn_and_leaves_an_unlike_one_to_the_baseline() {
    let quad = Quadrotor::new(Vehicle::fpv250());
    let trained = turn(-30.0, -1.0, 1.5);
    let learned = learn_maneuver(&quad, &trained, "trained", &config(200), 5);
    assert!(
        learned.actions.iter().any(|a| a.q > 0.0),
        "training found no positive-Q primitive"
    );
    let lib = Library {
        maneuvers: vec![learned],
    };
    let closure = Closure::default();
    let yes = lib.decide(&trained.state, &closure);
    assert!(yes.confident, "{yes:?}");
    assert_eq!(yes.distance.unwrap().dlambda_m, 0.0);
    assert!(yes.q.unwrap() > 0.0 && yes.visits.unwrap() >= 1);
    // A turn unlike anything trained: the other way, sharper, climbing.
    let unlike = lib.decide(&turn(150.0, 1.0, 1.5).state, &closure);
    assert!(!unlike.confident && unlike.primitive.is_none(), "{unlike:?}");
    assert!(unlike.distance.unwrap().dlambda_m > closure.epsilon_lambda_m);
    // The same shape entered much faster is not ε-close either.
    let mut fast = trained.state.clone();
    fast.entry_speed_mps += 2.0 * closure.epsilon_u_mps;
    assert!(!lib.decide(&fast, &closure).confident);
}

#[test]
fn the_switch_takes_the_highest_q_among_close_states() {
    let quad = Quadrotor::new(Vehicle::fpv250());
    let m = turn(-30.0, -1.0, 1.5);
    let mut a = learn_maneuver(&quad, &m, "a", &config(60), 1);
    let mut b = a.clone();
    b.label = "b".into();
    for action in a.actions.iter_mut() {
        action.q = 0.5;
        action.primitive.duration_s = m.nominal_duration_s * 0.8;
    }
    for action in b.actions.iter_mut() {
        action.q = 0.25;
        action.primitive.duration_s = m.nominal_duration_s * 0.8;
    }
    b.actions[0].q = 0.9;
    let lib = Library { maneuvers: vec![a, b] };
    let d = lib.decide(&m.state, &Closure::default());
    assert_eq!(d.maneuver_label.as_deref(), Some("b"));
    assert_eq!(d.q, Some(0.9));

    // Ranked: the choice first, then by falling Q, each action once; the
    // equal-Q actions of `a` keep storage order; never more than asked.
    let ranked = lib.decide_ranked(&m.state, &Closure::default(), 4);
    assert_eq!(ranked[0], d);
    assert_eq!(ranked.len(), 4.min(lib.primitive_count()));
    let qs: Vec<f64> = ranked.iter().map(|r| r.q.unwrap()).collect();
    assert!(qs.windows(2).all(|w| w[0] >= w[1]), "{qs:?}");
    assert_eq!(qs[1], 0.5);
    assert_eq!(ranked[1].maneuver_label.as_deref(), Some("a"));
    assert_eq!(
        ranked[1].primitive.as_ref(),
        Some(&lib.maneuvers[0].actions[0].primitive)
    );
    assert!(ranked.iter().all(|r| r.confident));
    // Nothing close: one not-confident answer, however many were asked for.
    let unlike = lib.decide_ranked(&turn(150.0, 1.0, 1.5).state, &Closure::default(), 4);
    assert_eq!(unlike.len(), 1);
    assert!(!unlike[0].confident);
}

#[test]
fn refining_a_prior_brings_the_flight_to_the_local_goal() {
    use swoop_core::learning::{flatness_prior, refine_prior, run_episode, EpisodeConfig, RefineConfig};
    let quad = Quadrotor::new(Vehicle::fpv250());
    let episode = EpisodeConfig::default();
    let mut improved = 0;
    let cases = [(90.0, 0.0, 1.5), (-60.0, 1.0, 3.0), (150.0, -1.0, 1.5)];
    for (angle, dz, u) in cases {
        let m = turn(angle, dz, u);
        let prior = flatness_prior(&m, 12.0, 2).expect("a prior for a synthetic turn");
        let refined = refine_prior(&quad, &m, &prior, 12.0, &episode, &RefineConfig::default());
        refined.validate().expect("refinement stays inside eq (9)'s bounds");
        assert_eq!(refined.duration_s, prior.duration_s, "refinement keeps the timing");
        let (before, after) = (
            run_episode(&quad, &m, &prior, None, &episode),
            run_episode(&quad, &m, &refined, None, &episode),
        );
        let miss = |x: &swoop_core::learning::EpisodeMeasure| x.mean_deviation_m + x.goal_deviation_m;
        assert!(
            miss(&after) <= miss(&before) + 1e-12,
            "{angle}°: {before:?} → {after:?}"
        );
        if after.goal_deviation_m < 0.5 * before.goal_deviation_m {
            improved += 1;
        }
    }
    assert!(improved >= 2, "refinement should at least halve δ on most turns");
}

#[test]
fn an_episode_flies_the_hand_back_and_holds_it_to_its_bound() {
    use swoop_core::learning::{refined_priors, run_episode, EpisodeConfig, SamplerConfig};
    let quad = Quadrotor::new(Vehicle::fpv250());
    let m = turn(60.0, 0.0, 1.5);
    assert!(
        !m.recovery.is_empty(),
        "a turn of a planned mission knows what follows its exit"
    );
    let p = refined_priors(&quad, &m, &SamplerConfig::default(), &EpisodeConfig::default())
        .into_iter()
        .next()
        .expect("a refined prior");
    let free = EpisodeConfig {
        recovery_max_deviation_m: f64::INFINITY,
        ..EpisodeConfig::default()
    };
    let strict = EpisodeConfig {
        recovery_max_deviation_m: 0.0,
        ..EpisodeConfig::default()
    };
    let a = run_episode(&quad, &m, &p, None, &free);
    let b = run_episode(&quad, &m, &p, None, &strict);
    assert!(!a.crashed, "{a:?}");
    assert!(b.crashed, "no recovery is exactly on the path: {b:?}");
    // The recovery does not change what eqs (12)–(13) measure.
    assert_eq!(
        (a.mean_deviation_m, a.goal_deviation_m),
        (b.mean_deviation_m, b.goal_deviation_m)
    );
}
