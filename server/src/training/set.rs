//! What a job learns, pass by pass, computed the same way every time from
//! the job's spec and the results it has already stored — so a job resumed
//! by another worker after a crash learns exactly what the first would have.

use crate::model::{JobSpec, TrainingTarget};
use swoop_core::course::Course;
use swoop_core::learning::{course_turns, pass_agent, standard_catalog, states_met, LearningConfig};
use swoop_core::library::{Closure, Library};
use swoop_core::maneuver::Maneuver;
use swoop_core::mission::{Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;

/// The world a job's later passes fly in: the course planned at its baseline limit.
pub enum Ground {
    Course(Box<Mission>),
    Catalog,
}

pub fn learning_config(spec: &JobSpec) -> LearningConfig {
    LearningConfig {
        iterations: spec.iterations as usize,
        epsilon: spec.epsilon,
        ..LearningConfig::default()
    }
}

/// Pass 1: the course's turns as the baseline enters them, or the catalog.
pub fn first_pass(spec: &JobSpec, vehicle: &Vehicle) -> Result<(Ground, Vec<(String, Maneuver)>), String> {
    match &spec.target {
        TrainingTarget::Course(name) => {
            let course = Course::load(name).map_err(|e| e.to_string())?;
            let scale = Mission::default_speed_scale(&course);
            let mission =
                Mission::plan(&course, vehicle, scale, &MissionConfig::default()).map_err(|e| e.to_string())?;
            let turns = course_turns(&mission);
            Ok((Ground::Course(Box::new(mission)), turns))
        }
        TrainingTarget::Catalog(_) => Ok((Ground::Catalog, standard_catalog(vehicle).map_err(|e| e.to_string())?)),
    }
}

/// Pass `pass` ≥ 2 of a course job, given everything the job learned so far.
pub fn later_pass(ground: &Ground, so_far: &Library, config: &LearningConfig, pass: u32) -> Vec<(String, Maneuver)> {
    match ground {
        Ground::Course(mission) => states_met(mission, so_far, &Closure::default(), &pass_agent(config), pass as usize),
        Ground::Catalog => Vec::new(),
    }
}
