//! Bad input on every endpoint of both transports: gRPC INVALID_ARGUMENT
//! (message and `swoop-field` metadata naming the field) or NOT_FOUND; REST
//! 400 / 404 with `{"error": {"code", "message", "field"?}}`. Never a 5xx,
//! never a panic, and nothing written by a rejected request.

use crate::library::handmade_library;
use crate::support::*;
use serde_json::{json, Value};
use std::fmt::Debug;
use swoop_proto::v1 as pb;
use tonic::Code;

/// An INVALID_ARGUMENT naming `field` in its message and its metadata.
fn invalid<T: Debug>(r: Result<tonic::Response<T>, tonic::Status>, field: &str, what: &str) {
    let s = match r {
        Ok(v) => panic!("{what}: accepted: {:?}", v.into_inner()),
        Err(s) => s,
    };
    assert_eq!(s.code(), Code::InvalidArgument, "{what}: {s:?}");
    assert!(
        s.message().starts_with(&format!("{field}: ")) && s.message().len() > field.len() + 2,
        "{what}: the message must name `{field}`: {:?}",
        s.message()
    );
    let meta = s.metadata().get("swoop-field").map(|v| v.to_str().unwrap().to_string());
    assert_eq!(meta.as_deref(), Some(field), "{what}: swoop-field metadata");
}

fn not_found<T: Debug>(r: Result<tonic::Response<T>, tonic::Status>, what: &str) {
    let s = match r {
        Ok(v) => panic!("{what}: accepted: {:?}", v.into_inner()),
        Err(s) => s,
    };
    assert_eq!(s.code(), Code::NotFound, "{what}: {s:?}");
    assert!(s.message().contains("not found"), "{what}: {:?}", s.message());
}

fn state(speed: f64, shape: &[[f64; 3]]) -> pb::ManeuverState {
    pb::ManeuverState {
        entry_speed_mps: speed,
        shape_m: shape
            .iter()
            .map(|p| pb::Vec3 {
                x: p[0],
                y: p[1],
                z: p[2],
            })
            .collect(),
    }
}

const SHAPE: [[f64; 3]; 5] = [
    [0.0, 0.0, 0.0],
    [0.5, 0.0, 0.0],
    [1.0, 0.2, 0.0],
    [1.2, 0.7, 0.0],
    [1.2, 1.2, 0.0],
];

fn good_state() -> pb::ManeuverState {
    state(2.0, &SHAPE)
}

fn lookup(s: pb::ManeuverState, closure: Option<pb::Closure>) -> pb::LookupRequest {
    pb::LookupRequest {
        state: Some(s),
        closure,
        alternatives: 0,
    }
}

fn shape_with(i: usize, axis: usize, v: f64) -> Vec<[f64; 3]> {
    let mut s = SHAPE.to_vec();
    s[i][axis] = v;
    s
}

