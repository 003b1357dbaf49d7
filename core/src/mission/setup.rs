//! A mission: a course planned for one vehicle at one speed scale, with its
//! nominal path and turns — everything a flight needs that does not change
//! from one flight to the next.

use super::path::NominalPath;
use super::turns::{find_turns, Turn, TurnRules};
use crate::course::Course;
use crate::dynamics::Quadrotor;
use crate::geometry::Aabb;
use crate::planning::PlanError;
use crate::trajectory::{plan_course, Plan};
use crate::vehicle::Vehicle;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionConfig {
    /// Clearance the planner keeps beyond the collision radius, so tracking
    /// errors of a few centimetres do not already touch a wall.
    pub planning_margin_m: f64,
    pub turn_rules: TurnRules,
}

impl Default for MissionConfig {
    fn default() -> Self {
        Self {
            planning_margin_m: 0.15,
            turn_rules: TurnRules::default(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error("invalid speed scale {0}: must be a positive finite number")]
    SpeedScale(f64),
    #[error("planning failed: {0}")]
    Plan(#[from] PlanError),
}

#[derive(Debug, Clone)]
pub struct Mission {
    pub course: Course,
    pub vehicle: Vehicle,
    pub quad: Quadrotor,
    pub speed_scale: f64,
    pub plan: Plan,
    pub path: NominalPath,
    pub turns: Vec<Turn>,
    /// The rules `turns` were found with, kept so a re-timed copy of the
    /// mission finds the same turns.
    pub turn_rules: TurnRules,
    /// Obstacles and gate frames, gathered once for the per-step crash check.
    pub solids: Vec<Aabb>,
}

impl Mission {
    pub fn plan(
        course: &Course,
        vehicle: &Vehicle,
        speed_scale: f64,
        config: &MissionConfig,
    ) -> Result<Self, MissionError> {
        if !(speed_scale.is_finite() && speed_scale > 0.0) {
            return Err(MissionError::SpeedScale(speed_scale));
        }
        let plan = plan_course(
            course,
            vehicle.collision_radius_m + config.planning_margin_m,
            speed_scale,
        )?;
        let path = NominalPath::from_trajectory(&plan.trajectory);
        let turns = find_turns(
            &path,
            plan.trajectory.waypoints(),
            plan.trajectory.knot_times(),
            &config.turn_rules,
        );
        Ok(Self {
            course: course.clone(),
            vehicle: vehicle.clone(),
            quad: Quadrotor::new(vehicle.clone()),
            speed_scale,
            plan,
            path,
            turns,
            turn_rules: config.turn_rules,
            solids: course.solids(),
        })
    }

    /// The speed scale stored in the course by `swoop tune`, else 1.
    pub fn default_speed_scale(course: &Course) -> f64 {
        course.baseline.as_ref().map_or(1.0, |b| b.speed_scale)
    }
}
