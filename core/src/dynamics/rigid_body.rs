//! The rigid body with four lagged rotors, stepped by classic RK4.

use crate::vehicle::{Vehicle, STANDARD_GRAVITY_MPS2};
use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector4};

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

    fn unpack(s: &Packed, rotor: &[f64; 4]) -> Self {
        Self {
            position_m: Vector3::new(s[0], s[1], s[2]),
            velocity_mps: Vector3::new(s[3], s[4], s[5]),
            // Renormalising once per step keeps the quaternion unit to machine precision.
            attitude: {
                // The step leaves the norm within ~1e-12 of 1: a Taylor
                // renormalisation is exact to machine precision, without a
                // square root and a division on the critical path.
                let eps = s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9] - 1.0;
                let inv = if eps.abs() < 1e-4 {
                    1.0 - 0.5 * eps + 0.375 * eps * eps
                } else {
                    1.0 / (1.0 + eps).sqrt()
                };
                UnitQuaternion::new_unchecked(Quaternion::new(s[6] * inv, s[7] * inv, s[8] * inv, s[9] * inv))
            },
            body_rate_radps: Vector3::new(s[10], s[11], s[12]),
            rotor_radps: Vector4::new(rotor[0], rotor[1], rotor[2], rotor[3]),
        }
    }
}

/// The rigid body as a flat array: position, velocity, quaternion (w, x, y,
/// z), body rates. Plain arrays keep the RK4 stages in registers.
type Packed = [f64; 13];

/// The rotational state: quaternion (w, x, y, z) and body rates.
type Rot = [f64; 7];

/// `a + b * h`, element-wise, with step `hq` for the quaternion part and
/// `hw` for the rates.
#[inline(always)]
fn axpy(a: &Rot, b: &Rot, hq: f64, hw: f64) -> Rot {
    let mut out = [0.0; 7];
    for i in 0..4 {
        out[i] = a[i] + b[i] * hq;
    }
    for i in 4..7 {
        out[i] = a[i] + b[i] * hw;
    }
    out
}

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
    motor_rate_per_s: f64,
    inv_mass_per_kg: f64,
    thrust_per_mass: f64,
    roll_per_inertia: f64,
    pitch_per_inertia: f64,
    yaw_per_inertia: f64,
    /// (I_z − I_y)/I_x, (I_x − I_z)/I_y, (I_y − I_x)/I_z: the gyroscopic terms.
    gyro: [f64; 3],
    /// (dt, e^(−dt/2τ), e^(−dt/τ)) for the usual step, so a step needs no exp().
    motor_decay: (f64, f64, f64),
}

/// The physics step the decay factors are precomputed for.
const USUAL_DT_S: f64 = 1e-3;

impl Quadrotor {
    pub fn new(vehicle: Vehicle) -> Self {
        let inertia = vehicle.inertia_kgm2;
        Self {
            inertia,
            motor_rate_per_s: 1.0 / vehicle.motor_time_constant_s,
            inv_mass_per_kg: 1.0 / vehicle.mass_kg,
            thrust_per_mass: vehicle.thrust_coeff_n_s2 / vehicle.mass_kg,
            roll_per_inertia: vehicle.thrust_coeff_n_s2 * vehicle.arm_m / inertia.x,
            pitch_per_inertia: vehicle.thrust_coeff_n_s2 * vehicle.arm_m / inertia.y,
            yaw_per_inertia: vehicle.moment_coeff_nm_s2 / inertia.z,
            gyro: [
                (inertia.z - inertia.y) / inertia.x,
                (inertia.x - inertia.z) / inertia.y,
                (inertia.y - inertia.x) / inertia.z,
            ],
            motor_decay: (
                USUAL_DT_S,
                (-0.5 * USUAL_DT_S / vehicle.motor_time_constant_s).exp(),
                (-USUAL_DT_S / vehicle.motor_time_constant_s).exp(),
            ),
            vehicle,
        }
    }

