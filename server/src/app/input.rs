//! Requests as they arrive, before validation, shared by both transports:
//! REST deserialises JSON straight into these, gRPC moves the generated
//! messages' fields into them. Validation happens once, in `parse()`-style
//! functions below, so both transports reject the same things with the same
//! messages naming the same fields.

use super::error::{AppError, AppResult};
use crate::model::{JobSpec, OutcomeKey, Range, ReportedOutcome, TrainingTarget};
use crate::rest::schema;
use serde::Deserialize;
use swoop_core::course::BUILTIN;
use swoop_core::learning::{EpisodeMeasure, RewardSpec, BEST, PUNISHMENT};
use swoop_core::library::LearnedManeuver;
use swoop_core::library::{Closure, Library};
use swoop_core::maneuver::{ManeuverState, SHAPE_POINTS};
use swoop_core::Vector3;
use utoipa::ToSchema;

pub const MAX_PAGE_SIZE: u32 = 1000;
pub const DEFAULT_PAGE_SIZE: u32 = 100;
pub const MAX_BATCH_LOOKUPS: usize = 10_000;
/// Most next-best choices one lookup may ask for.
pub const MAX_ALTERNATIVES: u32 = 8;
/// Fastest entry speed a state may have (m/s): past the fastest racing
/// quadcopters, and small enough that distances between states stay finite.
pub const MAX_ENTRY_SPEED_MPS: f64 = 100.0;
/// Largest |coordinate| of any point a request gives (m): shape control
/// points and world positions alike. A turn spans metres and a world
/// hundreds at most; beyond this a distance could overflow to infinity.
pub const MAX_COORDINATE_M: f64 = 1000.0;
/// Most visits an imported action may carry: what the store's 64-bit
/// signed integer column holds.
pub const MAX_VISITS: u64 = i64::MAX as u64;
/// Closure samples (n of eq 16) a request may ask for.
pub const MIN_CLOSURE_SAMPLES: u32 = 2;
pub const MAX_CLOSURE_SAMPLES: u32 = 1000;

/// A maneuver state (eq 8) as a request gives it: the speed at entry and
/// the 5 control points of the shape curve in the turn's canonical frame.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = ManeuverStateInput)]
pub struct StateInput {
    /// Speed along the path at the entry point (u of eq 8), m/s.
    #[schema(schema_with = schema::entry_speed)]
    pub entry_speed_mps: f64,
    /// The shape curve's control points (m), canonical frame.
    #[schema(schema_with = schema::shape_input)]
    pub shape_m: Vec<[f64; 3]>,
}

/// The ε-closure of eq 17 and how the switch picks among close states;
/// absent or null fields take the defaults.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ClosureInput {
    /// Largest entry-speed difference |du| (eq 15), m/s; default 0.3.
    #[schema(minimum = 0.0)]
    pub epsilon_u_mps: Option<f64>,
    /// Largest mean distance between the shape curves (eq 16), m; default 0.05.
    #[schema(minimum = 0.0)]
    pub epsilon_lambda_m: Option<f64>,
    /// n of eq 16: points at which two shape curves are compared; default 20.
    #[serde(default, deserialize_with = "whole::option")]
    #[schema(schema_with = schema::closure_samples)]
    pub samples: Option<u32>,
    /// Take authority only with a primitive shorter than the maneuver's
    /// nominal duration; default true.
    pub require_speedup: Option<bool>,
}

/// Ask the switch about one state.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = LookupRequest)]
pub struct LookupInput {
    /// The state to look up (required).
    #[schema(required = true, value_type = StateInput)]
    pub state: Option<StateInput>,
    pub closure: Option<ClosureInput>,
    /// How many next-best choices to add to the answer (0 when absent):
    /// what a pilot falls back on when its own safety check vetoes the choice.
    #[serde(default, deserialize_with = "whole::option")]
    #[schema(schema_with = schema::alternatives)]
    pub alternatives: Option<u32>,
}

