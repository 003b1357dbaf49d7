//! Plans: a built-in course and an inline world, the same on both transports.

use crate::support::*;
use serde_json::json;
use swoop_proto::v1 as pb;

fn v(x: f64, y: f64, z: f64) -> pb::Vec3 {
    pb::Vec3 { x, y, z }
}

/// What every plan must be: samples from t 0 to the duration in order,
/// turns inside the flight, each with its state and the switch's decision.
fn assert_plan_shape(p: &pb::PlanResponse, min_turns: usize) {
    assert!(
        p.duration_s > 0.0 && p.duration_s.is_finite(),
        "duration {}",
        p.duration_s
    );
    assert!(p.length_m > 0.0);
    assert!(p.speed_scale > 0.0);
    assert!(p.waypoints_m.len() >= 2);
    let samples = &p.samples;
    assert!(samples.len() >= 2);
    assert_eq!(samples[0].t_s, 0.0);
    assert_eq!(samples.last().unwrap().t_s, p.duration_s);
    assert!(
        samples.windows(2).all(|w| w[0].t_s < w[1].t_s),
        "sample times must increase"
    );
    for s in samples {
        let all = [&s.position_m, &s.velocity_mps, &s.acceleration_mps2];
        assert!(all.iter().all(|v| v
            .as_ref()
            .is_some_and(|v| v.x.is_finite() && v.y.is_finite() && v.z.is_finite())));
    }
    assert!(p.turns.len() >= min_turns, "{} turns", p.turns.len());
    for (i, t) in p.turns.iter().enumerate() {
        assert_eq!(t.index, i as u32);
        assert!(t.corner_m.is_some());
        assert!(0.0 <= t.entry_time_s && t.entry_time_s < t.exit_time_s && t.exit_time_s <= p.duration_s);
        let state = t.state.as_ref().unwrap_or_else(|| panic!("turn {i} has no state"));
        assert_eq!(state.shape_m.len(), 5);
        assert!(state.entry_speed_mps >= 0.0);
        assert!(t.decision.is_some(), "turn {i} has no decision");
    }
}

#[tokio::test]
async fn plan_the_maze_on_both_transports() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;

    // With an empty library: no decision can be confident, none names a maneuver.
    let plan = |closure| pb::PlanRequest {
        world: Some(pb::plan_request::World::Course("maze".into())),
        closure,
        ..Default::default()
    };
    let empty = server.planner().plan(plan(None)).await.expect("Plan").into_inner();
    assert_plan_shape(&empty, 8);
    for t in &empty.turns {
        let d = t.decision.as_ref().unwrap();
        assert!(!d.confident && d.maneuver_id.is_none() && d.distance.is_none(), "{d:?}");
    }
    let rest = server.post_ok("/v1/plans", &json!({"course": "maze"})).await;
    assert_same(&plan_json(&empty), &rest, "the maze with an empty library");

    // After learning the maze: every turn's decision names a maneuver, and
    // is what Lookup answers for the turn's state; still one answer on both.
    train(&server, course_spec("maze", 30, 0)).await;
    let trained = server.planner().plan(plan(None)).await.expect("Plan").into_inner();
    assert_plan_shape(&trained, 8);
    assert_eq!(
        trained.samples, empty.samples,
        "the plan itself does not depend on the library"
    );
    for t in &trained.turns {
        let decision = t.decision.as_ref().unwrap();
        assert!(decision.maneuver_id.is_some(), "{decision:?}");
        let lookup = server
            .library()
            .lookup(pb::LookupRequest {
                state: t.state.clone(),
                closure: None,
                ..Default::default()
            })
            .await
            .expect("Lookup")
            .into_inner();
        assert_eq!(&lookup, decision);
    }
    let rest = server.post_ok("/v1/plans", &json!({"course": "maze"})).await;
    assert_same(&plan_json(&trained), &rest, "the trained maze");

    // Options travel the same way on both: a speed scale, a sample spacing
    // and a closure.
    let request = pb::PlanRequest {
        world: Some(pb::plan_request::World::Course("maze".into())),
        speed_scale: Some(0.8),
        sample_interval_s: 0.25,
        closure: Some(pb::Closure {
            epsilon_u_mps: Some(2.0),
            epsilon_lambda_m: Some(0.2),
            samples: Some(10),
            require_speedup: Some(false),
        }),
        ..Default::default()
    };
    let slow = server.planner().plan(request).await.expect("Plan").into_inner();
    assert_plan_shape(&slow, 8);
    assert_eq!(slow.speed_scale, 0.8);
    assert_eq!(slow.samples[1].t_s, 0.25);
    let rest = server
        .post_ok(
            "/v1/plans",
            &json!({"course": "maze", "speed_scale": 0.8, "sample_interval_s": 0.25,
                    "closure": {"epsilon_u_mps": 2.0, "epsilon_lambda_m": 0.2, "samples": 10, "require_speedup": false}}),
        )
        .await;
    assert_same(&plan_json(&slow), &rest, "the maze with options");
    server.assert_healthy().await;
}

