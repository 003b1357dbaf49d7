//! 6-DoF quadcopter dynamics of paper eqs (1)–(5), integrated with fixed-step RK4.
//!
//! Frames: world z up; body x forward, y left, z up; the attitude quaternion
//! rotates body vectors into the world frame; body rates are in the body frame.

mod mixer;
mod rigid_body;

pub use mixer::{allocate, rotor_wrench, Wrench};
pub use rigid_body::{Environment, Quadrotor, State};
