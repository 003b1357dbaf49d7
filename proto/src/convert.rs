//! The one place the generated messages meet swoop's core types: states,
//! primitives, closures and job-state names, used by the server and the
//! client alike. Pure field moves; validating what arrives is the
//! receiver's (the server's input checks, the client's `Primitive::validate`).

use crate::v1 as pb;
use swoop_core::library::Closure;
use swoop_core::maneuver::ManeuverState;
use swoop_core::primitive::{Primitive, Profile};
use swoop_core::Vector3;

pub fn vec3_out(v: &Vector3<f64>) -> pb::Vec3 {
    pb::Vec3 { x: v.x, y: v.y, z: v.z }
}

pub fn vec3_in(v: &pb::Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

pub fn state_out(s: &ManeuverState) -> pb::ManeuverState {
    pb::ManeuverState {
        entry_speed_mps: s.entry_speed_mps,
        shape_m: s.shape_m.iter().map(vec3_out).collect(),
    }
}

pub fn primitive_out(p: &Primitive) -> pb::Primitive {
    pb::Primitive {
        duration_s: p.duration_s,
        roll_rad: p.roll_rad.0.clone(),
        pitch_rad: p.pitch_rad.0.clone(),
        yaw_rate_radps: p.yaw_rate_radps.0.clone(),
    }
}

/// A received primitive, not yet checked against eq (9).
pub fn primitive_in(p: &pb::Primitive) -> Primitive {
    Primitive {
        duration_s: p.duration_s,
        roll_rad: Profile(p.roll_rad.clone()),
        pitch_rad: Profile(p.pitch_rad.clone()),
        yaw_rate_radps: Profile(p.yaw_rate_radps.clone()),
    }
}

/// A closure as a request sends it: every field set.
pub fn closure_out(c: &Closure) -> pb::Closure {
    pb::Closure {
        epsilon_u_mps: Some(c.epsilon_u_mps),
        epsilon_lambda_m: Some(c.epsilon_lambda_m),
        samples: Some(u32::try_from(c.samples).unwrap_or(u32::MAX)),
        require_speedup: Some(c.require_speedup),
    }
}

/// Every job state with its name, in the task model's order.
pub const JOB_STATES: [(pb::JobState, &str); 5] = [
    (pb::JobState::Queued, "queued"),
    (pb::JobState::Running, "running"),
    (pb::JobState::Succeeded, "succeeded"),
    (pb::JobState::Failed, "failed"),
    (pb::JobState::Canceled, "canceled"),
];

/// A job state's name (`queued` …); `None` for unspecified.
pub fn job_state_name(s: pb::JobState) -> Option<&'static str> {
    JOB_STATES.iter().find(|(state, _)| *state == s).map(|(_, name)| *name)
}

/// The state of a name `job_state_name` gives.
pub fn job_state_named(name: &str) -> Option<pb::JobState> {
    JOB_STATES.iter().find(|(_, n)| *n == name).map(|(state, _)| *state)
}

/// Succeeded, failed or canceled: the job will not change again.
pub fn job_state_is_terminal(s: pb::JobState) -> bool {
    matches!(
        s,
        pb::JobState::Succeeded | pb::JobState::Failed | pb::JobState::Canceled
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_and_primitives_survive_the_round_trip() {
        let s = ManeuverState {
            entry_speed_mps: 2.5,
            shape_m: [0.0, 0.25, 0.5, 0.75, 1.0].map(|x| Vector3::new(x, -x * x, 0.1 * x)),
        };
        let back = state_out(&s);
        assert_eq!(back.shape_m.len(), 5);
        assert_eq!(vec3_in(&back.shape_m[4]), [1.0, -1.0, 0.1]);
        let p = Primitive {
            duration_s: 0.8,
            roll_rad: Profile(vec![0.1, -0.2, 0.3]),
            pitch_rad: Profile(vec![0.0, 0.1]),
            yaw_rate_radps: Profile(vec![1.0, 0.5, 0.0]),
        };
        assert_eq!(primitive_in(&primitive_out(&p)), p);
    }

    #[test]
    fn every_job_state_has_one_name_and_back() {
        for (state, name) in JOB_STATES {
            assert_eq!(job_state_name(state), Some(name));
            assert_eq!(job_state_named(name), Some(state));
        }
        assert_eq!(job_state_name(pb::JobState::Unspecified), None);
        assert_eq!(job_state_named("done"), None);
        assert!(job_state_is_terminal(pb::JobState::Canceled) && !job_state_is_terminal(pb::JobState::Running));
    }
}
