//! Motion primitives (the action of paper eq 9): roll, pitch and yaw-rate
//! profiles, each a linear or quadratic Bézier curve in normalised time, and
//! a duration. They are flown through the attitude loop with the thrust rule
//! of [`crate::control::PrimitiveFlyer`].

use crate::bezier::Bezier1;
use nalgebra::Vector1;
use serde::{Deserialize, Serialize};

/// Eq (9) bounds.
pub const MAX_TILT_RAD: f64 = std::f64::consts::FRAC_PI_2;
pub const MAX_YAW_RATE_RADPS: f64 = 2.0 * std::f64::consts::PI;
/// Table II bounds on the execution time T.
pub const MIN_DURATION_S: f64 = 0.05;
pub const MAX_DURATION_S: f64 = 5.0;

/// One profile: the control values of a linear (2) or quadratic (3) Bézier
/// curve over normalised time t ∈ [0, 1].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Profile(pub Vec<f64>);

impl Profile {
    pub fn eval(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, 1.0);
        match self.0.as_slice() {
            [a, b] => a + (b - a) * t,
            [a, b, c] => (1.0 - t) * (1.0 - t) * a + 2.0 * (1.0 - t) * t * b + t * t * c,
            other => Bezier1::new(other.iter().map(|v| Vector1::new(*v)).collect()).eval(t)[0],
        }
    }

    /// Derivative with respect to normalised time.
    pub fn derivative(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, 1.0);
        match self.0.as_slice() {
            [a, b] => b - a,
            [a, b, c] => 2.0 * ((1.0 - t) * (b - a) + t * (c - b)),
            other => {
                let c = Bezier1::new(other.iter().map(|v| Vector1::new(*v)).collect());
                c.derivative().eval(t)[0]
            }
        }
    }

    /// ∫₀ˣ p(t) dt in normalised time: ∫₀ˣ B_{n,i} = (1/(n+1)) Σ_{j>i} B_{n+1,j}(x).
    pub fn integral(&self, x: f64) -> f64 {
        let x = x.clamp(0.0, 1.0);
        let n = self.degree();
        let mut total = 0.0;
        for (i, c) in self.0.iter().enumerate() {
            let basis: f64 = (i + 1..=n + 1).map(|j| crate::bezier::bernstein(n + 1, j, x)).sum();
            total += c * basis / (n + 1) as f64;
        }
        total
    }

    pub fn degree(&self) -> usize {
        self.0.len().saturating_sub(1)
    }

    /// Largest |value| over t ∈ [0, 1] (a Bézier curve stays in the hull of its
    /// control points, so for degree ≤ 2 the extremes are at ends or the vertex).
    pub fn max_abs(&self) -> f64 {
        let mut m = self.eval(0.0).abs().max(self.eval(1.0).abs());
        if let [a, b, c] = self.0.as_slice() {
            let denom = a - 2.0 * b + c;
            if denom.abs() > 1e-15 {
                let t = (a - b) / denom;
                if (0.0..=1.0).contains(&t) {
                    m = m.max(self.eval(t).abs());
                }
            }
        }
        m
    }

    /// The profile scaled down (just inside) to peak at `bound` when it
    /// exceeds it, so a sampled or refined curve keeps eq (9)'s limits
    /// without changing its shape; unchanged otherwise.
    pub fn clamped(self, bound: f64) -> Profile {
        let peak = self.max_abs();
        if peak > bound {
            Profile(self.0.iter().map(|v| v * bound / peak * 0.999_999).collect())
        } else {
            self
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Primitive {
    pub duration_s: f64,
    /// Roll φ (rad) about body x, positive left side up (rolls right).
    pub roll_rad: Profile,
    /// Pitch θ (rad) about body y (left), positive nose down (accelerates forward).
    pub pitch_rad: Profile,
    /// Yaw rate ψ̇ (rad/s), positive counter-clockwise seen from above.
    pub yaw_rate_radps: Profile,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrimitiveError {
    #[error("primitive field `{field}`: {message}")]
    Invalid { field: &'static str, message: String },
}

impl Primitive {
    /// Check eq (9)'s bounds and Table II's duration range.
    pub fn validate(&self) -> Result<(), PrimitiveError> {
        let bad = |field, message: String| Err(PrimitiveError::Invalid { field, message });
        if !(self.duration_s.is_finite() && (MIN_DURATION_S..=MAX_DURATION_S).contains(&self.duration_s)) {
            return bad(
                "duration_s",
                format!(
                    "must be in [{MIN_DURATION_S}, {MAX_DURATION_S}] s, got {}",
                    self.duration_s
                ),
            );
        }
        for (field, p, max) in [
            ("roll_rad", &self.roll_rad, MAX_TILT_RAD),
            ("pitch_rad", &self.pitch_rad, MAX_TILT_RAD),
            ("yaw_rate_radps", &self.yaw_rate_radps, MAX_YAW_RATE_RADPS),
        ] {
            if !(2..=3).contains(&p.0.len()) {
                return bad(
                    field,
                    format!("needs 2 (linear) or 3 (quadratic) control values, got {}", p.0.len()),
                );
            }
            if p.0.iter().any(|v| !v.is_finite()) {
                return bad(field, "control values must be finite".into());
            }
            if p.max_abs() > max + 1e-12 {
                return bad(field, format!("exceeds the bound {max:.4} (eq 9)"));
            }
        }
        Ok(())
    }

    /// Roll, pitch, yaw rate at time `t_s` into the primitive.
    pub fn at(&self, t_s: f64) -> (f64, f64, f64) {
        let t = t_s / self.duration_s;
        (
            self.roll_rad.eval(t),
            self.pitch_rad.eval(t),
            self.yaw_rate_radps.eval(t),
        )
    }

    /// The same primitive for the mirror-image turn (left ↔ right).
    pub fn mirrored(&self) -> Primitive {
        let neg = |p: &Profile| Profile(p.0.iter().map(|v| -v).collect());
        Primitive {
            duration_s: self.duration_s,
            roll_rad: neg(&self.roll_rad),
            pitch_rad: self.pitch_rad.clone(),
            yaw_rate_radps: neg(&self.yaw_rate_radps),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Primitive {
        Primitive {
            duration_s: 0.8,
            roll_rad: Profile(vec![0.0, -0.9, 0.0]),
            pitch_rad: Profile(vec![0.1, 0.2]),
            yaw_rate_radps: Profile(vec![0.0, 3.0, 0.5]),
        }
    }

    #[test]
    fn profiles_evaluate_as_bezier_curves() {
        let p = sample();
        let (r, th, y) = p.at(0.4);
        assert!((r + 0.45).abs() < 1e-12);
        assert!((th - 0.15).abs() < 1e-12);
        assert!((y - (0.5 * 3.0 + 0.25 * 0.5)).abs() < 1e-12);
        assert!((p.roll_rad.max_abs() - 0.45).abs() < 1e-12);
    }

    #[test]
    fn integral_and_derivative_match_numerics() {
        let p = Profile(vec![0.3, -1.2, 2.0]);
        let n = 10_000;
        let riemann: f64 = (0..n).map(|i| p.eval((i as f64 + 0.5) / n as f64 * 0.7)).sum::<f64>() * 0.7 / n as f64;
        assert!((p.integral(0.7) - riemann).abs() < 1e-8);
        let h = 1e-6;
        assert!((p.derivative(0.4) - (p.eval(0.4 + h) - p.eval(0.4 - h)) / (2.0 * h)).abs() < 1e-6);
        let lin = Profile(vec![1.0, 3.0]);
        assert!((lin.integral(1.0) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn bounds_of_eq_9_are_enforced() {
        assert!(sample().validate().is_ok());
        let mut p = sample();
        p.roll_rad = Profile(vec![0.0, 1.7]);
        assert!(p.validate().unwrap_err().to_string().contains("roll_rad"));
        let mut p = sample();
        p.yaw_rate_radps = Profile(vec![0.0, 20.0, 0.0]);
        assert!(p.validate().is_err(), "peak 10 rad/s > 2π");
        let mut p = sample();
        p.duration_s = 6.0;
        assert!(p.validate().unwrap_err().to_string().contains("duration_s"));
        let mut p = sample();
        p.pitch_rad = Profile(vec![0.0; 4]);
        assert!(p.validate().is_err());
    }
}
