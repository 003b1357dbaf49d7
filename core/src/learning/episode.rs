//! One episode: fly one primitive through one maneuver from its entry state,
//! in an obstacle-free world, and measure T, σ and δ (paper IV-B).

use super::reward::EpisodeMeasure;
use crate::control::{GeometricController, PrimitiveFlyer, Reference};
use crate::dynamics::{allocate, Environment, Quadrotor, State};
use crate::maneuver::{Maneuver, RECOVERY_SAMPLE_S};
use crate::mission::{Disturbance, PathTracker};
use crate::primitive::Primitive;
use crate::vehicle::STANDARD_GRAVITY_MPS2;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeConfig {
    /// The same rates as a mission flight: 1 kHz physics, 250 Hz control.
    pub physics_dt_s: f64,
    pub control_every_steps: usize,
    /// Leaving the maneuver's path (measured as σ is, see `run_episode`) by
    /// more than this ends the episode as a crash: 1 m by default, a bound
    /// against runaway flights only, since how far a primitive may stray in
    /// the real course is the agent's rollout's to judge, with the walls in it
    /// (measurements: RESULTS.md, 'Tuning log').
    pub max_deviation_m: f64,
    /// After the primitive, the geometric controller's recovery (when the
    /// maneuver carries one) is flown too and must stay this close to the
    /// path; infinite skips it.
    #[serde(default = "default_recovery_max_deviation_m")]
    pub recovery_max_deviation_m: f64,
    /// Fly each primitive with feedback toward the path it flies from the
    /// episode's real entry on the nominal airframe, as the agent does with
    /// `AgentConfig::primitive_feedback`, so that Q describes that flight
    /// (on by default, chosen by measurement: RESULTS.md, 'Robust
    /// primitives'); `false` flies the profile open loop (the paper).
    #[serde(default = "default_primitive_feedback")]
    pub primitive_feedback: bool,
}

/// The recovery bound, under the flight's 0.3 m crash bound (the baseline
/// itself deviates up to 0.22–0.28 m at its limit): tighter rejects primitives
/// the real course's rollout would accept, looser lets Q favour primitives the
/// rollout then vetoes (measurements: RESULTS.md, 'Tuning log').
pub const RECOVERY_MAX_DEVIATION_M: f64 = 0.2;

fn default_recovery_max_deviation_m() -> f64 {
    RECOVERY_MAX_DEVIATION_M
}

fn default_primitive_feedback() -> bool {
    true
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            physics_dt_s: 1e-3,
            control_every_steps: 4,
            max_deviation_m: 1.0,
            recovery_max_deviation_m: default_recovery_max_deviation_m(),
            primitive_feedback: default_primitive_feedback(),
        }
    }
}

/// Attitude that produces acceleration `acc` (canonical or world frame) with
/// heading `yaw_rad`: the flatness map the geometric controller also uses.
pub fn attitude_for(acc: &Vector3<f64>, yaw_rad: f64) -> UnitQuaternion<f64> {
    let b3 = (acc + Vector3::z() * STANDARD_GRAVITY_MPS2).normalize();
    let heading = Vector3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0);
    let b2 = b3.cross(&heading).normalize();
    let b1 = b2.cross(&b3);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[b1, b2, b3])))
}

/// The vehicle as it enters the maneuver, in the canonical frame: as it was
/// seen to arrive when that is known, else on the nominal trajectory — at the
/// origin, with the nominal velocity, tilted for the nominal acceleration,
/// rotors carrying the thrust that needs.
pub fn entry_state(quad: &Quadrotor, maneuver: &Maneuver) -> State {
    if let Some(entry) = maneuver.entry {
        return entry;
    }
    let v = &quad.vehicle;
    let acc = maneuver.entry_acceleration_mps2;
    let thrust_n = v.mass_kg * (acc + Vector3::z() * STANDARD_GRAVITY_MPS2).norm();
    let rotor = (thrust_n / (4.0 * v.thrust_coeff_n_s2))
        .sqrt()
        .clamp(v.rotor_speed_min_radps, v.rotor_speed_max_radps);
    let mut s = State::at_rest(Vector3::zeros(), rotor);
    s.velocity_mps = maneuver.entry_velocity_mps;
    s.attitude = attitude_for(&acc, 0.0);
    s
}

