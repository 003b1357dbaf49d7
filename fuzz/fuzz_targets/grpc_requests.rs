//! Any bytes as a gRPC request body: the first byte picks one of the request
//! messages of `swoop.v1`, the rest is decoded with prost. A message that
//! decodes goes through the conversion the gRPC transport uses
//! (`grpc::convert`) and the application's validation (`app::input`, in the
//! order the `App` methods apply it). Nothing may panic, a rejection must be
//! an invalid-argument error naming a field, and accepted values are finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use prost::Message;
use swoop_core::library::Library;
use swoop_proto::v1 as pb;
use swoop_server::app::input::{self, id, page, required, ClosureInput, JobSpecInput, StateInput};
use swoop_server::app::{world_course, AppError, AppResult};
use swoop_server::grpc::convert::*;
use swoop_server::model::JobState;

/// A rejection must name the field at fault; an acceptance is returned.
fn checked<T>(r: AppResult<T>) -> Option<T> {
    match r {
        Ok(v) => Some(v),
        Err(AppError::InvalidArgument { field, .. }) => {
            assert!(!field.is_empty(), "an invalid argument names no field");
            None
        }
        Err(other) => panic!("validation answered {other:?}, not an invalid argument"),
    }
}

fn state(s: &StateInput, field: &str) {
    if let Some(s) = checked(s.parse(field)) {
        assert!(s.is_finite() && s.entry_speed_mps >= 0.0, "{s:?}");
    }
}

fn closure(c: Option<&pb::Closure>) {
    if let Some(c) = checked(ClosureInput::parse(c.map(closure_in).as_ref(), "closure")) {
        assert!(c.epsilon_u_mps.is_finite() && c.epsilon_lambda_m.is_finite(), "{c:?}");
    }
}

fn range(r: Option<&pb::Range>, field: &str) {
    if let Some(r) = checked(range_in(r).parse(field)) {
        assert!(r.min.is_none_or(f64::is_finite) && r.max.is_none_or(f64::is_finite));
    }
}

fn page_of(size: u32, token: &str) {
    if let Some((size, after)) = checked(page(size, token)) {
        assert!((1..=input::MAX_PAGE_SIZE).contains(&size) && after.is_none_or(|a| a > 0));
    }
}

fn job_spec(spec: Option<&pb::JobSpec>) {
    let spec: Option<JobSpecInput> = spec.map(job_spec_in);
    if let Some(s) = checked(required("spec", spec.as_ref()).and_then(|s| s.parse("spec"))) {
        assert!(s.epsilon.is_finite() && s.iterations >= 1 && s.passes >= 1, "{s:?}");
    }
}

fn plan(r: &pb::PlanRequest) {
    closure(r.closure.as_ref());
    let start = checked(
        r.start_m
            .as_ref()
            .map(|p| input::vec3("start_m", vec3_in(p)))
            .transpose(),
    );
    let goal = checked(r.goal_m.as_ref().map(|p| input::vec3("goal_m", vec3_in(p))).transpose());
    if let Some(s) = r.speed_scale {
        checked(input::finite("speed_scale", s));
    }
    if let (Some(pb::plan_request::World::Obstacles(w)), Some(Some(start)), Some(Some(goal))) = (&r.world, start, goal)
    {
        if let Some(course) = checked(world_course(&world_in(w), start, goal)) {
            assert!(course.bounds.is_valid() && course.grid_resolution_m.is_finite());
        }
    }
}

fn one<M: Message + Default>(bytes: &[u8], validate: impl FnOnce(&M)) {
    if let Ok(m) = M::decode(bytes) {
        validate(&m);
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&which, bytes)) = data.split_first() else {
        return;
    };
    let ids = |field: &str, v: i64| {
        checked(id(field, v));
    };
    match which % 16 {
        0 => one(bytes, |r: &pb::LookupRequest| {
            if let Some(s) = checked(required("state", r.state.as_ref())) {
                state(&state_in(s), "state");
            }
            closure(r.closure.as_ref());
        }),
        1 => one(bytes, |r: &pb::BatchLookupRequest| {
            for (i, s) in r.states.iter().take(input::MAX_BATCH_LOOKUPS).enumerate() {
                state(&state_in(s), &format!("states[{i}]"));
            }
            closure(r.closure.as_ref());
        }),
        2 => one(bytes, |r: &pb::GetManeuverRequest| ids("id", r.id)),
        3 => one(bytes, |r: &pb::ListManeuversRequest| {
            page_of(r.page_size, &r.page_token);
            range(r.entry_speed_mps.as_ref(), "entry_speed_mps");
            range(r.turn_angle_deg.as_ref(), "turn_angle_deg");
            range(r.altitude_change_m.as_ref(), "altitude_change_m");
            if let Some(j) = r.job_id {
                ids("job_id", j);
            }
        }),
        4 => one(bytes, |r: &pb::GetPrimitiveRequest| ids("id", r.id)),
        5 => one(bytes, |r: &pb::ListPrimitivesRequest| {
            page_of(r.page_size, &r.page_token);
            if let Some(m) = r.maneuver_id {
                ids("maneuver_id", m);
            }
            range(r.q.as_ref(), "q");
        }),
        6 => one(bytes, |_: &pb::GetStatsRequest| {}),
        7 => one(bytes, |_: &pb::ExportLibraryRequest| {}),
        8 => one(bytes, |r: &pb::ImportLibraryRequest| {
            let _ = Library::from_json(&r.library_json, "library_json");
        }),
        9 => one(bytes, |r: &pb::ReportOutcomeRequest| {
            ids("primitive_id", r.primitive_id);
            checked(input::finite("reward", r.reward));
        }),
        10 => one(bytes, plan),
        11 => one(bytes, |r: &pb::SubmitJobRequest| job_spec(r.spec.as_ref())),
        12 => one(bytes, |r: &pb::GetJobRequest| ids("id", r.id)),
        13 => one(bytes, |r: &pb::ListJobsRequest| {
            page_of(r.page_size, &r.page_token);
            let s = job_state_in(r.state);
            assert!(s.is_empty() || JobState::parse(&s).is_some() || s.starts_with('#'));
        }),
        14 => one(bytes, |r: &pb::CancelJobRequest| ids("id", r.id)),
        _ => one(bytes, |r: &pb::WatchJobRequest| ids("id", r.id)),
    }
});
