//! Flying a primitive: its roll / pitch / yaw-rate plan through the attitude
//! loop, with a thrust rule that holds the maneuver's altitude profile.
//!
//! Thrust rule: collective thrust holds the altitude of the maneuver's nominal
//! path *at the point nearest the vehicle* — PD feedback on that altitude and
//! on the vertical speed the path's slope asks for at the vehicle's speed, at
//! the translational loop's gains, divided by the cosine of the current tilt;
//! clamped to the rotors' range by the allocation. A pilot does the same with
//! the throttle stick. Tying altitude to progress rather than to time keeps
//! climbs and dives where the path has them however fast the primitive flies,
//! and leaves the three profiles to the horizontal motion, as in the paper.

use super::attitude::{attitude_torque, AttitudeGains};
use super::geometric::GeometricGains;
use crate::dynamics::{State, Wrench};
use crate::mission::PathTracker;
use crate::primitive::Primitive;
use crate::vehicle::{Vehicle, STANDARD_GRAVITY_MPS2};
use nalgebra::{Rotation3, Vector3};

/// A primitive being flown from a given start in a given frame.
#[derive(Debug, Clone)]
pub struct PrimitiveFlyer {
    pub primitive: Primitive,
    /// Heading of the maneuver's canonical frame in the world.
    pub heading_rad: f64,
    /// The maneuver's nominal path, in the frame the vehicle is flown in.
    path_m: Vec<Vector3<f64>>,
    tracker: PathTracker,
    attitude: AttitudeGains,
    k_z: f64,
    k_vz: f64,
    mass_kg: f64,
    inertia_kgm2: Vector3<f64>,
}

impl PrimitiveFlyer {
    /// `path_m`: the nominal path through the turn (~1 cm apart), in the same
    /// frame as the states the flyer will be given.
    pub fn new(vehicle: &Vehicle, primitive: Primitive, heading_rad: f64, path_m: Vec<Vector3<f64>>) -> Self {
        let gains = GeometricGains::for_vehicle(vehicle);
        Self {
            primitive,
            heading_rad,
            path_m,
            tracker: PathTracker::new(),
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

    /// Altitude reference (z, ż, z̈) for a vehicle at `p` moving at `v`: the
    /// path's altitude at the nearest point, and the climb rate of moving
    /// along the path there at the vehicle's speed along it.
    pub fn altitude_reference(&mut self, p: &Vector3<f64>, v: &Vector3<f64>) -> (f64, f64, f64) {
        let (_, i, f) = self.tracker.nearest(&self.path_m, p);
        let n = self.path_m.len();
        if n < 2 {
            return (self.path_m.first().map_or(p.z, |q| q.z), 0.0, 0.0);
        }
        let (a, b) = (self.path_m[i], self.path_m[(i + 1).min(n - 1)]);
        let z = a.z + (b.z - a.z) * f;
        // Vertical speed of moving along the path at the vehicle's speed along it.
        let tangent = (b - a).try_normalize(1e-12).unwrap_or_else(Vector3::x);
        let along = v.dot(&tangent).max(0.0);
        // Feed-forward: the path's vertical curvature d²z/ds² (over ±5 cm) times
        // the along-path speed squared, so climbs start when the path does.
        let (lo, hi) = (i.saturating_sub(5), (i + 5).min(n - 1));
        let z_ss = if hi > lo + 1 {
            let (pl, pm, ph) = (self.path_m[lo], self.path_m[i], self.path_m[hi]);
            let (dl, dh) = ((pm - pl).norm(), (ph - pm).norm());
            if dl > 1e-9 && dh > 1e-9 {
                2.0 * ((ph.z - pm.z) / dh - (pm.z - pl.z) / dl) / (dl + dh)
            } else {
                0.0
            }
        } else {
            0.0
        };
        (z, tangent.z * along, z_ss * along * along)
    }

    pub fn wrench(&mut self, t_s: f64, estimate: &State) -> Wrench {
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
        let (z_d, vz_d, az_d) = self.altitude_reference(&estimate.position_m, &estimate.velocity_mps);
        let az = az_d + self.k_z * (z_d - estimate.position_m.z) + self.k_vz * (vz_d - estimate.velocity_mps.z);
        let up = (r * Vector3::z()).z.max(0.2);
        let thrust_n = (self.mass_kg * (STANDARD_GRAVITY_MPS2 + az) / up).max(0.0);
        Wrench { thrust_n, torque_nm }
    }
}
