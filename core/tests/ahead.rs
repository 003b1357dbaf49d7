//! Deciding ahead: a pilot whose turn decisions are prepared from a predicted
//! entry (as a vehicle on a clock does) flies exactly like one deciding at
//! the entry when the prediction is exact, refuses a prepared primitive when
//! the vehicle enters off the prediction, leaves an unprepared turn to the
//! baseline, and measures every turn a primitive flew.

use swoop_core::agent::{AgentConfig, AgentPilot, TurnOutcome};
use swoop_core::course::Course;
use swoop_core::learning::{course_turns, flatness_prior, refine_prior, EpisodeConfig, RefineConfig};
use swoop_core::library::{ActionRecord, Closure, LearnedManeuver, Library};
use swoop_core::mission::{fly, Flight, FlightOptions, FlightReport, Mission, MissionConfig};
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

/// Every maze turn with one refined flatness prior at Q 1.
fn refined_library(m: &Mission) -> Library {
    Library {
        maneuvers: course_turns(m)
            .into_iter()
            .map(|(label, man)| LearnedManeuver {
                label,
                state: man.state.clone(),
                nominal_duration_s: man.nominal_duration_s,
                actions: flatness_prior(&man, 8.0, 2)
                    .map(|prior| ActionRecord {
                        primitive: refine_prior(
                            &m.quad,
                            &man,
                            &prior,
                            8.0,
                            &EpisodeConfig::default(),
                            &RefineConfig { iterations: 3 },
                        ),
                        q: 1.0,
                        visits: 1,
                    })
                    .into_iter()
                    .collect(),
            })
            .collect(),
    }
}

/// A flight whose pilot decides ahead: every 20 ms cycle, once the next
/// turn's entry is within `lead_s` at the current speed, its entry is
/// predicted and its decision prepared and offered at once (`prepare`
/// false: never prepared). Returns the report, the outcomes measured, the
/// pilot's entry errors (m) and how many turns it entered unprepared.
fn fly_ahead(
    m: &Mission,
    library: &Library,
    config: AgentConfig,
    options: &FlightOptions,
    prepare: bool,
) -> (FlightReport, Vec<TurnOutcome>, Vec<f64>, usize) {
    let lead_s = 0.5;
    let mut flight = Flight::new(m, options);
    let mut pilot = AgentPilot::with_config(m, library, &Closure::default(), config).deciding_ahead();
    let mut outcomes = Vec::new();
    let mut prepared_up_to = 0;
    loop {
        if let Some(k) = pilot.next_turn().filter(|k| prepare && *k >= prepared_up_to) {
            let speed_mps = flight.estimate().velocity_mps.norm().max(0.1);
            if (m.turns[k].entry_arc_m - flight.progress_m()) / speed_mps <= lead_s {
                if let Some(p) = pilot.predict_entry(m, flight.estimate_time_s(), flight.estimate(), k) {
                    assert_eq!(p.turn, k);
                    let prepared = pilot.prepare(m, &p);
                    pilot.offer(prepared);
                }
                prepared_up_to = k + 1;
            }
        }
        let t_s = flight.time_s();
        let flying = flight.advance_to(t_s + 0.02, &mut pilot);
        outcomes.extend(pilot.take_outcomes());
        if !flying {
            break;
        }
    }
    let errors = pilot.entry_errors().iter().map(|e| e.off_m).collect();
    let unprepared = pilot.unprepared_entries();
    (flight.finish(&pilot).0, outcomes, errors, unprepared)
}

