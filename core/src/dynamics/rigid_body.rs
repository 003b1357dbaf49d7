//! The rigid body with four lagged rotors, stepped by classic RK4.

use super::mixer::rotor_wrench;
use crate::vehicle::{Vehicle, STANDARD_GRAVITY_MPS2};
use nalgebra::{Quaternion, SVector, UnitQuaternion, Vector3, Vector4};

/// Full simulation state: 13 rigid-body states plus 4 rotor speeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    pub position_m: Vector3<f64>,
    pub velocity_mps: Vector3<f64>,
    /// Rotates body vectors into the world frame.
    pub attitude: UnitQuaternion<f64>,
    /// Body-frame angular velocity.
    pub body_rate_radps: Vector3<f64>,
    /// Actual rotor speeds (after the motor lag).
    pub rotor_radps: Vector4<f64>,
}

impl State {
    /// At rest at `position_m`, level, rotors spinning at `rotor_radps`.
    pub fn at_rest(position_m: Vector3<f64>, rotor_radps: f64) -> Self {
        Self {
            position_m,
            velocity_mps: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            body_rate_radps: Vector3::zeros(),
            rotor_radps: Vector4::repeat(rotor_radps),
        }
    }

    /// Yaw (heading) of the body x axis in the world frame.
    pub fn yaw_rad(&self) -> f64 {
        let x = self.attitude * Vector3::x();
        x.y.atan2(x.x)
    }

    fn pack(&self) -> Packed {
        let q = self.attitude.quaternion();
        let mut s = Packed::zeros();
        s.fixed_rows_mut::<3>(0).copy_from(&self.position_m);
        s.fixed_rows_mut::<3>(3).copy_from(&self.velocity_mps);
        s[6] = q.w;
        s[7] = q.i;
        s[8] = q.j;
        s[9] = q.k;
        s.fixed_rows_mut::<3>(10).copy_from(&self.body_rate_radps);
        s.fixed_rows_mut::<4>(13).copy_from(&self.rotor_radps);
        s
    }

    fn unpack(s: &Packed) -> Self {
        Self {
            position_m: s.fixed_rows::<3>(0).into(),
            velocity_mps: s.fixed_rows::<3>(3).into(),
            // Renormalising once per step keeps the quaternion unit to machine precision.
            attitude: UnitQuaternion::from_quaternion(Quaternion::new(s[6], s[7], s[8], s[9])),
            body_rate_radps: s.fixed_rows::<3>(10).into(),
            rotor_radps: s.fixed_rows::<4>(13).into(),
        }
    }
}

type Packed = SVector<f64, 17>;

/// What acts on the vehicle besides its rotors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Environment {
    pub gravity_mps2: f64,
    /// A world-frame force such as a wind gust.
    pub external_force_n: Vector3<f64>,
}

impl Default for Environment {
    fn default() -> Self {
        Self {
            gravity_mps2: STANDARD_GRAVITY_MPS2,
            external_force_n: Vector3::zeros(),
        }
    }
}

/// The airframe with its derived constants, ready to integrate.
#[derive(Debug, Clone)]
pub struct Quadrotor {
    pub vehicle: Vehicle,
    inertia: Vector3<f64>,
    inertia_inv: Vector3<f64>,
    motor_rate_per_s: f64,
}

impl Quadrotor {
    pub fn new(vehicle: Vehicle) -> Self {
        let inertia = vehicle.inertia_kgm2;
        Self {
            inertia_inv: inertia.map(|i| 1.0 / i),
            inertia,
            motor_rate_per_s: 1.0 / vehicle.motor_time_constant_s,
            vehicle,
        }
    }

