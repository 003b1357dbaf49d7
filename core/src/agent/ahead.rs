//! Deciding a turn ahead of its entry: a vehicle on a clock cannot spend a
//! control cycle on the switch's lookup and the rollouts (~17 ms of CPU), so
//! it predicts where it will enter the next turn, has the decision made from
//! there on a worker, and at the entry flies it only if the vehicle really
//! arrived where the rollout started.

use super::choice::{not_confident, ChoiceContext};
use super::pilot::AgentPilot;
use super::TurnEntry;
use crate::control::PrimitiveFlyer;
use crate::decision::Decision;
use crate::dynamics::{Environment, State};
use crate::mission::{check_crash, Mission, Pilot};

/// Longest a prediction simulates ahead of the vehicle.
pub const MAX_PREDICTION_S: f64 = 2.0;
/// The prediction's physics step and control rate: the flight's (1 kHz, 250 Hz),
/// so the predicted entry is the state at the control update the pilot will
/// enter the turn in.
const PREDICTION_DT_S: f64 = 1e-3;
const PREDICTION_CONTROL_EVERY: usize = 4;

/// Where and when the vehicle is predicted to enter a turn (flight time, and
/// the state as the pilot will know it there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    pub turn: usize,
    pub time_s: f64,
    pub state: State,
}

/// A turn's decision made ahead, from a predicted entry: the switch's answer,
/// and the primitive whose rollout passed from there, if one did.
#[derive(Debug, Clone)]
pub struct PreparedTurn {
    pub(super) prediction: Prediction,
    pub(super) decision: Decision,
    pub(super) flyer: Option<PrimitiveFlyer>,
    pub(super) unknown: Vec<TurnEntry>,
}

/// How far the real entry was from the predicted one, for a turn whose
/// prepared primitive passed its rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EntryError {
    pub off_m: f64,
    pub off_mps: f64,
    /// Beyond the agent's tolerance: the baseline flew the turn.
    pub refused: bool,
}

impl PreparedTurn {
    pub fn turn(&self) -> usize {
        self.prediction.turn
    }

    pub fn prediction(&self) -> &Prediction {
        &self.prediction
    }

    pub fn decision(&self) -> &Decision {
        &self.decision
    }

    /// A primitive passed its rollout from the predicted entry.
    pub fn will_fly(&self) -> bool {
        self.flyer.is_some()
    }
}

impl<'a> AgentPilot<'a> {
    /// The same pilot, taking each turn's decision from [`Self::offer`]
    /// instead of making it at the entry; a turn nobody prepared stays with
    /// the geometric controller.
    pub fn deciding_ahead(mut self) -> Self {
        self.ahead = true;
        self
    }

    /// The next turn whose entry the pilot has not reached; `None` past the last.
    pub fn next_turn(&self) -> Option<usize> {
        (self.next_turn < self.maneuvers.len()).then_some(self.next_turn)
    }

    /// Where the vehicle, now in `estimate` at flight time `t_s`, will enter
    /// turn `turn` (the next one or a later one): this pilot's own commands
    /// (a primitive in flight, its hand-back, the decisions offered for the
    /// turns before, the geometric controller) flown on the nominal airframe
    /// in still air, for at most [`MAX_PREDICTION_S`]. `None` for a turn
    /// already entered, when the entry is not reached in that time, or when
    /// the predicted flight crashes on the way.
    pub fn predict_entry(&self, mission: &Mission, t_s: f64, estimate: &State, turn: usize) -> Option<Prediction> {
        if turn < self.next_turn || turn >= self.maneuvers.len() {
            return None;
        }
        let mut pilot = self.clone();
        pilot.ahead = true;
        let mut state = *estimate;
        let mut rotor_radps = nalgebra::Vector4::zeros();
        let steps = (MAX_PREDICTION_S / PREDICTION_DT_S).round() as usize;
        for step in 0..steps {
            let t = t_s + step as f64 * PREDICTION_DT_S;
            if step % PREDICTION_CONTROL_EVERY == 0 {
                rotor_radps = pilot.command(mission, t, &state).rotor_radps;
                if pilot.next_turn > turn {
                    return Some(Prediction { turn, time_s: t, state });
                }
            }
            if check_crash(mission, &state.position_m).is_some() {
                return None;
            }
            state = mission
                .quad
                .step(&state, &rotor_radps, &Environment::default(), PREDICTION_DT_S);
        }
        None
    }

    /// The decision for `prediction`'s turn as if the vehicle were at its
    /// entry: the switch, then the rollouts from the predicted state. The
    /// slow part (lookup and rollouts), meant for a worker thread.
    ///
    /// The rollouts assume the geometric controller flies every later turn
    /// (no nested choice, as at lookahead 0): a pilot deciding ahead cannot
    /// count on its next turn's decision, which may come back late or be
    /// refused at the entry, and a hand-back checked only up to a primitive
    /// that then does not fly is a hand-back nobody checked (one crash in a
    /// 100-vehicle maze fleet before this).
    pub fn prepare(&self, mission: &Mission, prediction: &Prediction) -> PreparedTurn {
        let mut unknown = Vec::new();
        let context = ChoiceContext {
            mission,
            t_s: prediction.time_s,
            lookahead: 0,
            parallel: self.config.parallel_rollouts,
            abandoned: &|| false,
        };
        let (decision, flyer) = self.choose(context, prediction.turn, &prediction.state, &mut unknown);
        PreparedTurn {
            prediction: *prediction,
            decision,
            flyer,
            unknown,
        }
    }

    /// Turns entered with no decision offered for them (they went to the
    /// geometric controller).
    pub fn unprepared_entries(&self) -> usize {
        self.unprepared_entries
    }

    /// Each prepared primitive's entry error, in the order the turns were
    /// entered (flown or refused for being off).
    pub fn entry_errors(&self) -> &[EntryError] {
        &self.entry_errors
    }

    /// Hand the pilot a prepared decision; it is used at that turn's entry
    /// (a later offer for the same turn replaces it).
    pub fn offer(&mut self, prepared: PreparedTurn) {
        if let Some(slot) = self.prepared.get_mut(prepared.turn()) {
            *slot = Some(prepared);
        }
    }

    /// Turn `k`'s prepared decision at its entry in `estimate`: flown only if
    /// the vehicle arrived within the tolerance of the entry its rollout
    /// started from (otherwise the rollout's verdict says nothing about it).
    pub(super) fn take_prepared(&mut self, k: usize, estimate: &State) -> (Decision, Option<PrimitiveFlyer>) {
        let Some(prepared) = self.prepared.get_mut(k).and_then(Option::take) else {
            self.unprepared_entries += 1;
            let decision = Decision {
                veto: Some("no decision was ready at the entry".into()),
                ..not_confident()
            };
            return (decision, None);
        };
        self.unknown_entries.extend(prepared.unknown);
        let mut decision = prepared.decision;
        let predicted = &prepared.prediction.state;
        let off_m = (estimate.position_m - predicted.position_m).norm();
        let off_mps = (estimate.velocity_mps - predicted.velocity_mps).norm();
        let refused = off_m > self.config.ahead_entry_tolerance_m || off_mps > self.config.ahead_entry_tolerance_mps;
        if prepared.flyer.is_some() {
            self.entry_errors.push(EntryError {
                off_m,
                off_mps,
                refused,
            });
        }
        if prepared.flyer.is_some() && refused {
            decision.veto = Some(format!(
                "entered {off_m:.3} m and {off_mps:.2} m/s from the predicted entry its rollout checked"
            ));
            return (decision, None);
        }
        (decision, prepared.flyer)
    }
}
