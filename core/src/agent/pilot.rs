//! The pilot the flight asks for commands: the geometric controller on the
//! (shifted) reference, a primitive while one is flying, the switch's choice
//! at each turn entry.

use super::ahead::{EntryError, PreparedTurn};
use super::choice::{not_confident, ChoiceContext};
use super::config::AgentConfig;
use super::meter::{Meter, TurnOutcome};
use crate::control::PrimitiveFlyer;
use crate::decision::Decision;
use crate::dynamics::{allocate, Quadrotor, State};
use crate::library::{Closure, PrimitiveSource};
use crate::maneuver::Maneuver;
use crate::mission::{Authority, BaselinePilot, Command, Mission, PathTracker, Pilot};
use nalgebra::Vector3;

/// A primitive in flight.
#[derive(Debug, Clone)]
struct Active {
    turn: usize,
    flyer: PrimitiveFlyer,
    started_s: f64,
    maneuver: Maneuver,
    meter: Meter,
}

#[derive(Clone)]
pub struct AgentPilot<'a> {
    pub(super) baseline: BaselinePilot,
    pub(super) source: &'a dyn PrimitiveSource,
    pub(super) closure: Closure,
    pub(super) config: AgentConfig,
    /// The airframes a rollout is flown with (see `rollout_heavier_fraction`).
    pub(super) rollout_models: Vec<Quadrotor>,
    /// The decision of each turn, made online as the vehicle enters it: the
    /// shape comes from the nominal path, u is the vehicle's speed then
    /// (eq 8: "the state of the quadcopter right before the maneuver").
    pub(super) decisions: Vec<Option<Decision>>,
    pub(super) maneuvers: Vec<Option<Maneuver>>,
    tracker: PathTracker,
    /// Reference time = flight time − shift; grows by what each primitive saves.
    shift_s: f64,
    pub(super) next_turn: usize,
    active: Option<Active>,
    /// Entry states the rollouts predicted at later turns where the switch
    /// was not confident, with the turn (see [`Self::unknown_entries`]).
    pub(super) unknown_entries: Vec<(usize, State)>,
    /// Decide each turn from what [`Self::offer`] gave, not at the entry
    /// (see [`Self::deciding_ahead`]).
    pub(super) ahead: bool,
    pub(super) prepared: Vec<Option<PreparedTurn>>,
    pub(super) entry_errors: Vec<EntryError>,
    pub(super) unprepared_entries: usize,
    /// Turns flown by primitives, measured, not yet taken.
    outcomes: Vec<TurnOutcome>,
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
        let maneuvers_len = maneuvers.len();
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
            ahead: false,
            prepared: vec![None; maneuvers_len],
            entry_errors: Vec::new(),
            unprepared_entries: 0,
            outcomes: Vec::new(),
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

    /// The turns primitives flew since the last call, as measured in flight.
    pub fn take_outcomes(&mut self) -> Vec<TurnOutcome> {
        std::mem::take(&mut self.outcomes)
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
                active.meter.sample(&estimate.position_m);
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
        }
        if let Some(active) = self.active.take() {
            // Hand back at the local goal: the reference resumes there now.
            self.shift_s = t_s - mission.turns[active.turn].exit_ref_time_s;
            let outcome = active.meter.finish(active.flyer.duration_s(), &estimate.position_m);
            self.outcomes.push(outcome);
        }
        while self.next_turn < mission.turns.len() && progress_m >= mission.turns[self.next_turn].entry_arc_m {
            let k = self.next_turn;
            self.next_turn += 1;
            let turn = &mission.turns[k];
            // A turn passed while a previous primitive flew is left to the baseline.
            if progress_m > turn.exit_arc_m - 0.5 * (turn.exit_arc_m - turn.entry_arc_m) {
                continue;
            }
            let (decision, flyer) = if self.ahead {
                self.take_prepared(k, estimate)
            } else {
                let mut unknown = Vec::new();
                let context = ChoiceContext {
                    mission,
                    t_s,
                    lookahead: self.config.rollout_lookahead_turns,
                    parallel: self.config.parallel_rollouts,
                    abandoned: &|| false,
                };
                let chosen = self.choose(context, k, estimate, &mut unknown);
                self.unknown_entries.extend(unknown);
                chosen
            };
            let primitive_id = decision.primitive_id;
            self.decisions[k] = Some(decision);
            if let (Some(mut flyer), Some(m)) = (flyer, &self.maneuvers[k]) {
                let mut meter = Meter::start(k, primitive_id, m, estimate);
                meter.sample(&estimate.position_m);
                let wrench = flyer.wrench(0.0, estimate);
                let reference_m = m.frame.to_world(&Vector3::zeros());
                self.active = Some(Active {
                    turn: k,
                    flyer,
                    started_s: t_s,
                    maneuver: m.clone(),
                    meter,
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