    /// Time derivative of the packed state (eqs 1, 3, 4, 5 and the motor lag).
    #[inline]
    fn derivative(&self, s: &Packed, rotor_cmd: &Vector4<f64>, env: &Environment) -> Packed {
        let q = Quaternion::new(s[6], s[7], s[8], s[9]);
        let w: Vector3<f64> = s.fixed_rows::<3>(10).into();
        let rotor: Vector4<f64> = s.fixed_rows::<4>(13).into();
        let wrench = rotor_wrench(&self.vehicle, &rotor);

        // Body z in the world frame, from the (not yet renormalised) quaternion.
        let n2 = q.norm_squared();
        let zb = Vector3::new(
            2.0 * (q.i * q.k + q.w * q.j),
            2.0 * (q.j * q.k - q.w * q.i),
            q.w * q.w - q.i * q.i - q.j * q.j + q.k * q.k,
        ) / n2;
        let accel = zb * (wrench.thrust_n / self.vehicle.mass_kg) + env.external_force_n / self.vehicle.mass_kg
            - Vector3::z() * env.gravity_mps2;
        // q̇ = ½ q ⊗ (0, ω)
        let qd = q * Quaternion::from_parts(0.0, w) * 0.5;
        let iw = self.inertia.component_mul(&w);
        let wd = (wrench.torque_nm - w.cross(&iw)).component_mul(&self.inertia_inv);
        let rotor_d = (rotor_cmd - rotor) * self.motor_rate_per_s;

        let mut d = Packed::zeros();
        d.fixed_rows_mut::<3>(0).copy_from(&s.fixed_rows::<3>(3));
        d.fixed_rows_mut::<3>(3).copy_from(&accel);
        d[6] = qd.w;
        d[7] = qd.i;
        d[8] = qd.j;
        d[9] = qd.k;
        d.fixed_rows_mut::<3>(10).copy_from(&wd);
        d.fixed_rows_mut::<4>(13).copy_from(&rotor_d);
        d
    }

    /// One RK4 step of `dt_s` with the rotor commands held (zero-order hold).
    pub fn step(&self, state: &State, rotor_cmd_radps: &Vector4<f64>, env: &Environment, dt_s: f64) -> State {
        let s = state.pack();
        let k1 = self.derivative(&s, rotor_cmd_radps, env);
        let k2 = self.derivative(&(s + k1 * (0.5 * dt_s)), rotor_cmd_radps, env);
        let k3 = self.derivative(&(s + k2 * (0.5 * dt_s)), rotor_cmd_radps, env);
        let k4 = self.derivative(&(s + k3 * dt_s), rotor_cmd_radps, env);
        State::unpack(&(s + (k1 + (k2 + k3) * 2.0 + k4) * (dt_s / 6.0)))
    }

    /// Angular momentum in the world frame.
    pub fn angular_momentum_world(&self, state: &State) -> Vector3<f64> {
        state.attitude * self.inertia.component_mul(&state.body_rate_radps)
    }

