//! The agent (paper IV-C): fly the nominal trajectory with the geometric
//! controller; at each turn the library is confident about (eq 14), hand
//! authority to the best learned primitive; when it ends, hand authority back
//! at the local goal, with the rest of the reference shifted in time.

use crate::control::PrimitiveFlyer;
use crate::dynamics::{allocate, Quadrotor, State};
use crate::library::{Closure, Decision, PrimitiveSource};
use crate::maneuver::Maneuver;
use crate::mission::{check_crash_with_margin, Authority, BaselinePilot, Command, Mission, PathTracker, Pilot};
use nalgebra::Vector3;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A primitive in flight.
#[derive(Debug, Clone)]
struct Active {
    turn: usize,
    flyer: PrimitiveFlyer,
    started_s: f64,
    maneuver: Maneuver,
}

/// The agent's safety settings around a hand-over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentConfig {
    /// A vehicle further than this from a turn's entry point is not in the
    /// state the primitive was learned from (it starts at the entry point), so
    /// the switch leaves the turn to the geometric controller.
    pub entry_tolerance_m: f64,
    /// The rollout before a hand-over simulates this long past the primitive's end.
    pub rollout_recovery_s: f64,
    /// Largest predicted deviation from the path the rollout accepts (a margin
    /// under the flight's crash bound for what the prediction cannot know:
    /// gusts, noise, the mass error).
    pub rollout_max_deviation_m: f64,
    /// Clearance beyond the collision radius the predicted flight must keep.
    /// The planner keeps the path 0.15 m beyond the collision radius from
    /// walls, so 0.1 m left a primitive 5 cm to cut a corner by (maze turn 14:
    /// every candidate vetoed 0.56 s in); 0.06 m is the margin the deviation
    /// bound keeps too (0.30 − 0.24 m). With the mass models below, maze over
    /// training seeds 0–5: 24.5 → 24.9 % nominal, no held-out crash.
    pub rollout_clearance_m: f64,
    /// How deep a rollout may nest the switch's choice at a later turn it
    /// reaches (each later turn is asked once; see the rollout in `AgentPilot`).
    /// At depth 0 the rollout assumes the baseline flies every later turn.
    pub rollout_lookahead_turns: usize,
    /// How many of the switch's candidates (best Q first) a turn may try when
    /// the rollout vetoes the best: a primitive a little slower that keeps
    /// clear of the wall still beats handing the turn to the baseline.
    pub rollout_candidates: usize,
    /// The rollout is flown at the nominal mass and at nominal × (1 + this)
    /// and × (1 − [`Self::rollout_lighter_fraction`]): the airframe's true
    /// mass is not known to the agent (the disturbance model draws it within
    /// ±5 %), and a hand-back that the nominal model recovers from can leave a
    /// heavier vehicle past the bound in the next corner, where the geometric
    /// controller at its limit has no margin. The heavy side is the one that
    /// crashes — every held-out crash so far drew a mass 4.4–5 % heavy (the
    /// last, after the clearance change, 4.4–4.7 %), in a
    /// corner where the baseline itself peaks at 0.296–0.299 m of 0.3 — so it
    /// is checked at the disturbance model's full +5 %. With ±3.5 % (and the
    /// 0.06 m clearance) the agent crashed in 1 of 800 held-out maze flights
    /// (training seeds 0–3, flight seeds 1001–1200), with +5 / −3.5 % in none
    /// of 600 (training seeds 0–2); without mass models, in 9 of 200.
    pub rollout_heavier_fraction: f64,
    /// The light side of the rollout's airframes (see above): 3.5 %; no
    /// crash has come from a light airframe.
    pub rollout_lighter_fraction: f64,
    /// Roll out each candidate's airframes on threads of their own at a turn
    /// entry: the same decisions as one after the other (the verdict and the
    /// recorded entries of the airframes in order up to the first veto), sooner
    /// on a machine with cores to spare. `false` runs them one after the other.
    pub parallel_rollouts: bool,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            entry_tolerance_m: 0.3,
            rollout_recovery_s: 0.8,
            rollout_max_deviation_m: 0.24,
            rollout_clearance_m: 0.06,
            rollout_lookahead_turns: 1,
            rollout_candidates: 4,
            rollout_heavier_fraction: 0.05,
            rollout_lighter_fraction: 0.035,
            parallel_rollouts: true,
        }
    }
}

