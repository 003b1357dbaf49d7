//! Training on a course's own turns, in passes. Pass 1 learns each turn as
//! the baseline enters it. Once the agent flies some turns faster, it enters
//! the later ones in other states (faster, elsewhere in time), so each further
//! pass flies the agent with the library so far, records the states it
//! really enters every turn in, and learns those too — the library grows by
//! the states the agent meets, incrementally, as in the paper's eq (7) view
//! of experience. It also learns the states the agent's rollouts predicted
//! it would enter later turns in after a hand-over, where the switch was not
//! confident: a hand-over vetoed for want of a primitive at the next turn is
//! never flown, so no flight would ever meet those states.

use super::batch::train_all;
use super::catalog::course_turns;
use super::trainer::LearningConfig;
use crate::agent::{AgentConfig, AgentPilot};
use crate::library::{Closure, Library, PrimitiveSource};
use crate::maneuver::Maneuver;
use crate::mission::{fly, FlightOptions, Mission};

/// Learn `mission`'s turns in `passes` passes (at least 1).
pub fn train_course(
    mission: &Mission,
    config: &LearningConfig,
    seed: u64,
    threads: usize,
    passes: usize,
    closure: &Closure,
    progress: &(dyn Fn(usize) + Sync),
) -> Library {
    let first = course_turns(mission);
    let mut library = train_all(&mission.quad, &first, config, seed, threads, progress);
    for pass in 1..passes.max(1) {
        let fresh = states_met(mission, &library, closure, &pass_agent(config), pass + 1);
        if fresh.is_empty() {
            break;
        }
        let more = train_all(
            &mission.quad,
            &fresh,
            config,
            pass_seed(seed, pass + 1),
            threads,
            progress,
        );
        library.maneuvers.extend(more.maneuvers);
    }
    library
}

/// The agent a later pass flies: the default one, flying primitives the way
/// the episodes do.
pub fn pass_agent(config: &LearningConfig) -> AgentConfig {
    AgentConfig {
        primitive_feedback: config.episode.primitive_feedback,
        ..AgentConfig::default()
    }
}

/// The run seed of pass `pass` (1-based): each pass explores afresh.
pub fn pass_seed(seed: u64, pass: usize) -> u64 {
    seed.wrapping_add(pass.saturating_sub(1) as u64)
}

/// The maneuvers of pass `pass` (≥ 2): fly the agent `agent` with `library`, record
/// the state it really enters each turn in, and keep those the library is
/// not yet confident about, labelled with the pass; then the states its
/// rollouts predicted it would enter later turns in after a hand-over,
/// where the switch was not confident (labelled "predicted").
pub fn states_met(
    mission: &Mission,
    library: &Library,
    closure: &Closure,
    agent: &AgentConfig,
    pass: usize,
) -> Vec<(String, Maneuver)> {
    let options = FlightOptions {
        record_trace: true,
        ..FlightOptions::default()
    };
    let mut pilot = AgentPilot::with_config(mission, library, closure, *agent);
    let (report, trace) = fly(mission, &mut pilot, &options);
    let mut fresh: Vec<(String, Maneuver)> = Vec::new();
    // (turn, entry speed) of each maneuver in `fresh`.
    let mut learned: Vec<(usize, f64)> = Vec::new();
    for (turn, seen) in mission.turns.iter().zip(&report.turns) {
        let Some(at) = seen.entry_time_s else { continue };
        let Some(row) = trace.iter().find(|r| r.t_s >= at - 1e-9) else {
            continue;
        };
        let Some(m) = Maneuver::of_turn(mission, turn) else {
            continue;
        };
        let m = m.entered_as(&row.state);
        // Only states the library cannot fly yet are worth learning: those it
        // is not confident about, and those whose primitive the agent's
        // rollout vetoed from the state it really arrived in.
        let vetoed = seen.decision.as_ref().is_some_and(|d| d.confident && d.veto.is_some());
        if vetoed || !library.decide(&m.state, closure).confident {
            learned.push((turn.index, m.state.entry_speed_mps));
            fresh.push((
                format!("{} turn {} (pass {})", mission.course.name, turn.index, pass),
                m,
            ));
        }
    }
    // And the states the rollouts predicted for later turns where the
    // switch was not confident (no ε-close state with a positive-Q, swift
    // primitive): learning them lets the next pass hand a turn over even
    // when the primitive leaves the next one faster than any flight has
    // entered it. One per turn and band of ε_u / 2 in entry speed (against
    // the real entries above too), so that the states learned cover every
    // entry speed predicted with half of ε_u to spare.
    for &(k, state) in pilot.unknown_entries() {
        let Some(m) = Maneuver::of_turn(mission, &mission.turns[k]) else {
            continue;
        };
        let m = m.entered_as(&state);
        let u = m.state.entry_speed_mps;
        let covered = learned
            .iter()
            .any(|&(j, v)| j == k && (v - u).abs() <= 0.5 * closure.epsilon_u_mps);
        if covered || library.decide(&m.state, closure).confident {
            continue;
        }
        learned.push((k, u));
        fresh.push((
            format!("{} turn {} (pass {}, predicted)", mission.course.name, k, pass),
            m,
        ));
    }
    fresh
}