/// Ask the switch about many states at once, with one closure.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = BatchLookupRequest)]
pub struct BatchLookupInput {
    /// The states, answered in order (1 to 10,000).
    #[serde(default)]
    #[schema(required = true, schema_with = schema::batch_states)]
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

impl ImportInput {
    /// The library file, checked as core checks it and with every state
    /// within the bounds a lookup's state must keep, so nothing imported
    /// can make a lookup's distance overflow.
    pub fn library(&self) -> AppResult<Library> {
        // Integer fields take whole-number floats here too (`"visits": 3.0`),
        // as in every JSON body; only a file core refuses pays the re-parse.
        let library = match Library::from_json(&self.library_json, "library_json") {
            Ok(library) => library,
            Err(e) => match whole::integers_written_as_floats(&self.library_json) {
                // The rewritten file's error, if any, is the one still to fix.
                Some(text) => Library::from_json(&text, "library_json")
                    .map_err(|e| AppError::invalid("library_json", e.to_string()))?,
                None => return Err(AppError::invalid("library_json", e.to_string())),
            },
        };
        for (i, m) in library.maneuvers.iter().enumerate() {
            check_imported(i, m)?;
        }
        Ok(library)
    }
}

/// A reward observed flying a primitive, folded into its Q (eq 7).
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = ReportOutcomeRequest)]
pub struct ReportOutcomeInput {
    /// The primitive flown.
    #[serde(deserialize_with = "whole::int")]
    #[schema(minimum = 1, maximum = 9_223_372_036_854_775_807_i64)]
    pub primitive_id: i64,
    /// The reward, in [-100, 10] (the range of eq 10).
    #[schema(schema_with = schema::reward)]
    pub reward: f64,
    /// What the vehicle measured flying the primitive; when given, `reward`
    /// must be eq 10 of it (the server checks, so a fleet's reports and a
    /// training job's episodes score alike).
    #[serde(default)]
    #[schema(nullable = false)]
    pub measure: Option<OutcomeMeasureInput>,
    /// Idempotency key: a report whose key was counted before is answered
    /// with the primitive as it stands and not counted again. Without a key,
    /// every report counts.
    #[serde(default)]
    #[schema(nullable = false)]
    pub key: Option<OutcomeKeyInput>,
}

/// What a vehicle measured over one primitive-flown turn (eqs 11–13).
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = OutcomeMeasure)]
pub struct OutcomeMeasureInput {
    /// Execution time T of the primitive (s), > 0.
    #[schema(exclusive_minimum = 0.0, maximum = 1000.0)]
    pub time_s: f64,
    /// Mean deviation σ from the path the primitive should fly (m), ≥ 0.
    #[schema(minimum = 0.0, maximum = 1000.0)]
    pub mean_deviation_m: f64,
    /// Distance δ from the local goal at the hand-back (m), ≥ 0.
    #[schema(minimum = 0.0, maximum = 1000.0)]
    pub goal_deviation_m: f64,
    /// The turn ended in a crash (the reward is then the punishment).
    #[serde(default)]
    pub crashed: bool,
}

/// Which report this is: the vehicle, its flight and the turn. Ids are 1–64
/// characters of letters, digits and `-_.:`.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = OutcomeKey)]
pub struct OutcomeKeyInput {
    #[schema(min_length = 1, max_length = 64, pattern = "^[A-Za-z0-9._:-]+$")]
    pub vehicle_id: String,
    #[schema(min_length = 1, max_length = 64, pattern = "^[A-Za-z0-9._:-]+$")]
    pub flight_id: String,
    /// The turn's index along the course.
    #[serde(deserialize_with = "whole::int")]
    #[schema(minimum = 0, maximum = 4_294_967_295_u32)]
    pub turn: u32,
}

/// Longest vehicle or flight id of an outcome key.
pub const MAX_OUTCOME_ID_CHARS: usize = 64;
/// Largest T, σ or δ a measure may give: far past any bound of Table II,
/// small enough to store and compare exactly.
pub const MAX_MEASURE_VALUE: f64 = 1000.0;

impl OutcomeKeyInput {
    pub fn parse(&self) -> AppResult<OutcomeKey> {
        Ok(OutcomeKey {
            vehicle_id: outcome_id("key.vehicle_id", &self.vehicle_id)?,
            flight_id: outcome_id("key.flight_id", &self.flight_id)?,
            turn: self.turn,
        })
    }
}

