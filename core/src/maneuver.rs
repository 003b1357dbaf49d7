//! Maneuvers: the turns of a nominal path as the learning sees them.
//!
//! A maneuver's *state* (paper eq 8) is the speed `u` at entry and a
//! 4th-order Bézier fit (5 control points, 3D) of the nominal path through
//! the turn, written in a canonical frame — origin at the entry point, x
//! along the entry heading, z up — so the same turn anywhere in the world,
//! facing any way, has the same state. The exit point is the local goal.

use crate::bezier::{fit, Bezier3};
use crate::trajectory::FlatOutput;
use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Control points of the state's shape curve.
pub const SHAPE_POINTS: usize = 5;

/// Points at which two shapes are compared in eq (16).
pub const DEFAULT_CLOSURE_SAMPLES: usize = 20;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManeuverState {
    /// Speed along the path at the entry point (u in eq 8).
    pub entry_speed_mps: f64,
    /// The shape curve's control points in the canonical frame (λ in eq 14).
    pub shape_m: [Vector3<f64>; SHAPE_POINTS],
}

/// The two distances of ε-closure (eqs 15, 16).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateDistance {
    pub du_mps: f64,
    pub dlambda_m: f64,
}

impl ManeuverState {
    pub fn curve(&self) -> Bezier3 {
        Bezier3::new(self.shape_m.to_vec())
    }

    /// Eqs (15)–(16): speed difference, and the mean Euclidean distance of
    /// the two shape curves sampled at `samples` evenly spaced parameters.
    pub fn distance(&self, other: &ManeuverState, samples: usize) -> StateDistance {
        let samples = samples.max(2);
        let total: f64 = (0..samples)
            .map(|i| i as f64 / (samples - 1) as f64)
            .map(|t| (shape_at(&self.shape_m, t) - shape_at(&other.shape_m, t)).norm())
            .sum();
        StateDistance {
            du_mps: (self.entry_speed_mps - other.entry_speed_mps).abs(),
            dlambda_m: total / samples as f64,
        }
    }

    /// Heading change of the shape from its entry tangent to its exit tangent, left positive.
    pub fn turn_angle_deg(&self) -> f64 {
        let d = self.shape_m[4] - self.shape_m[3];
        d.y.atan2(d.x).to_degrees()
    }

    pub fn altitude_change_m(&self) -> f64 {
        self.shape_m[4].z - self.shape_m[0].z
    }

    pub fn is_finite(&self) -> bool {
        self.entry_speed_mps.is_finite() && self.shape_m.iter().all(|p| p.iter().all(|c| c.is_finite()))
    }
}

/// The shape curve at `t`: [`Bezier3::eval`]'s de Casteljau, operation for
/// operation (so the same bits), on the fixed control points without the
/// curve's allocation — eq (16) runs it for every state a lookup compares.
fn shape_at(shape_m: &[Vector3<f64>; SHAPE_POINTS], t: f64) -> Vector3<f64> {
    let t = t.clamp(0.0, 1.0);
    let mut buf = *shape_m;
    for level in 1..SHAPE_POINTS {
        for i in 0..SHAPE_POINTS - level {
            buf[i] = buf[i] * (1.0 - t) + buf[i + 1] * t;
        }
    }
    buf[0]
}

/// The canonical frame of a turn: where it starts and which way it faces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanonicalFrame {
    pub origin_m: Vector3<f64>,
    pub heading_rad: f64,
}

impl CanonicalFrame {
    /// World → canonical.
    pub fn to_local(&self, p: &Vector3<f64>) -> Vector3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), -self.heading_rad) * (p - self.origin_m)
    }

    pub fn vector_to_local(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), -self.heading_rad) * v
    }

    /// Canonical → world.
    pub fn to_world(&self, p: &Vector3<f64>) -> Vector3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), self.heading_rad) * p + self.origin_m
    }
}