    /// Collective thrust per unit mass and body torque of rotors at `rotor`
    /// (eqs 2, 4, 5).
    #[inline(always)]
    fn rotor_accel(&self, rotor: &[f64; 4]) -> [f64; 4] {
        let o2 = [
            rotor[0] * rotor[0],
            rotor[1] * rotor[1],
            rotor[2] * rotor[2],
            rotor[3] * rotor[3],
        ];
        // Eq (4) rows on Ω² directly, with k_t, l and k_m folded into the constants.
        let (p, q) = (o2[1] - o2[0], o2[2] - o2[3]);
        [
            (o2[0] + o2[1] + o2[2] + o2[3]) * self.thrust_per_mass,
            (p + q) * self.roll_per_inertia,
            (p - q) * self.pitch_per_inertia,
            (o2[2] + o2[3] - o2[0] - o2[1]) * self.yaw_per_inertia,
        ]
    }

    /// The rotational state's derivative (eq 3 and q̇ = ½ q ⊗ (0, ω)) and
    /// the linear acceleration (eq 1), for rotational state `x` = (q, ω)
    /// and rotor contribution `r` from [`Self::rotor_accel`]; `a_ext` is
    /// gravity plus external forces per unit mass. Scalars: the innermost
    /// loop of training.
    ///
    /// The quaternion part comes back as 2q̇ = q ⊗ (0, ω): the caller folds
    /// the ½ into its step sizes. Scaling by a power of two is exact (short of
    /// subnormals), so the results are bit for bit those of halving ω here,
    /// with one multiply fewer on each stage's dependency chain.
    #[inline(always)]
    fn derivative(&self, x: &Rot, r: &[f64; 4], a_ext: &[f64; 3]) -> (Rot, [f64; 3]) {
        let [qw, qx, qy, qz, wx, wy, wz] = *x;
        // Eq (1): body z in the world frame from the stage quaternion, whose
        // squared norm is 1 + ε with ε = O(h²) (q·q̇ = 0); 1 − ε is 1/(1+ε) to
        // O(h⁴) per stage, below RK4's own error, without a division.
        let eps = qw * qw + qx * qx + qy * qy + qz * qz - 1.0;
        let a = r[0] * (1.0 - eps);
        // 2X·a as X·(2a): exact either way, one multiply fewer.
        let a2 = 2.0 * a;
        let acc = [
            (qx * qz + qw * qy) * a2 + a_ext[0],
            (qy * qz - qw * qx) * a2 + a_ext[1],
            (qw * qw - qx * qx - qy * qy + qz * qz) * a + a_ext[2],
        ];
        // Eq (3) for a diagonal inertia: ω̇_x = M_x/I_x − (I_z − I_y)/I_x ω_y ω_z, …
        let g = &self.gyro;
        (
            [
                // 2q̇ = q ⊗ (0, ω)
                -(qx * wx + qy * wy + qz * wz),
                qw * wx + qy * wz - qz * wy,
                qw * wy + qz * wx - qx * wz,
                qw * wz + qx * wy - qy * wx,
                r[1] - g[0] * wy * wz,
                r[2] - g[1] * wz * wx,
                r[3] - g[2] * wx * wy,
            ],
            acc,
        )
    }