fn outcome_id(field: &str, v: &str) -> AppResult<String> {
    if v.is_empty() || v.chars().count() > MAX_OUTCOME_ID_CHARS {
        return Err(AppError::invalid(
            field,
            format!(
                "must be 1 to {MAX_OUTCOME_ID_CHARS} characters, got {}",
                v.chars().count()
            ),
        ));
    }
    if let Some(c) = v.chars().find(|c| !(c.is_ascii_alphanumeric() || "-_.:".contains(*c))) {
        return Err(AppError::invalid(
            field,
            format!("may hold only letters, digits and -_.:, got {c:?}"),
        ));
    }
    Ok(v.to_string())
}

impl OutcomeMeasureInput {
    pub fn parse(&self) -> AppResult<EpisodeMeasure> {
        let value = |field: &str, v: f64| -> AppResult<f64> {
            let v = finite(field, v)?;
            if !(0.0..=MAX_MEASURE_VALUE).contains(&v) {
                return Err(AppError::invalid(
                    field,
                    format!("must be in [0, {MAX_MEASURE_VALUE}], got {v}"),
                ));
            }
            Ok(v)
        };
        let time_s = value("measure.time_s", self.time_s)?;
        if time_s == 0.0 {
            return Err(AppError::invalid("measure.time_s", "must be positive, got 0"));
        }
        Ok(EpisodeMeasure {
            time_s,
            mean_deviation_m: value("measure.mean_deviation_m", self.mean_deviation_m)?,
            goal_deviation_m: value("measure.goal_deviation_m", self.goal_deviation_m)?,
            crashed: self.crashed,
        })
    }
}

impl ReportOutcomeInput {
    /// The report, with the reward checked against the measure when one is given.
    pub fn parse(&self) -> AppResult<ReportedOutcome> {
        let primitive_id = id("primitive_id", self.primitive_id)?;
        let reward = finite("reward", self.reward)?;
        if !(PUNISHMENT..=BEST).contains(&reward) {
            return Err(AppError::invalid(
                "reward",
                format!("must be in [{PUNISHMENT}, {BEST}] (the range of eq 10), got {reward}"),
            ));
        }
        let measure = self.measure.as_ref().map(OutcomeMeasureInput::parse).transpose()?;
        if let Some(m) = &measure {
            let expected = RewardSpec::default().reward(m).total;
            // The vehicle computes the same formula; allow only rounding.
            if (reward - expected).abs() > 1e-9 * expected.abs().max(1.0) {
                return Err(AppError::invalid(
                    "reward",
                    format!("is not eq 10 of the measure: the measure gives {expected}, the report says {reward}"),
                ));
            }
        }
        Ok(ReportedOutcome {
            primitive_id,
            reward,
            measure,
            key: self.key.as_ref().map(OutcomeKeyInput::parse).transpose()?,
        })
    }
}

/// What to learn and how: exactly one of `course` and `catalog`; absent or
/// null optional fields take the defaults.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobSpecInput {
    pub course: Option<String>,
    pub catalog: Option<String>,
    #[serde(default, deserialize_with = "whole::option")]
    pub iterations: Option<u32>,
    pub epsilon: Option<f64>,
    #[serde(default, deserialize_with = "whole::option")]
    pub seed: Option<u64>,
    #[serde(default, deserialize_with = "whole::option")]
    pub passes: Option<u32>,
}

/// Submit a training job.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = SubmitJobRequest)]
pub struct SubmitJobInput {
    /// What to learn (required).
    #[schema(required = true, value_type = JobSpecInput)]
    pub spec: Option<JobSpecInput>,
}

/// An axis-aligned box (m), world frame.
#[derive(Debug, Clone, Copy, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = BoundingBoxInput)]
pub struct BoxInput {
    /// The low corner.
    #[schema(value_type = schema::Vec3Input)]
    pub min_m: [f64; 3],
    /// The high corner.
    #[schema(value_type = schema::Vec3Input)]
    pub max_m: [f64; 3],
}

