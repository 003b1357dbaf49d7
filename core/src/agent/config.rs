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
    /// A turn decided ahead of its entry (a vehicle on a clock) is flown only
    /// if the vehicle enters within this distance and speed difference of the
    /// predicted entry its rollout was flown from: further off, the rollout's
    /// verdict says nothing about the real flight. Chosen by measurement
    /// (RESULTS.md, fleet).
    pub ahead_entry_tolerance_m: f64,
    pub ahead_entry_tolerance_mps: f64,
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
        }
    }
}
