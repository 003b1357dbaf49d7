//! JSON schemas the derives cannot write: swoop_core's types as they appear
//! in JSON (core stays free of any OpenAPI dependency, so they are written
//! here, beside the serde shapes they describe), and field schemas whose
//! bounds are the validation constants themselves, so the document states
//! exactly the limits the server enforces.

use crate::app::input::{
    JobSpecInput, MAX_ALTERNATIVES, MAX_BATCH_LOOKUPS, MAX_CLOSURE_SAMPLES, MAX_COORDINATE_M, MAX_ENTRY_SPEED_MPS,
    MAX_ITERATIONS, MAX_PASSES, MIN_CLOSURE_SAMPLES,
};
use crate::model::JobSpec;
use serde_json::json;
use swoop_core::course::BUILTIN;
use swoop_core::learning::{BEST, PUNISHMENT};
use swoop_core::maneuver::SHAPE_POINTS;
use swoop_core::primitive::{MAX_DURATION_S, MAX_TILT_RAD, MAX_YAW_RATE_RADPS, MIN_DURATION_S};
use utoipa::openapi::schema::{
    AdditionalProperties, AllOfBuilder, AnyOfBuilder, ArrayBuilder, ObjectBuilder, OneOfBuilder, Ref, Schema,
    SchemaType, Type,
};
use utoipa::openapi::RefOr;
use utoipa::{PartialSchema, ToSchema};

/// The catalogs a job may learn.
pub const CATALOGS: [&str; 1] = ["standard"];

fn number() -> ObjectBuilder {
    ObjectBuilder::new().schema_type(Type::Number)
}

fn integer() -> ObjectBuilder {
    ObjectBuilder::new().schema_type(Type::Integer)
}

fn or_null(t: Type) -> SchemaType {
    [t, Type::Null].into_iter().collect()
}

fn reference<T: ToSchema>() -> Ref {
    Ref::from_schema_name(T::name())
}

