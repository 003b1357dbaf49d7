//! Flying a primitive: its roll / pitch / yaw-rate plan through the attitude
//! loop, with a thrust rule that holds the maneuver's altitude profile.
//!
//! Thrust rule: collective thrust makes the vertical acceleration follow the
//! altitude of the maneuver's shape curve, z_d(t/T), with PD feedback at the
//! translational loop's gains, divided by the cosine of the current tilt;
//! clamped to the rotors' range by the allocation. A pilot does the same with
//! the throttle stick; it lets the primitive's three profiles concern only the
//! horizontal motion, as in the paper.

use super::attitude::{attitude_torque, AttitudeGains};
use super::geometric::GeometricGains;
use crate::bezier::Bezier3;
use crate::dynamics::{State, Wrench};
use crate::primitive::Primitive;
use crate::vehicle::{Vehicle, STANDARD_GRAVITY_MPS2};
use nalgebra::{Rotation3, Vector3};

/// A primitive being flown from a given start in a given frame.
#[derive(Debug, Clone)]
pub struct PrimitiveFlyer {
    pub primitive: Primitive,
    /// Heading of the maneuver's canonical frame in the world.
    pub heading_rad: f64,
    /// World altitude of the canonical origin.
    pub origin_z_m: f64,
    /// The maneuver's shape curve (canonical frame) for the altitude profile.
    shape: Bezier3,
    shape_d: Bezier3,
    shape_dd: Bezier3,
    attitude: AttitudeGains,
    k_z: f64,
    k_vz: f64,
    mass_kg: f64,
    inertia_kgm2: Vector3<f64>,
}

impl PrimitiveFlyer {
    pub fn new(vehicle: &Vehicle, primitive: Primitive, heading_rad: f64, origin_z_m: f64, shape: Bezier3) -> Self {
        let gains = GeometricGains::for_vehicle(vehicle);
        let shape_d = shape.derivative();
        let shape_dd = shape_d.derivative();
        Self {
            primitive,
            heading_rad,
            origin_z_m,
            shape,
            shape_d,
            shape_dd,
            attitude: gains.attitude,
            k_z: gains.k_x_per_kg,
            k_vz: gains.k_v_per_kg,
            mass_kg: vehicle.mass_kg,
            inertia_kgm2: vehicle.inertia_kgm2,
        }
    }

    pub fn duration_s(&self) -> f64 {
        self.primitive.duration_s
    }

    /// Desired attitude at `t_s` into the primitive.
    pub fn desired_attitude(&self, t_s: f64) -> Rotation3<f64> {
        let p = &self.primitive;
        let x = t_s / p.duration_s;
        let (roll, pitch, _) = p.at(t_s);
        let yaw = self.heading_rad + p.yaw_rate_radps.integral(x) * p.duration_s;
        Rotation3::from_euler_angles(roll, pitch, yaw)
    }

    /// Altitude reference (world z, ż, z̈) at `t_s`.
    pub fn altitude_reference(&self, t_s: f64) -> (f64, f64, f64) {
        let t_total = self.primitive.duration_s;
        let x = (t_s / t_total).clamp(0.0, 1.0);
        (
            self.origin_z_m + self.shape.eval(x).z,
            self.shape_d.eval(x).z / t_total,
            self.shape_dd.eval(x).z / (t_total * t_total),
        )
    }

    pub fn wrench(&self, t_s: f64, estimate: &State) -> Wrench {
        let p = &self.primitive;
        let t_total = p.duration_s;
        let x = t_s / t_total;
        let (roll, pitch, yaw_rate) = p.at(t_s);
        let r_d = self.desired_attitude(t_s);
        // Euler (ZYX) rates to body rates of the desired attitude.
        let roll_rate = p.roll_rad.derivative(x) / t_total;
        let pitch_rate = p.pitch_rad.derivative(x) / t_total;
        let (sr, cr) = roll.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        let omega_d = Vector3::new(
            roll_rate - yaw_rate * sp,
            pitch_rate * cr + yaw_rate * sr * cp,
            -pitch_rate * sr + yaw_rate * cr * cp,
        );
        let r = estimate.attitude.to_rotation_matrix();
        let torque_nm = attitude_torque(
            &self.attitude,
            &self.inertia_kgm2,
            &r,
            &estimate.body_rate_radps,
            &r_d,
            &omega_d,
        );
        let (z_d, vz_d, az_d) = self.altitude_reference(t_s);
        let az = az_d + self.k_z * (z_d - estimate.position_m.z) + self.k_vz * (vz_d - estimate.velocity_mps.z);
        let up = (r * Vector3::z()).z.max(0.2);
        let thrust_n = (self.mass_kg * (STANDARD_GRAVITY_MPS2 + az) / up).max(0.0);
        Wrench { thrust_n, torque_nm }
    }
}
