//! swoop-core: the pure domain of swoop — the FPV250's dynamics, obstacle courses,
//! A* + minimum-snap planning, the geometric tracking controller and whole-course
//! missions. No I/O beyond reading data files, no async, deterministic given a seed.

pub mod agent;
pub mod bezier;
pub mod control;
pub mod course;
pub mod decision;
pub mod dynamics;
pub mod geometry;
pub mod learning;
pub mod library;
pub mod maneuver;
pub mod mission;
pub mod planning;
pub mod primitive;
pub mod synth;
pub mod trajectory;
pub mod vehicle;

pub use nalgebra::{UnitQuaternion, Vector3};
