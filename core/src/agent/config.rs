//! The agent's safety settings around a hand-over.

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
    /// gusts, noise, the mass error; measurements: RESULTS.md, 'Tuning log').
    pub rollout_max_deviation_m: f64,
    /// Clearance beyond the collision radius the predicted flight must keep:
    /// the planner keeps the path 0.15 m beyond it from walls, so 0.1 m left a
    /// primitive 5 cm to cut a corner by; 0.06 m is the margin the deviation
    /// bound keeps too (0.30 − 0.24 m) (measurements: RESULTS.md, 'Tuning log').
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
    /// crashes, so it is checked at the disturbance model's full +5 %
    /// (measurements: RESULTS.md, 'Tuning log').
    pub rollout_heavier_fraction: f64,
    /// The light side of the rollout's airframes (see above): 3.5 %; no
    /// crash has come from a light airframe (measurements: RESULTS.md,
    /// 'Tuning log').
    pub rollout_lighter_fraction: f64,
    /// Roll out each candidate's airframes on threads of their own at a turn
    /// entry: the same decisions as one after the other (the verdict and the
    /// recorded entries of the airframes in order up to the first veto), sooner
    /// on a machine with cores to spare. `false` runs them one after the other.
    pub parallel_rollouts: bool,
    /// A turn decided ahead of its entry (a vehicle on a clock) is flown only
    /// if the vehicle enters within this distance and speed difference of the
    /// predicted entry its rollout was flown from: further off, the rollout's
    /// verdict says nothing about the real flight. Chosen by measurement
    /// (RESULTS.md, fleet).
    pub ahead_entry_tolerance_m: f64,
    pub ahead_entry_tolerance_mps: f64,
    /// Fly each primitive with feedback toward the path it flies from the
    /// real entry on the nominal airframe (`control::PrimitiveReference`), as
    /// the training episodes do by default (`EpisodeConfig`); `false` flies
    /// the profile open loop, as the paper. On: chosen by measurement
    /// (RESULTS.md, 'Robust primitives').
    pub primitive_feedback: bool,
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
            ahead_entry_tolerance_m: 0.05,
            ahead_entry_tolerance_mps: 0.1,
            primitive_feedback: true,
        }
    }
}
