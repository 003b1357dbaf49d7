//! Obstacle courses: boxes, bounds, start, goal and optional gates, read from
//! `courses/*.toml`. A course also carries the baseline's limit speed scale
//! once `swoop tune` has found it, so every run of it is reproducible.

use crate::geometry::Aabb;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The three courses shipped with swoop, embedded so the binary works from any directory.
pub const BUILTIN: [(&str, &str); 3] = [
    ("maze", include_str!("../../courses/maze.toml")),
    ("racing", include_str!("../../courses/racing.toml")),
    ("lab", include_str!("../../courses/lab.toml")),
];

#[derive(Debug, thiserror::Error)]
pub enum CourseError {
    #[error("cannot read course file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("malformed course file {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("invalid course {origin}: field `{field}`: {message}")]
    Invalid {
        origin: String,
        field: String,
        message: String,
    },
    #[error("unknown course `{0}` (built-in courses: maze, racing, lab; or give a path to a .toml file)")]
    Unknown(String),
}

/// A gate the path must pass through, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    pub position: Vector3<f64>,
    /// Direction of travel through the gate. With it the path must pass
    /// [`GATE_LEAD_M`] before and after the gate along this direction, so it
    /// really flies through rather than touching the centre and turning back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<Vector3<f64>>,
    /// A physical frame around the opening: solid, like any obstacle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<GateFrame>,
}

/// How far before and after a directed gate the path is held on its axis.
pub const GATE_LEAD_M: f64 = 0.5;

/// A square gate frame: four bars around an opening, in the plane
/// perpendicular to the gate's direction (which must be along x or y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GateFrame {
    /// Inner edge of the square opening.
    pub opening_m: f64,
    /// Thickness of each bar.
    pub bar_m: f64,
}

impl Gate {
    /// The frame's four bars as boxes (none without a frame).
    pub fn frame_bars(&self) -> Vec<Aabb> {
        let (Some(frame), Some(d)) = (&self.frame, &self.direction) else {
            return Vec::new();
        };
        let (h, t) = (frame.opening_m / 2.0, frame.bar_m);
        let p = self.position;
        // Lateral axis of the opening: y for a gate flown along x, x for one along y.
        let lateral = if d.x.abs() > d.y.abs() { 1 } else { 0 };
        let along = 1 - lateral;
        let bar = |lat: (f64, f64), z: (f64, f64)| {
            let mut min = p;
            let mut max = p;
            min[along] -= t / 2.0;
            max[along] += t / 2.0;
            min[lateral] = p[lateral] + lat.0;
            max[lateral] = p[lateral] + lat.1;
            min.z = p.z + z.0;
            max.z = p.z + z.1;
            Aabb::new(min, max)
        };
        vec![
            bar((-h - t, -h), (-h - t, h + t)),
            bar((h, h + t), (-h - t, h + t)),
            bar((-h, h), (h, h + t)),
            bar((-h, h), (-h - t, -h)),
        ]
    }
}

/// What `swoop tune` found for the baseline on this course.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineLimit {
    /// Fastest speed scale at which the baseline still completes the course.
    pub speed_scale: f64,
    /// How it was found, for the record (command and search settings).
    #[serde(default)]
    pub found_by: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Course {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The flyable volume; leaving it is a crash.
    pub bounds: Aabb,
    pub start: Vector3<f64>,
    pub goal: Vector3<f64>,
    #[serde(default)]
    pub gates: Vec<Gate>,
    #[serde(default)]
    pub obstacles: Vec<Aabb>,
    /// Voxel edge of the planning grid.
    #[serde(default = "default_resolution_m")]
    pub grid_resolution_m: f64,
    #[serde(default)]
    pub baseline: Option<BaselineLimit>,
}

fn default_resolution_m() -> f64 {
    0.1
}

