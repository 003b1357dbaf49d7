//! Flying a primitive with feedback: its attitude profile stays the
//! feed-forward, and a bounded acceleration correction tracks the path the
//! same primitive flies from the vehicle's real entry on the nominal airframe
//! in still air (the agent's nominal rollout). A heavier airframe, an air
//! current or a sensor error is then corrected during the turn instead of
//! after it; on the nominal airframe from its own entry the correction is zero
//! and the primitive flies exactly as learned (eq 9 unchanged).

use super::geometric::GeometricGains;
use crate::dynamics::State;
use crate::vehicle::Vehicle;
use nalgebra::{Rotation3, Unit, Vector3};

/// Gains and limits of the correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedbackGains {
    /// Position and velocity error gains per unit mass (1/s², 1/s): the
    /// geometric controller's translational loop (3 rad/s, ζ 0.9), already
    /// tuned to sit well inside the attitude loop's 25 rad/s.
    pub k_x_per_kg: f64,
    pub k_v_per_kg: f64,
    /// Largest correcting acceleration (m/s²): about 0.3 g, several times
    /// what a 5 % mass error or the model's 0.04 N air currents demand, small
    /// against the primitive's own 1–3 g, so it cannot turn the primitive
    /// into another maneuver.
    pub max_accel_mps2: f64,
    /// Largest tilt the correction may add to the profile's attitude (rad):
    /// 0.25 rad (14°) holds the 0.3 g at the primitive's own thrust.
    pub max_tilt_rad: f64,
}

impl FeedbackGains {
    pub fn for_vehicle(v: &Vehicle) -> Self {
        let g = GeometricGains::for_vehicle(v);
        Self {
            k_x_per_kg: g.k_x_per_kg,
            k_v_per_kg: g.k_v_per_kg,
            max_accel_mps2: 3.0,
            max_tilt_rad: 0.25,
        }
    }
}

/// The path a primitive flies from a given entry on the nominal airframe in
/// still air, one sample per control update from the entry (flown by
/// `PrimitiveFlyer::with_feedback`).
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveReference {
    pub sample_s: f64,
    pub position_m: Vec<Vector3<f64>>,
    pub velocity_mps: Vec<Vector3<f64>>,
}

impl PrimitiveReference {
    /// Position and velocity at `tau_s` into the primitive (linear between
    /// samples, held past the last).
    pub fn at(&self, tau_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let n = self.position_m.len();
        let x = (tau_s / self.sample_s).max(0.0);
        let i = (x.floor() as usize).min(n.saturating_sub(1));
        let j = (i + 1).min(n - 1);
        let f = (x - i as f64).clamp(0.0, 1.0);
        (
            self.position_m[i] + (self.position_m[j] - self.position_m[i]) * f,
            self.velocity_mps[i] + (self.velocity_mps[j] - self.velocity_mps[i]) * f,
        )
    }
}

/// The correction at one control update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correction {
    pub attitude: Rotation3<f64>,
    pub thrust_n: f64,
    /// The correcting acceleration asked for, after its bound (m/s²).
    pub accel_mps2: Vector3<f64>,
}