/// Fly `primitive` through `maneuver`; `disturbance` (if any) perturbs mass,
/// wind, the state estimate and the entry position, as in a seeded flight.
pub fn run_episode(
    quad: &Quadrotor,
    maneuver: &Maneuver,
    primitive: &Primitive,
    mut disturbance: Option<&mut Disturbance>,
    config: &EpisodeConfig,
) -> EpisodeMeasure {
    let sim = match &disturbance {
        Some(d) => {
            let mut v = quad.vehicle.clone();
            v.mass_kg *= d.mass_scale;
            Quadrotor::new(v)
        }
        None => quad.clone(),
    };
    let mut state = entry_state(quad, maneuver);
    if let Some(d) = &disturbance {
        state.position_m += d.initial_offset_m;
        state.velocity_mps *= d.initial_speed_scale;
    }
    let dt = config.physics_dt_s;
    let mut flyer = PrimitiveFlyer::new(
        &quad.vehicle,
        primitive.clone(),
        0.0,
        maneuver.path_m.clone(),
        maneuver.path_time_s.clone(),
    );
    if config.primitive_feedback {
        // The reference starts from where the vehicle really is (the entry
        // jitter included), on the nominal airframe: what the agent's flyer
        // tracks from its estimate at the entry.
        flyer = flyer.with_feedback(quad, &state, dt, config.control_every_steps);
    }
    let steps = (primitive.duration_s / dt).round().max(1.0) as usize;
    let mut tracker = PathTracker::new();
    // σ (eq 12) is measured from the guide path (the nominal path with the
    // entry's offset faded out over the first half of the turn, the path the
    // flatness prior follows): from the nominal path, the off-path entries
    // course training learns (the baseline arrives up to 0.11 m off) charged
    // every primitive with the offset it inherits and pushed good ones over
    // Table II's 0.1 m. The runaway bound (`max_deviation_m`) uses the same
    // path; the flight's crash bound (0.3 m from the nominal path) is the
    // rollout's to check (measurements: RESULTS.md, 'Tuning log').
    let guide = maneuver.guide_path();
    let (mut dev_sum, mut dev_n) = (0.0, 0usize);
    let mut cmd = nalgebra::Vector4::zeros();
    let mut crashed = false;
    for step in 0..steps {
        let t = step as f64 * dt;
        if step % config.control_every_steps == 0 {
            let mut estimate = state;
            if let Some(d) = disturbance.as_deref_mut() {
                let (dp, dv) = d.estimate_noise();
                estimate.position_m += dp;
                estimate.velocity_mps += dv;
            }
            cmd = allocate(&quad.vehicle, &flyer.wrench(t, &estimate));
            let (deviation, _, _) = tracker.nearest(&guide, &state.position_m);
            dev_sum += deviation;
            dev_n += 1;
            if deviation > config.max_deviation_m || !deviation.is_finite() {
                crashed = true;
                break;
            }
        }
        let env = Environment {
            external_force_n: disturbance
                .as_deref_mut()
                .map_or(Vector3::zeros(), |d| d.gust_force_n(t)),
            ..Environment::default()
        };
        state = sim.step(&state, &cmd, &env, dt);
    }
    let goal_deviation_m = (state.position_m - maneuver.local_goal_m()).norm();
    // The hand-back (paper IV-C): the geometric controller takes over at the
    // local goal and tracks the nominal trajectory on from the exit. A
    // primitive that leaves the vehicle too fast, too slow or pointing the
    // wrong way makes that recovery swing wide; past the recovery bound the
    // episode is a crash. σ and δ stay those of the primitive (eqs 12–13).
    if !crashed && config.recovery_max_deviation_m.is_finite() && !maneuver.recovery.is_empty() {
        let controller = GeometricController::new(&quad.vehicle);
        let mut path: Vec<Vector3<f64>> = maneuver.path_m.clone();
        path.extend(maneuver.recovery.iter().map(|f| f.pos));
        let mut yaw_rad = state.yaw_rad();
        let every = config.control_every_steps;
        let steps_per_sample = (RECOVERY_SAMPLE_S / dt).round().max(1.0) as usize;
        let recovery_steps = (maneuver.recovery.len() - 1) * steps_per_sample;
        for step in 0..recovery_steps {
            let t = primitive.duration_s + step as f64 * dt;
            if step % every == 0 {
                let mut estimate = state;
                if let Some(d) = disturbance.as_deref_mut() {
                    let (dp, dv) = d.estimate_noise();
                    estimate.position_m += dp;
                    estimate.velocity_mps += dv;
                }
                let flat = maneuver.recovery[step / steps_per_sample];
                let reference = Reference::along_travel(flat, yaw_rad);
                yaw_rad = reference.yaw_rad;
                cmd = allocate(&quad.vehicle, &controller.wrench(&estimate, &reference));
                let (deviation, _, _) = tracker.nearest(&path, &state.position_m);
                if deviation > config.recovery_max_deviation_m || !deviation.is_finite() {
                    crashed = true;
                    break;
                }
            }
            let env = Environment {
                external_force_n: disturbance
                    .as_deref_mut()
                    .map_or(Vector3::zeros(), |d| d.gust_force_n(t)),
                ..Environment::default()
            };
            state = sim.step(&state, &cmd, &env, dt);
        }
    }
    EpisodeMeasure {
        time_s: primitive.duration_s,
        mean_deviation_m: if dev_n > 0 {
            dev_sum / dev_n as f64
        } else {
            f64::INFINITY
        },
        goal_deviation_m,
        crashed: crashed || !goal_deviation_m.is_finite(),
    }
}
