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
//!   disturbance-free simulation ([`super::refine`], where the ladder is built);
//! * a *perturbation* of the best action explored so far: Gaussian steps on
//!   its control values and duration, sometimes changing its degree.
//!
//! Every value stays inside eq (9)'s bounds and Table II's duration range.

use super::guide::timed_guide;
use crate::bezier::bernstein;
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
    profile.clamped(bound)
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
    Profile(values).clamped(bound)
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
