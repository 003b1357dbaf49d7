//! The X-configuration mixer of paper eq (4) and its inverse (control allocation).
//!
//! Rotors as PX4's quad X: 1 front-right, 2 back-left, 3 front-left, 4 back-right.
//! Rotors 1 and 2 spin counter-clockwise seen from above, so their drag torque on
//! the body is −z; 3 and 4 spin clockwise (+z). Hence the yaw row −M1 −M2 +M3 +M4.

use crate::vehicle::Vehicle;
use nalgebra::{Vector3, Vector4};

/// Collective thrust along body z and torque about the body axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    pub thrust_n: f64,
    pub torque_nm: Vector3<f64>,
}

/// Eqs (2), (4), (5): the wrench produced by the rotors spinning at `omega_radps`.
#[inline]
pub fn rotor_wrench(v: &Vehicle, omega_radps: &Vector4<f64>) -> Wrench {
    let w2 = omega_radps.component_mul(omega_radps);
    let f = w2 * v.thrust_coeff_n_s2;
    let m = w2 * v.moment_coeff_nm_s2;
    Wrench {
        thrust_n: f.sum(),
        torque_nm: Vector3::new(
            (-f[0] + f[1] + f[2] - f[3]) * v.arm_m,
            (-f[0] + f[1] - f[2] + f[3]) * v.arm_m,
            -m[0] - m[1] + m[2] + m[3],
        ),
    }
}

/// Rotor speed commands that realise `desired` as closely as the rotor limits allow.
///
/// When the exact solution saturates, authority is given up in the order a
/// racing flight controller gives it up: yaw first, then collective thrust
/// (shifted only as far as the roll/pitch differential needs to fit), and
/// roll and pitch torque are scaled down only when their spread alone exceeds
/// the rotors' range. Attitude is what keeps the vehicle upright at the limit.
pub fn allocate(v: &Vehicle, desired: &Wrench) -> Vector4<f64> {
    let f_min = v.thrust_coeff_n_s2 * v.rotor_speed_min_radps.powi(2);
    let f_max = v.thrust_coeff_n_s2 * v.rotor_speed_max_radps.powi(2);
    let c = v.moment_coeff_nm_s2 / v.thrust_coeff_n_s2;
    let span = f_max - f_min;

    // Per-rotor force contributions of each wrench component (inverse of eq 4).
    let roll = Vector4::new(-1.0, 1.0, 1.0, -1.0) * (desired.torque_nm.x / (4.0 * v.arm_m));
    let pitch = Vector4::new(-1.0, 1.0, -1.0, 1.0) * (desired.torque_nm.y / (4.0 * v.arm_m));
    let yaw_unit = Vector4::new(-1.0, -1.0, 1.0, 1.0) * (desired.torque_nm.z / (4.0 * c));
    let collective = desired.thrust_n.clamp(4.0 * f_min, 4.0 * f_max) / 4.0;

    let mut rp = roll + pitch;
    let rp_spread = rp.max() - rp.min();
    if rp_spread > span {
        rp *= span / rp_spread;
    }
    // Shift the collective only as far as roll/pitch need to fit.
    let shift_lo = f_min - (collective + rp.min());
    let shift_hi = f_max - (collective + rp.max());
    let base = collective
        + if shift_lo > 0.0 {
            shift_lo
        } else if shift_hi < 0.0 {
            shift_hi
        } else {
            0.0
        };
    // Largest yaw fraction that fits every rotor around that collective:
    // yaw never moves the collective, so it never makes the vehicle climb or sink.
    let mut yaw_fraction: f64 = 1.0;
    for i in 0..4 {
        let y = yaw_unit[i];
        let room = if y > 0.0 {
            f_max - base - rp[i]
        } else {
            f_min - base - rp[i]
        };
        if y.abs() > 1e-15 {
            yaw_fraction = yaw_fraction.min((room / y).max(0.0));
        }
    }
    let diff = rp + yaw_unit * yaw_fraction;
    let forces = diff.add_scalar(base);
    forces.map(|f| (f.clamp(f_min, f_max) / v.thrust_coeff_n_s2).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn allocation_inverts_the_mixer_inside_the_limits() {
        let v = Vehicle::fpv250();
        let want = Wrench {
            thrust_n: 5.0,
            torque_nm: Vector3::new(0.02, -0.03, 0.004),
        };
        let got = rotor_wrench(&v, &allocate(&v, &want));
        assert!((got.thrust_n - want.thrust_n).abs() < 1e-9);
        assert!((got.torque_nm - want.torque_nm).norm() < 1e-9);
    }

    #[test]
    fn saturated_allocation_keeps_roll_and_pitch_before_yaw_and_thrust() {
        let v = Vehicle::fpv250();
        let want = Wrench {
            thrust_n: 12.0,
            torque_nm: Vector3::new(0.3, 0.0, 0.5),
        };
        let omega = allocate(&v, &want);
        for w in omega.iter() {
            assert!(*w >= v.rotor_speed_min_radps - 1e-9 && *w <= v.rotor_speed_max_radps + 1e-9);
        }
        let got = rotor_wrench(&v, &omega);
        assert!((got.torque_nm.x - 0.3).abs() < 1e-9, "roll kept: {:?}", got.torque_nm);
        assert!(got.torque_nm.z < 0.5, "yaw given up first");
    }
}
