//! Who flies: a pilot turns the state estimate into rotor commands at the
//! control rate. The baseline pilot is the geometric controller tracking the
//! nominal trajectory; the learning issue adds the agent.

use super::setup::Mission;
use crate::control::{GeometricController, Reference};
use crate::dynamics::{allocate, State};
use nalgebra::{Vector3, Vector4};
use serde::Serialize;

/// Which controller has authority at an instant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Authority {
    Geometric,
    Primitive,
}

impl Authority {
    pub fn as_str(&self) -> &'static str {
        match self {
            Authority::Geometric => "geometric",
            Authority::Primitive => "primitive",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Speed commanded to each rotor, already inside the rotor limits.
    pub rotor_radps: Vector4<f64>,
    /// Where the pilot wants to be now (for the trace).
    pub reference_m: Vector3<f64>,
    pub authority: Authority,
}

pub trait Pilot {
    fn controller_name(&self) -> &str;
    /// Called once per control period with the time and the state estimate.
    fn command(&mut self, mission: &Mission, t_s: f64, estimate: &State) -> Command;

    /// The switch's decision for a turn, for pilots that have one.
    fn turn_decision(&self, _turn_index: usize) -> Option<crate::decision::Decision> {
        None
    }
}

/// The geometric tracking controller over the minimum-snap trajectory.
#[derive(Debug, Clone)]
pub struct BaselinePilot {
    controller: GeometricController,
    last_yaw_rad: f64,
}

impl BaselinePilot {
    pub fn new(mission: &Mission) -> Self {
        let start = mission.path.tangent_at_arc(0.05);
        Self {
            controller: GeometricController::new(&mission.vehicle),
            last_yaw_rad: start.y.atan2(start.x),
        }
    }

    /// The reference at trajectory time `t_s`, yaw along travel.
    pub fn reference(&mut self, mission: &Mission, t_s: f64) -> Reference {
        let r = Reference::along_travel(mission.plan.trajectory.sample(t_s), self.last_yaw_rad);
        self.last_yaw_rad = r.yaw_rad;
        r
    }

    /// Track `reference` from `estimate`.
    pub fn track(&self, mission: &Mission, estimate: &State, reference: &Reference) -> Vector4<f64> {
        allocate(&mission.vehicle, &self.controller.wrench(estimate, reference))
    }
}

impl Pilot for BaselinePilot {
    fn controller_name(&self) -> &str {
        "baseline"
    }

    fn command(&mut self, mission: &Mission, t_s: f64, estimate: &State) -> Command {
        let reference = self.reference(mission, t_s);
        Command {
            rotor_radps: self.track(mission, estimate, &reference),
            reference_m: reference.flat.pos,
            authority: Authority::Geometric,
        }
    }
}