/// A world given inline instead of a built-in course's name, validated as
/// a course file is (everything inside the bounds, start and goal free),
/// with its fields named under `obstacles.`.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct WorldInput {
    /// The flyable volume (required).
    #[schema(required = true, value_type = BoxInput)]
    pub bounds: Option<BoxInput>,
    /// Solid boxes the path must avoid.
    #[serde(default)]
    pub obstacles: Vec<BoxInput>,
    /// Points the path must pass, in order, between start and goal.
    #[serde(default)]
    #[schema(value_type = Vec<schema::Vec3Input>)]
    pub gates_m: Vec<[f64; 3]>,
    /// Occupancy-grid voxel size (m).
    #[schema(schema_with = schema::grid_resolution)]
    pub grid_resolution_m: Option<f64>,
}

/// Plan a trajectory: exactly one of `course` and `obstacles`.
#[derive(Debug, Clone, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = PlanRequest)]
pub struct PlanInput {
    /// A built-in course.
    #[schema(schema_with = schema::course_name_or_null)]
    pub course: Option<String>,
    /// An inline world.
    pub obstacles: Option<WorldInput>,
    /// Start point (m): default the course's own; required with `obstacles`.
    #[schema(value_type = Option<schema::Vec3Input>)]
    pub start_m: Option<[f64; 3]>,
    /// Goal point (m): default the course's own; required with `obstacles`.
    #[schema(value_type = Option<schema::Vec3Input>)]
    pub goal_m: Option<[f64; 3]>,
    /// Global time scale of the trajectory (1 = the nominal allocation), in
    /// [0.01, 100]; absent means the course's stored baseline limit, or 1.
    #[schema(minimum = 0.01, maximum = 100.0)]
    pub speed_scale: Option<f64>,
    /// The closure of each turn's lookup.
    pub closure: Option<ClosureInput>,
    /// Trajectory sample spacing (s).
    #[schema(schema_with = schema::sample_interval)]
    pub sample_interval_s: Option<f64>,
}

/// Integer fields of a JSON body: JSON Schema (2020-12) counts `1.0` as an
/// integer, so a whole-number float is taken too; `1.5`, or a value out of
/// the type's range, is refused naming the field.
pub mod whole {
    use serde::de::{self, Deserializer, Unexpected, Visitor};
    use std::fmt;
    use std::marker::PhantomData;

    /// `T`'s range as words, for the error.
    struct Whole<T>(PhantomData<T>);

    impl<'de, T: TryFrom<u64> + TryFrom<i64>> Visitor<'de> for Whole<T> {
        type Value = T;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "an integer in the range of {}", std::any::type_name::<T>())
        }

        fn visit_u64<E: de::Error>(self, v: u64) -> Result<T, E> {
            T::try_from(v).map_err(|_| E::invalid_value(Unexpected::Unsigned(v), &self))
        }

        fn visit_i64<E: de::Error>(self, v: i64) -> Result<T, E> {
            T::try_from(v).map_err(|_| E::invalid_value(Unexpected::Signed(v), &self))
        }

        fn visit_f64<E: de::Error>(self, v: f64) -> Result<T, E> {
            // 2^64 and -2^63 are exact in f64; a whole float in between converts exactly.
            let whole = v.is_finite() && v.fract() == 0.0;
            let out = if whole && (0.0..18_446_744_073_709_551_616.0).contains(&v) {
                T::try_from(v as u64).ok()
            } else if whole && (-9_223_372_036_854_775_808.0..0.0).contains(&v) {
                T::try_from(v as i64).ok()
            } else {
                None
            };
            out.ok_or_else(|| E::invalid_value(Unexpected::Float(v), &self))
        }
    }

    /// A required integer field: `#[serde(deserialize_with = "whole::int")]`.
    pub fn int<'de, D: Deserializer<'de>, T: TryFrom<u64> + TryFrom<i64>>(d: D) -> Result<T, D::Error> {
        d.deserialize_any(Whole(PhantomData))
    }

    struct Maybe<T>(PhantomData<T>);

    impl<'de, T: TryFrom<u64> + TryFrom<i64>> Visitor<'de> for Maybe<T> {
        type Value = Option<T>;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "null or an integer in the range of {}", std::any::type_name::<T>())
        }

        fn visit_none<E: de::Error>(self) -> Result<Option<T>, E> {
            Ok(None)
        }

        fn visit_unit<E: de::Error>(self) -> Result<Option<T>, E> {
            Ok(None)
        }

        fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Option<T>, D::Error> {
            int(d).map(Some)
        }
    }

    /// `text` with every whole-number float (`3.0`, `1e2`) written as an
    /// integer, for a deserialiser without [`int`]; `None` when it is not
    /// JSON or has none. Floats keep their values (an f64 field reads `3`
    /// as 3.0); -0.0 keeps its sign and stays a float.
    pub fn integers_written_as_floats(text: &str) -> Option<String> {
        fn walk(v: &mut serde_json::Value, changed: &mut bool) {
            use serde_json::Value;
            match v {
                Value::Number(n) if n.is_f64() => {
                    let f = n.as_f64().unwrap_or(f64::NAN);
                    let whole = f.is_finite() && f.fract() == 0.0 && !(f == 0.0 && f.is_sign_negative());
                    if whole && (0.0..18_446_744_073_709_551_616.0).contains(&f) {
                        *v = Value::from(f as u64);
                        *changed = true;
                    } else if whole && (-9_223_372_036_854_775_808.0..0.0).contains(&f) {
                        *v = Value::from(f as i64);
                        *changed = true;
                    }
                }
                Value::Array(items) => items.iter_mut().for_each(|i| walk(i, changed)),
                Value::Object(map) => map.values_mut().for_each(|i| walk(i, changed)),
                _ => {}
            }
        }
        let mut value: serde_json::Value = serde_json::from_str(text).ok()?;
        let mut changed = false;
        walk(&mut value, &mut changed);
        changed.then(|| value.to_string())
    }

    /// An optional integer field (null or absent is `None`):
    /// `#[serde(default, deserialize_with = "whole::option")]`.
    pub fn option<'de, D: Deserializer<'de>, T: TryFrom<u64> + TryFrom<i64>>(d: D) -> Result<Option<T>, D::Error> {
        d.deserialize_option(Maybe(PhantomData))
    }
}

