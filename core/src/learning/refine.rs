//! Refining a flatness prior before it is tried: a few Levenberg–Marquardt
//! steps on its control values against a disturbance-free simulation.
//!
//! Why: the prior's roll / pitch / yaw-rate come from differential flatness
//! of the re-timed path, fitted by linear or quadratic Bézier curves and flown
//! open loop. The fit and the attitude loop's lag leave it 0.3–1.5 m from the
//! local goal, ten times Table II's 0.1 m, so ε-greedy search from it spent
//! most of its 200 episodes on −100s. Correcting the few control values so the
//! simulated flight follows the re-timed path, reaches the local goal, leaves
//! at the path's exit velocity and lets the geometric controller's recovery
//! track the nominal trajectory after the hand-back gives the learner
//! candidates that are already near the bounds.
//!
//! The recovery residuals matter: without them a prior refined to 0.02 m at
//! the local goal could still leave the vehicle so fast or so tilted that
//! the recovery swung 0.4 m wide, and every episode of it was a crash (maze
//! turn 0). With them the agent's improvement grows on racing and the lab
//! and stays about the same on the maze (measurements: RESULTS.md, 'Tuning log').
//!
//! These simulations are the sampler's model, not episodes: they carry no
//! disturbance, update no Q and are not counted as iterations. What the
//! library learns is still eq (7)'s running mean over disturbed episodes.

use super::episode::{entry_state, EpisodeConfig};
use super::guide::timed_guide;
use super::sampler::{flatness_prior, SamplerConfig};
use crate::control::{GeometricController, PrimitiveFlyer, Reference};
use crate::dynamics::{allocate, Environment, Quadrotor};
use crate::maneuver::{Maneuver, RECOVERY_SAMPLE_S};
use crate::primitive::{Primitive, Profile, MAX_TILT_RAD, MAX_YAW_RATE_RADPS};
use nalgebra::{DMatrix, DVector, Vector3};

/// Points along the primitive at which the flight is compared with the path.
const CHECKPOINTS: usize = 12;
/// Residual weights: the local goal counts more than a path point, and the
/// exit velocity error is weighed as the distance it makes in this long.
const GOAL_WEIGHT: f64 = 2.0;
const EXIT_VELOCITY_WEIGHT_S: f64 = 0.25;
/// Checkpoints in the geometric controller's recovery after the primitive.
const RECOVERY_CHECKPOINTS: usize = 4;

/// Settings of the refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineConfig {
    pub iterations: usize,
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self { iterations: 3 }
    }
}

/// Where the re-timed path wants the vehicle at `t_s`, and how fast at the end.
struct Target {
    points: Vec<Vector3<f64>>,
    times_s: Vec<f64>,
}

impl Target {
    fn at(&self, t_s: f64) -> Vector3<f64> {
        let t = &self.times_s;
        let i = t.partition_point(|x| *x < t_s).clamp(1, t.len() - 1);
        let span = (t[i] - t[i - 1]).max(1e-12);
        let f = ((t_s - t[i - 1]) / span).clamp(0.0, 1.0);
        self.points[i - 1] + (self.points[i] - self.points[i - 1]) * f
    }

    fn exit_velocity(&self) -> Vector3<f64> {
        let n = self.points.len();
        let k = 5.min(n - 1);
        (self.points[n - 1] - self.points[n - 1 - k]) / (self.times_s[n - 1] - self.times_s[n - 1 - k]).max(1e-6)
    }
}

/// The control values of a primitive's three profiles, as one vector.
fn values(p: &Primitive) -> Vec<f64> {
    p.roll_rad
        .0
        .iter()
        .chain(&p.pitch_rad.0)
        .chain(&p.yaw_rate_radps.0)
        .copied()
        .collect()
}

fn with_values(p: &Primitive, v: &[f64]) -> Primitive {
    let (a, b) = (p.roll_rad.0.len(), p.pitch_rad.0.len());
    Primitive {
        duration_s: p.duration_s,
        roll_rad: Profile(v[..a].to_vec()).clamped(MAX_TILT_RAD),
        pitch_rad: Profile(v[a..a + b].to_vec()).clamped(MAX_TILT_RAD),
        yaw_rate_radps: Profile(v[a + b..].to_vec()).clamped(MAX_YAW_RATE_RADPS),
    }
}