fn course_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// Declares a marker type whose schema is `$body`, registered under the
/// marker's name.
macro_rules! schema {
    ($(#[$doc:meta])* $name:ident => $body:expr) => {
        $(#[$doc])*
        pub struct $name;

        impl PartialSchema for $name {
            fn schema() -> RefOr<Schema> {
                $body.into()
            }
        }

        impl ToSchema for $name {}
    };
}

schema!(
    /// A 3-vector `[x, y, z]` in an answer.
    Vec3 => ArrayBuilder::new()
        .items(number())
        .min_items(Some(3))
        .max_items(Some(3))
        .description(Some("A 3-vector [x, y, z]."))
);

schema!(
    /// A point a request gives, each coordinate within ±`MAX_COORDINATE_M`.
    Vec3Input => ArrayBuilder::new()
        .items(number().minimum(Some(-MAX_COORDINATE_M)).maximum(Some(MAX_COORDINATE_M)))
        .min_items(Some(3))
        .max_items(Some(3))
        .description(Some(format!(
            "A point [x, y, z] (m), each coordinate within ±{MAX_COORDINATE_M} m; a coordinate outside is a 400 naming it (`start_m.y`)."
        )))
);

schema!(
    /// core's `ManeuverState` as stored and answered.
    ManeuverState => ObjectBuilder::new()
        .description(Some(
            "The state of a maneuver (eq 8): the speed at entry and the 4th-order Bézier fit of the nominal path \
             through the turn, in the turn's canonical frame (origin at the entry point, x along the entry heading, z up).",
        ))
        .property("entry_speed_mps", number().description(Some("Speed along the path at the entry point (m/s).")))
        .property(
            "shape_m",
            ArrayBuilder::new()
                .items(reference::<Vec3>())
                .min_items(Some(SHAPE_POINTS))
                .max_items(Some(SHAPE_POINTS))
                .description(Some("The shape curve's control points (m).")),
        )
        .required("entry_speed_mps")
        .required("shape_m")
);

schema!(
    /// core's `StateDistance`: the two distances of ε-closure.
    StateDistance => ObjectBuilder::new()
        .description(Some("The two distances of ε-closure (eqs 15, 16)."))
        .property("du_mps", number().minimum(Some(0.0)).description(Some("|entry-speed difference| (m/s).")))
        .property(
            "dlambda_m",
            number().minimum(Some(0.0)).description(Some("Mean distance between the two shape curves (m).")),
        )
        .required("du_mps")
        .required("dlambda_m")
);

fn profile(what: &str) -> ArrayBuilder {
    ArrayBuilder::new()
        .items(number())
        .min_items(Some(2))
        .max_items(Some(3))
        .description(Some(format!(
            "{what}: the control values of a linear (2) or quadratic (3) Bézier curve over normalised time [0, 1]."
        )))
}

schema!(
    /// core's `Primitive`: an action of eq 9.
    Primitive => ObjectBuilder::new()
        .description(Some("A motion primitive (eq 9): roll, pitch and yaw-rate profiles flown for `duration_s`."))
        .property("duration_s", number().description(Some("Execution time T (s).")))
        .property("roll_rad", profile("Roll φ (rad), positive rolls right"))
        .property("pitch_rad", profile("Pitch θ (rad), positive nose down"))
        .property("yaw_rate_radps", profile("Yaw rate ψ̇ (rad/s), positive counter-clockwise seen from above"))
        .required("duration_s")
        .required("roll_rad")
        .required("pitch_rad")
        .required("yaw_rate_radps")
);

/// A profile as an imported file may give it. The server checks the curve,
/// not its control values: the ends are the curve's own, but a quadratic's
/// middle value may reach 3 × the bound with the curve still inside it
/// (ends at −b, middle at 3b: the vertex is at +b). So each value is
/// bounded by what any accepted file can hold; a schema-valid file may
/// still be refused (400) for its curve.
fn profile_input(what: &str, bound: f64) -> ArrayBuilder {
    // Past 3b by more than the 1e-12 the curve check allows for rounding, nothing passes.
    let widest = |bound: f64| 3.0 * bound + 1e-11;
    ArrayBuilder::new()
        .items(number().minimum(Some(-widest(bound))).maximum(Some(widest(bound))))
        .min_items(Some(2))
        .max_items(Some(3))
        .description(Some(format!(
            "{what}: 2 (linear) or 3 (quadratic) Bézier control values; the curve must stay within ±{bound:.4} \
             (a quadratic's middle value may exceed that, up to 3×)."
        )))
}

/// One action of a library file; `primitive` is `Primitive` or its bounded input form.
/// `max_visits`: the bound an import holds visits to (none in an export).
fn library_action(primitive: RefOr<Schema>, max_visits: Option<u64>) -> ObjectBuilder {
    ObjectBuilder::new()
        .property("primitive", primitive)
        .property("q", number().description(Some("Running mean of the rewards (eq 7).")))
        .property("visits", integer().minimum(Some(0)).maximum(max_visits))
        .required("primitive")
        .required("q")
        .required("visits")
}

fn library_maneuver(state: RefOr<Schema>, action: Ref) -> ObjectBuilder {
    ObjectBuilder::new()
        .property("label", ObjectBuilder::new().schema_type(Type::String))
        .property("state", state)
        .property("nominal_duration_s", number())
        .property("actions", ArrayBuilder::new().items(action))
        .required("label")
        .required("state")
        .required("nominal_duration_s")
        .required("actions")
}

fn library_file(maneuver: Ref, description: &str) -> ObjectBuilder {
    ObjectBuilder::new()
        .description(Some(description))
        .property(
            "format",
            ObjectBuilder::new()
                .schema_type(Type::String)
                .enum_values(Some([swoop_core::library::FORMAT])),
        )
        .property("version", integer().enum_values(Some([swoop_core::library::VERSION])))
        .property("maneuvers", ArrayBuilder::new().items(maneuver))
        .required("format")
        .required("version")
        .required("maneuvers")
}

schema!(
    /// One action in an exported library file.
    LibraryAction => library_action(reference::<Primitive>().into(), None)
);

schema!(
    /// One maneuver in an exported library file.
    LibraryManeuver => library_maneuver(reference::<ManeuverState>().into(), reference::<LibraryAction>())
);

schema!(
    /// The portable library file as export writes it.
    LibraryFile => library_file(
        reference::<LibraryManeuver>(),
        "The portable library file (`*.swooplib.json`, UTF-8 JSON, format version 1), maneuvers and actions in \
         store order.",
    )
);

schema!(
    /// One action in a library file to import: the primitive within eq 9's
    /// bounds and Table II's duration range.
    LibraryActionInput => library_action(
        ObjectBuilder::new()
            .property("duration_s", number().minimum(Some(MIN_DURATION_S)).maximum(Some(MAX_DURATION_S)))
            .property("roll_rad", profile_input("Roll (rad)", MAX_TILT_RAD))
            .property("pitch_rad", profile_input("Pitch (rad)", MAX_TILT_RAD))
            .property("yaw_rate_radps", profile_input("Yaw rate (rad/s)", MAX_YAW_RATE_RADPS))
            .required("duration_s")
            .required("roll_rad")
            .required("pitch_rad")
            .required("yaw_rate_radps")
            .into(),
        Some(crate::app::input::MAX_VISITS),
    )
);

schema!(
    /// One maneuver in a library file to import: its state within the
    /// bounds a lookup's state keeps (unknown fields are ignored).
    LibraryManeuverInput => library_maneuver(
        ObjectBuilder::new()
            .property("entry_speed_mps", entry_speed())
            .property("shape_m", shape_input())
            .required("entry_speed_mps")
            .required("shape_m")
            .into(),
        reference::<LibraryActionInput>(),
    )
);

schema!(
    /// The portable library file as import reads it.
    LibraryFileInput => library_file(
        reference::<LibraryManeuverInput>(),
        "The portable library file (as export writes it). On import, every state must be within the bounds a \
         lookup's state keeps, every primitive within eq 9's bounds (the curve, so a quadratic's middle control \
         value may lie beyond them) and Table II's duration range; unknown fields are ignored. It lands whole or \
         not at all.",
    )
);

schema!(
    /// The error body of every non-2xx JSON answer.
    Error => ObjectBuilder::new()
        .description(Some("Every error: `{\"error\": {\"code\", \"message\", \"field\"?}}`."))
        .property(
            "error",
            ObjectBuilder::new()
                .property(
                    "code",
                    ObjectBuilder::new().schema_type(Type::String).description(Some(
                        "Stable machine-readable code, the words of gRPC's codes: INVALID_ARGUMENT, UNAUTHENTICATED, \
                         PERMISSION_DENIED, NOT_FOUND, FAILED_PRECONDITION, RESOURCE_EXHAUSTED, UNSUPPORTED_MEDIA_TYPE, \
                         METHOD_NOT_ALLOWED, UNAVAILABLE, INTERNAL.",
                    )),
                )
                .property(
                    "message",
                    ObjectBuilder::new()
                        .schema_type(Type::String)
                        .description(Some("For people; with `field`, it starts with `<field>: `.")),
                )
                .property(
                    "field",
                    ObjectBuilder::new().schema_type(Type::String).description(Some(
                        "With INVALID_ARGUMENT: the path of the offending input (`state.shape_m[2].x`, `page_size`).",
                    )),
                )
                .required("code")
                .required("message"),
        )
        .required("error")
);

schema!(
    /// One server-sent event of a job's watch stream.
    JobEvent => ObjectBuilder::new()
        .description(Some(
            "One server-sent event. `job`: `data` is the Job as one line of JSON (the object GET /v1/jobs/{id} answers). \
             `error` (the job cannot be read any more, or the server is shutting down): `data` is plain text, and the stream ends.",
        ))
        .property(
            "event",
            ObjectBuilder::new().schema_type(Type::String).enum_values(Some(["job", "error"])),
        )
        .property(
            "data",
            ObjectBuilder::new()
                .schema_type(Type::String)
                .content_media_type("application/json")
                .description(Some("A Job as JSON (event `job`), or plain text (event `error`).")),
        )
        .required("event")
        .required("data")
);

/// The spec fields a course and a catalog share.
fn spec_common(o: ObjectBuilder) -> ObjectBuilder {
    o.property(
        "iterations",
        integer()
            .schema_type(or_null(Type::Integer))
            .minimum(Some(1))
            .maximum(Some(MAX_ITERATIONS))
            .default(Some(json!(200)))
            .description(Some(format!("Episodes per maneuver, in [1, {MAX_ITERATIONS}]."))),
    )
    .property(
        "epsilon",
        number()
            .schema_type(or_null(Type::Number))
            .minimum(Some(0.0))
            .maximum(Some(1.0))
            .default(Some(json!(0.4)))
            .description(Some("Exploration probability, in [0, 1].")),
    )
    .property(
        "seed",
        integer()
            .schema_type(or_null(Type::Integer))
            .minimum(Some(0))
            .maximum(Some(u64::MAX))
            .default(Some(json!(0)))
            .description(Some("Random seed (an unsigned 64-bit integer).")),
    )
}

impl PartialSchema for JobSpecInput {
    fn schema() -> RefOr<Schema> {
        let course = spec_common(
            ObjectBuilder::new()
                .title(Some("course"))
                .property(
                    "course",
                    ObjectBuilder::new()
                        .schema_type(Type::String)
                        .enum_values(Some(course_names()))
                        .description(Some("Learn the turns of this built-in course.")),
                )
                .property(
                    "passes",
                    integer()
                        .schema_type(or_null(Type::Integer))
                        .minimum(Some(1))
                        .maximum(Some(MAX_PASSES))
                        .default(Some(json!(1)))
                        .description(Some(format!(
                            "Passes of learning, each flying the agent with the library so far; in [1, {MAX_PASSES}]."
                        ))),
                )
                .property("catalog", ObjectBuilder::new().schema_type(Type::Null))
                .required("course")
                .additional_properties(Some(AdditionalProperties::FreeForm(false))),
        );
        let catalog = spec_common(
            ObjectBuilder::new()
                .title(Some("catalog"))
                .property(
                    "catalog",
                    ObjectBuilder::new()
                        .schema_type(Type::String)
                        .enum_values(Some(CATALOGS))
                        .description(Some("Learn a catalog of synthetic turns.")),
                )
                .property(
                    "passes",
                    integer()
                        .schema_type(or_null(Type::Integer))
                        .minimum(Some(1))
                        .maximum(Some(1))
                        .description(Some("A catalog is learned in one pass: 1 or null.")),
                )
                .property("course", ObjectBuilder::new().schema_type(Type::Null))
                .required("catalog")
                .additional_properties(Some(AdditionalProperties::FreeForm(false))),
        );
        OneOfBuilder::new()
            .description(Some(
                "What to learn and how: exactly one of `course` and `catalog` (neither, both, or a null one is a 400 \
                 with `field` = `spec`); absent or null optional fields take the defaults.",
            ))
            .item(course)
            .item(catalog)
            .into()
    }
}

impl ToSchema for JobSpecInput {}

impl PartialSchema for JobSpec {
    fn schema() -> RefOr<Schema> {
        let target = |name: &str| {
            ObjectBuilder::new()
                .property(name, ObjectBuilder::new().schema_type(Type::String))
                .required(name)
        };
        let spec = ObjectBuilder::new()
            .description(Some(
                "The validated specification with every default filled in: `course` or `catalog` at the top level.",
            ))
            .property(
                "course",
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .description(Some("The built-in course whose turns are learned.")),
            )
            .property(
                "catalog",
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .description(Some("The catalog of synthetic turns.")),
            )
            .property("iterations", integer().minimum(Some(0)).maximum(Some(u32::MAX)))
            .property("epsilon", number())
            .property("seed", integer().minimum(Some(0)).maximum(Some(u64::MAX)))
            .property("passes", integer().minimum(Some(0)).maximum(Some(u32::MAX)))
            .required("iterations")
            .required("epsilon")
            .required("seed")
            .required("passes");
        exactly_one_of(spec.into(), [target("course"), target("catalog")])
    }
}

impl ToSchema for JobSpec {}

/// `schema` that must also match exactly one of `alternatives`: utoipa's
/// object has no `oneOf` beside its properties, and an `allOf` of the two
/// says the same.
pub fn exactly_one_of(schema: RefOr<Schema>, alternatives: impl IntoIterator<Item = ObjectBuilder>) -> RefOr<Schema> {
    let one_of = alternatives.into_iter().fold(OneOfBuilder::new(), |b, a| b.item(a));
    AllOfBuilder::new().item(schema).item(one_of).into()
}

// ---- field schemas (`#[schema(schema_with = ...)]`) ----

/// `entry_speed_mps` of a state in a request.
pub fn entry_speed() -> ObjectBuilder {
    number()
        .minimum(Some(0.0))
        .maximum(Some(MAX_ENTRY_SPEED_MPS))
        .description(Some(format!(
            "Speed along the path at the entry point (u of eq 8), m/s, in [0, {MAX_ENTRY_SPEED_MPS}]."
        )))
}

/// `shape_m` of a state in a request.
pub fn shape_input() -> ArrayBuilder {
    ArrayBuilder::new()
        .items(reference::<Vec3Input>())
        .min_items(Some(SHAPE_POINTS))
        .max_items(Some(SHAPE_POINTS))
        .description(Some(format!(
            "The shape curve's exactly {SHAPE_POINTS} control points (m), canonical frame."
        )))
}

pub fn closure_samples() -> ObjectBuilder {
    integer()
        .schema_type(or_null(Type::Integer))
        .minimum(Some(MIN_CLOSURE_SAMPLES))
        .maximum(Some(MAX_CLOSURE_SAMPLES))
        .default(Some(json!(20)))
        .description(Some(format!(
            "n of eq 16: points at which two shape curves are compared, in [{MIN_CLOSURE_SAMPLES}, {MAX_CLOSURE_SAMPLES}]."
        )))
}

pub fn alternatives() -> ObjectBuilder {
    integer()
        .schema_type(or_null(Type::Integer))
        .minimum(Some(0))
        .maximum(Some(MAX_ALTERNATIVES))
        .default(Some(json!(0)))
        .description(Some(format!(
            "How many next-best confident choices to add to the answer, in [0, {MAX_ALTERNATIVES}]: what a pilot falls \
             back on when its own safety check vetoes the choice."
        )))
}

pub fn batch_states() -> ArrayBuilder {
    ArrayBuilder::new()
        .items(reference::<crate::app::input::StateInput>())
        .min_items(Some(1))
        .max_items(Some(MAX_BATCH_LOOKUPS))
        .description(Some(format!(
            "The states, answered in order: 1 to {MAX_BATCH_LOOKUPS}."
        )))
}

pub fn reward() -> ObjectBuilder {
    number()
        .minimum(Some(PUNISHMENT))
        .maximum(Some(BEST))
        .description(Some(format!(
            "The reward, in [{PUNISHMENT}, {BEST}] (the range of eq 10)."
        )))
}

pub fn course_name_or_null() -> ObjectBuilder {
    let mut names: Vec<serde_json::Value> = course_names().into_iter().map(|n| json!(n)).collect();
    names.push(serde_json::Value::Null);
    ObjectBuilder::new()
        .schema_type(or_null(Type::String))
        .enum_values(Some(names))
        .description(Some("A built-in course."))
}

/// A number that is either 0 (meaning the default) or at least `min`, or null.
fn zero_or_at_least(min: f64, description: &str) -> AnyOfBuilder {
    AnyOfBuilder::new()
        .item(ObjectBuilder::new().schema_type(Type::Null))
        .item(number().enum_values(Some([0])))
        .item(number().minimum(Some(min)))
        .description(Some(description))
}

pub fn sample_interval() -> AnyOfBuilder {
    zero_or_at_least(
        0.001,
        "Trajectory sample spacing (s): at least 0.001, and giving at most 100,000 samples over the trajectory; \
         absent, null or 0 means 0.1.",
    )
}

pub fn grid_resolution() -> AnyOfBuilder {
    zero_or_at_least(
        0.02,
        "Occupancy-grid voxel size (m): at least 0.02, and the bounds at it make at most 20,000,000 voxels; absent, \
         null or 0 means 0.1.",
    )
}

pub fn page_size() -> ObjectBuilder {
    integer()
        .minimum(Some(0))
        .maximum(Some(crate::app::input::MAX_PAGE_SIZE))
        .default(Some(json!(0)))
}

/// A page token as the server gives them out (a positive decimal id), or
/// empty for the first page: exactly what the server takes back.
pub fn page_token() -> ObjectBuilder {
    ObjectBuilder::new()
        .schema_type(Type::String)
        .pattern(Some(r"^(\+?0*[1-9][0-9]{0,17})?$"))
        .default(Some(json!("")))
}

pub fn job_state_filter() -> ObjectBuilder {
    let mut states: Vec<&str> = vec![""];
    states.extend(crate::model::JobState::ALL.iter().map(|s| s.as_str()));
    ObjectBuilder::new()
        .schema_type(Type::String)
        .enum_values(Some(states))
        .default(Some(json!("")))
}

pub fn readiness_status() -> ObjectBuilder {
    ObjectBuilder::new()
        .schema_type(Type::String)
        .enum_values(Some(["ready", "unavailable"]))
}
