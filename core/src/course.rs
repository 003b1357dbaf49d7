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
    Invalid { origin: String, field: String, message: String },
    #[error("unknown course `{0}` (built-in courses: maze, racing, lab; or give a path to a .toml file)")]
    Unknown(String),
}

/// A gate the path must pass through, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    pub position: Vector3<f64>,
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
        let text = std::fs::read_to_string(path)
            .map_err(|source| CourseError::Io { path: path.display().to_string(), source })?;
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
            return Err(bad("grid_resolution_m", format!("must be at least 0.02 m, got {}", self.grid_resolution_m)));
        }
        let cells = self.bounds.size() / self.grid_resolution_m;
        if cells.x * cells.y * cells.z > 2.0e7 {
            return Err(bad("grid_resolution_m", "grid would exceed 20 million voxels; use a coarser resolution".into()));
        }
        for (field, p) in [("start", &self.start), ("goal", &self.goal)] {
            if !p.iter().all(|c| c.is_finite()) || !self.bounds.contains(p) {
                return Err(bad(field, format!("{p:?} must be finite and inside bounds")));
            }
        }
        for (i, g) in self.gates.iter().enumerate() {
            if !g.position.iter().all(|c| c.is_finite()) || !self.bounds.contains(&g.position) {
                return Err(bad(&format!("gates[{i}].position"), "must be finite and inside bounds".into()));
            }
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            if !o.is_valid() {
                return Err(bad(&format!("obstacles[{i}]"), "min must be below max on every axis, all finite".into()));
            }
        }
        if let Some(b) = &self.baseline {
            if !(b.speed_scale.is_finite() && b.speed_scale > 0.0) {
                return Err(bad("baseline.speed_scale", format!("must be positive, got {}", b.speed_scale)));
            }
        }
        Ok(())
    }

    /// Start, gates in order, goal: the points the path must visit.
    pub fn route(&self) -> Vec<Vector3<f64>> {
        let mut r = vec![self.start];
        r.extend(self.gates.iter().map(|g| g.position));
        r.push(self.goal);
        r
    }

    /// Distance from `p` to the nearest obstacle surface (infinity with none).
    pub fn obstacle_distance(&self, p: &Vector3<f64>) -> f64 {
        self.obstacles.iter().map(|o| o.distance_to(p)).fold(f64::INFINITY, f64::min)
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
    fn round_trips_through_toml() {
        let c = Course::load("maze").unwrap();
        let back = Course::parse(&c.to_toml(), "round-trip").unwrap();
        assert_eq!(c, back);
    }
}
