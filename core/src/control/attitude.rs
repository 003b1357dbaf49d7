//! The attitude error and torque law of Lee, Leok & McClamroch (2010), shared by
//! the full SE(3) tracking controller and the primitive's attitude loop.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeGains {
    /// Attitude error gain per axis (N m / rad).
    pub k_r: Vector3<f64>,
    /// Angular-rate error gain per axis (N m s / rad).
    pub k_omega: Vector3<f64>,
}

impl AttitudeGains {
    /// Gains from a natural frequency and damping ratio of the linearised attitude
    /// loop: k_R = J ωn², k_Ω = 2 ζ ωn J, axis by axis.
    pub fn from_bandwidth(inertia_kgm2: &Vector3<f64>, wn_radps: Vector3<f64>, zeta: f64) -> Self {
        Self {
            k_r: inertia_kgm2.component_mul(&wn_radps.component_mul(&wn_radps)),
            k_omega: inertia_kgm2.component_mul(&wn_radps) * (2.0 * zeta),
        }
    }
}

/// Torque that drives attitude `r` (body→world) with body rates `omega` to `r_d`
/// with desired body rates `omega_d` (expressed in the desired frame).
///
/// The law is Lee, Leok & McClamroch's M = k_R e_R − k_Ω e_Ω + ω × Jω, with
/// one change a flight controller needs: the attitude error is split into
/// tilt (aligning the thrust axis, which is what keeps the vehicle on its
/// path) and yaw about the desired thrust axis, each exact at any angle.
/// Lee's e_R = ½(R_dᵀR − RᵀR_d)^∨ shrinks to zero as the yaw error nears
/// 180°, and mixed with it a tilt error is rotated into the wrong axes — at
/// a split-S, where the heading reverses, the vehicle then falls. The
/// feed-forward angular acceleration is left out: at these gains it stays
/// negligible for the smooth references used here.
pub fn attitude_torque(
    gains: &AttitudeGains,
    inertia_kgm2: &Vector3<f64>,
    r: &Rotation3<f64>,
    omega: &Vector3<f64>,
    r_d: &Rotation3<f64>,
    omega_d: &Vector3<f64>,
) -> Vector3<f64> {
    let b3 = r * Vector3::z();
    let b3_d = r_d * Vector3::z();
    // Shortest rotation taking the thrust axis onto the desired one (world frame).
    let axis = b3.cross(&b3_d);
    let tilt_angle = axis.norm().atan2(b3.dot(&b3_d));
    let tilt_world = match axis.try_normalize(1e-12) {
        Some(a) => a * tilt_angle,
        // Exactly upside down: any horizontal axis will do.
        None if tilt_angle > 1.0 => r * Vector3::x() * tilt_angle,
        None => Vector3::zeros(),
    };
    let tilted = Rotation3::new(tilt_world) * r;
    // What remains is a rotation about the desired thrust axis: the yaw error.
    let rest = tilted.matrix().transpose() * r_d.matrix();
    let yaw_error = rest[(1, 0)].atan2(rest[(0, 0)]);
    let correction_body = r.inverse() * tilt_world + Vector3::z() * yaw_error;
    let rd_in_body = r.matrix().transpose() * r_d.matrix();
    let e_omega = omega - rd_in_body * omega_d;
    gains.k_r.component_mul(&correction_body) - gains.k_omega.component_mul(&e_omega)
        + omega.cross(&inertia_kgm2.component_mul(omega))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> (AttitudeGains, Vector3<f64>) {
        let j = Vector3::new(0.0015, 0.0015, 0.0028);
        (
            AttitudeGains::from_bandwidth(&j, Vector3::new(20.0, 20.0, 10.0), 0.8),
            j,
        )
    }

    #[test]
    fn small_errors_match_lee_et_al() {
        let (g, j) = gains();
        let r = Rotation3::from_euler_angles(0.02, -0.01, 0.5);
        let r_d = Rotation3::from_euler_angles(0.0, 0.0, 0.51);
        let m = attitude_torque(&g, &j, &r, &Vector3::zeros(), &r_d, &Vector3::zeros());
        let rdt_r = r_d.matrix().transpose() * r.matrix();
        let skew = rdt_r - rdt_r.transpose();
        let e_r = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]) * 0.5;
        let lee = -g.k_r.component_mul(&e_r);
        assert!((m - lee).norm() < 0.02 * lee.norm(), "{m:?} vs {lee:?}");
    }

    #[test]
    fn tilt_is_corrected_the_right_way_even_with_a_reversed_heading() {
        let (g, j) = gains();
        // Rolled +0.3 rad (left side up) while the desired attitude is level,
        // heading reversed: the roll torque must still be negative.
        let r = Rotation3::from_euler_angles(0.3, 0.0, 0.0);
        let r_d = Rotation3::from_euler_angles(0.0, 0.0, std::f64::consts::PI - 0.01);
        let m = attitude_torque(&g, &j, &r, &Vector3::zeros(), &r_d, &Vector3::zeros());
        assert!(m.x < -0.5 * g.k_r.x * 0.3, "{m:?}");
        assert!(m.z.abs() > 0.5 * g.k_r.z, "yaw error acted on: {m:?}");
    }
}