/// Correct the feed-forward (`attitude`, `thrust_n`) toward `reference`
/// (position, velocity) for a vehicle in `estimate`: the force the profile
/// asks for plus `mass_kg` × the bounded PD acceleration, its direction
/// within `max_tilt_rad` of the profile's thrust axis.
pub fn correct(
    gains: &FeedbackGains,
    mass_kg: f64,
    attitude: &Rotation3<f64>,
    thrust_n: f64,
    reference: (Vector3<f64>, Vector3<f64>),
    estimate: &State,
) -> Correction {
    let (p_ref, v_ref) = reference;
    let demand = gains.k_x_per_kg * (p_ref - estimate.position_m) + gains.k_v_per_kg * (v_ref - estimate.velocity_mps);
    let accel_mps2 = if demand.norm() > gains.max_accel_mps2 {
        demand * (gains.max_accel_mps2 / demand.norm())
    } else {
        demand
    };
    let axis_ff = attitude * Vector3::z();
    let force_n = axis_ff * thrust_n + accel_mps2 * mass_kg;
    if accel_mps2 == Vector3::zeros() || force_n.norm() < 1e-9 {
        return Correction {
            attitude: *attitude,
            thrust_n,
            accel_mps2,
        };
    }
    let wanted = force_n / force_n.norm();
    // `angle` clamps the cosine; nalgebra's `rotation_between` does not, and
    // turned a 1e-15 m/s² correction into a NaN attitude (1.0000000000000002.acos()).
    let angle = axis_ff.angle(&wanted);
    if angle < 1e-9 {
        return Correction {
            attitude: *attitude,
            thrust_n: force_n.dot(&axis_ff).max(0.0),
            accel_mps2,
        };
    }
    // Turn the thrust axis toward the wanted one, by at most the bound; a
    // wanted axis opposite the profile's is turned about any perpendicular.
    let about = Unit::try_new(axis_ff.cross(&wanted), 1e-12).unwrap_or_else(|| {
        let other = if axis_ff.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        Unit::new_normalize(axis_ff.cross(&other))
    });
    let tilt = Rotation3::from_axis_angle(&about, angle.min(gains.max_tilt_rad));
    let axis = tilt * axis_ff;
    Correction {
        attitude: tilt * attitude,
        thrust_n: force_n.dot(&axis).max(0.0),
        accel_mps2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn hovering_at(p: Vector3<f64>) -> State {
        State::at_rest(p, 0.0)
    }

    #[test]
    fn no_error_no_correction() {
        let g = FeedbackGains::for_vehicle(&Vehicle::fpv250());
        let attitude = Rotation3::from_euler_angles(0.4, -0.2, 1.0);
        let s = hovering_at(Vector3::new(1.0, 2.0, 3.0));
        let c = correct(&g, 0.5, &attitude, 7.0, (s.position_m, s.velocity_mps), &s);
        assert_eq!(c.accel_mps2, Vector3::zeros());
        assert_eq!(c.attitude, attitude);
        assert_eq!(c.thrust_n, 7.0);
    }

    #[test]
    fn a_sag_asks_for_more_thrust_and_a_drift_tilts_against_it() {
        let g = FeedbackGains::for_vehicle(&Vehicle::fpv250());
        let level = Rotation3::identity();
        let reference = (Vector3::new(0.0, 0.0, 1.0), Vector3::zeros());
        // 5 cm low: thrust up, attitude unchanged.
        let low = correct(
            &g,
            0.5,
            &level,
            5.0,
            reference,
            &hovering_at(Vector3::new(0.0, 0.0, 0.95)),
        );
        assert!(low.thrust_n > 5.0, "{low:?}");
        assert!((low.attitude * Vector3::z() - Vector3::z()).norm() < 1e-12);
        // 5 cm off in +y: the thrust axis leans toward −y.
        let off = correct(
            &g,
            0.5,
            &level,
            5.0,
            reference,
            &hovering_at(Vector3::new(0.0, 0.05, 1.0)),
        );
        assert!((off.attitude * Vector3::z()).y < 0.0, "{off:?}");
    }

    #[test]
    fn the_correction_stays_within_its_bounds() {
        let g = FeedbackGains::for_vehicle(&Vehicle::fpv250());
        let attitude = Rotation3::from_euler_angles(0.6, 0.1, -0.3);
        let mut s = hovering_at(Vector3::new(10.0, -7.0, 0.0));
        s.velocity_mps = Vector3::new(-5.0, 3.0, 2.0);
        s.attitude = UnitQuaternion::identity();
        let c = correct(&g, 0.5, &attitude, 6.0, (Vector3::zeros(), Vector3::zeros()), &s);
        assert!(c.accel_mps2.norm() <= g.max_accel_mps2 + 1e-12, "{c:?}");
        let tilt = (attitude * Vector3::z()).angle(&(c.attitude * Vector3::z()));
        assert!(tilt <= g.max_tilt_rad + 1e-9, "{tilt}");
        assert!(c.thrust_n >= 0.0);
    }

    #[test]
    fn a_rounding_sized_or_an_opposite_demand_stays_finite() {
        let g = FeedbackGains::for_vehicle(&Vehicle::fpv250());
        let attitude = Rotation3::from_euler_angles(1.2950631924806375, -0.12589668487222877, 0.7);
        let s = hovering_at(Vector3::new(3.7, 1.7, 1.5));
        let tiny = (s.position_m + Vector3::new(-2.4e-16, -1.2e-16, 0.0), s.velocity_mps);
        let c = correct(&g, 0.5, &attitude, 5.18, tiny, &s);
        assert!(
            c.thrust_n.is_finite() && c.attitude.matrix().iter().all(|v| v.is_finite()),
            "{c:?}"
        );
        assert!((c.attitude.matrix() - attitude.matrix()).norm() < 1e-12);
        // All the force asked for points against the profile's thrust axis.
        let below = (s.position_m - (attitude * Vector3::z()) * 100.0, s.velocity_mps);
        let c = correct(&g, 0.5, &attitude, 0.0, below, &s);
        assert!(
            c.thrust_n.is_finite() && c.attitude.matrix().iter().all(|v| v.is_finite()),
            "{c:?}"
        );
    }

    #[test]
    fn a_reference_is_sampled_at_each_control_update_and_interpolated_between() {
        let r = PrimitiveReference {
            sample_s: 0.004,
            position_m: vec![Vector3::zeros(), Vector3::new(0.004, 0.0, 0.0)],
            velocity_mps: vec![Vector3::new(1.0, 0.0, 0.0); 2],
        };
        assert_eq!(r.at(0.0).0, Vector3::zeros());
        assert!((r.at(0.002).0.x - 0.002).abs() < 1e-15);
        assert_eq!(r.at(1.0).0, Vector3::new(0.004, 0.0, 0.0));
    }
}
