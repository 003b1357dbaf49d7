//! The agent in a course: with nothing learned it is the baseline, a
//! primitive that would hit a wall is vetoed before it gets authority, and
//! then the next-best candidate is tried; a hand-back is checked through
//! every turn the baseline will fly after it.

use nalgebra::Vector3;
use swoop_core::agent::{AgentConfig, AgentPilot, MAX_ROLLOUT_RECOVERY_S};
use swoop_core::course::Course;
use swoop_core::geometry::Aabb;
use swoop_core::learning::{course_turns, flatness_prior, refine_prior, states_met, EpisodeConfig, RefineConfig};
use swoop_core::library::{ActionRecord, Closure, LearnedManeuver, Library};
use swoop_core::maneuver::Maneuver;
use swoop_core::mission::{fly, BaselinePilot, FlightOptions, Mission, MissionConfig, PathTracker};
use swoop_core::primitive::{Primitive, Profile};
use swoop_core::vehicle::Vehicle;

fn maze() -> Mission {
    let course = Course::load("maze").unwrap();
    Mission::plan(
        &course,
        &Vehicle::fpv250(),
        Mission::default_speed_scale(&course),
        &MissionConfig::default(),
    )
    .unwrap()
}

#[test]
fn with_an_empty_library_the_agent_flies_exactly_the_baseline() {
    let m = maze();
    let options = FlightOptions::default();
    let (base, _) = fly(&m, &mut BaselinePilot::new(&m), &options);
    let empty = Library::default();
    let (agent, _) = fly(&m, &mut AgentPilot::new(&m, &empty, &Closure::default()), &options);
    assert_eq!(agent.navigation_time_s, base.navigation_time_s);
    assert_eq!(agent.mean_deviation_m, base.mean_deviation_m);
    assert!(agent
        .turns
        .iter()
        .all(|t| t.confident == Some(false) && t.authority == "geometric"));
}

/// A primitive that ignores the turn: level and straight for most of its nominal time.
fn straight_on(nominal_duration_s: f64) -> Primitive {
    Primitive {
        duration_s: 0.9 * nominal_duration_s,
        roll_rad: Profile(vec![0.0, 0.0]),
        pitch_rad: Profile(vec![0.0, 0.0]),
        yaw_rate_radps: Profile(vec![0.0, 0.0]),
    }
}

/// One visit of `primitive` with value `q`.
fn action(primitive: Primitive, q: f64) -> ActionRecord {
    ActionRecord {
        primitive,
        q,
        visits: 1,
    }
}

/// A library of `m`'s turns, each "learned" with the actions `actions` gives it.
fn hand_learned(m: &Mission, actions: impl Fn(&Maneuver) -> Vec<ActionRecord>) -> Library {
    Library {
        maneuvers: course_turns(m)
            .into_iter()
            .map(|(label, man)| LearnedManeuver {
                label,
                state: man.state.clone(),
                nominal_duration_s: man.nominal_duration_s,
                actions: actions(&man),
            })
            .collect(),
    }
}

#[test]
fn when_the_best_primitive_is_vetoed_the_next_best_candidate_flies_the_turn() {
    let m = maze();
    // Each turn: the straight-on primitive at Q 2 (the switch's choice, which
    // the rollout must veto) and a refined flatness prior at Q 1.
    let library = hand_learned(&m, |man| {
        let mut actions = vec![action(straight_on(man.nominal_duration_s), 2.0)];
        if let Some(prior) = flatness_prior(man, 8.0, 2) {
            let refined = refine_prior(
                &m.quad,
                man,
                &prior,
                8.0,
                &EpisodeConfig::default(),
                &RefineConfig { iterations: 3 },
            );
            actions.push(action(refined, 1.0));
        }
        actions
    });
    let closure = Closure::default();
    let fly_with = |candidates: usize| {
        let config = AgentConfig {
            rollout_candidates: candidates,
            ..AgentConfig::default()
        };
        fly(
            &m,
            &mut AgentPilot::with_config(&m, &library, &closure, config),
            &FlightOptions::default(),
        )
        .0
    };
    // Q 1 flies a turn only once Q 2 has been vetoed there.
    let fallbacks = |report: &swoop_core::mission::FlightReport| {
        report
            .turns
            .iter()
            .filter(|t| t.authority == "primitive" && t.decision.as_ref().is_some_and(|d| d.q == Some(1.0)))
            .count()
    };
    let only_best = fly_with(1);
    let with_fallback = fly_with(2);
    assert!(only_best.succeeded() && with_fallback.succeeded());
    assert_eq!(fallbacks(&only_best), 0);
    assert!(
        fallbacks(&with_fallback) >= 1,
        "no turn flown by the next-best candidate: {:?}",
        with_fallback
            .turns
            .iter()
            .map(|t| t.decision.as_ref().and_then(|d| d.veto.clone()))
            .collect::<Vec<_>>()
    );
    assert!(with_fallback
        .turns
        .iter()
        .filter(|t| t.authority == "primitive")
        .all(|t| t.decision.as_ref().is_some_and(|d| d.veto.is_none())));
}

