//! Flying a primitive: its roll / pitch / yaw-rate plan through the attitude
//! loop, with a thrust rule that holds the maneuver's altitude profile.
//!
//! Thrust rule: collective thrust makes the altitude follow the nominal
//! turn's own altitude profile, compressed into the primitive's duration —
//! z_d(t) = z_nominal(t · D/T) for a turn the nominal trajectory flies in D —
//! with its vertical acceleration as feed-forward and PD feedback at the
//! translational loop's gains, divided by the cosine of the current tilt;
//! clamped to the rotors' range by the allocation. A pilot does the same with
//! the throttle stick; it leaves the primitive's three profiles to the
//! horizontal motion, as in the paper.

use super::attitude::{attitude_torque, AttitudeGains};
use super::geometric::GeometricGains;
use super::primitive_feedback::{correct, FeedbackGains, PrimitiveReference};
use crate::dynamics::{allocate, Environment, Quadrotor, State, Wrench};
use crate::primitive::Primitive;
use crate::vehicle::{Vehicle, STANDARD_GRAVITY_MPS2};
use nalgebra::{Rotation3, Vector3};

/// A primitive being flown from a given start in a given frame.
#[derive(Debug, Clone)]
pub struct PrimitiveFlyer {
    pub primitive: Primitive,
    /// Heading of the maneuver's canonical frame in the world.
    pub heading_rad: f64,
    /// The maneuver's nominal path, in the frame the vehicle is flown in,
    /// and the nominal time at each of its points (from 0).
    path_m: Vec<Vector3<f64>>,
    path_time_s: Vec<f64>,
    attitude: AttitudeGains,
    k_z: f64,
    k_vz: f64,
    mass_kg: f64,
    inertia_kgm2: Vector3<f64>,
    /// With feedback: the correction's gains and the path it tracks (see
    /// `primitive_feedback`); `None` flies the profile open loop (the paper).
    feedback: Option<(FeedbackGains, PrimitiveReference)>,
}

impl PrimitiveFlyer {
    /// `path_m`: the nominal path through the turn (~1 cm apart), in the same
    /// frame as the states the flyer will be given; `path_time_s`: the
    /// nominal time of each point.
    pub fn new(
        vehicle: &Vehicle,
        primitive: Primitive,
        heading_rad: f64,
        path_m: Vec<Vector3<f64>>,
        path_time_s: Vec<f64>,
    ) -> Self {
        let gains = GeometricGains::for_vehicle(vehicle);
        Self {
            primitive,
            heading_rad,
            path_m,
            path_time_s,
            attitude: gains.attitude,
            k_z: gains.k_x_per_kg,
            k_vz: gains.k_v_per_kg,
            mass_kg: vehicle.mass_kg,
            inertia_kgm2: vehicle.inertia_kgm2,
            feedback: None,
        }
    }

    /// The same primitive flown with feedback toward the path it flies from
    /// `entry` on `quad` (the nominal airframe) in still air, sampled at the
    /// control rate (`dt_s` × `every`).
    pub fn with_feedback(mut self, quad: &Quadrotor, entry: &State, dt_s: f64, every: usize) -> Self {
        let reference = self.nominal_reference(quad, entry, dt_s, every);
        self.feedback = Some((FeedbackGains::for_vehicle(&quad.vehicle), reference));
        self
    }

    /// Fly this primitive open loop from `entry` on `quad` (physics step
    /// `dt_s`, control every `every` steps) and keep the state at each
    /// control update: the path the feedback tracks.
    fn nominal_reference(&self, quad: &Quadrotor, entry: &State, dt_s: f64, every: usize) -> PrimitiveReference {
        let mut flyer = self.clone();
        flyer.feedback = None;
        let every = every.max(1);
        let steps = (flyer.duration_s() / dt_s).round().max(1.0) as usize;
        let (mut position_m, mut velocity_mps) = (Vec::new(), Vec::new());
        let mut state = *entry;
        let mut cmd = nalgebra::Vector4::zeros();
        for step in 0..=steps {
            if step % every == 0 {
                position_m.push(state.position_m);
                velocity_mps.push(state.velocity_mps);
                cmd = allocate(&quad.vehicle, &flyer.wrench(step as f64 * dt_s, &state));
            }
            state = quad.step(&state, &cmd, &Environment::default(), dt_s);
        }
        PrimitiveReference {
            sample_s: dt_s * every as f64,
            position_m,
            velocity_mps,
        }
    }

    /// The path the feedback tracks, when it is on.
    pub fn reference(&self) -> Option<&PrimitiveReference> {
        self.feedback.as_ref().map(|(_, r)| r)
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

    /// Nominal altitude at nominal time `tau_s` (linear between points).
    fn nominal_z(&self, tau_s: f64) -> f64 {
        let t = &self.path_time_s;
        let n = t.len();
        if n == 0 {
            return 0.0;
        }
        let i = t.partition_point(|x| *x < tau_s).clamp(1, n.max(2) - 1).min(n - 1);
        if n < 2 {
            return self.path_m[0].z;
        }
        let (t0, t1) = (t[i - 1], t[i]);
        let f = if t1 > t0 {
            ((tau_s - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.path_m[i - 1].z + (self.path_m[i].z - self.path_m[i - 1].z) * f
    }

    /// Altitude reference (z, ż, z̈) at `t_s` into the primitive: the nominal
    /// altitude profile compressed into the primitive's duration, its
    /// derivatives by central differences over ±20 ms of primitive time.
    pub fn altitude_reference(&self, t_s: f64) -> (f64, f64, f64) {
        let total = self.primitive.duration_s;
        let nominal = self.path_time_s.last().copied().unwrap_or(total);
        let k = nominal / total;
        let h = 0.02f64.min(total / 4.0);
        let z = |t: f64| self.nominal_z(t.clamp(0.0, total) * k);
        let (zm, z0, zp) = (z(t_s - h), z(t_s), z(t_s + h));
        (z0, (zp - zm) / (2.0 * h), (zp - 2.0 * z0 + zm) / (h * h))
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
        let (z_d, vz_d, az_d) = self.altitude_reference(t_s);
        let az = az_d + self.k_z * (z_d - estimate.position_m.z) + self.k_vz * (vz_d - estimate.velocity_mps.z);
        let up = (r * Vector3::z()).z.max(0.2);
        let mut thrust_n = (self.mass_kg * (STANDARD_GRAVITY_MPS2 + az) / up).max(0.0);
        let mut r_d = r_d;
        if let Some((gains, reference)) = &self.feedback {
            let c = correct(gains, self.mass_kg, &r_d, thrust_n, reference.at(t_s), estimate);
            r_d = c.attitude;
            thrust_n = c.thrust_n;
        }
        let torque_nm = attitude_torque(
            &self.attitude,
            &self.inertia_kgm2,
            &r,
            &estimate.body_rate_radps,
            &r_d,
            &omega_d,
        );
        Wrench { thrust_n, torque_nm }
    }
}