    /// One step of `dt_s` with the rotor commands held (zero-order hold).
    ///
    /// The motor lag Ω̇ = (Ω_cmd − Ω)/τ is linear with a constant input over
    /// the step, so the rotor speeds are integrated exactly —
    /// Ω(t) = Ω_cmd + (Ω₀ − Ω_cmd) e^(−t/τ) — and fed to classic RK4 of the
    /// rigid body at the stage times 0, dt/2, dt. Exact motors are more
    /// accurate than RK4 of them, and take the rotors off the stages'
    /// dependency chain (one step is the innermost loop of training).
    // Always inlined: as a call (plain #[inline] was not taken in the
    // benchmark's loop), the 136-byte State came back through a return slot
    // and was copied on with two memcpy calls per step, whose wide loads also
    // defeat store forwarding from the step's stores; inlined, the step
    // writes straight into the caller's state (~100 → ~78 ns, bit-identical).
    // There are only a handful of call sites.
    #[inline(always)]
    pub fn step(&self, state: &State, rotor_cmd_radps: &Vector4<f64>, env: &Environment, dt_s: f64) -> State {
        let (e_half, e_full) = if dt_s == self.motor_decay.0 {
            (self.motor_decay.1, self.motor_decay.2)
        } else {
            (
                (-0.5 * dt_s * self.motor_rate_per_s).exp(),
                (-dt_s * self.motor_rate_per_s).exp(),
            )
        };
        let c = rotor_cmd_radps;
        let o = &state.rotor_radps;
        let at = |e: f64| {
            [
                c[0] + (o[0] - c[0]) * e,
                c[1] + (o[1] - c[1]) * e,
                c[2] + (o[2] - c[2]) * e,
                c[3] + (o[3] - c[3]) * e,
            ]
        };
        let (o0, o_mid, o_end) = ([o[0], o[1], o[2], o[3]], at(e_half), at(e_full));
        let (r0, r_mid, r_end) = (
            self.rotor_accel(&o0),
            self.rotor_accel(&o_mid),
            self.rotor_accel(&o_end),
        );
        let inv_m = self.inv_mass_per_kg;
        let f = &env.external_force_n;
        let a_ext = [f.x * inv_m, f.y * inv_m, f.z * inv_m - env.gravity_mps2];
        // Classic RK4 on (q, ω); position and velocity follow from the stage
        // accelerations in closed form (algebraically the same RK4, without
        // carrying p and v through the stages): v' = v + h/6 (a1 + 2a2 + 2a3 + a4),
        // p' = p + h v + h²/6 (a1 + a2 + a3).
        let q = state.attitude.quaternion();
        let w = &state.body_rate_radps;
        let x = [q.w, q.i, q.j, q.k, w.x, w.y, w.z];
        let h = dt_s;
        // The k's quaternion parts are 2q̇ (see `derivative`): their steps are halved.
        let (h2, h4) = (0.5 * h, 0.25 * h);
        let (k1, a1) = self.derivative(&x, &r0, &a_ext);
        let (k2, a2) = self.derivative(&axpy(&x, &k1, h4, h2), &r_mid, &a_ext);
        let (k3, a3) = self.derivative(&axpy(&x, &k2, h4, h2), &r_mid, &a_ext);
        let (k4, a4) = self.derivative(&axpy(&x, &k3, h2, h), &r_end, &a_ext);
        let h6 = h / 6.0;
        let h12 = 0.5 * h6;
        let mut next = [0.0; 13];
        for i in 0..3 {
            let (p, v) = (state.position_m[i], state.velocity_mps[i]);
            next[i] = p + h * v + h * h6 * (a1[i] + a2[i] + a3[i]);
            next[3 + i] = v + h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i]);
        }
        for i in 0..4 {
            next[6 + i] = x[i] + h12 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        for i in 4..7 {
            next[6 + i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        State::unpack(&next, &o_end)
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
    fn motor_lag_is_first_order_and_exact_at_any_step() {
        let q = quad();
        let tau = q.vehicle.motor_time_constant_s;
        let expected = 1000.0 * (1.0 - (-1.0f64).exp());
        for dt in [1e-4, 1e-3, tau / 3.0] {
            let start = State::at_rest(Vector3::zeros(), 0.0);
            let s = run(&q, start, Vector4::repeat(1000.0), &Environment::default(), dt, tau);
            assert!(
                (s.rotor_radps[0] - expected).abs() < 1e-6,
                "dt {dt}: {}",
                s.rotor_radps[0]
            );
        }
    }
}