/// Residuals of flying `p` through `m` without disturbance.
fn residuals(
    quad: &Quadrotor,
    m: &Maneuver,
    p: &Primitive,
    target: &Target,
    config: &EpisodeConfig,
) -> Option<DVector<f64>> {
    let mut flyer = PrimitiveFlyer::new(&quad.vehicle, p.clone(), 0.0, m.path_m.clone(), m.path_time_s.clone());
    let mut state = entry_state(quad, m);
    let dt = config.physics_dt_s;
    let steps = (p.duration_s / dt).round().max(1.0) as usize;
    let env = Environment::default();
    let mut out: Vec<f64> = Vec::with_capacity(3 * (CHECKPOINTS + 2));
    let mut next_check = 1;
    let mut cmd = nalgebra::Vector4::zeros();
    for step in 0..steps {
        if step % config.control_every_steps == 0 {
            cmd = allocate(&quad.vehicle, &flyer.wrench(step as f64 * dt, &state));
        }
        state = quad.step(&state, &cmd, &env, dt);
        let t = (step + 1) as f64 * dt;
        while next_check < CHECKPOINTS && t >= p.duration_s * next_check as f64 / CHECKPOINTS as f64 {
            out.extend((state.position_m - target.at(t)).iter());
            next_check += 1;
        }
    }
    out.extend(((state.position_m - m.local_goal_m()) * GOAL_WEIGHT).iter());
    out.extend(((state.velocity_mps - target.exit_velocity()) * EXIT_VELOCITY_WEIGHT_S).iter());
    if m.recovery.len() > 1 {
        // The hand-back as the episode flies it: where the geometric
        // controller's recovery puts the vehicle against its reference.
        let controller = GeometricController::new(&quad.vehicle);
        let mut yaw_rad = state.yaw_rad();
        let per_sample = (RECOVERY_SAMPLE_S / dt).round().max(1.0) as usize;
        let total = (m.recovery.len() - 1) * per_sample;
        let every = total.div_ceil(RECOVERY_CHECKPOINTS).max(1);
        for step in 0..total {
            if step % config.control_every_steps == 0 {
                let reference = Reference::along_travel(m.recovery[step / per_sample], yaw_rad);
                yaw_rad = reference.yaw_rad;
                cmd = allocate(&quad.vehicle, &controller.wrench(&state, &reference));
            }
            state = quad.step(&state, &cmd, &env, dt);
            if (step + 1) % every == 0 {
                let k = ((step + 1) / per_sample).min(m.recovery.len() - 1);
                out.extend((state.position_m - m.recovery[k].pos).iter());
            }
        }
    }
    let r = DVector::from_vec(out);
    r.iter().all(|x| x.is_finite()).then_some(r)
}

/// `prior` (flown in the re-timed path of `accel_mps2`) with its control
/// values corrected; `prior` itself when nothing improves on it.
pub fn refine_prior(
    quad: &Quadrotor,
    m: &Maneuver,
    prior: &Primitive,
    accel_mps2: f64,
    episode: &EpisodeConfig,
    config: &RefineConfig,
) -> Primitive {
    let Some((points, times_s)) = timed_guide(m, accel_mps2) else {
        return prior.clone();
    };
    let target = Target { points, times_s };
    let mut x = values(prior);
    let Some(mut r) = residuals(quad, m, prior, &target, episode) else {
        return prior.clone();
    };
    let mut cost = r.norm_squared();
    let mut lambda = 1e-2;
    for _ in 0..config.iterations {
        // Forward-difference Jacobian: 1 mrad on tilts, 10 mrad/s on yaw rates.
        let n = x.len();
        let yaw_from = prior.roll_rad.0.len() + prior.pitch_rad.0.len();
        let mut jac = DMatrix::<f64>::zeros(r.len(), n);
        for j in 0..n {
            let h = if j >= yaw_from { 1e-2 } else { 1e-3 };
            let mut xj = x.clone();
            xj[j] += h;
            let Some(rj) = residuals(quad, m, &with_values(prior, &xj), &target, episode) else {
                return with_values(prior, &x);
            };
            if rj.len() != r.len() {
                return with_values(prior, &x);
            }
            jac.set_column(j, &((rj - &r) / h));
        }
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * &r;
        let mut improved = false;
        for _ in 0..4 {
            let mut a = jtj.clone();
            for j in 0..n {
                a[(j, j)] += lambda * jtj[(j, j)].max(1e-9);
            }
            let Some(step) = a.lu().solve(&(-&jtr)) else { break };
            let candidate: Vec<f64> = x.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
            let trial = with_values(prior, &candidate);
            match residuals(quad, m, &trial, &target, episode) {
                Some(rc) if rc.len() == r.len() && rc.norm_squared() < cost => {
                    x = values(&trial);
                    cost = rc.norm_squared();
                    r = rc;
                    lambda = (lambda * 0.3).max(1e-6);
                    improved = true;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    with_values(prior, &x)
}

/// Acceleration budgets of the refined priors, spread over the config's range.
pub const REFINED_LADDER_STEPS: usize = 5;

/// The first fresh actions of a maneuver: flatness priors at
/// `REFINED_LADDER_STEPS` acceleration budgets from gentle to hard, each
/// quadratic then linear, refined against a disturbance-free simulation.
/// Deterministic: they draw nothing from the learner's random stream.
pub fn refined_priors(
    quad: &Quadrotor,
    m: &Maneuver,
    config: &SamplerConfig,
    episode: &EpisodeConfig,
) -> Vec<Primitive> {
    if config.refine_iterations == 0 {
        return Vec::new();
    }
    let refine = RefineConfig {
        iterations: config.refine_iterations,
    };
    let mut out = Vec::new();
    for i in 0..REFINED_LADDER_STEPS {
        let f = i as f64 / (REFINED_LADDER_STEPS - 1) as f64;
        let accel = config.accel_min_mps2 + f * (config.accel_max_mps2 - config.accel_min_mps2);
        for degree in [2, 1] {
            if let Some(prior) = flatness_prior(m, accel, degree) {
                let refined = refine_prior(quad, m, &prior, accel, episode, &refine);
                if refined.validate().is_ok() {
                    out.push(refined);
                }
            }
        }
    }
    out
}