#[test]
fn an_exact_prediction_flies_exactly_the_decisions_made_at_the_entry() {
    let m = maze();
    let library = refined_library(&m);
    // Deciding ahead checks a hand-back with the baseline through every
    // later turn: the same as deciding at the entry with no lookahead.
    let config = AgentConfig {
        parallel_rollouts: false,
        rollout_lookahead_turns: 0,
        ..AgentConfig::default()
    };
    let options = FlightOptions::default();
    let at_entry = fly(
        &m,
        &mut AgentPilot::with_config(&m, &library, &Closure::default(), config),
        &options,
    )
    .0;
    let (ahead, outcomes, errors, _) = fly_ahead(&m, &library, config, &options, true);
    let flown = at_entry.turns.iter().filter(|t| t.authority == "primitive").count();
    assert!(flown >= 3, "too few primitive turns for the case to mean much: {flown}");
    // Still air, the nominal airframe, no sensor noise: the prediction is the
    // flight, to rounding (the pilot's reference is recomputed once more for
    // the estimate the prediction starts from).
    assert!(errors.iter().all(|e| *e < 1e-9), "{errors:?}");
    assert_eq!(ahead.navigation_time_s, at_entry.navigation_time_s);
    for (a, b) in ahead.turns.iter().zip(&at_entry.turns) {
        assert_eq!(a.authority, b.authority, "turn {}", a.index);
        assert_eq!(a.entry_time_s, b.entry_time_s, "turn {}", a.index);
        let (da, db) = (a.decision.as_ref().unwrap(), b.decision.as_ref().unwrap());
        assert_eq!(
            (&da.primitive, &da.veto, da.q),
            (&db.primitive, &db.veto, db.q),
            "turn {}",
            a.index
        );
    }
    // One outcome per primitive turn, in order, measured as eqs 10–13 expect.
    let turns: Vec<usize> = ahead
        .turns
        .iter()
        .enumerate()
        .filter(|(_, t)| t.authority == "primitive")
        .map(|(k, _)| k)
        .collect();
    assert_eq!(outcomes.iter().map(|o| o.turn).collect::<Vec<_>>(), turns);
    for o in &outcomes {
        let primitive = ahead.turns[o.turn]
            .decision
            .as_ref()
            .and_then(|d| d.primitive.clone())
            .unwrap();
        assert_eq!(o.time_s, primitive.duration_s);
        assert!(o.primitive_id.is_none(), "a local library has no store ids");
        assert!(o.mean_deviation_m.is_finite() && o.mean_deviation_m < 0.1, "{o:?}");
        assert!(o.goal_deviation_m.is_finite() && o.goal_deviation_m < 0.3, "{o:?}");
    }
}

#[test]
fn a_turn_nobody_prepared_stays_with_the_baseline() {
    let m = maze();
    let library = refined_library(&m);
    let (report, outcomes, _, unprepared) =
        fly_ahead(&m, &library, AgentConfig::default(), &FlightOptions::default(), false);
    assert!(report.succeeded());
    assert!(outcomes.is_empty());
    assert_eq!(unprepared, m.turns.len());
    for t in &report.turns {
        assert_eq!(t.authority, "geometric");
        let veto = t.decision.as_ref().and_then(|d| d.veto.clone()).unwrap_or_default();
        assert!(veto.contains("no decision was ready"), "{veto}");
    }
}

#[test]
fn a_vehicle_entering_off_the_prediction_keeps_the_baseline() {
    let m = maze();
    let library = refined_library(&m);
    // Gusts, the mass draw and sensor noise move the real entry off the
    // prediction; with a tolerance of a micrometre nothing may fly.
    let options = FlightOptions {
        seed: Some(3),
        ..FlightOptions::default()
    };
    let strict = AgentConfig {
        ahead_entry_tolerance_m: 1e-6,
        ..AgentConfig::default()
    };
    let (report, outcomes, errors, _) = fly_ahead(&m, &library, strict, &options, true);
    assert!(report.succeeded());
    assert!(!errors.is_empty(), "no prepared primitive: the case under test is gone");
    assert!(outcomes.is_empty());
    let refused = report
        .turns
        .iter()
        .filter(|t| {
            t.decision
                .as_ref()
                .and_then(|d| d.veto.as_deref())
                .is_some_and(|v| v.contains("from the predicted entry"))
        })
        .count();
    assert_eq!(refused, errors.len());
    assert!(report.turns.iter().all(|t| t.authority == "geometric"));
    // The default tolerance lets the same flight's prepared primitives fly.
    let (relaxed, _, _, _) = fly_ahead(&m, &library, AgentConfig::default(), &options, true);
    assert!(relaxed.succeeded());
    assert!(relaxed.turns.iter().any(|t| t.authority == "primitive"));
}