#[test]
fn a_confident_primitive_that_would_crash_is_vetoed_and_the_flight_is_safe() {
    let m = maze();
    // Every turn "learned" with a primitive that ignores it. Q is positive,
    // so the switch is confident; the rollout must see it run into the maze.
    let library = hand_learned(&m, |man| vec![action(straight_on(man.nominal_duration_s), 1.0)]);
    let (report, _) = fly(
        &m,
        &mut AgentPilot::new(&m, &library, &Closure::default()),
        &FlightOptions::default(),
    );
    assert!(report.succeeded(), "{:?}", report.crash_reason);
    let vetoed = report
        .turns
        .iter()
        .filter(|t| t.confident == Some(true) && t.decision.as_ref().is_some_and(|d| d.veto.is_some()))
        .count();
    assert!(vetoed >= 4, "only {vetoed} vetoes");
    assert!(report
        .turns
        .iter()
        .filter(|t| t.turn_angle_deg.abs() >= 90.0)
        .all(|t| t.authority == "geometric"));
}

#[test]
fn a_rollout_at_the_mass_corners_vetoes_what_the_nominal_one_lets_through() {
    use swoop_core::learning::{train_course, LearningConfig};
    let m = maze();
    let config = LearningConfig {
        iterations: 60,
        ..LearningConfig::default()
    };
    let closure = Closure::default();
    let library = train_course(&m, &config, 0, 2, 1, &closure, &|_| {});
    let flown = |mass_fraction: f64| {
        let agent = AgentConfig {
            rollout_heavier_fraction: mass_fraction,
            rollout_lighter_fraction: mass_fraction,
            ..AgentConfig::default()
        };
        let (report, _) = fly(
            &m,
            &mut AgentPilot::with_config(&m, &library, &closure, agent),
            &FlightOptions::default(),
        );
        assert!(report.succeeded(), "{:?}", report.crash_reason);
        report.turns.iter().filter(|t| t.authority == "primitive").count()
    };
    let nominal_only = flown(0.0);
    // A vehicle 40 % heavier or lighter than the model: no learned primitive
    // hands back cleanly enough for both.
    let corners = flown(0.4);
    assert!(nominal_only > 0);
    assert!(
        corners < nominal_only,
        "{corners} turns flown at ±40 % vs {nominal_only}"
    );
}

/// A library that knows only maze turn `k`: one refined flatness prior.
fn only_turn(m: &Mission, k: usize) -> Library {
    let (label, man) = course_turns(m)[k].clone();
    let prior = flatness_prior(&man, 8.0, 2).expect("a prior for the turn");
    let refined = refine_prior(
        &m.quad,
        &man,
        &prior,
        8.0,
        &EpisodeConfig::default(),
        &RefineConfig { iterations: 3 },
    );
    Library {
        maneuvers: vec![LearnedManeuver {
            label,
            state: man.state.clone(),
            nominal_duration_s: man.nominal_duration_s,
            actions: vec![action(refined, 1.0)],
        }],
    }
}

/// `m` with a 10 cm box on the path at turn `j`'s corner.
fn boxed_at_corner(m: &Mission, j: usize) -> Mission {
    let mut blocked = m.clone();
    let corner = blocked.turns[j].corner_m;
    blocked.solids.push(Aabb::new(
        corner - Vector3::new(0.05, 0.05, 0.05),
        corner + Vector3::new(0.05, 0.05, 0.05),
    ));
    blocked
}

#[test]
fn a_hand_back_is_checked_through_every_turn_the_switch_leaves_to_the_baseline() {
    // Only turn 11 is learned (a refined flatness prior), so the switch
    // leaves turn 12 to the baseline. A box on the path at turn 13's corner:
    // the flight there crashes whatever flies turn 11, so a rollout of turn
    // 11's primitive that follows the geometric controller through turn 12
    // *and on* sees it and vetoes; one that stopped at turn 12's exit did not.
    let k = 11;
    let clear = maze();
    let library = only_turn(&clear, k);
    let closure = Closure::default();
    let turn_k = |m: &Mission| {
        let (report, _) = fly(
            m,
            &mut AgentPilot::new(m, &library, &closure),
            &FlightOptions::default(),
        );
        report.turns[k].clone()
    };
    let flown = turn_k(&clear);
    assert_eq!(flown.authority, "primitive", "{:?}", flown.decision);
    let blocked = boxed_at_corner(&clear, k + 2);
    let corner = blocked.turns[k + 2].corner_m;
    assert!(
        blocked.turns[k + 2].exit_ref_time_s - blocked.turns[k].exit_ref_time_s < MAX_ROLLOUT_RECOVERY_S,
        "the box is beyond the rollout's reach: the case under test is gone"
    );
    // Beyond where the old rollout looked: the box keeps more than the
    // collision radius, the rollout's clearance and its own half-diagonal
    // (0.2 + 0.1 + 0.09 m) from the path up to turn 12's exit.
    let (_, corner_arc_m) =
        PathTracker::at_arc(&blocked.path, blocked.turns[k + 2].entry_arc_m).update(&blocked.path, &corner);
    assert!(
        corner_arc_m - blocked.turns[k + 1].exit_arc_m > 0.4,
        "the box is within the old rollout's reach: the case under test is gone"
    );
    let vetoed = turn_k(&blocked);
    assert_eq!(vetoed.authority, "geometric");
    let why = vetoed.decision.and_then(|d| d.veto).unwrap_or_default();
    let the_box = format!("collision with obstacle {}", blocked.solids.len() - 1);
    assert!(why.contains(&the_box) && why.contains("into the recovery"), "{why}");
}

