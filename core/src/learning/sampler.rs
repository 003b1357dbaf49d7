//! Where fresh actions come from. The paper samples control points at random
//! within eq (9)'s bounds; swoop samples them around an informed guess, so 200
//! iterations find swift primitives rather than mostly crashes:
//!
//! * the *flatness prior*: the maneuver's own nominal path, re-timed to be
//!   flown as fast as a randomly drawn acceleration budget allows (entering at
//!   the entry speed), turned into roll / pitch / yaw-rate by differential
//!   flatness and fitted with a linear or quadratic Bézier curve;
//! * first of all, a ladder of such priors at five acceleration budgets,
//!   each *refined* by a few Levenberg–Marquardt steps against a
//!   disturbance-free simulation ([`super::refine`]);
//! * a *perturbation* of the best action explored so far: Gaussian steps on
//!   its control values and duration, sometimes changing its degree.
//!
//! Every value stays inside eq (9)'s bounds and Table II's duration range.

use super::episode::EpisodeConfig;
use super::refine::{refine_prior, RefineConfig};
use crate::bezier::bernstein;
use crate::dynamics::Quadrotor;
use crate::maneuver::Maneuver;
use crate::primitive::{Primitive, Profile, MAX_DURATION_S, MAX_TILT_RAD, MAX_YAW_RATE_RADPS, MIN_DURATION_S};
use crate::vehicle::STANDARD_GRAVITY_MPS2;
use nalgebra::{Rotation3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SamplerConfig {
    /// Range of the acceleration budget the prior's timing is drawn with.
    pub accel_min_mps2: f64,
    pub accel_max_mps2: f64,
    /// Probability that a fresh sample is a new prior rather than a perturbation.
    pub prior_probability: f64,
    /// Standard deviations of a perturbation step.
    pub tilt_step_rad: f64,
    pub yaw_rate_step_radps: f64,
    pub duration_step_fraction: f64,
    /// Levenberg–Marquardt steps on each prior of the refined ladder (see
    /// `learning::refine`); 0 turns the ladder off.
    #[serde(default = "default_refine_iterations")]
    pub refine_iterations: usize,
}

fn default_refine_iterations() -> usize {
    3
}

/// Acceleration budgets of the refined priors, spread over the config's range.
pub const REFINED_LADDER_STEPS: usize = 5;

impl Default for SamplerConfig {
    fn default() -> Self {
        Self {
            accel_min_mps2: 4.0,
            accel_max_mps2: 20.0,
            prior_probability: 0.35,
            tilt_step_rad: 0.05,
            yaw_rate_step_radps: 0.3,
            duration_step_fraction: 0.05,
            refine_iterations: default_refine_iterations(),
        }
    }
}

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

/// How far ahead of the path the prior's attitude is taken: the attitude
/// loop's time constant (1/25 rad/s) plus the motors' (20 ms).
pub const ATTITUDE_LEAD_S: f64 = 0.06;

/// Samples of the profiles a re-timed path needs, `count` evenly spaced in time.
struct FlatnessSamples {
    duration_s: f64,
    roll: Vec<f64>,
    pitch: Vec<f64>,
    yaw_rate: Vec<f64>,
}

/// Time stamps for flying `m`'s path as fast as an acceleration budget allows:
/// the classic forward/backward pass over the path's curvature, entering at
/// the maneuver's entry speed and leaving no faster than `EXIT_SPEED_FACTOR`
/// times the nominal exit speed (the geometric controller takes over there and
/// brakes to the reference).
fn fast_timing(m: &Maneuver, pts: &[Vector3<f64>], accel_mps2: f64) -> Option<Vec<f64>> {
    let n = pts.len();
    if n < 12 {
        return None;
    }
    // Curvature from the circle through points k apart (k·1 cm smooths the samples).
    let k = 5usize;
    let mut kappa = vec![0.0; n];
    for i in 0..n {
        let (a, b, c) = (pts[i.saturating_sub(k)], pts[i], pts[(i + k).min(n - 1)]);
        let (ab, bc, ca) = ((b - a).norm(), (c - b).norm(), (a - c).norm());
        let area2 = (b - a).cross(&(c - a)).norm();
        if ab * bc * ca > 1e-12 {
            kappa[i] = 2.0 * area2 / (ab * bc * ca);
        }
    }
    // Half the budget along the path, the rest across it (a friction-circle split).
    let lateral = accel_mps2 * 0.85;
    let longitudinal = accel_mps2 * 0.5;
    let cap = 12.0f64;
    let mut v: Vec<f64> = kappa
        .iter()
        .map(|q| if *q > 1e-6 { (lateral / q).sqrt().min(cap) } else { cap })
        .collect();
    let u = m.state.entry_speed_mps.max(0.05);
    let exit_nominal = {
        let t = &m.path_time_s;
        ((pts[n - 1] - pts[n - 6]).norm() / (t[n - 1] - t[n - 6]).max(1e-6)).max(0.2)
    };
    v[0] = u.min(v[0].max(u));
    v[n - 1] = v[n - 1].min(EXIT_SPEED_FACTOR * exit_nominal);
    for i in 1..n {
        let ds = (pts[i] - pts[i - 1]).norm();
        v[i] = v[i].min((v[i - 1] * v[i - 1] + 2.0 * longitudinal * ds).sqrt());
    }
    for i in (0..n - 1).rev() {
        let ds = (pts[i + 1] - pts[i]).norm();
        v[i] = v[i].min((v[i + 1] * v[i + 1] + 2.0 * longitudinal * ds).sqrt());
    }
    if v[0] < u - 1e-9 {
        // Cannot slow from u in time for what comes: brake as hard as allowed from u.
        v[0] = u;
        for i in 1..n {
            let ds = (pts[i] - pts[i - 1]).norm();
            v[i] = v[i].max(
                (v[i - 1] * v[i - 1] - 2.0 * longitudinal * ds)
                    .max(0.01)
                    .sqrt()
                    .min(v[i - 1]),
            );
        }
    }
    let mut t = vec![0.0];
    for i in 1..n {
        let ds = (pts[i] - pts[i - 1]).norm();
        t.push(t[i - 1] + 2.0 * ds / (v[i] + v[i - 1]).max(1e-6));
    }
    Some(t)
}

/// The exit speed bound of [`fast_timing`], relative to the nominal exit speed.
///
/// A primitive that need not slow down to the nominal exit speed is shorter,
/// and what it saves is kept: the reference resumes at the local goal, the
/// vehicle, faster than the reference there, runs ahead of it and the
/// geometric controller brakes along the path, which costs deviation only if
/// it also has to turn. Measured with the agent_lab example (training seeds
/// 0 / 1 / 2, nominal flight; held-out seeds 1001–1200 for crashes, training
/// seed 0), with the rollout that follows every baseline-flown turn and σ
/// still from the nominal path, this constant edited for each value
/// (RESULTS.md section 2): at 1.1 maze 21.4 / 18.4 /
/// 15.1 %, racing 11.3 / 12.8 / 11.4 %, no crash; at 1.5 maze 26.8 / 23.0 /
/// 21.9 %, racing 12.2 / 9.6 / 12.4 %, crashes 0 of 200 on the maze and 2 on
/// racing (the baseline: 0 and 2); at 1.75 maze 22.6 / 23.6 / 24.3 %, racing
/// 13.8 / 9.0 / 11.8 %, crashes 1 and 0; the lab 2.8 % at all three.
pub const EXIT_SPEED_FACTOR: f64 = 1.5;

/// The path the prior flies: the nominal one, but starting where the vehicle
/// really enters and blending into the nominal path over its first half
/// (smoothstep), so the prior steers an off-path entry back onto it.
pub(super) fn guide_path(m: &Maneuver) -> Vec<Vector3<f64>> {
    let offset = m.entry.map_or(Vector3::zeros(), |e| e.position_m - m.path_m[0]);
    if offset.norm() < 1e-9 {
        return m.path_m.clone();
    }
    let n = m.path_m.len();
    m.path_m
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let x = (i as f64 / (0.5 * (n - 1) as f64)).min(1.0);
            let fade = 1.0 - x * x * (3.0 - 2.0 * x);
            p + offset * fade
        })
        .collect()
}

