//! What the client reads from the server's answers, checked before the
//! simulator flies it; the field moves themselves are `swoop_proto::convert`.

use anyhow::{anyhow, Result};
use swoop_core::decision::Decision;
use swoop_core::maneuver::StateDistance;
use swoop_core::primitive::Primitive;
pub use swoop_proto::convert::{closure_out, state_out};
use swoop_proto::v1 as pb;

/// A received primitive, validated against eq (9) so a bad answer can never
/// reach the flight.
pub fn primitive_in(p: &pb::Primitive) -> Result<Primitive> {
    let primitive = swoop_proto::convert::primitive_in(p);
    primitive
        .validate()
        .map_err(|e| anyhow!("the server sent an invalid primitive: {e}"))?;
    Ok(primitive)
}

/// The answer and its alternatives, best first.
pub fn ranked_in(mut r: pb::LookupResponse) -> Result<Vec<Decision>> {
    let alternatives = std::mem::take(&mut r.alternatives);
    std::iter::once(r).chain(alternatives).map(decision_in).collect()
}

/// The switch's answer as the agent expects it. Authority needs both the
/// confidence and a primitive: the agent flies whatever primitive it gets.
pub fn decision_in(r: pb::LookupResponse) -> Result<Decision> {
    let primitive = match (&r.primitive, r.confident) {
        (Some(p), true) => Some(primitive_in(p)?),
        _ => None,
    };
    Ok(Decision {
        confident: r.confident && primitive.is_some(),
        maneuver_index: r.maneuver_id.and_then(|id| usize::try_from(id).ok()),
        maneuver_label: r.maneuver_label,
        distance: r.distance.map(|d| StateDistance {
            du_mps: d.du_mps,
            dlambda_m: d.dlambda_m,
        }),
        q: r.q,
        visits: r.visits,
        primitive_id: r.primitive_id.filter(|_| primitive.is_some()),
        primitive,
        veto: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use swoop_core::maneuver::ManeuverState;
    use swoop_core::Vector3;

    fn answer(confident: bool) -> pb::LookupResponse {
        pb::LookupResponse {
            confident,
            maneuver_id: Some(42),
            maneuver_label: Some("turn 1".into()),
            distance: Some(pb::StateDistance {
                du_mps: 0.1,
                dlambda_m: 0.01,
            }),
            primitive_id: Some(7),
            primitive: Some(pb::Primitive {
                duration_s: 0.8,
                roll_rad: vec![0.0, 0.3],
                pitch_rad: vec![0.0, 0.1, 0.0],
                yaw_rate_radps: vec![0.0, 1.0],
            }),
            q: Some(3.5),
            visits: Some(4),
            alternatives: Vec::new(),
        }
    }

    #[test]
    fn alternatives_follow_the_choice_in_order() {
        let mut a = answer(true);
        let mut second = answer(true);
        second.q = Some(2.0);
        a.alternatives = vec![second];
        let ranked = ranked_in(a).unwrap();
        assert_eq!(ranked.iter().map(|d| d.q).collect::<Vec<_>>(), [Some(3.5), Some(2.0)]);
        assert!(ranked.iter().all(|d| d.confident));
    }

    #[test]
    fn a_confident_answer_carries_its_primitive() {
        let d = decision_in(answer(true)).unwrap();
        assert!(d.confident);
        assert_eq!(d.maneuver_index, Some(42));
        assert_eq!(d.primitive.unwrap().duration_s, 0.8);
        assert_eq!(d.q, Some(3.5));
    }

    #[test]
    fn no_primitive_is_flown_without_confidence() {
        let d = decision_in(answer(false)).unwrap();
        assert!(!d.confident);
        assert!(d.primitive.is_none());
        assert_eq!(d.maneuver_label.as_deref(), Some("turn 1"));
    }

    #[test]
    fn an_invalid_primitive_is_refused() {
        let mut a = answer(true);
        a.primitive.as_mut().unwrap().duration_s = -1.0;
        assert!(decision_in(a).unwrap_err().to_string().contains("invalid primitive"));
    }

    #[test]
    fn states_keep_every_point() {
        let s = ManeuverState {
            entry_speed_mps: 2.0,
            shape_m: [Vector3::new(1.0, 2.0, 3.0); 5],
        };
        let out = state_out(&s);
        assert_eq!(out.shape_m.len(), 5);
        assert_eq!((out.shape_m[4].x, out.shape_m[4].y, out.shape_m[4].z), (1.0, 2.0, 3.0));
    }
}