// ---- validation ----

/// What the server holds an imported maneuver (at position `i` of its
/// file) to beyond core's checks: a state within the bounds a lookup's state
/// must keep, and visits the store can hold; the error names `library_json`.
pub fn check_imported(i: usize, m: &LearnedManeuver) -> AppResult<()> {
    if !state_ok(&m.state) {
        check_state(&format!("maneuvers[{i}].state"), &m.state)
            .map_err(|e| AppError::invalid("library_json", e.to_string()))?;
    }
    for (j, a) in m.actions.iter().enumerate() {
        if a.visits > MAX_VISITS {
            return Err(AppError::invalid(
                "library_json",
                format!(
                    "maneuvers[{i}].actions[{j}].visits: at most {MAX_VISITS}, got {}",
                    a.visits
                ),
            ));
        }
    }
    Ok(())
}

pub fn finite(field: &str, v: f64) -> AppResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(AppError::invalid(field, format!("must be a finite number, got {v}")))
    }
}

/// A point a request gives: each coordinate finite and within
/// ±[`MAX_COORDINATE_M`]; the error names the axis (`start_m.y`).
pub fn vec3(field: &str, v: [f64; 3]) -> AppResult<Vector3<f64>> {
    if point_ok(v) {
        return Ok(Vector3::new(v[0], v[1], v[2]));
    }
    for (axis, c) in ["x", "y", "z"].iter().zip(v) {
        let f = format!("{field}.{axis}");
        finite(&f, c)?;
        if c.abs() > MAX_COORDINATE_M {
            return Err(AppError::invalid(
                f,
                format!("must be within ±{MAX_COORDINATE_M} m, got {c}"),
            ));
        }
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// What [`vec3`] accepts, without naming anything: checks of valid input
/// (every lookup's state, every maneuver of an import) allocate no field
/// names; only a refusal builds its message.
fn point_ok(v: [f64; 3]) -> bool {
    v.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE_M)
}

/// What [`entry_speed`] accepts (see [`point_ok`]).
fn speed_ok(u: f64) -> bool {
    u.is_finite() && (0.0..=MAX_ENTRY_SPEED_MPS).contains(&u)
}

/// What [`check_state`] accepts (see [`point_ok`]).
fn state_ok(s: &ManeuverState) -> bool {
    speed_ok(s.entry_speed_mps) && s.shape_m.iter().all(|p| point_ok([p.x, p.y, p.z]))
}

/// An entry speed: finite and in [0, [`MAX_ENTRY_SPEED_MPS`]].
pub fn entry_speed(field: &str, u: f64) -> AppResult<f64> {
    if speed_ok(u) {
        return Ok(u);
    }
    let u = finite(field, u)?;
    if !(0.0..=MAX_ENTRY_SPEED_MPS).contains(&u) {
        return Err(AppError::invalid(
            field,
            format!("must be in [0, {MAX_ENTRY_SPEED_MPS}] m/s, got {u}"),
        ));
    }
    Ok(u)
}

/// A whole state within the request bounds (speed and every control
/// point), for states that arrive already parsed, as in a library file.
pub fn check_state(field: &str, s: &ManeuverState) -> AppResult<()> {
    if state_ok(s) {
        return Ok(());
    }
    entry_speed(&format!("{field}.entry_speed_mps"), s.entry_speed_mps)?;
    for (i, p) in s.shape_m.iter().enumerate() {
        vec3(&format!("{field}.shape_m[{i}]"), [p.x, p.y, p.z])?;
    }
    Ok(())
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
        let valid = speed_ok(self.entry_speed_mps)
            && self.shape_m.len() == SHAPE_POINTS
            && self.shape_m.iter().all(|p| point_ok(*p));
        if !valid {
            // The named checks, for the refusal's message.
            entry_speed(&format!("{field}.entry_speed_mps"), self.entry_speed_mps)?;
            if self.shape_m.len() != SHAPE_POINTS {
                return Err(AppError::invalid(
                    format!("{field}.shape_m"),
                    format!(
                        "needs exactly {SHAPE_POINTS} control points, got {}",
                        self.shape_m.len()
                    ),
                ));
            }
            for (i, p) in self.shape_m.iter().enumerate() {
                vec3(&format!("{field}.shape_m[{i}]"), *p)?;
            }
        }
        let mut shape_m = [Vector3::zeros(); SHAPE_POINTS];
        for (s, p) in shape_m.iter_mut().zip(&self.shape_m) {
            *s = Vector3::new(p[0], p[1], p[2]);
        }
        Ok(ManeuverState {
            entry_speed_mps: self.entry_speed_mps,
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
            if !(MIN_CLOSURE_SAMPLES..=MAX_CLOSURE_SAMPLES).contains(&n) {
                return Err(AppError::invalid(
                    format!("{field}.samples"),
                    format!("must be in [{MIN_CLOSURE_SAMPLES}, {MAX_CLOSURE_SAMPLES}], got {n}"),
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
    fn absurd_states_are_refused_naming_the_field() {
        let ok = StateInput {
            entry_speed_mps: MAX_ENTRY_SPEED_MPS,
            shape_m: shape(),
        };
        assert!(ok.parse("state").is_ok());
        let mut s = ok.clone();
        s.entry_speed_mps = MAX_ENTRY_SPEED_MPS + 0.1;
        assert_eq!(s.parse("state").unwrap_err().field(), Some("state.entry_speed_mps"));
        let mut s = ok.clone();
        s.shape_m[1][0] = 1e308;
        let e = s.parse("states[3]").unwrap_err();
        assert_eq!(e.field(), Some("states[3].shape_m[1].x"));
        assert!(e.to_string().contains("1000"), "{e}");
        let mut s = ok.clone();
        s.shape_m[4][2] = -MAX_COORDINATE_M;
        assert!(s.parse("state").is_ok(), "the bound itself is allowed");
        assert_eq!(
            vec3("goal_m", [0.0, 1001.0, 0.0]).unwrap_err().field(),
            Some("goal_m.y")
        );
    }

    #[test]
    fn a_stored_state_is_checked_to_the_same_bounds_naming_the_field() {
        let state = |u: f64, c: f64| ManeuverState {
            entry_speed_mps: u,
            shape_m: [Vector3::new(0.0, c, 0.0); SHAPE_POINTS],
        };
        for ok in [
            state(0.0, -MAX_COORDINATE_M),
            state(MAX_ENTRY_SPEED_MPS, MAX_COORDINATE_M),
            state(-0.0, 0.0),
        ] {
            assert!(check_state("s", &ok).is_ok(), "{ok:?}");
        }
        for (bad, field) in [
            (state(f64::NAN, 0.0), "s.entry_speed_mps"),
            (state(-1e-300, 0.0), "s.entry_speed_mps"),
            (state(1.0, f64::INFINITY), "s.shape_m[0].y"),
            (state(1.0, -MAX_COORDINATE_M - 1e-9), "s.shape_m[0].y"),
        ] {
            assert_eq!(check_state("s", &bad).unwrap_err().field(), Some(field), "{bad:?}");
        }
    }

    #[test]
    fn the_extreme_allowed_states_are_a_finite_distance_apart() {
        let far = |sign: f64| ManeuverState {
            entry_speed_mps: if sign > 0.0 { MAX_ENTRY_SPEED_MPS } else { 0.0 },
            shape_m: [Vector3::new(sign, sign, sign) * MAX_COORDINATE_M; SHAPE_POINTS],
        };
        let d = far(1.0).distance(&far(-1.0), 1000);
        assert!(d.du_mps.is_finite() && d.dlambda_m.is_finite(), "{d:?}");
    }

    #[test]
    fn an_imported_library_keeps_the_state_bounds() {
        let file = |speed: f64| {
            format!(
                r#"{{"format": "swoop-library", "version": 1, "maneuvers": [{{"label": "a",
                "state": {{"entry_speed_mps": {speed}, "shape_m": [[0,0,0],[1,0,0],[2,0,0],[3,0,0],[4,0,0]]}},
                "nominal_duration_s": 1.0, "actions": []}}]}}"#
            )
        };
        let input = |text: String| ImportInput {
            library_json: text,
            replace: false,
        };
        assert_eq!(input(file(2.0)).library().unwrap().maneuvers.len(), 1);
        let whole = file(2.0).replace("\"version\": 1", "\"version\": 1.0");
        assert_eq!(input(whole).library().unwrap().maneuvers.len(), 1, "version 1.0");
        let many = file(2.0).replace("\"actions\": []", &format!("\"actions\": [{{\"primitive\": {{\"duration_s\": 1, \"roll_rad\": [0, 0], \"pitch_rad\": [0, 0], \"yaw_rate_radps\": [0, 0]}}, \"q\": 1, \"visits\": {}}}]", MAX_VISITS + 1));
        let e = input(many).library().unwrap_err();
        assert!(e.to_string().contains("maneuvers[0].actions[0].visits"), "{e}");
        let e = input(file(1e300)).library().unwrap_err();
        assert_eq!(e.field(), Some("library_json"));
        assert!(e.to_string().contains("maneuvers[0].state.entry_speed_mps"), "{e}");
    }

    #[test]
    fn integer_fields_take_whole_floats_only() {
        let spec = |json: &str| serde_json::from_str::<JobSpecInput>(json);
        let s = spec(r#"{"course": "lab", "iterations": 12.0, "seed": 3e3, "passes": null}"#).unwrap();
        assert_eq!((s.iterations, s.seed, s.passes), (Some(12), Some(3000), None));
        assert_eq!(spec(r#"{"course": "lab"}"#).unwrap().iterations, None);
        for bad in [
            r#"{"iterations": 1.5}"#,
            r#"{"iterations": -1}"#,
            r#"{"iterations": 4294967296}"#,
            r#"{"seed": -1.0}"#,
            r#"{"seed": 1e20}"#,
            r#"{"passes": "2"}"#,
        ] {
            assert!(spec(bad).is_err(), "{bad} was accepted");
        }
        let outcome: ReportOutcomeInput = serde_json::from_str(r#"{"primitive_id": 7.0, "reward": 1}"#).unwrap();
        assert_eq!(outcome.primitive_id, 7);
        let lookup: LookupInput =
            serde_json::from_str(r#"{"alternatives": 2.0, "closure": {"samples": 30.0}}"#).unwrap();
        assert_eq!(
            (lookup.alternatives, lookup.closure.unwrap().samples),
            (Some(2), Some(30))
        );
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