/// The path the prior flies and its re-timed stamps within `accel_mps2`.
pub(super) fn timed_guide(m: &Maneuver, accel_mps2: f64) -> Option<(Vec<Vector3<f64>>, Vec<f64>)> {
    let guide = guide_path(m);
    let t = fast_timing(m, &guide, accel_mps2)?;
    Some((guide, t))
}

fn timed_profiles(m: &Maneuver, accel_mps2: f64, count: usize) -> Option<FlatnessSamples> {
    let (guide, new_t) = timed_guide(m, accel_mps2)?;
    let pts = &guide;
    let duration_s = *new_t.last().unwrap();
    if duration_s < MIN_DURATION_S {
        return None;
    }
    // Position at uniform times by linear interpolation on the re-timed path.
    let n = count.max(8);
    let h = duration_s / (n - 1) as f64;
    let mut j = 0;
    let pos: Vec<Vector3<f64>> = (0..n)
        .map(|k| {
            let t = k as f64 * h;
            while j + 2 < new_t.len() && new_t[j + 1] < t {
                j += 1;
            }
            let span = (new_t[j + 1] - new_t[j]).max(1e-12);
            let f = ((t - new_t[j]) / span).clamp(0.0, 1.0);
            pts[j] + (pts[j + 1] - pts[j]) * f
        })
        .collect();
    let vel = |k: usize| -> Vector3<f64> {
        match k {
            0 => (pos[1] - pos[0]) / h,
            k if k == n - 1 => (pos[n - 1] - pos[n - 2]) / h,
            k => (pos[k + 1] - pos[k - 1]) / (2.0 * h),
        }
    };
    let acc = |k: usize| -> Vector3<f64> {
        let k = k.clamp(1, n - 2);
        (pos[k + 1] - pos[k] * 2.0 + pos[k - 1]) / (h * h)
    };
    let mut yaw = Vec::with_capacity(n);
    let mut last = 0.0;
    for k in 0..n {
        let v = vel(k);
        let y = if v.xy().norm() > 0.1 { v.y.atan2(v.x) } else { last };
        // Unwrap so the yaw rate never jumps by 2π.
        let mut y = y;
        while y - last > std::f64::consts::PI {
            y -= std::f64::consts::TAU;
        }
        while y - last < -std::f64::consts::PI {
            y += std::f64::consts::TAU;
        }
        yaw.push(y);
        last = y;
    }
    let (mut roll, mut pitch, mut yaw_rate) = (Vec::new(), Vec::new(), Vec::new());
    // The attitude loop and the motors lag the command by ~1/ω_n + τ_motor;
    // commanding the attitude that far ahead cancels most of it.
    let lead = (ATTITUDE_LEAD_S / h).round() as usize;
    for k in 0..n {
        let ka = (k + lead).min(n - 1);
        let b3 = (acc(ka) + Vector3::z() * STANDARD_GRAVITY_MPS2).normalize();
        let b = Rotation3::from_axis_angle(&Vector3::z_axis(), -yaw[ka]) * b3;
        roll.push((-b.y).clamp(-1.0, 1.0).asin());
        pitch.push(b.x.atan2(b.z));
        let rate = match k {
            0 => (yaw[1] - yaw[0]) / h,
            k if k == n - 1 => (yaw[n - 1] - yaw[n - 2]) / h,
            k => (yaw[k + 1] - yaw[k - 1]) / (2.0 * h),
        };
        yaw_rate.push(rate);
    }
    Some(FlatnessSamples {
        duration_s,
        roll,
        pitch,
        yaw_rate,
    })
}

