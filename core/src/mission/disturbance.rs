//! Seeded disturbances: what makes two flights of the same plan differ, so a
//! result can be shown robust rather than lucky. Every draw comes from one
//! ChaCha stream seeded by the user's `--seed`.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Magnitudes of the disturbances a seed draws.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DisturbanceLevel {
    /// Actual mass is nominal × (1 ± this), unknown to the controller.
    pub mass_fraction: f64,
    /// Peak horizontal gust force (N); 0.04 N is 1% of the FPV250's weight,
    /// the air currents of an indoor flight arena rather than wind outdoors.
    pub gust_force_n: f64,
    /// How often the gust changes (it is interpolated in between).
    pub gust_period_s: f64,
    /// Standard deviations of the position / velocity estimate's noise,
    /// motion-capture-like.
    pub position_noise_m: f64,
    pub velocity_noise_mps: f64,
    /// Uniform jitter of the initial position on each axis.
    pub initial_jitter_m: f64,
    /// Initial speed is nominal × (1 ± this) (used by learning episodes,
    /// whose vehicle enters a turn at speed rather than from rest).
    #[serde(default)]
    pub initial_speed_fraction: f64,
}

impl Default for DisturbanceLevel {
    fn default() -> Self {
        Self {
            mass_fraction: 0.05,
            gust_force_n: 0.04,
            gust_period_s: 0.5,
            position_noise_m: 0.003,
            velocity_noise_mps: 0.01,
            initial_jitter_m: 0.02,
            initial_speed_fraction: 0.0,
        }
    }
}

/// One seeded realisation of the disturbances.
#[derive(Debug, Clone)]
pub struct Disturbance {
    rng: ChaCha8Rng,
    level: DisturbanceLevel,
    pub mass_scale: f64,
    pub initial_offset_m: Vector3<f64>,
    pub initial_speed_scale: f64,
    gust_prev_n: Vector3<f64>,
    gust_next_n: Vector3<f64>,
    gust_t0_s: f64,
}

impl Disturbance {
    pub fn new(seed: u64, level: DisturbanceLevel) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mass_scale = 1.0 + rng.random_range(-1.0..=1.0) * level.mass_fraction;
        let j = level.initial_jitter_m;
        let initial_offset_m = Vector3::new(
            rng.random_range(-1.0..=1.0) * j,
            rng.random_range(-1.0..=1.0) * j,
            rng.random_range(-1.0..=1.0) * j,
        );
        let initial_speed_scale = 1.0 + rng.random_range(-1.0..=1.0) * level.initial_speed_fraction;
        let mut d = Self {
            rng,
            level,
            mass_scale,
            initial_offset_m,
            initial_speed_scale,
            gust_prev_n: Vector3::zeros(),
            gust_next_n: Vector3::zeros(),
            gust_t0_s: 0.0,
        };
        d.gust_next_n = d.draw_gust();
        d
    }

    fn draw_gust(&mut self) -> Vector3<f64> {
        let heading = self.rng.random_range(0.0..std::f64::consts::TAU);
        let magnitude = self.rng.random_range(0.0..=self.level.gust_force_n);
        Vector3::new(heading.cos(), heading.sin(), 0.0) * magnitude
    }

    fn gaussian(&mut self) -> f64 {
        // Box–Muller; 1 − u keeps the logarithm finite.
        let u1: f64 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The gust force at `t_s` (call with non-decreasing times).
    pub fn gust_force_n(&mut self, t_s: f64) -> Vector3<f64> {
        while t_s >= self.gust_t0_s + self.level.gust_period_s {
            self.gust_t0_s += self.level.gust_period_s;
            self.gust_prev_n = self.gust_next_n;
            self.gust_next_n = self.draw_gust();
        }
        let f = (t_s - self.gust_t0_s) / self.level.gust_period_s;
        self.gust_prev_n + (self.gust_next_n - self.gust_prev_n) * f
    }

    /// Position and velocity noise for one estimate.
    pub fn estimate_noise(&mut self) -> (Vector3<f64>, Vector3<f64>) {
        let p = Vector3::new(self.gaussian(), self.gaussian(), self.gaussian()) * self.level.position_noise_m;
        let v = Vector3::new(self.gaussian(), self.gaussian(), self.gaussian()) * self.level.velocity_noise_mps;
        (p, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_draws_other_seed_other_draws() {
        let mut a = Disturbance::new(7, DisturbanceLevel::default());
        let mut b = Disturbance::new(7, DisturbanceLevel::default());
        let mut c = Disturbance::new(8, DisturbanceLevel::default());
        assert_eq!(a.mass_scale, b.mass_scale);
        assert_eq!(a.gust_force_n(1.3), b.gust_force_n(1.3));
        assert_eq!(a.estimate_noise(), b.estimate_noise());
        assert_ne!(a.mass_scale, c.mass_scale);
        assert!(c.gust_force_n(2.0).norm() <= 0.1 + 1e-12);
    }
}
