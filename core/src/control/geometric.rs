//! The geometric tracking controller on SE(3) (Lee, Leok & McClamroch 2010),
//! written for a z-up world: the desired thrust direction comes from the
//! trajectory's acceleration (differential flatness), yaw follows the direction
//! of travel, and the desired body rates come from the jerk.

use super::attitude::{attitude_torque, AttitudeGains};
use crate::dynamics::{State, Wrench};
use crate::trajectory::FlatOutput;
use crate::vehicle::{Vehicle, STANDARD_GRAVITY_MPS2};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeometricGains {
    /// Position error gain per unit mass (1/s²).
    pub k_x_per_kg: f64,
    /// Velocity error gain per unit mass (1/s).
    pub k_v_per_kg: f64,
    pub attitude: AttitudeGains,
    /// Largest tilt of the commanded thrust from vertical: beyond it a pilot
    /// would lose altitude authority, so the horizontal demand is cut instead.
    pub max_tilt_rad: f64,
}

impl GeometricGains {
    /// Gains for `v`: translational loop at 3 rad/s (ζ 0.9); attitude at 25 rad/s
    /// about roll and pitch and 10 rad/s in yaw (ζ 0.8), inside what a 20 ms
    /// motor lag and a 250 Hz loop support.
    pub fn for_vehicle(v: &Vehicle) -> Self {
        let wn = 3.0;
        Self {
            k_x_per_kg: wn * wn,
            k_v_per_kg: 2.0 * 0.9 * wn,
            attitude: AttitudeGains::from_bandwidth(&v.inertia_kgm2, Vector3::new(10.0, 10.0, 6.0), 0.8),
            max_tilt_rad: 70f64.to_radians(),
        }
    }
}

/// What the controller tracks at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub flat: FlatOutput,
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
}

impl Reference {
    /// Yaw along the horizontal direction of travel; below 0.1 m/s the heading
    /// is ill-defined, so `fallback_yaw_rad` (the last heading) is held.
    pub fn along_travel(flat: FlatOutput, fallback_yaw_rad: f64) -> Self {
        let v = flat.vel;
        let speed2 = v.x * v.x + v.y * v.y;
        if speed2 < 0.01 {
            return Self {
                flat,
                yaw_rad: fallback_yaw_rad,
                yaw_rate_radps: 0.0,
            };
        }
        let a = flat.acc;
        // The heading's rate is unbounded as the horizontal speed nears zero;
        // cap the feed-forward at the 360°/s a pilot's stick allows (eq 9).
        let max_rate = std::f64::consts::TAU;
        let yaw_rate_radps = ((v.x * a.y - v.y * a.x) / speed2).clamp(-max_rate, max_rate);
        Self {
            flat,
            yaw_rad: v.y.atan2(v.x),
            yaw_rate_radps,
        }
    }
}

#[derive(Debug, Clone)]
pub struct GeometricController {
    pub gains: GeometricGains,
    mass_kg: f64,
    inertia_kgm2: Vector3<f64>,
}

impl GeometricController {
    pub fn new(vehicle: &Vehicle) -> Self {
        Self::with_gains(vehicle, GeometricGains::for_vehicle(vehicle))
    }

    pub fn with_gains(vehicle: &Vehicle, gains: GeometricGains) -> Self {
        Self {
            gains,
            mass_kg: vehicle.mass_kg,
            inertia_kgm2: vehicle.inertia_kgm2,
        }
    }

    /// The wrench that tracks `reference` from `state`.
    pub fn wrench(&self, state: &State, reference: &Reference) -> Wrench {
        let m = self.mass_kg;
        let e_x = state.position_m - reference.flat.pos;
        let e_v = state.velocity_mps - reference.flat.vel;
        let mut f_des = (-e_x * self.gains.k_x_per_kg - e_v * self.gains.k_v_per_kg + reference.flat.acc) * m
            + Vector3::z() * (m * STANDARD_GRAVITY_MPS2);
        // Keep the thrust direction within the tilt limit and above the horizon.
        f_des.z = f_des.z.max(0.1 * m * STANDARD_GRAVITY_MPS2);
        let horizontal = f_des.xy().norm();
        let max_horizontal = f_des.z * self.gains.max_tilt_rad.tan();
        if horizontal > max_horizontal {
            let s = max_horizontal / horizontal;
            f_des.x *= s;
            f_des.y *= s;
        }

        let r = state.attitude.to_rotation_matrix();
        let thrust_n = f_des.dot(&(r * Vector3::z())).max(0.0);
        let b3 = f_des.normalize();
        let heading = Vector3::new(reference.yaw_rad.cos(), reference.yaw_rad.sin(), 0.0);
        let b2 = b3.cross(&heading).normalize();
        let b1 = b2.cross(&b3);
        let r_d = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[b1, b2, b3]));

        // Differential flatness: the jerk rotates the thrust direction.
        let f_mag = f_des.norm();
        let h = (reference.flat.jerk - b3 * b3.dot(&reference.flat.jerk)) * (m / f_mag);
        let omega_d = Vector3::new(-h.dot(&b2), h.dot(&b1), reference.yaw_rate_radps * b3.z);

        let torque_nm = attitude_torque(
            &self.gains.attitude,
            &self.inertia_kgm2,
            &r,
            &state.body_rate_radps,
            &r_d,
            &omega_d,
        );
        Wrench { thrust_n, torque_nm }
    }
}