/// Least-squares Bézier control values of `degree` (1 or 2) through samples
/// at evenly spaced normalised times, scaled into ±`bound`.
fn fit_profile(samples: &[f64], degree: usize, bound: f64) -> Profile {
    let n = samples.len();
    let k = degree + 1;
    let mut ata = nalgebra::DMatrix::<f64>::zeros(k, k);
    let mut atb = nalgebra::DVector::<f64>::zeros(k);
    for (i, y) in samples.iter().enumerate() {
        let t = i as f64 / (n - 1) as f64;
        let basis: Vec<f64> = (0..k).map(|j| bernstein(degree, j, t)).collect();
        for a in 0..k {
            atb[a] += basis[a] * y;
            for b in 0..k {
                ata[(a, b)] += basis[a] * basis[b];
            }
        }
    }
    let c = ata.lu().solve(&atb).unwrap_or_else(|| nalgebra::DVector::zeros(k));
    let profile = Profile(c.iter().copied().collect());
    clamp_profile(profile, bound)
}

pub(super) fn clamp_profile(p: Profile, bound: f64) -> Profile {
    let peak = p.max_abs();
    if peak > bound {
        Profile(p.0.iter().map(|v| v * bound / peak * 0.999_999).collect())
    } else {
        p
    }
}

/// The flatness prior of `m` flown within `accel_mps2`, profiles of `degree`.
pub fn flatness_prior(m: &Maneuver, accel_mps2: f64, degree: usize) -> Option<Primitive> {
    let p = flatness_profiles(m, accel_mps2, degree)?;
    p.validate().ok().map(|_| p)
}

