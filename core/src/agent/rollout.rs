//! The rollout simulation before a hand-over: the primitive from the
//! vehicle's estimate, then the geometric controller's recovery on the
//! shifted reference through the turns that follow, in the real course.

use super::choice::ChoiceContext;
use super::pilot::AgentPilot;
use super::{Abandoned, TurnEntry};
use crate::control::PrimitiveFlyer;
use crate::dynamics::{allocate, Environment, Quadrotor, State};
use crate::mission::{check_crash_with_margin, Mission, PathTracker};

/// One candidate's hand-over as a rollout checks it: turn `k`'s primitive
/// (`flyer`) flown from `estimate` at flight time `t_s`, with `lookahead`
/// nested choices of later turns allowed.
#[derive(Clone, Copy)]
pub(super) struct Handover<'h> {
    pub mission: &'h Mission,
    pub k: usize,
    pub estimate: &'h State,
    pub t_s: f64,
    pub flyer: &'h PrimitiveFlyer,
    pub lookahead: usize,
}

/// Longest recovery a rollout simulates, however many turns the switch leaves
/// to the baseline after the hand-back.
pub const MAX_ROLLOUT_RECOVERY_S: f64 = 3.0;

/// Where in a rollout something happened, for the veto's explanation.
fn phase(tau_s: f64, primitive_s: f64) -> String {
    if tau_s < primitive_s {
        format!("{tau_s:.2} s into the primitive")
    } else {
        format!("{:.2} s into the recovery", tau_s - primitive_s)
    }
}

impl AgentPilot<'_> {
    /// The safety check before taking authority: simulate the primitive from
    /// the current estimate and then the geometric controller's recovery on
    /// the shifted reference, in the real course (the learning world had no
    /// obstacles). `Err` says why the turn stays with the baseline.
    ///
    /// The recovery is followed through the next turn. When the vehicle
    /// reaches the next turn's entry and `lookahead` allows, the rollout asks
    /// the switch what it would do there, as the flight will: if that turn's
    /// primitive passes its own rollout from the predicted state, the agent
    /// will fly it and this rollout is done; otherwise the geometric
    /// controller flies the next turn here too, as it would then, and the
    /// rollout goes on through the turn after it (and so on, within
    /// [`MAX_ROLLOUT_RECOVERY_S`]) asking the switch again there. Stopping at
    /// the first turn left to the baseline let a nominal racing flight crash:
    /// a hand-back tracked through a geometric turn 13 swung 0.3 m wide in
    /// turn 14.
    ///
    /// A nested rollout (`lookahead` 0) asks no one and follows the baseline
    /// through every later turn within the cap, so that its verdict is at
    /// least as strict as the one the flight will reach at that turn with
    /// its own lookahead: a nested "pass" that the real choice then vetoed
    /// would leave a hand-back error nobody checked past that turn.
    pub(super) fn rollout(
        &self,
        handover: Handover<'_>,
        model: &Quadrotor,
        unknown: &mut Vec<TurnEntry>,
        abandoned: &Abandoned<'_>,
    ) -> Result<(), String> {
        let Handover {
            mission,
            k,
            estimate,
            t_s,
            flyer,
            lookahead,
        } = handover;
        let mut flyer = flyer.clone();
        let turn = &mission.turns[k];
        let dt = 1e-3;
        let every = 4;
        let duration = flyer.duration_s();
        let shift = t_s + duration - turn.exit_ref_time_s;
        let mut pilot = self.baseline.clone();
        let mut tracker = PathTracker::at_arc(&mission.path, turn.entry_arc_m);
        let mut state = *estimate;
        let mut cmd = nalgebra::Vector4::zeros();
        // The recovery is followed at least through the next turn: a hand-back
        // that leaves the vehicle a little off can still be tracked on a
        // straight, and then swing past the bound in the next corner, where
        // the geometric controller at its limit has no margin left.
        let steps_through = |j: usize| -> usize {
            let through_s = mission
                .turns
                .get(j)
                .map_or(0.0, |next| next.exit_ref_time_s - turn.exit_ref_time_s)
                .min(MAX_ROLLOUT_RECOVERY_S);
            let recovery_s = self.config.rollout_recovery_s.max(through_s);
            ((duration + recovery_s) / dt).round() as usize
        };
        let mut steps = if lookahead == 0 {
            steps_through(mission.turns.len().saturating_sub(1))
        } else {
            steps_through(k + 1)
        };
        // The next turn the rollout has not yet asked the switch about.
        let mut next_k = k + 1;
        let mut step = 0;
        while step < steps {
            let tau = step as f64 * dt;
            if step % every == 0 {
                if abandoned() {
                    return Err("abandoned: its verdict is no longer needed".into());
                }
                cmd = if tau < duration {
                    allocate(&mission.vehicle, &flyer.wrench(tau, &state))
                } else {
                    let reference = pilot.reference(mission, t_s + tau - shift);
                    pilot.track(mission, &state, &reference)
                };
                let (deviation, progress_m) = tracker.update(&mission.path, &state.position_m);
                if tau >= duration && lookahead > 0 {
                    if let Some(next) = mission.turns.get(next_k).filter(|n| progress_m >= n.entry_arc_m) {
                        let midway = next.exit_arc_m - 0.5 * (next.exit_arc_m - next.entry_arc_m);
                        if progress_m <= midway {
                            let context = ChoiceContext {
                                mission,
                                t_s: t_s + tau,
                                lookahead: lookahead - 1,
                                parallel: false,
                                abandoned,
                            };
                            let (decision, next_flyer) = self.choose(context, next_k, &state, unknown);
                            if next_flyer.is_some() {
                                return Ok(());
                            }
                            // Unknown (and not for being off the entry point:
                            // from there no primitive may fly the turn at all).
                            if !decision.confident && decision.veto.is_none() {
                                unknown.push((next_k, state));
                            }
                        }
                        // The switch leaves that turn to the geometric
                        // controller: follow it through the turn after, too,
                        // since the hand-back's error can still be there.
                        next_k += 1;
                        steps = steps.max(steps_through(next_k));
                    }
                }
                if deviation > self.config.rollout_max_deviation_m {
                    return Err(format!(
                        "rollout deviates {deviation:.2} m from the path {}",
                        phase(tau, duration)
                    ));
                }
            }
            if let Some(crash) = check_crash_with_margin(mission, &state.position_m, self.config.rollout_clearance_m) {
                return Err(format!("rollout predicts {crash} {}", phase(tau, duration)));
            }
            state = model.step(&state, &cmd, &Environment::default(), dt);
            step += 1;
        }
        Ok(())
    }
}