#[derive(Clone)]
pub struct AgentPilot<'a> {
    baseline: BaselinePilot,
    source: &'a dyn PrimitiveSource,
    closure: Closure,
    config: AgentConfig,
    /// The airframes a rollout is flown with (see `rollout_heavier_fraction`).
    rollout_models: Vec<Quadrotor>,
    /// The decision of each turn, made online as the vehicle enters it: the
    /// shape comes from the nominal path, u is the vehicle's speed then
    /// (eq 8: "the state of the quadcopter right before the maneuver").
    decisions: Vec<Option<Decision>>,
    maneuvers: Vec<Option<Maneuver>>,
    tracker: PathTracker,
    /// Reference time = flight time − shift; grows by what each primitive saves.
    shift_s: f64,
    next_turn: usize,
    active: Option<Active>,
    /// Entry states the rollouts predicted at later turns where the switch
    /// was not confident, with the turn (see [`Self::unknown_entries`]).
    unknown_entries: Vec<(usize, State)>,
}

/// The primitive flyer for maneuver `m`, in the world frame.
fn flyer_for(mission: &Mission, m: &Maneuver, primitive: crate::primitive::Primitive) -> PrimitiveFlyer {
    let world_path: Vec<Vector3<f64>> = m.path_m.iter().map(|p| m.frame.to_world(p)).collect();
    PrimitiveFlyer::new(
        &mission.vehicle,
        primitive,
        m.frame.heading_rad,
        world_path,
        m.path_time_s.clone(),
    )
}

/// One candidate's hand-over as a rollout checks it: turn `k`'s primitive
/// (`flyer`) flown from `estimate` at flight time `t_s`, with `lookahead`
/// nested choices of later turns allowed.
#[derive(Clone, Copy)]
struct Handover<'h> {
    mission: &'h Mission,
    k: usize,
    estimate: &'h State,
    t_s: f64,
    flyer: &'h PrimitiveFlyer,
    lookahead: usize,
}

/// A predicted entry state at a later turn: (turn index, state).
type TurnEntry = (usize, State);

/// Says a rollout's verdict is no longer wanted (a parallel sibling before
/// it vetoed already), so it may stop.
type Abandoned<'a> = dyn Fn() -> bool + Sync + 'a;

/// One airframe's rollout: its verdict and the entries it recorded.
type AirframeOutcome = (Result<(), String>, Vec<TurnEntry>);