/// A library file with one thing broken by `edit`.
fn broken_file(edit: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(&handmade_library().to_json()).unwrap();
    edit(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

fn broken_files() -> Vec<(&'static str, String)> {
    vec![
        ("not JSON", "this is not a library".to_string()),
        ("empty", String::new()),
        ("an array", "[]".to_string()),
        ("wrong format", broken_file(|v| v["format"] = json!("zip"))),
        ("version 2", broken_file(|v| v["version"] = json!(2))),
        (
            "no maneuvers",
            broken_file(|v| drop(v.as_object_mut().unwrap().remove("maneuvers"))),
        ),
        (
            "4 shape points",
            broken_file(|v| drop(v["maneuvers"][2]["state"]["shape_m"].as_array_mut().unwrap().pop())),
        ),
        (
            "a string speed",
            broken_file(|v| v["maneuvers"][1]["state"]["entry_speed_mps"] = json!("fast")),
        ),
        (
            "a too long primitive",
            broken_file(|v| v["maneuvers"][0]["actions"][1]["primitive"]["duration_s"] = json!(60.0)),
        ),
        (
            "a 4-value profile",
            broken_file(|v| v["maneuvers"][0]["actions"][0]["primitive"]["roll_rad"] = json!([0.1, 0.2, 0.3, 0.4])),
        ),
        (
            "a tilt beyond eq 9",
            broken_file(|v| v["maneuvers"][2]["actions"][0]["primitive"]["pitch_rad"] = json!([0.0, 3.0])),
        ),
        (
            "negative visits",
            broken_file(|v| v["maneuvers"][0]["actions"][0]["visits"] = json!(-1)),
        ),
    ]
}

/// No 5xx and no INTERNAL / UNKNOWN in everything the server counted.
async fn assert_no_server_errors(server: &Server) {
    let (status, metrics) = server.get_text("/metrics").await;
    assert_eq!(status, StatusCode::OK);
    for line in metrics.lines().filter(|l| l.starts_with("swoop_requests_total{")) {
        for bad in [
            "status=\"5",
            "status=\"INTERNAL\"",
            "status=\"UNKNOWN\"",
            "status=\"UNAVAILABLE\"",
        ] {
            assert!(!line.contains(bad), "a server error was answered: {line}");
        }
    }
    server.assert_healthy().await;
}

#[tokio::test]
async fn bad_input_over_grpc() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let mut lib = server.library();
    let mut training = server.training();
    let mut planner = server.planner();

    // ---- Lookup / BatchLookup ----
    let r = lib.lookup(pb::LookupRequest::default()).await;
    invalid(r, "state", "Lookup without a state");
    for (field, s) in [
        ("state.entry_speed_mps", state(f64::NAN, &SHAPE)),
        ("state.entry_speed_mps", state(f64::INFINITY, &SHAPE)),
        ("state.entry_speed_mps", state(-1.0, &SHAPE)),
        ("state.shape_m", state(2.0, &SHAPE[..4])),
        ("state.shape_m", state(2.0, &[])),
        ("state.shape_m", state(2.0, &[SHAPE, SHAPE].concat())),
        ("state.shape_m[2].y", state(2.0, &shape_with(2, 1, f64::NAN))),
        ("state.shape_m[4].z", state(2.0, &shape_with(4, 2, f64::NEG_INFINITY))),
        ("state.shape_m[0].x", state(2.0, &shape_with(0, 0, f64::INFINITY))),
    ] {
        let r = lib.lookup(lookup(s.clone(), None)).await;
        invalid(r, field, &format!("Lookup {s:?}"));
    }
    let closures = [
        (
            "closure.samples",
            pb::Closure {
                samples: Some(1),
                ..Default::default()
            },
        ),
        (
            "closure.samples",
            pb::Closure {
                samples: Some(1_000_000),
                ..Default::default()
            },
        ),
        (
            "closure.epsilon_u_mps",
            pb::Closure {
                epsilon_u_mps: Some(f64::NAN),
                ..Default::default()
            },
        ),
        (
            "closure.epsilon_u_mps",
            pb::Closure {
                epsilon_u_mps: Some(-0.1),
                ..Default::default()
            },
        ),
        (
            "closure.epsilon_lambda_m",
            pb::Closure {
                epsilon_lambda_m: Some(f64::INFINITY),
                ..Default::default()
            },
        ),
    ];
    for (field, c) in &closures {
        let r = lib.lookup(lookup(good_state(), Some(*c))).await;
        invalid(r, field, &format!("Lookup with {c:?}"));
    }
    let mut too_many = lookup(good_state(), None);
    too_many.alternatives = 9;
    invalid(lib.lookup(too_many).await, "alternatives", "Lookup with 9 alternatives");
    let r = lib.batch_lookup(pb::BatchLookupRequest::default()).await;
    invalid(r, "states", "BatchLookup of nothing");
    let r = lib
        .batch_lookup(pb::BatchLookupRequest {
            states: vec![good_state(), good_state(), state(2.0, &SHAPE[..4])],
            closure: None,
        })
        .await;
    invalid(r, "states[2].shape_m", "BatchLookup with a bad third state");
    let r = lib
        .batch_lookup(pb::BatchLookupRequest {
            states: vec![state(f64::NAN, &SHAPE)],
            closure: None,
        })
        .await;
    invalid(r, "states[0].entry_speed_mps", "BatchLookup with NaN");
    let r = lib
        .batch_lookup(pb::BatchLookupRequest {
            states: vec![good_state()],
            closure: Some(closures[0].1),
        })
        .await;
    invalid(r, "closure.samples", "BatchLookup with a bad closure");
    let r = lib
        .batch_lookup(pb::BatchLookupRequest {
            states: vec![good_state(); 10_001],
            closure: None,
        })
        .await;
    invalid(r, "states", "BatchLookup of 10001 states");

    // ---- maneuvers and primitives ----
    not_found(
        lib.get_maneuver(pb::GetManeuverRequest { id: 999_999 }).await,
        "GetManeuver 999999",
    );
    invalid(
        lib.get_maneuver(pb::GetManeuverRequest { id: 0 }).await,
        "id",
        "GetManeuver 0",
    );
    invalid(
        lib.get_maneuver(pb::GetManeuverRequest { id: -7 }).await,
        "id",
        "GetManeuver -7",
    );
    not_found(
        lib.get_primitive(pb::GetPrimitiveRequest { id: 999_999 }).await,
        "GetPrimitive 999999",
    );
    invalid(
        lib.get_primitive(pb::GetPrimitiveRequest { id: 0 }).await,
        "id",
        "GetPrimitive 0",
    );
    let list = |f: fn(&mut pb::ListManeuversRequest)| {
        let mut r = pb::ListManeuversRequest::default();
        f(&mut r);
        r
    };
    for (field, req) in [
        ("page_size", list(|r| r.page_size = 5000)),
        ("page_token", list(|r| r.page_token = "abc".into())),
        ("page_token", list(|r| r.page_token = "-3".into())),
        ("job_id", list(|r| r.job_id = Some(0))),
        (
            "entry_speed_mps",
            list(|r| {
                r.entry_speed_mps = Some(pb::Range {
                    min: Some(5.0),
                    max: Some(1.0),
                })
            }),
        ),
        (
            "turn_angle_deg.min",
            list(|r| {
                r.turn_angle_deg = Some(pb::Range {
                    min: Some(f64::NAN),
                    max: None,
                })
            }),
        ),
        (
            "altitude_change_m.max",
            list(|r| {
                r.altitude_change_m = Some(pb::Range {
                    min: None,
                    max: Some(f64::INFINITY),
                })
            }),
        ),
    ] {
        let what = format!("ListManeuvers {req:?}");
        invalid(lib.list_maneuvers(req).await, field, &what);
    }
    let r = lib
        .list_primitives(pb::ListPrimitivesRequest {
            maneuver_id: Some(999_999),
            ..Default::default()
        })
        .await;
    not_found(r, "ListPrimitives of maneuver 999999");
    for (field, req) in [
        (
            "page_size",
            pb::ListPrimitivesRequest {
                page_size: 5000,
                ..Default::default()
            },
        ),
        (
            "maneuver_id",
            pb::ListPrimitivesRequest {
                maneuver_id: Some(-1),
                ..Default::default()
            },
        ),
        (
            "q.max",
            pb::ListPrimitivesRequest {
                q: Some(pb::Range {
                    min: None,
                    max: Some(f64::NAN),
                }),
                ..Default::default()
            },
        ),
        (
            "q",
            pb::ListPrimitivesRequest {
                q: Some(pb::Range {
                    min: Some(1.0),
                    max: Some(-1.0),
                }),
                ..Default::default()
            },
        ),
    ] {
        let what = format!("ListPrimitives {req:?}");
        invalid(lib.list_primitives(req).await, field, &what);
    }

    // ---- outcomes ----
    for (field, id, reward) in [
        ("reward", 1, 1e9),
        ("reward", 1, -1000.0),
        ("reward", 1, f64::NAN),
        ("reward", 1, f64::INFINITY),
        ("primitive_id", 0, 1.0),
        ("primitive_id", -1, 1.0),
    ] {
        let r = lib
            .report_outcome(pb::ReportOutcomeRequest {
                primitive_id: id,
                reward,
                ..Default::default()
            })
            .await;
        invalid(r, field, &format!("ReportOutcome {id} {reward}"));
    }
    let r = lib
        .report_outcome(pb::ReportOutcomeRequest {
            primitive_id: 999_999,
            reward: 1.0,
            ..Default::default()
        })
        .await;
    not_found(r, "ReportOutcome of primitive 999999");
    let key = |vehicle: &str, flight: &str| pb::OutcomeKey {
        vehicle_id: vehicle.into(),
        flight_id: flight.into(),
        turn: 1,
    };
    let measure = |time_s: f64, mean: f64, goal: f64| pb::OutcomeMeasure {
        time_s,
        mean_deviation_m: mean,
        goal_deviation_m: goal,
        crashed: false,
    };
    let long = "v".repeat(65);
    for (field, reward, m, k) in [
        ("key.vehicle_id", 1.0, None, Some(key("", "f"))),
        ("key.vehicle_id", 1.0, None, Some(key(&long, "f"))),
        ("key.flight_id", 1.0, None, Some(key("v", "a flight"))),
        ("key.flight_id", 1.0, None, Some(key("v", "ünïcode"))),
        ("measure.time_s", 1.0, Some(measure(0.0, 0.01, 0.01)), None),
        ("measure.time_s", 1.0, Some(measure(f64::NAN, 0.01, 0.01)), None),
        ("measure.mean_deviation_m", 1.0, Some(measure(1.0, -0.01, 0.01)), None),
        ("measure.goal_deviation_m", 1.0, Some(measure(1.0, 0.01, 1e6)), None),
        ("reward", 9.0, Some(measure(1.0, 0.01, 0.01)), Some(key("v", "f"))),
    ] {
        let r = lib
            .report_outcome(pb::ReportOutcomeRequest {
                primitive_id: 1,
                reward,
                measure: m,
                key: k,
            })
            .await;
        invalid(r, field, &format!("ReportOutcome with a bad {field}"));
    }

    // ---- import: a malformed file lands nothing ----
    for (what, file) in broken_files() {
        for replace in [false, true] {
            let r = lib
                .import_library(pb::ImportLibraryRequest {
                    library_json: file.clone(),
                    replace,
                })
                .await;
            invalid(r, "library_json", &format!("ImportLibrary of {what}"));
        }
    }
    let s = stats(&server).await;
    assert_eq!((s.maneuvers, s.primitives, s.index_maneuvers), (0, 0, 0));
    // With a library stored, a rejected replace keeps it.
    let good = handmade_library().to_json();
    lib.import_library(pb::ImportLibraryRequest {
        library_json: good.clone(),
        replace: false,
    })
    .await
    .expect("a good import");
    let bad = broken_files().pop().unwrap().1;
    let r = lib
        .import_library(pb::ImportLibraryRequest {
            library_json: bad,
            replace: true,
        })
        .await;
    invalid(r, "library_json", "a bad replacing import");
    assert_eq!(export(&server).await, good);

    // ---- plans ----
    let maze = || pb::PlanRequest {
        world: Some(pb::plan_request::World::Course("maze".into())),
        ..Default::default()
    };
    let room = |bounds: Option<pb::BoundingBox>| pb::World {
        bounds,
        ..Default::default()
    };
    let bb = |min: [f64; 3], max: [f64; 3]| pb::BoundingBox {
        min_m: Some(pb::Vec3 {
            x: min[0],
            y: min[1],
            z: min[2],
        }),
        max_m: Some(pb::Vec3 {
            x: max[0],
            y: max[1],
            z: max[2],
        }),
    };
    let p = |x: f64, y: f64, z: f64| Some(pb::Vec3 { x, y, z });
    let inline = |world: pb::World, start, goal| pb::PlanRequest {
        world: Some(pb::plan_request::World::Obstacles(world)),
        start_m: start,
        goal_m: goal,
        ..Default::default()
    };
    let plans: Vec<(&str, pb::PlanRequest)> = vec![
        ("course", pb::PlanRequest::default()),
        (
            "course",
            pb::PlanRequest {
                world: Some(pb::plan_request::World::Course("moon".into())),
                ..Default::default()
            },
        ),
        (
            "speed_scale",
            pb::PlanRequest {
                speed_scale: Some(f64::NAN),
                ..maze()
            },
        ),
        (
            "speed_scale",
            pb::PlanRequest {
                speed_scale: Some(0.0),
                ..maze()
            },
        ),
        (
            "speed_scale",
            pb::PlanRequest {
                speed_scale: Some(1e6),
                ..maze()
            },
        ),
        (
            "sample_interval_s",
            pb::PlanRequest {
                sample_interval_s: -1.0,
                ..maze()
            },
        ),
        (
            "sample_interval_s",
            pb::PlanRequest {
                sample_interval_s: f64::NAN,
                ..maze()
            },
        ),
        (
            "sample_interval_s",
            pb::PlanRequest {
                sample_interval_s: 1e-4,
                ..maze()
            },
        ),
        (
            "start_m.y",
            pb::PlanRequest {
                start_m: p(1.0, f64::NAN, 1.0),
                ..maze()
            },
        ),
        (
            "goal_m.z",
            pb::PlanRequest {
                goal_m: p(1.0, 1.0, f64::INFINITY),
                ..maze()
            },
        ),
        (
            "start_m",
            pb::PlanRequest {
                start_m: p(100.0, 2.0, 1.0),
                ..maze()
            },
        ),
        (
            "closure.samples",
            pb::PlanRequest {
                closure: Some(closures[0].1),
                ..maze()
            },
        ),
        (
            "obstacles.bounds",
            inline(room(None), p(1.0, 1.0, 1.0), p(2.0, 2.0, 1.0)),
        ),
        (
            "start_m",
            inline(room(Some(bb([0.0; 3], [5.0, 5.0, 3.0]))), None, p(2.0, 2.0, 1.0)),
        ),
        (
            "goal_m",
            inline(room(Some(bb([0.0; 3], [5.0, 5.0, 3.0]))), p(1.0, 1.0, 1.0), None),
        ),
        (
            "obstacles.bounds.max_m.x",
            inline(
                room(Some(bb([0.0; 3], [f64::NAN, 5.0, 3.0]))),
                p(1.0, 1.0, 1.0),
                p(2.0, 2.0, 1.0),
            ),
        ),
        (
            "obstacles.bounds.min_m.x",
            inline(
                room(Some(pb::BoundingBox {
                    min_m: None,
                    max_m: p(5.0, 5.0, 3.0),
                })),
                p(1.0, 1.0, 1.0),
                p(2.0, 2.0, 1.0),
            ),
        ),
        (
            "obstacles.bounds",
            inline(
                room(Some(bb([5.0, 5.0, 3.0], [0.0; 3]))),
                p(1.0, 1.0, 1.0),
                p(2.0, 2.0, 1.0),
            ),
        ),
        (
            "obstacles.grid_resolution_m",
            inline(
                pb::World {
                    grid_resolution_m: 0.001,
                    ..room(Some(bb([0.0; 3], [5.0, 5.0, 3.0])))
                },
                p(1.0, 1.0, 1.0),
                p(2.0, 2.0, 1.0),
            ),
        ),
        (
            "obstacles.grid_resolution_m",
            inline(
                pb::World {
                    grid_resolution_m: 0.02,
                    ..room(Some(bb([0.0; 3], [500.0, 500.0, 300.0])))
                },
                p(1.0, 1.0, 1.0),
                p(2.0, 2.0, 1.0),
            ),
        ),
        (
            "obstacles.obstacles[1].min_m.z",
            inline(
                pb::World {
                    obstacles: vec![
                        bb([2.0, 2.0, 0.0], [3.0, 3.0, 1.0]),
                        bb([1.0, 1.0, f64::NAN], [2.0, 2.0, 1.0]),
                    ],
                    ..room(Some(bb([0.0; 3], [5.0, 5.0, 3.0])))
                },
                p(1.0, 1.0, 1.0),
                p(4.0, 4.0, 1.0),
            ),
        ),
        (
            "obstacles.gates_m[0].x",
            inline(
                pb::World {
                    gates_m: vec![pb::Vec3 {
                        x: f64::NAN,
                        y: 1.0,
                        z: 1.0,
                    }],
                    ..room(Some(bb([0.0; 3], [5.0, 5.0, 3.0])))
                },
                p(1.0, 1.0, 1.0),
                p(4.0, 4.0, 1.0),
            ),
        ),
    ];
    for (field, req) in plans {
        let what = format!("Plan {req:?}");
        invalid(planner.plan(req).await, field, &what);
    }

    // ---- training ----
    let spec = |f: fn(&mut pb::JobSpec)| {
        let mut s = course_spec("lab", 10, 0);
        f(&mut s);
        pb::SubmitJobRequest { spec: Some(s) }
    };
    for (field, req) in [
        ("spec", pb::SubmitJobRequest { spec: None }),
        ("spec", spec(|s| s.target = None)),
        (
            "spec.course",
            spec(|s| s.target = Some(pb::job_spec::Target::Course("moon".into()))),
        ),
        (
            "spec.catalog",
            spec(|s| s.target = Some(pb::job_spec::Target::Catalog("huge".into()))),
        ),
        ("spec.iterations", spec(|s| s.iterations = Some(0))),
        ("spec.iterations", spec(|s| s.iterations = Some(100_001))),
        ("spec.epsilon", spec(|s| s.epsilon = Some(2.0))),
        ("spec.epsilon", spec(|s| s.epsilon = Some(-0.5))),
        ("spec.epsilon", spec(|s| s.epsilon = Some(f64::NAN))),
        ("spec.passes", spec(|s| s.passes = Some(0))),
        ("spec.passes", spec(|s| s.passes = Some(11))),
        (
            "spec.passes",
            spec(|s| {
                s.target = Some(pb::job_spec::Target::Catalog("standard".into()));
                s.passes = Some(2)
            }),
        ),
    ] {
        let what = format!("SubmitJob {req:?}");
        invalid(training.submit_job(req).await, field, &what);
    }
    not_found(
        training.get_job(pb::GetJobRequest { id: 999_999 }).await,
        "GetJob 999999",
    );
    invalid(training.get_job(pb::GetJobRequest { id: 0 }).await, "id", "GetJob 0");
    not_found(
        training.cancel_job(pb::CancelJobRequest { id: 999_999 }).await,
        "CancelJob 999999",
    );
    invalid(
        training.cancel_job(pb::CancelJobRequest { id: -1 }).await,
        "id",
        "CancelJob -1",
    );
    not_found(
        training.watch_job(pb::WatchJobRequest { id: 999_999 }).await,
        "WatchJob 999999",
    );
    invalid(
        training.watch_job(pb::WatchJobRequest { id: 0 }).await,
        "id",
        "WatchJob 0",
    );
    for (field, req) in [
        (
            "state",
            pb::ListJobsRequest {
                state: 99,
                ..Default::default()
            },
        ),
        (
            "page_size",
            pb::ListJobsRequest {
                page_size: 5000,
                ..Default::default()
            },
        ),
        (
            "page_token",
            pb::ListJobsRequest {
                page_token: "next".into(),
                ..Default::default()
            },
        ),
    ] {
        let what = format!("ListJobs {req:?}");
        invalid(training.list_jobs(req).await, field, &what);
    }
    let jobs = training
        .list_jobs(pb::ListJobsRequest::default())
        .await
        .expect("ListJobs")
        .into_inner();
    assert!(jobs.jobs.is_empty(), "a rejected job was stored: {jobs:?}");

    assert_no_server_errors(&server).await;
}

/// One REST case: the answer's status, error code and field.
async fn rest_case(
    server: &Server,
    method: reqwest::Method,
    path: &str,
    body: Option<&str>,
    status: StatusCode,
    field: Option<&str>,
) {
    let what = format!("{method} {path} {}", body.unwrap_or(""));
    let (got, text) = server.send(method, path, body.map(str::to_string)).await;
    assert_eq!(got, status, "{what}: {text}");
    let v: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{what}: not JSON ({e}): {text}"));
    let error = v["error"]
        .as_object()
        .unwrap_or_else(|| panic!("{what}: no error object: {v}"));
    let code = if status == StatusCode::NOT_FOUND {
        "NOT_FOUND"
    } else {
        "INVALID_ARGUMENT"
    };
    assert_eq!(error.get("code"), Some(&json!(code)), "{what}: {v}");
    let message = error.get("message").and_then(Value::as_str).unwrap_or("");
    assert!(!message.is_empty(), "{what}: no message: {v}");
    assert_eq!(error.get("field").and_then(Value::as_str), field, "{what}: {v}");
    if let Some(field) = field {
        assert!(message.starts_with(&format!("{field}: ")), "{what}: {message}");
    }
}

#[tokio::test]
async fn bad_input_over_rest() {
    use reqwest::Method;
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let bad = StatusCode::BAD_REQUEST;
    let missing = StatusCode::NOT_FOUND;
    let shape = serde_json::to_string(&SHAPE).unwrap();
    let with_state = |state: &str| format!("{{\"state\": {state}}}");
    let st = |speed: &str, shape: &str| format!("{{\"entry_speed_mps\": {speed}, \"shape_m\": {shape}}}");

    // ---- lookups ----
    let lookups: Vec<(String, Option<&str>)> = vec![
        ("{}".into(), Some("state")),
        (String::new(), Some("state")),
        ("{\"state\": null}".into(), Some("state")),
        ("not json".into(), Some("body")),
        ("[1, 2]".into(), Some("[0]")),
        ("{".into(), Some("body")),
        ("{\"state\": {\"entry_speed_mps\": 1".into(), Some("state")),
        (
            with_state(&format!("{{\"shape_m\": {shape}}}")),
            Some("state.entry_speed_mps"),
        ),
        (with_state("{\"entry_speed_mps\": 1}"), Some("state.shape_m")),
        (with_state(&st("\"fast\"", &shape)), Some("state.entry_speed_mps")),
        (with_state(&st("-1", &shape)), Some("state.entry_speed_mps")),
        (with_state(&st("1e999", &shape)), Some("state.entry_speed_mps")),
        (with_state(&st("100.5", &shape)), Some("state.entry_speed_mps")),
        (
            with_state(&st("1", "[[0,0,0],[1e308,0,0],[1,0.2,0],[1.2,0.7,0],[1.2,1.2,0]]")),
            Some("state.shape_m[1].x"),
        ),
        (with_state(&st("null", &shape)), Some("state.entry_speed_mps")),
        (
            with_state(&st("1", &serde_json::to_string(&SHAPE[..4]).unwrap())),
            Some("state.shape_m"),
        ),
        (with_state(&st("1", "[]")), Some("state.shape_m")),
        (with_state(&st("1", "\"round\"")), Some("state.shape_m")),
        (
            with_state(&st("1", "[[0,0,0],[0.5,0],[1,0.2,0],[1.2,0.7,0],[1.2,1.2,0]]")),
            Some("state.shape_m[1]"),
        ),
        (
            with_state(&st("1", "[[0,0,0],[0.5,0,0],[1,\"y\",0],[1.2,0.7,0],[1.2,1.2,0]]")),
            Some("state.shape_m[2][1]"),
        ),
        (
            format!("{{\"state\": {}, \"color\": 1}}", st("1", &shape)),
            Some("color"),
        ),
        (
            with_state(&format!("{{\"entry_speed_mps\": 1, \"shape_m\": {shape}, \"yaw\": 0}}")),
            Some("state.yaw"),
        ),
        (
            format!("{{\"state\": {}, \"closure\": {{\"samples\": 1}}}}", st("1", &shape)),
            Some("closure.samples"),
        ),
        (
            format!("{{\"state\": {}, \"closure\": {{\"samples\": -1}}}}", st("1", &shape)),
            Some("closure.samples"),
        ),
        (
            format!(
                "{{\"state\": {}, \"closure\": {{\"epsilon_u_mps\": -1}}}}",
                st("1", &shape)
            ),
            Some("closure.epsilon_u_mps"),
        ),
        (
            format!(
                "{{\"state\": {}, \"closure\": {{\"epsilon_lambda_m\": \"wide\"}}}}",
                st("1", &shape)
            ),
            Some("closure.epsilon_lambda_m"),
        ),
        (
            format!(
                "{{\"state\": {}, \"closure\": {{\"require_speedup\": 1}}}}",
                st("1", &shape)
            ),
            Some("closure.require_speedup"),
        ),
        (
            format!("{{\"state\": {}, \"closure\": {{\"epsilon\": 1}}}}", st("1", &shape)),
            Some("closure.epsilon"),
        ),
        (
            format!("{{\"state\": {}, \"alternatives\": 9}}", st("1", &shape)),
            Some("alternatives"),
        ),
        (
            format!("{{\"state\": {}, \"alternatives\": -1}}", st("1", &shape)),
            Some("alternatives"),
        ),
    ];
    for (body, field) in &lookups {
        rest_case(&server, Method::POST, "/v1/lookup", Some(body), bad, *field).await;
    }
    let good = st("1", &shape);
    for (body, field) in [
        ("{}".to_string(), "states"),
        ("{\"states\": []}".to_string(), "states"),
        ("{\"states\": {}}".to_string(), "states"),
        (
            format!("{{\"states\": [{good}, {}]}}", st("-2", &shape)),
            "states[1].entry_speed_mps",
        ),
        (
            format!("{{\"states\": [{good}], \"closure\": {{\"samples\": 0}}}}"),
            "closure.samples",
        ),
        (format!("{{\"state\": {good}}}"), "state"),
    ] {
        rest_case(&server, Method::POST, "/v1/lookup/batch", Some(&body), bad, Some(field)).await;
    }

    // ---- maneuvers, primitives, stats ----
    let gets: Vec<(&str, StatusCode, Option<&str>)> = vec![
        ("/v1/maneuvers?page_size=5000", bad, Some("page_size")),
        ("/v1/maneuvers?page_size=-1", bad, Some("page_size")),
        ("/v1/maneuvers?page_size=abc", bad, Some("page_size")),
        ("/v1/maneuvers?page_token=abc", bad, Some("page_token")),
        ("/v1/maneuvers?bogus=1", bad, Some("bogus")),
        ("/v1/maneuvers?job_id=0", bad, Some("job_id")),
        ("/v1/maneuvers?job_id=abc", bad, Some("job_id")),
        (
            "/v1/maneuvers?min_entry_speed_mps=fast",
            bad,
            Some("min_entry_speed_mps"),
        ),
        (
            "/v1/maneuvers?min_entry_speed_mps=5&max_entry_speed_mps=1",
            bad,
            Some("min_entry_speed_mps"),
        ),
        ("/v1/maneuvers?min_turn_angle_deg=NaN", bad, Some("min_turn_angle_deg")),
        (
            "/v1/maneuvers?max_altitude_change_m=inf",
            bad,
            Some("max_altitude_change_m"),
        ),
        ("/v1/maneuvers/abc", bad, Some("id")),
        ("/v1/maneuvers/1.5", bad, Some("id")),
        ("/v1/maneuvers/99999999999999999999", bad, Some("id")),
        ("/v1/maneuvers/0", bad, Some("id")),
        ("/v1/maneuvers/-3", bad, Some("id")),
        ("/v1/maneuvers/999999", missing, None),
        ("/v1/primitives?page_size=5000", bad, Some("page_size")),
        ("/v1/primitives?maneuver_id=abc", bad, Some("maneuver_id")),
        ("/v1/primitives?maneuver_id=0", bad, Some("maneuver_id")),
        ("/v1/primitives?maneuver_id=999999", missing, None),
        ("/v1/primitives?min_q=1&max_q=0", bad, Some("min_q")),
        ("/v1/primitives?max_q=NaN", bad, Some("max_q")),
        ("/v1/primitives?q=1", bad, Some("q")),
        ("/v1/primitives/abc", bad, Some("id")),
        ("/v1/primitives/0", bad, Some("id")),
        ("/v1/primitives/999999", missing, None),
        ("/v1/jobs?state=bogus", bad, Some("state")),
        ("/v1/jobs?page_size=5000", bad, Some("page_size")),
        ("/v1/jobs?page_token=zz", bad, Some("page_token")),
        ("/v1/jobs?colour=red", bad, Some("colour")),
        ("/v1/jobs/999", missing, None),
        ("/v1/jobs/0", bad, Some("id")),
        ("/v1/jobs/abc", bad, Some("id")),
        ("/v1/jobs/999/events", missing, None),
        ("/v1/jobs/abc/events", bad, Some("id")),
        ("/v1/jobs/-1/events", bad, Some("id")),
        ("/v1/nothing", missing, None),
        ("/v1/maneuvers/1/primitives", missing, None),
    ];
    for (path, status, field) in gets {
        rest_case(&server, Method::GET, path, None, status, field).await;
    }
    for (path, status, field) in [
        ("/v1/jobs/999", missing, None),
        ("/v1/jobs/abc", bad, Some("id")),
        ("/v1/jobs/0", bad, Some("id")),
    ] {
        rest_case(&server, Method::DELETE, path, None, status, field).await;
    }

    // ---- outcomes ----
    for (body, status, field) in [
        ("{\"primitive_id\": 1, \"reward\": 1e9}", bad, Some("reward")),
        ("{\"primitive_id\": 1, \"reward\": -101}", bad, Some("reward")),
        ("{\"primitive_id\": 1, \"reward\": \"good\"}", bad, Some("reward")),
        ("{\"primitive_id\": 1}", bad, Some("reward")),
        ("{\"reward\": 1}", bad, Some("primitive_id")),
        ("{\"primitive_id\": \"one\", \"reward\": 1}", bad, Some("primitive_id")),
        ("{\"primitive_id\": 0, \"reward\": 1}", bad, Some("primitive_id")),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"weight\": 2}",
            bad,
            Some("weight"),
        ),
        ("{\"primitive_id\": 999999, \"reward\": 1}", missing, None),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"key\": {\"vehicle_id\": \"\", \"flight_id\": \"f\", \"turn\": 1}}",
            bad,
            Some("key.vehicle_id"),
        ),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"key\": {\"vehicle_id\": \"v\", \"flight_id\": \"f/1\", \"turn\": 1}}",
            bad,
            Some("key.flight_id"),
        ),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"key\": {\"vehicle_id\": \"v\", \"flight_id\": \"f\", \"turn\": -1}}",
            bad,
            Some("key.turn"),
        ),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"key\": {\"vehicle_id\": \"v\", \"flight_id\": \"f\"}}",
            bad,
            Some("key.turn"),
        ),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"measure\": {\"time_s\": 0, \"mean_deviation_m\": 0, \"goal_deviation_m\": 0}}",
            bad,
            Some("measure.time_s"),
        ),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"measure\": {\"time_s\": 1, \"mean_deviation_m\": -1, \"goal_deviation_m\": 0}}",
            bad,
            Some("measure.mean_deviation_m"),
        ),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"measure\": {\"time_s\": 1, \"mean_deviation_m\": 0.01}}",
            bad,
            Some("measure.goal_deviation_m"),
        ),
        (
            "{\"primitive_id\": 1, \"reward\": 1, \"measure\": {\"time_s\": 1, \"mean_deviation_m\": 0.01, \"goal_deviation_m\": 0.01}}",
            bad,
            Some("reward"),
        ),
    ] {
        rest_case(&server, Method::POST, "/v1/outcomes", Some(body), status, field).await;
    }

    // ---- plans ----
    let room = "{\"min_m\": [0, 0, 0], \"max_m\": [5, 5, 3]}";
    for (body, field) in [
        ("{}".to_string(), "course"),
        ("{\"course\": \"moon\"}".to_string(), "course"),
        ("{\"course\": 5}".to_string(), "course"),
        ("{\"course\": \"maze\", \"obstacles\": {}}".to_string(), "course"),
        ("{\"course\": \"maze\", \"speed_scale\": -1}".to_string(), "speed_scale"),
        ("{\"course\": \"maze\", \"speed_scale\": \"fast\"}".to_string(), "speed_scale"),
        ("{\"course\": \"maze\", \"sample_interval_s\": -0.5}".to_string(), "sample_interval_s"),
        ("{\"course\": \"maze\", \"sample_interval_s\": 0.0001}".to_string(), "sample_interval_s"),
        ("{\"course\": \"maze\", \"start_m\": [1, 2]}".to_string(), "start_m"),
        ("{\"course\": \"maze\", \"start_m\": [1, 2, 3, 4]}".to_string(), "start_m"),
        ("{\"course\": \"maze\", \"start_m\": [100, 2, 1]}".to_string(), "start_m"),
        ("{\"course\": \"maze\", \"goal_m\": [1, -2000, 1]}".to_string(), "goal_m.y"),
        ("{\"course\": \"maze\", \"colour\": 1}".to_string(), "colour"),
        (
            "{\"course\": \"maze\", \"closure\": {\"samples\": 1}}".to_string(),
            "closure.samples",
        ),
        (
            "{\"obstacles\": {\"obstacles\": []}, \"start_m\": [1, 1, 1], \"goal_m\": [2, 2, 2]}".to_string(),
            "obstacles.bounds",
        ),
        (
            format!("{{\"obstacles\": {{\"bounds\": {room}}}, \"goal_m\": [2, 2, 1]}}"),
            "start_m",
        ),
        (
            format!("{{\"obstacles\": {{\"bounds\": {room}}}, \"start_m\": [1, 1, 1]}}"),
            "goal_m",
        ),
        (
            "{\"obstacles\": {\"bounds\": {\"min_m\": [5, 5, 3], \"max_m\": [0, 0, 0]}}, \"start_m\": [1, 1, 1], \"goal_m\": [2, 2, 1]}"
                .to_string(),
            "obstacles.bounds",
        ),
        (
            "{\"obstacles\": {\"bounds\": {\"min_m\": [0, 0, 0]}}, \"start_m\": [1, 1, 1], \"goal_m\": [2, 2, 1]}"
                .to_string(),
            "obstacles.bounds.max_m",
        ),
        (
            format!(
                "{{\"obstacles\": {{\"bounds\": {room}, \"grid_resolution_m\": 0.001}}, \"start_m\": [1, 1, 1], \"goal_m\": [2, 2, 1]}}"
            ),
            "obstacles.grid_resolution_m",
        ),
        (
            format!(
                "{{\"obstacles\": {{\"bounds\": {room}, \"obstacles\": [{{\"min_m\": [1, 1], \"max_m\": [2, 2, 2]}}]}}, \"start_m\": [1, 1, 1], \"goal_m\": [2, 2, 1]}}"
            ),
            "obstacles.obstacles[0].min_m",
        ),
        (
            format!(
                "{{\"obstacles\": {{\"bounds\": {room}, \"walls\": []}}, \"start_m\": [1, 1, 1], \"goal_m\": [2, 2, 1]}}"
            ),
            "obstacles.walls",
        ),
    ] {
        rest_case(&server, Method::POST, "/v1/plans", Some(&body), bad, Some(field)).await;
    }

    // ---- jobs ----
    for (body, field) in [
        ("{}", "spec"),
        ("{\"spec\": {}}", "spec"),
        ("{\"spec\": \"lab\"}", "spec"),
        ("{\"spec\": {\"course\": \"moon\"}}", "spec.course"),
        ("{\"spec\": {\"course\": \"lab\", \"catalog\": \"standard\"}}", "spec"),
        ("{\"spec\": {\"catalog\": \"huge\"}}", "spec.catalog"),
        (
            "{\"spec\": {\"course\": \"lab\", \"iterations\": 0}}",
            "spec.iterations",
        ),
        (
            "{\"spec\": {\"course\": \"lab\", \"iterations\": -1}}",
            "spec.iterations",
        ),
        (
            "{\"spec\": {\"course\": \"lab\", \"iterations\": 1.5}}",
            "spec.iterations",
        ),
        (
            "{\"spec\": {\"course\": \"lab\", \"iterations\": 100001}}",
            "spec.iterations",
        ),
        ("{\"spec\": {\"course\": \"lab\", \"epsilon\": 2}}", "spec.epsilon"),
        ("{\"spec\": {\"course\": \"lab\", \"epsilon\": -0.1}}", "spec.epsilon"),
        ("{\"spec\": {\"course\": \"lab\", \"seed\": -1}}", "spec.seed"),
        ("{\"spec\": {\"course\": \"lab\", \"passes\": 0}}", "spec.passes"),
        ("{\"spec\": {\"catalog\": \"standard\", \"passes\": 2}}", "spec.passes"),
        ("{\"spec\": {\"course\": \"lab\", \"speed\": 2}}", "spec.speed"),
        ("{\"spec\": {\"course\": \"lab\"}, \"priority\": 1}", "priority"),
    ] {
        rest_case(&server, Method::POST, "/v1/jobs", Some(body), bad, Some(field)).await;
    }
    let (_, jobs) = server.get_json("/v1/jobs").await;
    assert_eq!(jobs["jobs"], json!([]), "a rejected job was stored");

    // ---- import ----
    for (what, file) in broken_files() {
        for path in ["/v1/library/import", "/v1/library/import?replace=true"] {
            let (status, v) = server.post_raw(path, file.clone()).await;
            assert_eq!(status, bad, "import of {what}: {v}");
            assert_eq!(v["error"]["code"], "INVALID_ARGUMENT", "{what}: {v}");
            assert_eq!(v["error"]["field"], "library_json", "{what}: {v}");
        }
    }
    let file = handmade_library().to_json();
    for (path, field) in [
        ("/v1/library/import?replace=maybe", "replace"),
        ("/v1/library/import?replace=1&replace=2", "replace"),
        ("/v1/library/import?bogus=1", "bogus"),
    ] {
        rest_case(&server, Method::POST, path, Some(&file), bad, Some(field)).await;
    }
    let (_, s) = server.get_json("/v1/stats").await;
    assert_eq!(
        (s["maneuvers"].as_u64(), s["primitives"].as_u64()),
        (Some(0), Some(0)),
        "{s}"
    );

    // A wrong method: 405 with the JSON error, never a 5xx.
    for (method, path) in [
        (Method::PUT, "/v1/lookup"),
        (Method::GET, "/v1/lookup"),
        (Method::DELETE, "/v1/maneuvers/1"),
        (Method::POST, "/v1/stats"),
    ] {
        let (status, text) = server.send(method.clone(), path, Some("{}".into())).await;
        assert_eq!(status, StatusCode::METHOD_NOT_ALLOWED, "{method} {path}: {text}");
        let v: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{method} {path}: {e}: {text}"));
        assert_eq!(v["error"]["code"], "METHOD_NOT_ALLOWED", "{v}");
    }

    assert_no_server_errors(&server).await;
}
