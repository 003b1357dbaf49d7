//! The nominal path: the planned trajectory resampled by arc length, and a
//! tracker that projects the vehicle onto it to measure deviation and progress.

use crate::trajectory::PiecewisePolynomial;
use nalgebra::Vector3;

/// Arc-length spacing of the resampled path; deviation is measured against
/// the polyline through these points, exact to well under a millimetre.
pub const PATH_SPACING_M: f64 = 0.01;

#[derive(Debug, Clone)]
pub struct NominalPath {
    points: Vec<Vector3<f64>>,
    /// Arc length at each point.
    arc_m: Vec<f64>,
    /// Reference time at which the trajectory passes each point.
    time_s: Vec<f64>,
}

impl NominalPath {
    /// Resample `trajectory` every [`PATH_SPACING_M`] of travel.
    pub fn from_trajectory(trajectory: &PiecewisePolynomial) -> Self {
        let duration = trajectory.duration_s();
        let dt = 1e-3_f64.min(duration / 100.0);
        let mut prev = trajectory.sample(0.0).pos;
        let (mut points, mut arc_m, mut time_s) = (vec![prev], vec![0.0], vec![0.0]);
        let mut arc = 0.0;
        let mut next_mark = PATH_SPACING_M;
        let steps = (duration / dt).ceil() as usize;
        for k in 1..=steps {
            let t = (k as f64 * dt).min(duration);
            let p = trajectory.sample(t).pos;
            let d = (p - prev).norm();
            if d > 0.0 {
                while arc + d >= next_mark {
                    let f = (next_mark - arc) / d;
                    points.push(prev + (p - prev) * f);
                    arc_m.push(next_mark);
                    time_s.push(t - dt + dt * f);
                    next_mark += PATH_SPACING_M;
                }
                arc += d;
            }
            prev = p;
        }
        if arc > *arc_m.last().unwrap() {
            points.push(prev);
            arc_m.push(arc);
            time_s.push(duration);
        }
        Self { points, arc_m, time_s }
    }

    pub fn length_m(&self) -> f64 {
        *self.arc_m.last().unwrap()
    }

    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// Arc length at each point.
    pub fn arcs(&self) -> &[f64] {
        &self.arc_m
    }

    /// Reference time at each point.
    pub fn times(&self) -> &[f64] {
        &self.time_s
    }

    fn index_at_arc(&self, s_m: f64) -> usize {
        self.arc_m.partition_point(|a| *a < s_m).min(self.points.len() - 1)
    }

    pub fn point_at_arc(&self, s_m: f64) -> Vector3<f64> {
        self.points[self.index_at_arc(s_m)]
    }

    /// Reference time at which the trajectory reaches arc length `s_m`.
    pub fn time_at_arc(&self, s_m: f64) -> f64 {
        self.time_s[self.index_at_arc(s_m)]
    }

    /// Arc length reached by the trajectory at reference time `t_s`.
    pub fn arc_at_time(&self, t_s: f64) -> f64 {
        let i = self.time_s.partition_point(|t| *t < t_s).min(self.points.len() - 1);
        self.arc_m[i]
    }

    /// Unit tangent at arc length `s_m` (direction of travel).
    pub fn tangent_at_arc(&self, s_m: f64) -> Vector3<f64> {
        let i = self.index_at_arc(s_m).clamp(1, self.points.len() - 1);
        let d = self.points[i] - self.points[i - 1];
        d.try_normalize(1e-12).unwrap_or_else(Vector3::x)
    }
}

/// Follows the vehicle along the path. Projection is searched only in a
/// window around the last match, so a path that doubles back near itself (a
/// maze's parallel corridors) is never matched to the wrong leg.
#[derive(Debug, Clone)]
pub struct PathTracker {
    segment: usize,
}

/// How far along the path (metres of arc) one update may search.
const WINDOW_BACK_M: f64 = 0.5;
const WINDOW_AHEAD_M: f64 = 1.5;

impl Default for PathTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl PathTracker {
    pub fn new() -> Self {
        Self { segment: 0 }
    }

