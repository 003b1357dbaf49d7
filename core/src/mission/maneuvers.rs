//! The maneuver of a planned mission's turn: kept with the mission it is cut
//! from, so that `maneuver` (the state and frame of a turn) stays beneath
//! `mission` and the mission's reports may name the switch's decisions.

use super::setup::Mission;
use super::turns::Turn;
use crate::maneuver::{Maneuver, RECOVERY_S, RECOVERY_SAMPLE_S};
use nalgebra::Vector3;

impl Maneuver {
    /// The maneuver of one turn of a planned mission.
    pub fn of_turn(mission: &Mission, turn: &Turn) -> Option<Maneuver> {
        let path = &mission.path;
        let inside: Vec<usize> = (0..path.points().len())
            .filter(|i| (turn.entry_arc_m..=turn.exit_arc_m).contains(&path.arcs()[*i]))
            .collect();
        let pts: Vec<Vector3<f64>> = inside.iter().map(|i| path.points()[*i]).collect();
        let times: Vec<f64> = inside.iter().map(|i| path.times()[*i]).collect();
        let trajectory = &mission.plan.trajectory;
        let entry = trajectory.sample(*times.first()?);
        let mut m = Maneuver::from_world_path(&pts, &times, entry.vel, entry.acc)?;
        let end_s = trajectory.duration_s();
        let samples = (RECOVERY_S / RECOVERY_SAMPLE_S).round() as usize;
        m.recovery = (0..=samples)
            .map(|i| turn.exit_ref_time_s + i as f64 * RECOVERY_SAMPLE_S)
            .take_while(|t| *t <= end_s)
            .map(|t| m.frame.flat_to_local(&trajectory.sample(t)))
            .collect();
        Some(m)
    }
}
