//! Requests as they arrive, before validation, shared by both transports:
//! REST deserialises JSON straight into these, gRPC moves the generated
//! messages' fields into them. Validation happens once, in `parse()`-style
//! functions below, so both transports reject the same things with the same
//! messages naming the same fields.

use super::error::{AppError, AppResult};
use crate::model::{JobSpec, Range, TrainingTarget};
use serde::Deserialize;
use swoop_core::course::BUILTIN;
use swoop_core::library::Closure;
use swoop_core::maneuver::{ManeuverState, SHAPE_POINTS};
use swoop_core::Vector3;

pub const MAX_PAGE_SIZE: u32 = 1000;
pub const DEFAULT_PAGE_SIZE: u32 = 100;
pub const MAX_BATCH_LOOKUPS: usize = 10_000;
/// Most next-best choices one lookup may ask for.
pub const MAX_ALTERNATIVES: u32 = 8;

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateInput {
    pub entry_speed_mps: f64,
    pub shape_m: Vec<[f64; 3]>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClosureInput {
    pub epsilon_u_mps: Option<f64>,
    pub epsilon_lambda_m: Option<f64>,
    pub samples: Option<u32>,
    pub require_speedup: Option<bool>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LookupInput {
    pub state: Option<StateInput>,
    pub closure: Option<ClosureInput>,
    /// How many next-best choices to add to the answer (0 when absent).
    #[serde(default)]
    pub alternatives: Option<u32>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchLookupInput {
    #[serde(default)]
    pub states: Vec<StateInput>,
    pub closure: Option<ClosureInput>,
}

#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeInput {
    pub min: Option<f64>,
    pub max: Option<f64>,
}

#[derive(Debug, Clone, Default)]
pub struct ListManeuversInput {
    pub page_size: u32,
    pub page_token: String,
    pub entry_speed_mps: RangeInput,
    pub turn_angle_deg: RangeInput,
    pub altitude_change_m: RangeInput,
    pub job_id: Option<i64>,
}

#[derive(Debug, Clone, Default)]
pub struct ListPrimitivesInput {
    pub maneuver_id: Option<i64>,
    pub page_size: u32,
    pub page_token: String,
    pub q: RangeInput,
}

#[derive(Debug, Clone, Default)]
pub struct ListJobsInput {
    pub page_size: u32,
    pub page_token: String,
    /// Text of a job state ("queued"…); empty for all.
    pub state: String,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportInput {
    pub library_json: String,
    #[serde(default)]
    pub replace: bool,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportOutcomeInput {
    pub primitive_id: i64,
    pub reward: f64,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobSpecInput {
    pub course: Option<String>,
    pub catalog: Option<String>,
    pub iterations: Option<u32>,
    pub epsilon: Option<f64>,
    pub seed: Option<u64>,
    pub passes: Option<u32>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubmitJobInput {
    pub spec: Option<JobSpecInput>,
}

#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxInput {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldInput {
    pub bounds: Option<BoxInput>,
    #[serde(default)]
    pub obstacles: Vec<BoxInput>,
    #[serde(default)]
    pub gates_m: Vec<[f64; 3]>,
    pub grid_resolution_m: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanInput {
    pub course: Option<String>,
    pub obstacles: Option<WorldInput>,
    pub start_m: Option<[f64; 3]>,
    pub goal_m: Option<[f64; 3]>,
    pub speed_scale: Option<f64>,
    pub closure: Option<ClosureInput>,
    pub sample_interval_s: Option<f64>,
}

// ---- validation ----

pub fn finite(field: &str, v: f64) -> AppResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(AppError::invalid(field, format!("must be a finite number, got {v}")))
    }
}

pub fn vec3(field: &str, v: [f64; 3]) -> AppResult<Vector3<f64>> {
    for (axis, c) in ["x", "y", "z"].iter().zip(v) {
        finite(&format!("{field}.{axis}"), c)?;
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

pub fn id(field: &str, v: i64) -> AppResult<i64> {
    if v > 0 {
        Ok(v)
    } else {
        Err(AppError::invalid(field, format!("must be a positive id, got {v}")))
    }
}

pub fn required<T>(field: &str, v: Option<T>) -> AppResult<T> {
    v.ok_or_else(|| AppError::invalid(field, "is required"))
}

impl StateInput {
    pub fn parse(&self, field: &str) -> AppResult<ManeuverState> {
        let u = finite(&format!("{field}.entry_speed_mps"), self.entry_speed_mps)?;
        if u < 0.0 {
            return Err(AppError::invalid(
                format!("{field}.entry_speed_mps"),
                format!("must be >= 0 m/s, got {u}"),
            ));
        }
        if self.shape_m.len() != SHAPE_POINTS {
            return Err(AppError::invalid(
                format!("{field}.shape_m"),
                format!(
                    "needs exactly {SHAPE_POINTS} control points, got {}",
                    self.shape_m.len()
                ),
            ));
        }
        let mut shape_m = [Vector3::zeros(); SHAPE_POINTS];
        for (i, (s, p)) in shape_m.iter_mut().zip(&self.shape_m).enumerate() {
            *s = vec3(&format!("{field}.shape_m[{i}]"), *p)?;
        }
        Ok(ManeuverState {
            entry_speed_mps: u,
            shape_m,
        })
    }
}

impl ClosureInput {
    pub fn parse(input: Option<&ClosureInput>, field: &str) -> AppResult<Closure> {
        let mut c = Closure::default();
        let Some(input) = input else { return Ok(c) };
        let non_negative = |name: &str, v: f64| -> AppResult<f64> {
            let f = format!("{field}.{name}");
            let v = finite(&f, v)?;
            if v < 0.0 {
                return Err(AppError::invalid(f, format!("must be >= 0, got {v}")));
            }
            Ok(v)
        };
        if let Some(v) = input.epsilon_u_mps {
            c.epsilon_u_mps = non_negative("epsilon_u_mps", v)?;
        }
        if let Some(v) = input.epsilon_lambda_m {
            c.epsilon_lambda_m = non_negative("epsilon_lambda_m", v)?;
        }
        if let Some(n) = input.samples {
            if !(2..=1000).contains(&n) {
                return Err(AppError::invalid(
                    format!("{field}.samples"),
                    format!("must be in [2, 1000], got {n}"),
                ));
            }
            c.samples = n as usize;
        }
        if let Some(b) = input.require_speedup {
            c.require_speedup = b;
        }
        Ok(c)
    }
}

impl RangeInput {
    pub fn parse(&self, field: &str) -> AppResult<Range> {
        if let Some(v) = self.min {
            finite(&format!("{field}.min"), v)?;
        }
        if let Some(v) = self.max {
            finite(&format!("{field}.max"), v)?;
        }
        if let (Some(lo), Some(hi)) = (self.min, self.max) {
            if lo > hi {
                return Err(AppError::invalid(field, format!("min {lo} is above max {hi}")));
            }
        }
        Ok(Range {
            min: self.min,
            max: self.max,
        })
    }
}

/// Page size (0 → the default) and the keyset position a token encodes.
pub fn page(page_size: u32, page_token: &str) -> AppResult<(u32, Option<i64>)> {
    if page_size > MAX_PAGE_SIZE {
        return Err(AppError::invalid(
            "page_size",
            format!("must be at most {MAX_PAGE_SIZE}, got {page_size}"),
        ));
    }
    let size = if page_size == 0 { DEFAULT_PAGE_SIZE } else { page_size };
    if page_token.is_empty() {
        return Ok((size, None));
    }
    match page_token.parse::<i64>() {
        Ok(v) if v > 0 => Ok((size, Some(v))),
        _ => Err(AppError::invalid(
            "page_token",
            format!("`{page_token}` is not a token this server gave out"),
        )),
    }
}

pub const MAX_ITERATIONS: u32 = 100_000;
pub const MAX_PASSES: u32 = 10;

impl JobSpecInput {
    pub fn parse(&self, field: &str) -> AppResult<JobSpec> {
        let f = |name: &str| format!("{field}.{name}");
        let target = match (&self.course, &self.catalog) {
            (Some(_), Some(_)) => {
                return Err(AppError::invalid(field, "give either `course` or `catalog`, not both"));
            }
            (Some(c), None) => {
                if !BUILTIN.iter().any(|(n, _)| *n == c.as_str()) {
                    let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
                    return Err(AppError::invalid(
                        f("course"),
                        format!("unknown course `{c}`; built-in courses: {}", names.join(", ")),
                    ));
                }
                TrainingTarget::Course(c.clone())
            }
            (None, Some(c)) => {
                if c != "standard" {
                    return Err(AppError::invalid(
                        f("catalog"),
                        format!("unknown catalog `{c}`; catalogs: standard"),
                    ));
                }
                TrainingTarget::Catalog(c.clone())
            }
            (None, None) => return Err(AppError::invalid(field, "needs `course` or `catalog`")),
        };
        let iterations = self.iterations.unwrap_or(200);
        if !(1..=MAX_ITERATIONS).contains(&iterations) {
            return Err(AppError::invalid(
                f("iterations"),
                format!("must be in [1, {MAX_ITERATIONS}], got {iterations}"),
            ));
        }
        let epsilon = finite(&f("epsilon"), self.epsilon.unwrap_or(0.4))?;
        if !(0.0..=1.0).contains(&epsilon) {
            return Err(AppError::invalid(
                f("epsilon"),
                format!("must be in [0, 1], got {epsilon}"),
            ));
        }
        let passes = self.passes.unwrap_or(1);
        if !(1..=MAX_PASSES).contains(&passes) {
            return Err(AppError::invalid(
                f("passes"),
                format!("must be in [1, {MAX_PASSES}], got {passes}"),
            ));
        }
        if passes > 1 && matches!(target, TrainingTarget::Catalog(_)) {
            return Err(AppError::invalid(
                f("passes"),
                "passes apply to a course, not a catalog",
            ));
        }
        Ok(JobSpec {
            target,
            iterations,
            epsilon,
            seed: self.seed.unwrap_or(0),
            passes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape() -> Vec<[f64; 3]> {
        vec![
            [0.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [1.0, 0.2, 0.0],
            [1.2, 0.7, 0.0],
            [1.2, 1.2, 0.0],
        ]
    }

    #[test]
    fn a_state_names_the_bad_field() {
        let mut s = StateInput {
            entry_speed_mps: 1.0,
            shape_m: shape(),
        };
        assert!(s.parse("state").is_ok());
        s.shape_m[2][1] = f64::NAN;
        let e = s.parse("state").unwrap_err();
        assert_eq!(e.field(), Some("state.shape_m[2].y"));
        s.shape_m.pop();
        assert_eq!(s.parse("state").unwrap_err().field(), Some("state.shape_m"));
        s.entry_speed_mps = -1.0;
        assert_eq!(s.parse("state").unwrap_err().field(), Some("state.entry_speed_mps"));
    }

    #[test]
    fn closure_defaults_and_bounds() {
        assert_eq!(ClosureInput::parse(None, "closure").unwrap(), Closure::default());
        let bad = ClosureInput {
            samples: Some(1),
            ..Default::default()
        };
        assert_eq!(
            ClosureInput::parse(Some(&bad), "closure").unwrap_err().field(),
            Some("closure.samples")
        );
        let bad = ClosureInput {
            epsilon_u_mps: Some(f64::INFINITY),
            ..Default::default()
        };
        assert_eq!(
            ClosureInput::parse(Some(&bad), "closure").unwrap_err().field(),
            Some("closure.epsilon_u_mps")
        );
    }

    #[test]
    fn pages_and_tokens() {
        assert_eq!(page(0, "").unwrap(), (DEFAULT_PAGE_SIZE, None));
        assert_eq!(page(5, "17").unwrap(), (5, Some(17)));
        assert_eq!(page(5000, "").unwrap_err().field(), Some("page_size"));
        assert_eq!(page(5, "abc").unwrap_err().field(), Some("page_token"));
    }

    #[test]
    fn job_specs() {
        let spec = JobSpecInput {
            course: Some("maze".into()),
            ..Default::default()
        };
        let s = spec.parse("spec").unwrap();
        assert_eq!((s.iterations, s.passes, s.seed), (200, 1, 0));
        let bad = JobSpecInput {
            course: Some("moon".into()),
            ..Default::default()
        };
        assert_eq!(bad.parse("spec").unwrap_err().field(), Some("spec.course"));
        assert_eq!(JobSpecInput::default().parse("spec").unwrap_err().field(), Some("spec"));
        let bad = JobSpecInput {
            catalog: Some("standard".into()),
            iterations: Some(0),
            ..Default::default()
        };
        assert_eq!(bad.parse("spec").unwrap_err().field(), Some("spec.iterations"));
    }
}