/// What the sequential check would have given: the airframes in order, each
/// one's entries kept, up to and including the first veto. What came after
/// it is dropped — even a panic, since the sequential check would never have
/// run that airframe.
fn merge_in_order(
    outcomes: Vec<std::thread::Result<AirframeOutcome>>,
    unknown: &mut Vec<TurnEntry>,
) -> Result<(), String> {
    for outcome in outcomes {
        let (verdict, seen) = outcome.unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        unknown.extend(seen);
        verdict?;
    }
    Ok(())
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

fn not_confident() -> Decision {
    Decision::not_confident()
}

impl<'a> AgentPilot<'a> {
    pub fn new(mission: &Mission, source: &'a dyn PrimitiveSource, closure: &Closure) -> Self {
        Self::with_config(mission, source, closure, AgentConfig::default())
    }

    pub fn with_config(
        mission: &Mission,
        source: &'a dyn PrimitiveSource,
        closure: &Closure,
        config: AgentConfig,
    ) -> Self {
        let maneuvers: Vec<Option<Maneuver>> = mission.turns.iter().map(|t| Maneuver::of_turn(mission, t)).collect();
        let mut rollout_models = vec![mission.quad.clone()];
        let heavier = 1.0 + config.rollout_heavier_fraction;
        let lighter = 1.0 - config.rollout_lighter_fraction;
        for (k, fraction) in [
            (heavier, config.rollout_heavier_fraction),
            (lighter, config.rollout_lighter_fraction),
        ] {
            // A zero, negative or odd fraction adds no airframe on that side.
            if fraction > 0.0 && k.is_finite() && k > 0.0 {
                let mut v = mission.vehicle.clone();
                v.mass_kg *= k;
                rollout_models.push(Quadrotor::new(v));
            }
        }
        Self {
            baseline: BaselinePilot::new(mission),
            source,
            closure: *closure,
            config,
            rollout_models,
            decisions: vec![None; maneuvers.len()],
            maneuvers,
            tracker: PathTracker::new(),
            shift_s: 0.0,
            next_turn: 0,
            active: None,
            unknown_entries: Vec::new(),
        }
    }

    pub fn decisions(&self) -> &[Option<Decision>] {
        &self.decisions
    }

    /// The states the rollouts predicted the vehicle entering later turns in
    /// (for every candidate and airframe they checked, vetoed or not) where
    /// the switch was not confident — no ε-close state with a positive-Q,
    /// swift primitive — as (turn index, predicted world state), in the
    /// order met, over the pilot's life (one flight). A primitive that
    /// leaves a turn faster makes the next turn start faster than any flight
    /// has yet entered it; without a primitive for that state the rollout
    /// hands the next turn to the geometric controller, which cannot take it
    /// at that speed, and vetoes the first. Course training learns these
    /// states too, so primitives can chain.
    pub fn unknown_entries(&self) -> &[(usize, State)] {
        &self.unknown_entries
    }

    /// The switch at turn `k`, for a vehicle in `estimate` at its entry: its
    /// choice first, then up to `rollout_candidates − 1` fallbacks.
    fn decide(&self, k: usize, estimate: &State) -> Vec<Decision> {
        let Some(m) = &self.maneuvers[k] else {
            return vec![not_confident()];
        };
        let mut query = m.state.clone();
        query.entry_speed_mps = estimate.velocity_mps.norm();
        let ranked = self
            .source
            .decide_ranked(&query, &self.closure, self.config.rollout_candidates.max(1));
        let offset = (estimate.position_m - m.frame.origin_m).norm();
        if offset > self.config.entry_tolerance_m {
            let mut decision = ranked.into_iter().next().unwrap_or_else(not_confident);
            decision.confident = false;
            decision.primitive = None;
            decision.veto = Some(format!("vehicle {offset:.2} m from the entry point"));
            return vec![decision];
        }
        ranked
    }

    /// The first of turn `k`'s candidates whose rollout passes, with its
    /// flyer; otherwise the switch's choice with the veto of each candidate.
    /// The predicted unknown entries go to `unknown` (see
    /// [`Self::unknown_entries`]).
    ///
    /// With `parallel`, each candidate's airframes are rolled out on threads
    /// of their own: the decision is the slowest call of the flight (up to
    /// 30 ms on one core, over a 50 Hz cycle; BENCHMARKS.md). The verdict and
    /// the entries kept are those of the airframes in order up to the first
    /// veto, exactly what the sequential check gives, so a flight does not
    /// depend on how its threads were scheduled. Nested choices (inside a
    /// rollout) stay sequential.
    #[allow(clippy::too_many_arguments)]
    fn choose(
        &self,
        mission: &Mission,
        k: usize,
        estimate: &State,
        t_s: f64,
        lookahead: usize,
        unknown: &mut Vec<TurnEntry>,
        parallel: bool,
        abandoned: &Abandoned<'_>,
    ) -> (Decision, Option<PrimitiveFlyer>) {
        let mut ranked = self.decide(k, estimate).into_iter();
        let first = ranked.next().unwrap_or_else(not_confident);
        let Some(m) = &self.maneuvers[k] else {
            return (first, None);
        };
        let mut vetoes = Vec::new();
        for decision in std::iter::once(first.clone()).chain(ranked) {
            let Some(primitive) = decision.primitive.clone() else {
                break;
            };
            let flyer = flyer_for(mission, m, primitive);
            let handover = Handover {
                mission,
                k,
                estimate,
                t_s,
                flyer: &flyer,
                lookahead,
            };
            let verdict = if parallel && self.rollout_models.len() > 1 {
                self.rollout_airframes_in_parallel(handover, unknown, abandoned)
            } else {
                self.rollout_models
                    .iter()
                    .try_for_each(|model| self.rollout(handover, model, unknown, abandoned))
            };
            match verdict {
                Ok(()) => return (decision, Some(flyer)),
                Err(why) => vetoes.push(why),
            }
        }
        let mut decision = first;
        if let Some(why) = vetoes.first() {
            decision.veto = Some(match vetoes.len() {
                1 => why.clone(),
                n => format!(
                    "{why} (and {} other candidate{} vetoed)",
                    n - 1,
                    if n == 2 { "" } else { "s" }
                ),
            });
        }
        (decision, None)
    }

    /// [`Self::rollout`] for every airframe at once, one thread each, with
    /// the verdict and entries of the sequential check (see [`Self::choose`]).
    fn rollout_airframes_in_parallel(
        &self,
        handover: Handover<'_>,
        unknown: &mut Vec<TurnEntry>,
        abandoned: &Abandoned<'_>,
    ) -> Result<(), String> {
        // The first airframe (in order) that vetoed so far: the ones after it
        // no longer matter and give up.
        let first_veto_slot = AtomicUsize::new(usize::MAX);
        let first_veto = &first_veto_slot;
        let outcomes: Vec<std::thread::Result<AirframeOutcome>> = std::thread::scope(|scope| {
            let running: Vec<_> = self
                .rollout_models
                .iter()
                .enumerate()
                .map(|(i, model)| {
                    let run = move || {
                        let mut seen = Vec::new();
                        let moot = move || first_veto.load(Ordering::Relaxed) < i || abandoned();
                        let verdict = self.rollout(handover, model, &mut seen, &moot);
                        if verdict.is_err() {
                            first_veto.fetch_min(i, Ordering::Relaxed);
                        }
                        (verdict, seen)
                    };
                    // Where no thread can be had, this airframe runs here.
                    std::thread::Builder::new().spawn_scoped(scope, run).map_err(|_| run())
                })
                .collect();
            running
                .into_iter()
                .map(|thread| match thread {
                    Ok(handle) => handle.join(),
                    Err(done_here) => Ok(done_here),
                })
                .collect()
        });
        merge_in_order(outcomes, unknown)
    }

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
    fn rollout(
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
                            let (decision, next_flyer) = self.choose(
                                mission,
                                next_k,
                                &state,
                                t_s + tau,
                                lookahead - 1,
                                unknown,
                                false,
                                abandoned,
                            );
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
            state = model.step(&state, &cmd, &crate::dynamics::Environment::default(), dt);
            step += 1;
        }
        Ok(())
    }
}

