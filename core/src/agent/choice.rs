//! The choice among a turn's candidates: the switch's ranked answer for the
//! vehicle's real entry, each candidate rolled out until one passes.

use super::pilot::AgentPilot;
use super::rollout::Handover;
use super::{Abandoned, TurnEntry};
use crate::control::PrimitiveFlyer;
use crate::decision::Decision;
use crate::dynamics::State;
use crate::maneuver::Maneuver;
use crate::mission::Mission;
use crate::primitive::Primitive;
use nalgebra::Vector3;

/// The primitive flyer for maneuver `m`, in the world frame; with
/// `feedback`, correcting toward the path it flies from `entry` on the
/// nominal airframe.
pub(super) fn flyer_for(
    mission: &Mission,
    m: &Maneuver,
    primitive: Primitive,
    feedback: Option<&State>,
) -> PrimitiveFlyer {
    let world_path: Vec<Vector3<f64>> = m.path_m.iter().map(|p| m.frame.to_world(p)).collect();
    let flyer = PrimitiveFlyer::new(
        &mission.vehicle,
        primitive,
        m.frame.heading_rad,
        world_path,
        m.path_time_s.clone(),
    );
    match feedback {
        // The flight's physics step and control rate (FlightOptions' defaults).
        Some(entry) => flyer.with_feedback(&mission.quad, entry, 1e-3, 4),
        None => flyer,
    }
}

/// What a choice at a turn is made within: the mission, the flight time of
/// the entry, how many nested choices its rollouts may make, and how they run.
#[derive(Clone, Copy)]
pub(super) struct ChoiceContext<'c> {
    pub mission: &'c Mission,
    pub t_s: f64,
    pub lookahead: usize,
    /// Roll a candidate's airframes out on threads of their own.
    pub parallel: bool,
    pub abandoned: &'c Abandoned<'c>,
}

pub(super) fn not_confident() -> Decision {
    Decision::not_confident()
}

impl AgentPilot<'_> {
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
    pub(super) fn choose(
        &self,
        context: ChoiceContext<'_>,
        k: usize,
        estimate: &State,
        unknown: &mut Vec<TurnEntry>,
    ) -> (Decision, Option<PrimitiveFlyer>) {
        let ChoiceContext {
            mission,
            t_s,
            lookahead,
            parallel,
            abandoned,
        } = context;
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
            let flyer = flyer_for(
                mission,
                m,
                primitive,
                self.config.primitive_feedback.then_some(estimate),
            );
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
}
