//! Turns of the nominal path: where its direction changes at a waypoint.
//! Each turn has an entry and an exit point on the path; the learning issue
//! flies these spans as maneuvers, the exit being the local goal.

use super::path::NominalPath;
use nalgebra::Vector3;
use serde::Serialize;

/// Settings of turn detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnRules {
    /// Direction change (3D, degrees) at which a waypoint counts as a turn.
    pub min_angle_deg: f64,
    /// Corners closer than this along the path merge into one turn: a voxel
    /// path often rounds one corner with two waypoints.
    pub merge_within_m: f64,
    /// Entry and exit lie this far before and after the corner along the
    /// path (1.0 m by default: longer maneuvers made the agent faster, and
    /// made it crash on held-out seeds: RESULTS.md section 2)…
    pub span_m: f64,
    /// …but never further than this fraction of the leg to the neighbouring
    /// corner, so consecutive turns do not overlap.
    pub max_leg_fraction: f64,
}

impl Default for TurnRules {
    fn default() -> Self {
        Self {
            min_angle_deg: 20.0,
            merge_within_m: 0.8,
            span_m: 1.0,
            max_leg_fraction: 0.45,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Turn {
    pub index: usize,
    /// The waypoint (or merged waypoints' middle) the path turns at.
    pub corner_m: Vector3<f64>,
    pub entry_arc_m: f64,
    pub exit_arc_m: f64,
    pub entry_m: Vector3<f64>,
    pub exit_m: Vector3<f64>,
    /// Horizontal heading change from the incoming to the outgoing leg, left positive.
    pub turn_angle_deg: f64,
    /// 3D direction change between the legs.
    pub direction_change_deg: f64,
    pub altitude_change_m: f64,
    /// Reference times of entry and exit on the nominal trajectory.
    pub entry_ref_time_s: f64,
    pub exit_ref_time_s: f64,
}

fn angle_between_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a.dot(b) / (a.norm() * b.norm())).clamp(-1.0, 1.0).acos().to_degrees()
}

fn heading_change_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    if a.xy().norm() < 1e-6 || b.xy().norm() < 1e-6 {
        return 0.0;
    }
    let d = b.y.atan2(b.x) - a.y.atan2(a.x);
    let d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    d.to_degrees()
}

/// Turns of `path`, given the trajectory's waypoints and the knot time of each.
pub fn find_turns(
    path: &NominalPath,
    waypoints: &[Vector3<f64>],
    knot_times_s: &[f64],
    rules: &TurnRules,
) -> Vec<Turn> {
    // Corners: waypoints whose legs differ in direction by at least the threshold.
    // Clusters of nearby corners merge into one.
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    for i in 1..waypoints.len().saturating_sub(1) {
        let a = waypoints[i] - waypoints[i - 1];
        let b = waypoints[i + 1] - waypoints[i];
        if a.norm() < 1e-9 || b.norm() < 1e-9 || angle_between_deg(&a, &b) < rules.min_angle_deg {
            continue;
        }
        let s = path.arc_at_time(knot_times_s[i]);
        match clusters.last_mut() {
            Some(c) if s - path.arc_at_time(knot_times_s[*c.last().unwrap()]) < rules.merge_within_m => c.push(i),
            _ => clusters.push(vec![i]),
        }
    }
    let arc_of = |i: usize| path.arc_at_time(knot_times_s[i]);
    let centers: Vec<f64> = clusters
        .iter()
        .map(|c| 0.5 * (arc_of(c[0]) + arc_of(*c.last().unwrap())))
        .collect();
    let total = path.length_m();
    let mut turns = Vec::new();
    for (k, cluster) in clusters.iter().enumerate() {
        let (first, last) = (cluster[0], *cluster.last().unwrap());
        let s_c = centers[k];
        let prev = if k == 0 { 0.0 } else { centers[k - 1] };
        let next = centers.get(k + 1).copied().unwrap_or(total);
        let half_cluster = 0.5 * (arc_of(last) - arc_of(first));
        let before = rules
            .span_m
            .min(rules.max_leg_fraction * (s_c - prev))
            .max(half_cluster);
        let after = rules
            .span_m
            .min(rules.max_leg_fraction * (next - s_c))
            .max(half_cluster);
        let entry_arc_m = (s_c - before).max(0.0);
        let exit_arc_m = (s_c + after).min(total);
        let incoming = waypoints[first] - waypoints[first - 1];
        let outgoing = waypoints[last + 1] - waypoints[last];
        let entry_m = path.point_at_arc(entry_arc_m);
        let exit_m = path.point_at_arc(exit_arc_m);
        turns.push(Turn {
            index: k,
            corner_m: cluster.iter().map(|i| waypoints[*i]).sum::<Vector3<f64>>() / cluster.len() as f64,
            entry_arc_m,
            exit_arc_m,
            entry_m,
            exit_m,
            turn_angle_deg: heading_change_deg(&incoming, &outgoing),
            direction_change_deg: angle_between_deg(&incoming, &outgoing),
            altitude_change_m: exit_m.z - entry_m.z,
            entry_ref_time_s: path.time_at_arc(entry_arc_m),
            exit_ref_time_s: path.time_at_arc(exit_arc_m),
        });
    }
    turns
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_change_is_signed_and_wrapped() {
        let x = Vector3::x();
        assert!((heading_change_deg(&x, &Vector3::y()) - 90.0).abs() < 1e-9);
        assert!((heading_change_deg(&x, &-Vector3::y()) + 90.0).abs() < 1e-9);
        let a = Vector3::new(-1.0, 0.01, 0.0);
        let b = Vector3::new(-1.0, -0.01, 0.0);
        assert!(heading_change_deg(&a, &b).abs() < 2.0);
    }
}