/// A turn ready to fly: its state, and the nominal path through it in the
/// canonical frame (for the deviation σ of eq 12 and the goal of eq 13).
#[derive(Debug, Clone, PartialEq)]
pub struct Maneuver {
    pub state: ManeuverState,
    pub frame: CanonicalFrame,
    /// Nominal path from entry to exit, canonical frame, ~1 cm apart.
    pub path_m: Vec<Vector3<f64>>,
    /// Nominal time of each path point, from 0 at entry.
    pub path_time_s: Vec<f64>,
    /// Nominal velocity and acceleration at entry, canonical frame.
    pub entry_velocity_mps: Vector3<f64>,
    pub entry_acceleration_mps2: Vector3<f64>,
    /// How long the nominal trajectory takes from entry to exit.
    pub nominal_duration_s: f64,
    /// The vehicle's full state at entry in the canonical frame, when it is
    /// known (from a flight of the course); otherwise episodes start on the
    /// nominal trajectory.
    pub entry: Option<crate::dynamics::State>,
    /// The nominal trajectory after the exit, canonical frame, one sample per
    /// [`RECOVERY_SAMPLE_S`] from the exit's reference time: what the
    /// geometric controller tracks once the primitive hands authority back.
    /// Episodes fly it too, so a primitive is judged on the hand-back it
    /// leaves behind, not only on its own span. Empty when unknown.
    pub recovery: Vec<FlatOutput>,
}

/// Spacing of a maneuver's recovery samples: the 250 Hz control period.
pub const RECOVERY_SAMPLE_S: f64 = 0.004;
/// How much of the trajectory after the exit a maneuver carries: the hand-back
/// transients the rollouts saw peaked 0.1–0.4 s after the exit.
pub const RECOVERY_S: f64 = 0.4;

impl CanonicalFrame {
    /// A flat output (position and its derivatives) from world to canonical.
    pub fn flat_to_local(&self, f: &FlatOutput) -> FlatOutput {
        FlatOutput {
            pos: self.to_local(&f.pos),
            vel: self.vector_to_local(&f.vel),
            acc: self.vector_to_local(&f.acc),
            jerk: self.vector_to_local(&f.jerk),
            snap: self.vector_to_local(&f.snap),
        }
    }
}