impl Course {
    /// A built-in course by name, or a course file by path.
    pub fn load(name_or_path: &str) -> Result<Self, CourseError> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(text, name_or_path);
        }
        let path = Path::new(name_or_path);
        if path.exists() {
            return Self::from_file(path);
        }
        Err(CourseError::Unknown(name_or_path.to_string()))
    }

    pub fn from_file(path: &Path) -> Result<Self, CourseError> {
        let text = std::fs::read_to_string(path).map_err(|source| CourseError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate; `origin` names the source in error messages.
    pub fn parse(text: &str, origin: &str) -> Result<Self, CourseError> {
        let course: Course = toml::from_str(text).map_err(|e| CourseError::Parse {
            origin: origin.to_string(),
            message: e.message().to_string(),
        })?;
        course.validate(origin)?;
        Ok(course)
    }

    fn validate(&self, origin: &str) -> Result<(), CourseError> {
        let bad = |field: &str, message: String| CourseError::Invalid {
            origin: origin.to_string(),
            field: field.to_string(),
            message,
        };
        if !self.bounds.is_valid() {
            return Err(bad("bounds", "min must be below max on every axis, all finite".into()));
        }
        if !(self.grid_resolution_m.is_finite() && self.grid_resolution_m >= 0.02) {
            return Err(bad(
                "grid_resolution_m",
                format!("must be at least 0.02 m, got {}", self.grid_resolution_m),
            ));
        }
        let cells = self.bounds.size() / self.grid_resolution_m;
        if cells.x * cells.y * cells.z > 2.0e7 {
            return Err(bad(
                "grid_resolution_m",
                "grid would exceed 20 million voxels; use a coarser resolution".into(),
            ));
        }
        for (field, p) in [("start", &self.start), ("goal", &self.goal)] {
            if !p.iter().all(|c| c.is_finite()) || !self.bounds.contains(p) {
                return Err(bad(field, format!("{p:?} must be finite and inside bounds")));
            }
        }
        for (i, g) in self.gates.iter().enumerate() {
            if !g.position.iter().all(|c| c.is_finite()) || !self.bounds.contains(&g.position) {
                return Err(bad(
                    &format!("gates[{i}].position"),
                    "must be finite and inside bounds".into(),
                ));
            }
            if let Some(f) = &g.frame {
                let horizontal_axis = g.direction.is_some_and(|d| {
                    let n = d.normalize();
                    n.z.abs() < 1e-9 && (n.x.abs() < 1e-9 || n.y.abs() < 1e-9)
                });
                if !horizontal_axis {
                    return Err(bad(
                        &format!("gates[{i}].frame"),
                        "a framed gate needs a direction along x or y".into(),
                    ));
                }
                if !(f.opening_m.is_finite() && f.opening_m > 0.0 && f.bar_m.is_finite() && f.bar_m > 0.0) {
                    return Err(bad(
                        &format!("gates[{i}].frame"),
                        "opening_m and bar_m must be positive".into(),
                    ));
                }
            }
            if let Some(d) = &g.direction {
                if !d.iter().all(|c| c.is_finite()) || d.norm() < 1e-9 {
                    return Err(bad(
                        &format!("gates[{i}].direction"),
                        "must be a finite non-zero vector".into(),
                    ));
                }
                for p in [
                    g.position - d.normalize() * GATE_LEAD_M,
                    g.position + d.normalize() * GATE_LEAD_M,
                ] {
                    if !self.bounds.contains(&p) {
                        return Err(bad(
                            &format!("gates[{i}].direction"),
                            "the gate's lead-in or lead-out leaves the bounds".into(),
                        ));
                    }
                }
            }
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            if !o.is_valid() {
                return Err(bad(
                    &format!("obstacles[{i}]"),
                    "min must be below max on every axis, all finite".into(),
                ));
            }
        }
        if let Some(b) = &self.baseline {
            if !(b.speed_scale.is_finite() && b.speed_scale > 0.0) {
                return Err(bad(
                    "baseline.speed_scale",
                    format!("must be positive, got {}", b.speed_scale),
                ));
            }
        }
        Ok(())
    }

    /// Start, gates in order (with the lead-in and lead-out points of
    /// directed gates), goal: the points the path must visit.
    pub fn route(&self) -> Vec<Vector3<f64>> {
        let mut r = vec![self.start];
        for g in &self.gates {
            match &g.direction {
                Some(d) => {
                    let lead = d.normalize() * GATE_LEAD_M;
                    r.extend([g.position - lead, g.position, g.position + lead]);
                }
                None => r.push(g.position),
            }
        }
        r.push(self.goal);
        r
    }

    /// Distance from `p` to the nearest solid surface (infinity with none).
    pub fn obstacle_distance(&self, p: &Vector3<f64>) -> f64 {
        self.solids()
            .iter()
            .map(|o| o.distance_to(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Everything solid: the obstacles, then the bars of every gate frame.
    pub fn solids(&self) -> Vec<Aabb> {
        let mut all = self.obstacles.clone();
        all.extend(self.gates.iter().flat_map(|g| g.frame_bars()));
        all
    }

    /// Serialise back to TOML (used by `swoop tune` to store the found limit).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a course always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_courses_parse() {
        for (name, _) in BUILTIN {
            let c = Course::load(name).unwrap();
            assert_eq!(c.name, name);
        }
    }

    #[test]
    fn unknown_course_is_named() {
        let e = Course::load("nope").unwrap_err().to_string();
        assert!(e.contains("unknown course `nope`"), "{e}");
    }

    #[test]
    fn malformed_and_invalid_files_name_the_problem() {
        let e = Course::parse("name = 3", "x.toml").unwrap_err().to_string();
        assert!(e.contains("malformed course file x.toml"), "{e}");
        let text = r#"
            name = "t"
            start = [0.5, 0.5, 0.5]
            goal = [9.0, 0.5, 0.5]
            [bounds]
            min = [0.0, 0.0, 0.0]
            max = [1.0, 1.0, 1.0]
        "#;
        let e = Course::parse(text, "x.toml").unwrap_err().to_string();
        assert!(e.contains("`goal`"), "{e}");
    }

    #[test]
    fn gate_frames_surround_the_opening() {
        let gate = Gate {
            position: Vector3::new(5.0, 5.0, 2.0),
            direction: Some(Vector3::x()),
            frame: Some(GateFrame {
                opening_m: 1.0,
                bar_m: 0.1,
            }),
        };
        let bars = gate.frame_bars();
        assert_eq!(bars.len(), 4);
        // The centre and the whole opening are free; just outside it is solid.
        for p in [gate.position, gate.position + Vector3::new(0.0, 0.45, 0.45)] {
            assert!(bars.iter().all(|b| !b.contains(&p)), "{p:?}");
        }
        for p in [
            gate.position + Vector3::new(0.0, 0.55, 0.0),
            gate.position + Vector3::new(0.0, 0.0, -0.55),
        ] {
            assert!(bars.iter().any(|b| b.contains(&p)), "{p:?}");
        }
    }

    #[test]
    fn round_trips_through_toml() {
        let c = Course::load("maze").unwrap();
        let back = Course::parse(&c.to_toml(), "round-trip").unwrap();
        assert_eq!(c, back);
    }
}