#[test]
fn course_training_learns_the_state_a_vetoed_hand_over_would_have_entered_the_next_turn_in() {
    // Only turn 11 is known. Its rollout reaches turn 12, which the library
    // knows nothing about, and so records the state the primitive would
    // have left the vehicle in there. With a box at turn 13's corner the
    // hand-over is vetoed, so no flight enters turn 12 that way: the next
    // training pass must learn turn 12 from the rollout's prediction too,
    // as well as from the state the baseline really entered it in.
    let k = 11;
    let clear = maze();
    let library = only_turn(&clear, k);
    let closure = Closure::default();
    let blocked = boxed_at_corner(&clear, k + 2);
    let mut agent = AgentPilot::new(&blocked, &library, &closure);
    // (The flight itself ends on the box, past turn 12's entry.)
    let (report, _) = fly(&blocked, &mut agent, &FlightOptions::default());
    assert_eq!(report.turns[k].authority, "geometric");
    let why = report.turns[k]
        .decision
        .as_ref()
        .and_then(|d| d.veto.clone())
        .unwrap_or_default();
    assert!(why.contains(&format!("obstacle {}", blocked.solids.len() - 1)), "{why}");
    let predicted: Vec<f64> = agent
        .unknown_entries()
        .iter()
        .filter(|(turn, _)| *turn == k + 1)
        .map(|(_, state)| state.velocity_mps.norm())
        .collect();
    assert!(!predicted.is_empty(), "the rollout recorded no state at turn {}", k + 1);
    let fresh = states_met(&blocked, &library, &closure, &AgentConfig::default(), 2);
    let next: Vec<(&str, f64)> = fresh
        .iter()
        .filter(|(label, _)| label.contains(&format!("turn {} (", k + 1)))
        .map(|(label, m)| (label.as_str(), m.state.entry_speed_mps))
        .collect();
    // The flight flew the baseline up to turn 12 (nothing else is known):
    // its real entry there is learned as before, and the prediction beside
    // it, since the primitive would have left turn 11 faster.
    let real: Vec<f64> = next
        .iter()
        .filter(|(label, _)| label.ends_with("(pass 2)"))
        .map(|&(_, u)| u)
        .collect();
    assert_eq!(real.len(), 1, "{next:?}");
    assert!(
        predicted.iter().all(|u| u - real[0] > 0.5 * closure.epsilon_u_mps),
        "{predicted:?} vs the baseline's {real:?}: the prediction is not faster, the case under test is gone"
    );
    assert!(
        next.iter()
            .any(|(label, u)| label.ends_with("(pass 2, predicted)") && (u - predicted[0]).abs() < 1e-9),
        "{next:?}"
    );
}

#[test]
fn rolling_out_the_airframes_in_parallel_decides_exactly_as_one_after_the_other() {
    // Turn 11 known, turn 12 not: its rollouts record predicted entries at
    // turn 12. With the box at turn 13's corner the nominal airframe vetoes
    // the hand-over, and the parallel check may have rolled out the other
    // two airframes by then: it must keep only what the sequential check saw.
    // (Whether they got that far depends on the threads' timing; the merge
    // itself is unit-tested in `agent`.)
    let k = 11;
    let clear = maze();
    let library = only_turn(&clear, k);
    let closure = Closure::default();
    let cases = [
        (clear.clone(), None, "primitive"),
        (boxed_at_corner(&clear, k + 2), None, "geometric"),
        (clear, Some(3), "primitive"),
    ];
    for (m, seed, authority) in cases {
        let flown = |parallel_rollouts: bool| {
            let config = AgentConfig {
                parallel_rollouts,
                ..AgentConfig::default()
            };
            let mut agent = AgentPilot::with_config(&m, &library, &closure, config);
            let options = FlightOptions {
                seed,
                ..FlightOptions::default()
            };
            let (report, _) = fly(&m, &mut agent, &options);
            (report, agent.unknown_entries().to_vec())
        };
        let (one_by_one, entries_one_by_one) = flown(false);
        let (parallel, entries_parallel) = flown(true);
        assert!(
            !entries_one_by_one.is_empty(),
            "no predicted entry: the case under test is gone"
        );
        assert_eq!(
            one_by_one.turns[k].authority, authority,
            "{:?}",
            one_by_one.turns[k].decision
        );
        assert_eq!(parallel, one_by_one);
        assert_eq!(entries_parallel, entries_one_by_one);
    }
}
