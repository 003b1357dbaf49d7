//! Generated messages ↔ the application's input and answer types. Pure
//! field moves: validation is the application's.

use crate::app::input::{BoxInput, ClosureInput, JobSpecInput, RangeInput, StateInput, WorldInput};
use crate::app::{LookupAnswer, PlanAnswer};
use crate::model::{JobRecord, JobState, LibraryStats, ManeuverRecord, PrimitiveRecord, Range, TrainingTarget};
use swoop_proto::convert::job_state_name;
pub use swoop_proto::convert::{primitive_in, primitive_out, state_out, vec3_in, vec3_out};
use swoop_proto::v1 as pb;

fn arr_out(v: &[f64; 3]) -> pb::Vec3 {
    pb::Vec3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

pub fn state_in(s: &pb::ManeuverState) -> StateInput {
    StateInput {
        entry_speed_mps: s.entry_speed_mps,
        shape_m: s.shape_m.iter().map(vec3_in).collect(),
    }
}

pub fn closure_in(c: &pb::Closure) -> ClosureInput {
    ClosureInput {
        epsilon_u_mps: c.epsilon_u_mps,
        epsilon_lambda_m: c.epsilon_lambda_m,
        samples: c.samples,
        require_speedup: c.require_speedup,
    }
}

pub fn range_in(r: Option<&pb::Range>) -> RangeInput {
    r.map_or_else(RangeInput::default, |r| RangeInput { min: r.min, max: r.max })
}

fn range_out(r: &Range) -> pb::Range {
    pb::Range { min: r.min, max: r.max }
}

pub fn lookup_out(a: &LookupAnswer) -> pb::LookupResponse {
    pb::LookupResponse {
        confident: a.confident,
        maneuver_id: a.maneuver_id,
        maneuver_label: a.maneuver_label.clone(),
        distance: a.distance.map(|d| pb::StateDistance {
            du_mps: d.du_mps,
            dlambda_m: d.dlambda_m,
        }),
        primitive_id: a.primitive_id,
        primitive: a.primitive.as_ref().map(primitive_out),
        q: a.q,
        visits: a.visits,
        alternatives: a.alternatives.iter().map(lookup_out).collect(),
    }
}

pub fn primitive_record_out(p: &PrimitiveRecord) -> pb::PrimitiveRecord {
    pb::PrimitiveRecord {
        id: p.id,
        maneuver_id: p.maneuver_id,
        ordinal: p.ordinal,
        primitive: Some(primitive_out(&p.primitive)),
        q: p.q,
        visits: p.visits,
    }
}

pub fn maneuver_out(m: &ManeuverRecord) -> pb::Maneuver {
    pb::Maneuver {
        id: m.id,
        label: m.label.clone(),
        state: Some(state_out(&m.state)),
        nominal_duration_s: m.nominal_duration_s,
        turn_angle_deg: m.turn_angle_deg,
        altitude_change_m: m.altitude_change_m,
        job_id: m.job_id,
        primitive_count: m.primitive_count,
        best_q: m.best_q,
        primitives: m.primitives.iter().map(primitive_record_out).collect(),
    }
}

pub fn stats_out(s: &LibraryStats) -> pb::LibraryStats {
    pb::LibraryStats {
        maneuvers: s.maneuvers,
        primitives: s.primitives,
        confident_maneuvers: s.confident_maneuvers,
        total_visits: s.total_visits,
        entry_speed_mps: Some(range_out(&s.entry_speed_mps)),
        turn_angle_deg: Some(range_out(&s.turn_angle_deg)),
        altitude_change_m: Some(range_out(&s.altitude_change_m)),
        index_maneuvers: s.index_maneuvers,
    }
}

pub fn job_spec_in(s: &pb::JobSpec) -> JobSpecInput {
    let (course, catalog) = match &s.target {
        Some(pb::job_spec::Target::Course(c)) => (Some(c.clone()), None),
        Some(pb::job_spec::Target::Catalog(c)) => (None, Some(c.clone())),
        None => (None, None),
    };
    JobSpecInput {
        course,
        catalog,
        iterations: s.iterations,
        epsilon: s.epsilon,
        seed: s.seed,
        passes: s.passes,
    }
}

pub fn job_state_out(s: JobState) -> pb::JobState {
    match s {
        JobState::Queued => pb::JobState::Queued,
        JobState::Running => pb::JobState::Running,
        JobState::Succeeded => pb::JobState::Succeeded,
        JobState::Failed => pb::JobState::Failed,
        JobState::Canceled => pb::JobState::Canceled,
    }
}

/// The text form the application filters by ("" = all).
pub fn job_state_in(s: i32) -> String {
    match pb::JobState::try_from(s) {
        Ok(state) => job_state_name(state).unwrap_or_default().to_string(),
        Err(_) => format!("#{s}"),
    }
}

pub fn job_out(j: &JobRecord) -> pb::Job {
    let target = match &j.spec.target {
        TrainingTarget::Course(c) => pb::job_spec::Target::Course(c.clone()),
        TrainingTarget::Catalog(c) => pb::job_spec::Target::Catalog(c.clone()),
    };
    pb::Job {
        id: j.id,
        state: job_state_out(j.state) as i32,
        spec: Some(pb::JobSpec {
            target: Some(target),
            iterations: Some(j.spec.iterations),
            epsilon: Some(j.spec.epsilon),
            seed: Some(j.spec.seed),
            passes: Some(j.spec.passes),
        }),
        maneuvers_total: j.maneuvers_total,
        maneuvers_done: j.maneuvers_done,
        episodes_total: j.episodes_total,
        episodes_done: j.episodes_done,
        primitives_written: j.primitives_written,
        error: j.error.clone(),
        created_at: j.created_at.clone(),
        started_at: j.started_at.clone().unwrap_or_default(),
        finished_at: j.finished_at.clone().unwrap_or_default(),
        attempts: j.attempts,
        cancel_requested: j.cancel_requested,
    }
}

fn box_in(b: &pb::BoundingBox) -> BoxInput {
    BoxInput {
        min_m: b.min_m.as_ref().map_or([f64::NAN; 3], vec3_in),
        max_m: b.max_m.as_ref().map_or([f64::NAN; 3], vec3_in),
    }
}

pub fn world_in(w: &pb::World) -> WorldInput {
    WorldInput {
        bounds: w.bounds.as_ref().map(box_in),
        obstacles: w.obstacles.iter().map(box_in).collect(),
        gates_m: w.gates_m.iter().map(vec3_in).collect(),
        grid_resolution_m: (w.grid_resolution_m != 0.0).then_some(w.grid_resolution_m),
    }
}

pub fn plan_out(p: &PlanAnswer) -> pb::PlanResponse {
    pb::PlanResponse {
        speed_scale: p.speed_scale,
        duration_s: p.duration_s,
        length_m: p.length_m,
        waypoints_m: p.waypoints_m.iter().map(arr_out).collect(),
        samples: p
            .samples
            .iter()
            .map(|s| pb::TrajectorySample {
                t_s: s.t_s,
                position_m: Some(arr_out(&s.position_m)),
                velocity_mps: Some(arr_out(&s.velocity_mps)),
                acceleration_mps2: Some(arr_out(&s.acceleration_mps2)),
            })
            .collect(),
        turns: p
            .turns
            .iter()
            .map(|t| pb::PlannedTurn {
                index: t.index,
                corner_m: Some(arr_out(&t.corner_m)),
                turn_angle_deg: t.turn_angle_deg,
                entry_time_s: t.entry_time_s,
                exit_time_s: t.exit_time_s,
                state: t.state.as_ref().map(state_out),
                decision: t.decision.as_ref().map(lookup_out),
            })
            .collect(),
    }
}

#[cfg(test)]
mod job_state_tests {
    use super::*;

    /// The store's names for job states are the wire's names, so a filter
    /// by name means the same on REST, gRPC and in the database.
    #[test]
    fn the_domain_and_the_wire_name_job_states_alike() {
        for state in JobState::ALL {
            assert_eq!(job_state_name(job_state_out(state)), Some(state.as_str()));
            assert_eq!(job_state_in(job_state_out(state) as i32), state.as_str());
        }
        assert_eq!(job_state_in(pb::JobState::Unspecified as i32), "");
    }
}
