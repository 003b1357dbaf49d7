//! Axis-aligned boxes: the one obstacle shape of a course, and its bounds.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// An axis-aligned box in the world frame (metres, z up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl Aabb {
    pub fn new(min: Vector3<f64>, max: Vector3<f64>) -> Self {
        Self { min, max }
    }

    /// True when every side has positive length and every coordinate is finite.
    pub fn is_valid(&self) -> bool {
        (0..3).all(|i| self.min[i].is_finite() && self.max[i].is_finite() && self.min[i] < self.max[i])
    }

    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// Euclidean distance from `p` to the box (0 inside).
    pub fn distance_to(&self, p: &Vector3<f64>) -> f64 {
        let mut d2 = 0.0;
        for i in 0..3 {
            let d = (self.min[i] - p[i]).max(0.0).max(p[i] - self.max[i]);
            d2 += d * d;
        }
        d2.sqrt()
    }

    /// The box grown by `margin_m` on every side.
    pub fn inflated(&self, margin_m: f64) -> Self {
        let m = Vector3::repeat(margin_m);
        Self {
            min: self.min - m,
            max: self.max + m,
        }
    }

    pub fn center(&self) -> Vector3<f64> {
        (self.min + self.max) * 0.5
    }

    pub fn size(&self) -> Vector3<f64> {
        self.max - self.min
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_is_zero_inside_and_euclidean_outside() {
        let b = Aabb::new(Vector3::zeros(), Vector3::new(1.0, 1.0, 1.0));
        assert_eq!(b.distance_to(&Vector3::new(0.5, 0.5, 0.5)), 0.0);
        assert!((b.distance_to(&Vector3::new(2.0, 0.5, 0.5)) - 1.0).abs() < 1e-12);
        assert!((b.distance_to(&Vector3::new(2.0, 2.0, 0.5)) - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn degenerate_boxes_are_invalid() {
        assert!(!Aabb::new(Vector3::zeros(), Vector3::new(1.0, 0.0, 1.0)).is_valid());
        assert!(!Aabb::new(Vector3::zeros(), Vector3::new(f64::NAN, 1.0, 1.0)).is_valid());
    }
}
