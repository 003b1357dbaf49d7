//! Controllers: the geometric tracking controller on SE(3) that is swoop's
//! baseline, and the attitude loop that learned primitives are flown through.

mod attitude;
mod geometric;
mod primitive_feedback;
mod primitive_flyer;

pub use attitude::{attitude_torque, AttitudeGains};
pub use geometric::{GeometricController, GeometricGains, Reference};
pub use primitive_feedback::{correct, Correction, FeedbackGains, PrimitiveReference};
pub use primitive_flyer::PrimitiveFlyer;