#[tokio::test]
async fn plan_an_inline_world_on_both_transports() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    // A wall across most of the room: the path must go round its open end.
    let wall = ([2.5, 0.0, 0.0], [3.5, 2.6, 3.0]);
    let (start, goal) = ([0.8, 0.8, 1.2], [5.2, 0.8, 1.2]);
    let world = pb::World {
        bounds: Some(pb::BoundingBox {
            min_m: Some(v(0.0, 0.0, 0.0)),
            max_m: Some(v(6.0, 4.0, 3.0)),
        }),
        obstacles: vec![pb::BoundingBox {
            min_m: Some(v(wall.0[0], wall.0[1], wall.0[2])),
            max_m: Some(v(wall.1[0], wall.1[1], wall.1[2])),
        }],
        gates_m: vec![],
        grid_resolution_m: 0.0,
    };
    let request = pb::PlanRequest {
        world: Some(pb::plan_request::World::Obstacles(world)),
        start_m: Some(v(start[0], start[1], start[2])),
        goal_m: Some(v(goal[0], goal[1], goal[2])),
        ..Default::default()
    };
    let plan = server.planner().plan(request).await.expect("Plan").into_inner();
    assert_plan_shape(&plan, 1);
    let first = plan.samples[0].position_m.as_ref().unwrap();
    assert_eq!([first.x, first.y, first.z], start);
    let last = plan.samples.last().unwrap().position_m.as_ref().unwrap();
    let miss = ((last.x - goal[0]).powi(2) + (last.y - goal[1]).powi(2) + (last.z - goal[2]).powi(2)).sqrt();
    assert!(miss < 1e-6, "the plan ends {miss} m from the goal");
    assert!(
        plan.length_m > goal[0] - start[0],
        "a straight line would cross the wall"
    );
    for s in &plan.samples {
        let p = s.position_m.as_ref().unwrap();
        let inside = (wall.0[0]..=wall.1[0]).contains(&p.x)
            && (wall.0[1]..=wall.1[1]).contains(&p.y)
            && (wall.0[2]..=wall.1[2]).contains(&p.z);
        assert!(!inside, "sample at t {} is inside the wall: {p:?}", s.t_s);
        assert!((0.0..=6.0).contains(&p.x) && (0.0..=4.0).contains(&p.y) && (0.0..=3.0).contains(&p.z));
    }
    assert!(
        plan.samples
            .iter()
            .any(|s| s.position_m.as_ref().unwrap().y > wall.1[1]),
        "the path goes round the wall's open end"
    );
    let rest = server
        .post_ok(
            "/v1/plans",
            &json!({
                "obstacles": {
                    "bounds": {"min_m": [0.0, 0.0, 0.0], "max_m": [6.0, 4.0, 3.0]},
                    "obstacles": [{"min_m": wall.0, "max_m": wall.1}],
                },
                "start_m": start,
                "goal_m": goal,
            }),
        )
        .await;
    assert_same(&plan_json(&plan), &rest, "an inline world");
    server.assert_healthy().await;
}