impl Pilot for AgentPilot<'_> {
    fn controller_name(&self) -> &str {
        "agent"
    }

    fn turn_decision(&self, turn_index: usize) -> Option<Decision> {
        Some(
            self.decisions
                .get(turn_index)
                .cloned()
                .flatten()
                .unwrap_or_else(not_confident),
        )
    }

    fn command(&mut self, mission: &Mission, t_s: f64, estimate: &State) -> Command {
        let (_, progress_m) = self.tracker.update(&mission.path, &estimate.position_m);
        if let Some(active) = &mut self.active {
            let tau = t_s - active.started_s;
            if tau < active.flyer.duration_s() {
                let wrench = active.flyer.wrench(tau, estimate);
                let m = &active.maneuver;
                let fraction = tau / active.flyer.duration_s();
                let i = ((m.path_m.len() - 1) as f64 * fraction) as usize;
                return Command {
                    rotor_radps: allocate(&mission.vehicle, &wrench),
                    reference_m: m.frame.to_world(&m.path_m[i]),
                    authority: Authority::Primitive,
                };
            }
            // Hand back at the local goal: the reference resumes there now.
            self.shift_s = t_s - mission.turns[active.turn].exit_ref_time_s;
            self.active = None;
        }
        while self.next_turn < mission.turns.len() && progress_m >= mission.turns[self.next_turn].entry_arc_m {
            let k = self.next_turn;
            self.next_turn += 1;
            let turn = &mission.turns[k];
            // A turn passed while a previous primitive flew is left to the baseline.
            if progress_m > turn.exit_arc_m - 0.5 * (turn.exit_arc_m - turn.entry_arc_m) {
                continue;
            }
            let mut unknown = Vec::new();
            let (decision, flyer) = self.choose(
                mission,
                k,
                estimate,
                t_s,
                self.config.rollout_lookahead_turns,
                &mut unknown,
                self.config.parallel_rollouts,
                &|| false,
            );
            self.unknown_entries.extend(unknown);
            self.decisions[k] = Some(decision);
            if let (Some(mut flyer), Some(m)) = (flyer, &self.maneuvers[k]) {
                let wrench = flyer.wrench(0.0, estimate);
                let reference_m = m.frame.to_world(&Vector3::zeros());
                self.active = Some(Active {
                    turn: k,
                    flyer,
                    started_s: t_s,
                    maneuver: m.clone(),
                });
                return Command {
                    rotor_radps: allocate(&mission.vehicle, &wrench),
                    reference_m,
                    authority: Authority::Primitive,
                };
            }
        }
        let reference = self.baseline.reference(mission, t_s - self.shift_s);
        Command {
            rotor_radps: self.baseline.track(mission, estimate, &reference),
            reference_m: reference.flat.pos,
            authority: Authority::Geometric,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(turn: usize) -> TurnEntry {
        (turn, State::at_rest(Vector3::new(turn as f64, 0.0, 1.0), 0.0))
    }

    fn outcome(verdict: Result<(), &str>, turns: &[usize]) -> std::thread::Result<AirframeOutcome> {
        Ok((
            verdict.map_err(str::to_string),
            turns.iter().map(|t| entry(*t)).collect(),
        ))
    }

    fn panicked() -> std::thread::Result<AirframeOutcome> {
        Err(Box::new("a rollout panicked"))
    }

    #[test]
    fn the_merge_keeps_the_airframes_up_to_the_first_veto_and_nothing_after() {
        let mut unknown = Vec::new();
        let verdict = merge_in_order(
            vec![
                outcome(Ok(()), &[1]),
                outcome(Err("heavy vetoes"), &[2, 3]),
                outcome(Err("light vetoes"), &[4]),
            ],
            &mut unknown,
        );
        assert_eq!(verdict, Err("heavy vetoes".to_string()));
        assert_eq!(unknown, vec![entry(1), entry(2), entry(3)]);

        let mut unknown = vec![entry(0)];
        let verdict = merge_in_order(
            vec![outcome(Ok(()), &[1]), outcome(Ok(()), &[]), outcome(Ok(()), &[2])],
            &mut unknown,
        );
        assert_eq!(verdict, Ok(()));
        assert_eq!(unknown, vec![entry(0), entry(1), entry(2)]);
    }

    #[test]
    fn a_panic_after_the_first_veto_is_dropped_as_the_sequential_check_never_ran_it() {
        let mut unknown = Vec::new();
        let verdict = merge_in_order(vec![outcome(Err("nominal vetoes"), &[]), panicked()], &mut unknown);
        assert_eq!(verdict, Err("nominal vetoes".to_string()));
    }

    #[test]
    #[should_panic(expected = "a rollout panicked")]
    fn a_panic_before_any_veto_is_raised() {
        let _ = merge_in_order(vec![outcome(Ok(()), &[1]), panicked()], &mut Vec::new());
    }
}