    /// A tracker that starts its search at arc length `s_m` of `path`.
    pub fn at_arc(path: &NominalPath, s_m: f64) -> Self {
        Self {
            segment: path.index_at_arc(s_m).saturating_sub(1),
        }
    }

    /// Distance from `p` to the path and the arc length of the nearest point.
    pub fn update(&mut self, path: &NominalPath, p: &Vector3<f64>) -> (f64, f64) {
        let (d, i, f) = self.nearest(&path.points, p);
        let s = if path.points.len() < 2 {
            0.0
        } else {
            path.arc_m[i] + f * (path.arc_m[i + 1] - path.arc_m[i])
        };
        (d, s)
    }

    /// Nearest point of a polyline sampled every [`PATH_SPACING_M`] or so,
    /// within the tracker's window: (distance, segment index, fraction along
    /// the segment). Exact but for points nearly equidistant from two parts
    /// of the path, where the distance may be too large by the bound below.
    pub fn nearest(&mut self, points: &[Vector3<f64>], p: &Vector3<f64>) -> (f64, usize, f64) {
        let n = points.len();
        if n < 2 {
            return (points.first().map_or(f64::INFINITY, |q| (p - q).norm()), 0, 0.0);
        }
        let back = (WINDOW_BACK_M / PATH_SPACING_M) as usize;
        let ahead = (WINDOW_AHEAD_M / PATH_SPACING_M) as usize;
        let lo = self.segment.saturating_sub(back).min(n - 2);
        let hi = (self.segment + ahead).min(n - 2);
        // Two passes, because this search is the hottest code of learning
        // (~200 segments at every control step of every episode): the nearest
        // vertex by squared distance (no division, no root), then the exact
        // projection on the two segments that share it. If the true nearest
        // point lies on another segment, one end of that segment is within
        // s/2 of it (segments no longer than s), so the answer exceeds the
        // true distance d by at most √(d² + (s/2)²) − d ≤ (s/2)²/(2d):
        // 0.125 mm at d = 0.1 m for the 1 cm path. It is never below it.
        let mut nearest_vertex = (f64::INFINITY, lo);
        for (i, q) in points.iter().enumerate().take(hi + 2).skip(lo) {
            let d2 = (p - q).norm_squared();
            if d2 < nearest_vertex.0 {
                nearest_vertex = (d2, i);
            }
        }
        let j = nearest_vertex.1;
        let mut best = (f64::INFINITY, self.segment.min(n - 2), 0.0);
        for i in j.saturating_sub(1).max(lo)..=j.min(hi) {
            let a = points[i];
            let ab = points[i + 1] - a;
            let len2 = ab.norm_squared();
            let f = if len2 > 0.0 {
                ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (a + ab * f - p).norm();
            if d < best.0 {
                best = (d, i, f);
            }
        }
        self.segment = best.1;
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Exact distance from `p` to the polyline: every segment projected.
    fn exact_distance(points: &[Vector3<f64>], p: &Vector3<f64>) -> f64 {
        points
            .windows(2)
            .map(|w| {
                let ab = w[1] - w[0];
                let f = ((p - w[0]).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                (w[0] + ab * f - p).norm()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// A polyline at the path spacing, out `leg_m` along x, around a 5 cm
    /// radius U-turn and back: the legs are 10 cm apart, so a query can be
    /// near both.
    fn hairpin(leg_m: f64) -> Vec<Vector3<f64>> {
        let steps = (leg_m / PATH_SPACING_M).round() as usize;
        let along = |i: usize| i as f64 * PATH_SPACING_M;
        let mut points: Vec<Vector3<f64>> = (0..=steps).map(|i| Vector3::new(along(i), 0.0, 1.0)).collect();
        for k in 1..16 {
            let a = std::f64::consts::PI * k as f64 / 16.0 - std::f64::consts::FRAC_PI_2;
            points.push(Vector3::new(leg_m + 0.05 * a.cos(), 0.05 + 0.05 * a.sin(), 1.0));
        }
        points.extend((0..=steps).map(|i| Vector3::new(leg_m - along(i), 0.1, 1.0)));
        points
    }

    #[test]
    fn the_nearest_vertex_search_matches_every_segment_projected() {
        let points = hairpin(0.6);
        // A fresh tracker's window (0.5 m back, 1.5 m ahead) covers all of it,
        // so the exact answer is over every segment.
        assert!(points.len() < (WINDOW_AHEAD_M / PATH_SPACING_M) as usize);
        let half_spacing = PATH_SPACING_M / 2.0;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut exact_hits = 0;
        for _ in 0..5_000 {
            let p = Vector3::new(
                rng.random_range(-0.1..0.8),
                rng.random_range(-0.2..0.3),
                rng.random_range(0.8..1.2),
            );
            let exact = exact_distance(&points, &p);
            let (d, i, f) = PathTracker::new().nearest(&points, &p);
            // Never nearer than the truth, and off by at most the search's
            // stated bound, (spacing / 2)² / (2 · distance).
            assert!(d >= exact - 1e-12, "{d} < exact {exact} at {p:?}");
            assert!(
                d - exact <= half_spacing.powi(2) / (2.0 * exact) + 1e-12,
                "{d} vs {exact} at {p:?}"
            );
            let on_path = points[i] + (points[i + 1] - points[i]) * f;
            assert!(((on_path - p).norm() - d).abs() < 1e-12);
            exact_hits += (d == exact) as usize;
        }
        assert!(exact_hits > 4_900, "exact in only {exact_hits} of 5000 queries");
    }

    #[test]
    fn the_tracker_keeps_to_its_window() {
        // Flying the outgoing leg of a 3 m hairpin 7 cm off it, towards the
        // return leg (then 3 cm away): the return leg is nearer, but more than
        // the window's 1.5 m of arc ahead, so the tracker must stay on the
        // leg it is following.
        let points = hairpin(3.0);
        let leg = (3.0 / PATH_SPACING_M) as usize;
        let mut tracker = PathTracker::new();
        for (k, q) in points.iter().enumerate().take(200) {
            let (d, i, _) = tracker.nearest(&points, &(q + Vector3::new(0.0, 0.07, 0.0)));
            assert!((d - 0.07).abs() < 1e-9, "step {k}: {d}");
            assert!(i < leg, "step {k}: matched segment {i} of the return leg");
        }
        // A search over the whole path would have taken the return leg.
        let p = points[100] + Vector3::new(0.0, 0.07, 0.0);
        assert!((exact_distance(&points, &p) - 0.03).abs() < 1e-9);
    }

    #[test]
    fn short_and_degenerate_paths_do_not_panic() {
        let p = Vector3::new(0.3, 0.2, 0.0);
        assert_eq!(PathTracker::new().nearest(&[], &p).0, f64::INFINITY);
        let one = [Vector3::zeros()];
        assert!((PathTracker::new().nearest(&one, &p).0 - p.norm()).abs() < 1e-12);
        let two = [Vector3::zeros(), Vector3::x()];
        let (d, i, f) = PathTracker::new().nearest(&two, &p);
        assert!((d - 0.2).abs() < 1e-12 && i == 0 && (f - 0.3).abs() < 1e-12);
        // A repeated vertex (a maneuver's path joined to its recovery) makes a
        // zero-length segment; the answer keeps within the bound.
        let mut repeated: Vec<Vector3<f64>> = (0..=20).map(|i| Vector3::x() * (i as f64 * 0.01)).collect();
        repeated.insert(10, repeated[10]);
        for x in [0.095, 0.1, 0.103] {
            let q = Vector3::new(x, 0.05, 0.0);
            let (d, _, _) = PathTracker::new().nearest(&repeated, &q);
            assert!(
                d >= 0.05 - 1e-12 && d - 0.05 <= 0.005f64.powi(2) / 0.1 + 1e-12,
                "{x}: {d}"
            );
        }
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        assert!(!PathTracker::new().nearest(&two, &nan).0.is_finite());
    }
}