/// The prior's profiles at any degree, not checked against eq (9)'s two
/// shapes: for measuring how much the linear/quadratic restriction costs.
pub fn flatness_profiles(m: &Maneuver, accel_mps2: f64, degree: usize) -> Option<Primitive> {
    let s = timed_profiles(m, accel_mps2, 41)?;
    Some(Primitive {
        duration_s: s.duration_s.clamp(MIN_DURATION_S, MAX_DURATION_S),
        roll_rad: fit_profile(&s.roll, degree, MAX_TILT_RAD),
        pitch_rad: fit_profile(&s.pitch, degree, MAX_TILT_RAD),
        yaw_rate_radps: fit_profile(&s.yaw_rate, degree, MAX_YAW_RATE_RADPS),
    })
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn perturb_profile(p: &Profile, step: f64, bound: f64, rng: &mut ChaCha8Rng) -> Profile {
    let mut values = p.0.clone();
    // Occasionally change the curve's degree (linear ↔ quadratic), keeping its ends.
    if rng.random::<f64>() < 0.1 {
        values = match values.as_slice() {
            [a, b] => vec![*a, 0.5 * (a + b), *b],
            [a, _, c] => vec![*a, *c],
            other => other.to_vec(),
        };
    }
    for v in values.iter_mut() {
        *v += step * gaussian(rng);
    }
    clamp_profile(Profile(values), bound)
}

/// A Gaussian step away from `base`.
pub fn perturb(base: &Primitive, config: &SamplerConfig, rng: &mut ChaCha8Rng) -> Primitive {
    let duration = base.duration_s * (config.duration_step_fraction * gaussian(rng)).exp();
    Primitive {
        duration_s: duration.clamp(MIN_DURATION_S, MAX_DURATION_S),
        roll_rad: perturb_profile(&base.roll_rad, config.tilt_step_rad, MAX_TILT_RAD, rng),
        pitch_rad: perturb_profile(&base.pitch_rad, config.tilt_step_rad, MAX_TILT_RAD, rng),
        yaw_rate_radps: perturb_profile(
            &base.yaw_rate_radps,
            config.yaw_rate_step_radps,
            MAX_YAW_RATE_RADPS,
            rng,
        ),
    }
}

/// A fresh action: a new prior, or a perturbation of `best` when there is one.
pub fn fresh_action(m: &Maneuver, best: Option<&Primitive>, config: &SamplerConfig, rng: &mut ChaCha8Rng) -> Primitive {
    if let Some(best) = best {
        if rng.random::<f64>() >= config.prior_probability {
            return perturb(best, config, rng);
        }
    }
    let accel = rng.random_range(config.accel_min_mps2..=config.accel_max_mps2);
    let degree = if rng.random::<f64>() < 0.75 { 2 } else { 1 };
    flatness_prior(m, accel, degree).unwrap_or_else(|| {
        // A maneuver too short to re-time: hover-like level flight for its nominal time.
        Primitive {
            duration_s: m.nominal_duration_s.clamp(MIN_DURATION_S, MAX_DURATION_S),
            roll_rad: Profile(vec![0.0, 0.0]),
            pitch_rad: Profile(vec![0.0, 0.0]),
            yaw_rate_radps: Profile(vec![0.0, 0.0]),
        }
    })
}