impl Maneuver {
    /// The same maneuver entered in `world_state` (the vehicle as it really
    /// arrives): u becomes its speed, and episodes start from exactly it.
    pub fn entered_as(mut self, world_state: &crate::dynamics::State) -> Maneuver {
        let yaw = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -self.frame.heading_rad);
        let local = crate::dynamics::State {
            position_m: self.frame.to_local(&world_state.position_m),
            velocity_mps: self.frame.vector_to_local(&world_state.velocity_mps),
            attitude: yaw * world_state.attitude,
            ..*world_state
        };
        self.state.entry_speed_mps = world_state.velocity_mps.norm();
        self.entry_velocity_mps = local.velocity_mps;
        self.entry = Some(local);
        self
    }

    /// The path a primitive should fly from where the vehicle really enters
    /// (canonical frame): the nominal one, with the entry's offset from it
    /// faded out over the first half (smoothstep). σ (eq 12) is measured from
    /// it, in learning and in flight, and the flatness prior follows it.
    pub fn guide_path(&self) -> Vec<Vector3<f64>> {
        let offset = self.entry.map_or(Vector3::zeros(), |e| e.position_m - self.path_m[0]);
        if offset.norm() < 1e-9 {
            return self.path_m.clone();
        }
        let n = self.path_m.len();
        self.path_m
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let x = (i as f64 / (0.5 * (n.max(2) - 1) as f64)).min(1.0);
                let fade = 1.0 - x * x * (3.0 - 2.0 * x);
                p + offset * fade
            })
            .collect()
    }

    pub fn local_goal_m(&self) -> Vector3<f64> {
        *self.path_m.last().expect("a maneuver path is never empty")
    }

    /// A maneuver from nominal path samples given in the world frame, with
    /// the nominal time of each (any origin).
    pub fn from_world_path(
        points: &[Vector3<f64>],
        times_s: &[f64],
        entry_velocity_mps: Vector3<f64>,
        entry_acceleration_mps2: Vector3<f64>,
    ) -> Option<Maneuver> {
        if points.len() < SHAPE_POINTS || times_s.len() != points.len() {
            return None;
        }
        let origin = points[0];
        // Heading: the horizontal direction of travel at entry; for a vertical
        // entry (a split-S) the horizontal direction from entry to exit.
        let flat = |v: Vector3<f64>| Vector3::new(v.x, v.y, 0.0);
        let heading_vec = [
            flat(entry_velocity_mps),
            flat(points[points.len() - 1] - origin),
            Vector3::x(),
        ]
        .into_iter()
        .find(|v| v.norm() > 1e-3)
        .unwrap_or_else(Vector3::x);
        let frame = CanonicalFrame {
            origin_m: origin,
            heading_rad: heading_vec.y.atan2(heading_vec.x),
        };
        let path_m: Vec<Vector3<f64>> = points.iter().map(|p| frame.to_local(p)).collect();
        let curve = fit(&path_m, SHAPE_POINTS - 1).ok()?;
        let mut shape_m = [Vector3::zeros(); SHAPE_POINTS];
        shape_m.copy_from_slice(&curve.control_points);
        let t0 = times_s[0];
        Some(Maneuver {
            state: ManeuverState {
                entry_speed_mps: entry_velocity_mps.norm(),
                shape_m,
            },
            frame,
            entry_velocity_mps: frame.vector_to_local(&entry_velocity_mps),
            entry_acceleration_mps2: frame.vector_to_local(&entry_acceleration_mps2),
            path_m,
            path_time_s: times_s.iter().map(|t| t - t0).collect(),
            nominal_duration_s: times_s[times_s.len() - 1] - t0,
            entry: None,
            recovery: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc(radius: f64, angle: f64, climb: f64) -> Vec<Vector3<f64>> {
        (0..=100)
            .map(|i| {
                let f = i as f64 / 100.0;
                let a = angle * f;
                Vector3::new(radius * a.sin(), radius * (1.0 - a.cos()), climb * f)
            })
            .collect()
    }

    fn times(p: &[Vector3<f64>]) -> Vec<f64> {
        (0..p.len()).map(|i| i as f64 * 0.01).collect()
    }

    #[test]
    fn the_shape_is_evaluated_to_the_bit_as_its_bezier_curve_evaluates_it() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for k in 0..500 {
            let scale = [1e-3, 1.0, 1e3][k % 3];
            let state = ManeuverState {
                entry_speed_mps: 1.0,
                shape_m: std::array::from_fn(|_| Vector3::from_fn(|_, _| rng.random_range(-scale..scale))),
            };
            let curve = state.curve();
            for t in [-0.5, 0.0, 1e-9, 0.25, rng.random_range(0.0..1.0), 0.999, 1.0, 2.0] {
                let (fast, slow) = (shape_at(&state.shape_m, t), curve.eval(t));
                assert_eq!(fast.map(f64::to_bits), slow.map(f64::to_bits), "t = {t}");
            }
        }
    }

    #[test]
    fn canonical_state_is_invariant_to_translating_and_yawing_the_turn() {
        let base = arc(1.0, 1.5, 0.5);
        let v = Vector3::new(1.5, 0.0, 0.3);
        let a = Maneuver::from_world_path(&base, &times(&base), v, Vector3::zeros()).unwrap();
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), 2.3);
        let shift = Vector3::new(12.0, -4.0, 1.0);
        let moved: Vec<Vector3<f64>> = base.iter().map(|p| rot * p + shift).collect();
        let b = Maneuver::from_world_path(&moved, &times(&moved), rot * v, Vector3::zeros()).unwrap();
        let d = a.state.distance(&b.state, DEFAULT_CLOSURE_SAMPLES);
        assert!(d.du_mps < 1e-12 && d.dlambda_m < 1e-9, "{d:?}");
        assert!(a.state.shape_m[0].norm() < 1e-12, "starts at the origin");
    }

    #[test]
    fn closure_is_symmetric_and_zero_on_identical_curves() {
        let (p, q) = (arc(1.0, 1.5, 0.0), arc(1.2, 1.2, 0.4));
        let a = Maneuver::from_world_path(&p, &times(&p), Vector3::x(), Vector3::zeros())
            .unwrap()
            .state;
        let b = Maneuver::from_world_path(&q, &times(&q), Vector3::x() * 1.4, Vector3::zeros())
            .unwrap()
            .state;
        assert_eq!(
            a.distance(&a, 20),
            StateDistance {
                du_mps: 0.0,
                dlambda_m: 0.0
            }
        );
        assert_eq!(a.distance(&b, 20), b.distance(&a, 20));
        assert!(a.distance(&b, 20).dlambda_m > 0.05);
    }

    #[test]
    fn a_left_turn_has_a_positive_angle() {
        let p = arc(1.0, 1.5, 0.3);
        let m = Maneuver::from_world_path(&p, &times(&p), Vector3::x(), Vector3::zeros()).unwrap();
        assert!(
            (m.state.turn_angle_deg() - 1.5f64.to_degrees()).abs() < 5.0,
            "{}",
            m.state.turn_angle_deg()
        );
        assert!((m.state.altitude_change_m() - 0.3).abs() < 1e-9);
    }
}