    pub fn rotational_energy_j(&self, state: &State) -> f64 {
        0.5 * state
            .body_rate_radps
            .dot(&self.inertia.component_mul(&state.body_rate_radps))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> Quadrotor {
        Quadrotor::new(Vehicle::fpv250())
    }

    fn run(q: &Quadrotor, mut s: State, cmd: Vector4<f64>, env: &Environment, dt: f64, duration: f64) -> State {
        let steps = (duration / dt).round() as usize;
        for _ in 0..steps {
            s = q.step(&s, &cmd, env, dt);
        }
        s
    }

    #[test]
    fn hover_speed_holds_position_within_a_millimetre_for_ten_seconds() {
        let q = quad();
        let hover = q.vehicle.hover_rotor_speed_radps();
        let start = Vector3::new(1.0, 2.0, 3.0);
        let s = run(
            &q,
            State::at_rest(start, hover),
            Vector4::repeat(hover),
            &Environment::default(),
            1e-3,
            10.0,
        );
        assert!(
            (s.position_m - start).norm() < 1e-3,
            "drifted {:?}",
            s.position_m - start
        );
    }

    #[test]
    fn free_fall_matches_half_g_t_squared() {
        let q = quad();
        let s = run(
            &q,
            State::at_rest(Vector3::zeros(), 0.0),
            Vector4::zeros(),
            &Environment::default(),
            1e-3,
            2.0,
        );
        let expected = -0.5 * STANDARD_GRAVITY_MPS2 * 4.0;
        assert!(
            (s.position_m.z - expected).abs() < 1e-9,
            "{} vs {expected}",
            s.position_m.z
        );
        assert!(s.position_m.xy().norm() < 1e-12);
    }

    /// Eq (4)'s signs: more thrust on the left rotors (2, 3) is positive roll
    /// about body x (left side up); more on the back rotors (2, 4) is positive
    /// rotation about body y, which points left (nose down); the clockwise rotors
    /// (3, 4) spinning faster is positive yaw about body z (counter-clockwise).
    #[test]
    fn differential_commands_turn_the_body_the_way_eq_4_says() {
        let q = quad();
        let h = q.vehicle.hover_rotor_speed_radps();
        let env = Environment {
            gravity_mps2: 0.0,
            ..Default::default()
        };
        let d = 50.0;
        let cases = [
            // (rotor 1, 2, 3, 4 offsets, axis, expected sign)
            (Vector4::new(-d, d, d, -d), 0, 1.0),  // eq 4 roll row: -F1 +F2 +F3 -F4
            (Vector4::new(-d, d, -d, d), 1, 1.0),  // pitch row: -F1 +F2 -F3 +F4
            (Vector4::new(-d, -d, d, d), 2, 1.0),  // yaw row: -M1 -M2 +M3 +M4
            (Vector4::new(d, -d, -d, d), 0, -1.0), // and the opposite roll
        ];
        for (offset, axis, sign) in cases {
            let cmd = Vector4::repeat(h) + offset;
            let mut s = State::at_rest(Vector3::zeros(), h);
            s.rotor_radps = cmd;
            let s = run(&q, s, cmd, &env, 1e-3, 0.05);
            let rate = s.body_rate_radps;
            assert!(rate[axis] * sign > 1e-3, "axis {axis}: rate {rate:?}");
            for other in (0..3).filter(|a| *a != axis) {
                assert!(
                    rate[other].abs() < 1e-9 * rate[axis].abs().max(1.0),
                    "axis {other} moved: {rate:?}"
                );
            }
        }
        // Positive roll about body x tilts body z toward −y: the vehicle accelerates right.
        let roll = State {
            attitude: UnitQuaternion::from_euler_angles(0.2, 0.0, 0.0),
            ..State::at_rest(Vector3::zeros(), h)
        };
        let s = run(&q, roll, Vector4::repeat(h), &Environment::default(), 1e-3, 0.1);
        assert!(s.velocity_mps.y < -1e-3, "{:?}", s.velocity_mps);
    }

    #[test]
    fn torque_free_tumbling_conserves_momentum_and_energy() {
        let q = quad();
        let env = Environment {
            gravity_mps2: 0.0,
            ..Default::default()
        };
        let mut s = State::at_rest(Vector3::zeros(), 0.0);
        s.body_rate_radps = Vector3::new(3.0, -1.0, 5.0);
        s.attitude = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let h0 = q.angular_momentum_world(&s);
        let e0 = q.rotational_energy_j(&s);
        let s = run(&q, s, Vector4::zeros(), &env, 1e-3, 10.0);
        let h1 = q.angular_momentum_world(&s);
        let e1 = q.rotational_energy_j(&s);
        assert!((h1 - h0).norm() / h0.norm() < 1e-8, "momentum {h0:?} -> {h1:?}");
        assert!((e1 - e0).abs() / e0 < 1e-8, "energy {e0} -> {e1}");
        assert!((s.attitude.quaternion().norm() - 1.0).abs() < 1e-12);
    }

    /// RK4 is 4th order: halving the step cuts the global error by ~2^4.
    #[test]
    fn rk4_error_shrinks_sixteen_fold_when_the_step_halves() {
        let q = quad();
        let env = Environment {
            gravity_mps2: 0.0,
            ..Default::default()
        };
        let mut s0 = State::at_rest(Vector3::zeros(), 0.0);
        s0.body_rate_radps = Vector3::new(4.0, -2.0, 6.0);
        let reference = run(&q, s0, Vector4::zeros(), &env, 1e-4, 1.0);
        let err = |dt: f64| {
            let s = run(&q, s0, Vector4::zeros(), &env, dt, 1.0);
            (s.body_rate_radps - reference.body_rate_radps).norm() + s.attitude.angle_to(&reference.attitude)
        };
        let (e1, e2) = (err(0.02), err(0.01));
        let ratio = e1 / e2;
        assert!((12.0..20.0).contains(&ratio), "ratio {ratio} ({e1} vs {e2})");
    }

    #[test]
    fn motor_lag_is_first_order() {
        let q = quad();
        let tau = q.vehicle.motor_time_constant_s;
        let s = run(
            &q,
            State::at_rest(Vector3::zeros(), 0.0),
            Vector4::repeat(1000.0),
            &Environment::default(),
            1e-4,
            tau,
        );
        let expected = 1000.0 * (1.0 - (-1.0f64).exp());
        assert!((s.rotor_radps[0] - expected).abs() < 1e-6, "{}", s.rotor_radps[0]);
    }
}
