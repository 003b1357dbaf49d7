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
}
