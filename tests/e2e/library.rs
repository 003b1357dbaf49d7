//! The library: lookups of trained and untrained states (the same answer on
//! both transports and the same as core's brute-force definition), browsing,
//! fleet outcomes, and import/export round trips.

use crate::support::*;
use serde_json::{json, Value};
use swoop_core::learning::{EpisodeMeasure, RewardSpec, PUNISHMENT};
use swoop_core::library::{ActionRecord, LearnedManeuver};
use swoop_core::library::{Closure, Library, PrimitiveSource};
use swoop_core::maneuver::ManeuverState;
use swoop_core::primitive::{Primitive, Profile};
use swoop_core::Vector3;
use swoop_proto::v1 as pb;

fn core_state(s: &pb::ManeuverState) -> ManeuverState {
    assert_eq!(s.shape_m.len(), 5);
    let mut shape_m = [Vector3::zeros(); 5];
    for (d, p) in shape_m.iter_mut().zip(&s.shape_m) {
        *d = Vector3::new(p.x, p.y, p.z);
    }
    ManeuverState {
        entry_speed_mps: s.entry_speed_mps,
        shape_m,
    }
}

fn pb_state(s: &ManeuverState) -> pb::ManeuverState {
    pb::ManeuverState {
        entry_speed_mps: s.entry_speed_mps,
        shape_m: s.shape_m.iter().map(|p| pb::Vec3 { x: p.x, y: p.y, z: p.z }).collect(),
    }
}

async fn lookup_grpc(server: &Server, state: &pb::ManeuverState) -> pb::LookupResponse {
    server
        .library()
        .lookup(pb::LookupRequest {
            state: Some(state.clone()),
            closure: None,
            ..Default::default()
        })
        .await
        .expect("Lookup")
        .into_inner()
}

async fn lookup_rest(server: &Server, state: &pb::ManeuverState) -> Value {
    server
        .post_ok("/v1/lookup", &json!({ "state": state_body(state) }))
        .await
}

/// The maneuver's first action with a positive Q that is faster than the
/// nominal maneuver (one the switch may take authority with).
fn swift_positive(m: &pb::Maneuver) -> Option<&pb::PrimitiveRecord> {
    m.primitives.iter().find(|p| {
        let d = p.primitive.as_ref().expect("a primitive").duration_s;
        p.q > 0.0 && d < m.nominal_duration_s
    })
}

/// Core's brute-force decision over the exported library, as the answer the
/// server must give (ids by export order = id order).
fn expected(library: &Library, state: &pb::ManeuverState) -> swoop_core::decision::Decision {
    library.decide(&core_state(state), &Closure::default())
}

fn assert_matches_core(
    answer: &pb::LookupResponse,
    decision: &swoop_core::decision::Decision,
    ids: &[i64],
    what: &str,
) {
    assert_eq!(answer.confident, decision.confident, "{what}");
    assert_eq!(answer.maneuver_id, decision.maneuver_index.map(|i| ids[i]), "{what}");
    assert_eq!(answer.maneuver_label, decision.maneuver_label, "{what}");
    assert_eq!(answer.q, decision.q, "{what}");
    assert_eq!(answer.visits, decision.visits, "{what}");
    let primitive = answer.primitive.as_ref().map(swoop_server::grpc::convert::primitive_in);
    assert_eq!(primitive, decision.primitive, "{what}");
    // The index computes eqs 15-16 as core does: the same bits.
    let distance = answer
        .distance
        .as_ref()
        .map(|d| (d.du_mps.to_bits(), d.dlambda_m.to_bits()));
    let want = decision.distance.map(|d| (d.du_mps.to_bits(), d.dlambda_m.to_bits()));
    assert_eq!(
        distance, want,
        "{what}: distance {:?} vs core's {:?}",
        answer.distance, decision.distance
    );
}

#[tokio::test]
async fn lookup_trained_and_untrained_states_on_both_transports() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let job = train(&server, course_spec("maze", 30, 0)).await;

    // A trained state: a maneuver of the job with a positive-Q, faster than
    // nominal primitive.
    let listed = all_maneuvers(&server, Some(job.id), 4).await;
    assert_eq!(listed.len(), job.maneuvers_total as usize);
    let mut full = Vec::new();
    for m in &listed {
        let got = get_maneuver(&server, m.id).await;
        assert_eq!(got.primitives.len(), m.primitive_count as usize);
        assert_eq!((got.id, &got.label, &got.state), (m.id, &m.label, &m.state));
        assert_eq!(got.best_q, got.primitives.iter().map(|p| p.q).reduce(f64::max));
        full.push(got);
    }
    let trained = full
        .iter()
        .find(|m| swift_positive(m).is_some())
        .expect("no learned maneuver with a positive-Q, faster-than-nominal primitive");
    let swift = swift_positive(trained).unwrap();
    let state = trained.state.clone().expect("a state");

    // What the switch must answer, by core's definition over the export.
    let library = Library::from_json(&export(&server).await, "export").expect("the export parses");
    let ids: Vec<i64> = all_maneuvers(&server, None, 1000).await.iter().map(|m| m.id).collect();

    let answer = lookup_grpc(&server, &state).await;
    assert!(answer.confident, "a trained state must be confident: {answer:?}");
    let chosen = answer.maneuver_id.expect("a maneuver id");
    if chosen != trained.id {
        // Another ε-close maneuver with an action at least as good.
        assert!(answer.q.unwrap() >= swift.q, "{answer:?} vs {swift:?}");
    }
    let pid = answer.primitive_id.expect("a primitive id");
    let record = server
        .library()
        .get_primitive(pb::GetPrimitiveRequest { id: pid })
        .await
        .expect("GetPrimitive")
        .into_inner();
    assert_eq!(record.maneuver_id, chosen);
    assert_eq!(Some(record.q), answer.q);
    assert_eq!(Some(record.visits), answer.visits);
    assert_eq!(record.primitive, answer.primitive);
    assert!(record.q > 0.0);
    if chosen == trained.id {
        assert_eq!(answer.distance.map(|d| (d.du_mps, d.dlambda_m)), Some((0.0, 0.0)));
    }
    assert_matches_core(&answer, &expected(&library, &state), &ids, "trained");
    assert_same(
        &lookup_json(&answer),
        &lookup_rest(&server, &state).await,
        "trained lookup",
    );

    // Untrained: the same shape far too fast, and a far-away shape.
    let mut fast = state.clone();
    fast.entry_speed_mps = 40.0;
    let mut far = state.clone();
    for p in &mut far.shape_m {
        p.x = p.x * 7.0 + 30.0;
        p.y = p.y * 7.0 - 20.0;
        p.z += 25.0;
    }
    for (name, s) in [("fast", &fast), ("far", &far)] {
        let a = lookup_grpc(&server, s).await;
        assert!(!a.confident, "{name}: {a:?}");
        assert!(a.maneuver_id.is_some(), "{name}: the nearest maneuver is named");
        assert_eq!(
            (a.primitive_id, &a.primitive, a.q, a.visits),
            (None, &None, None, None),
            "{name}"
        );
        let d = a.distance.expect("the distance to the nearest");
        assert!(d.du_mps > 0.3 || d.dlambda_m > 0.05, "{name}: not ε-close: {d:?}");
        assert_matches_core(&a, &expected(&library, s), &ids, name);
        assert_same(&lookup_json(&a), &lookup_rest(&server, s).await, name);
    }
    let d = lookup_grpc(&server, &far).await.distance.unwrap();
    assert!(d.dlambda_m > 10.0, "{d:?}");

    // With alternatives: the same choice first, then core's ranking
    // (`decide_ranked`), on both transports.
    let ranked = server
        .library()
        .lookup(pb::LookupRequest {
            state: Some(state.clone()),
            closure: None,
            alternatives: 3,
        })
        .await
        .expect("Lookup with alternatives")
        .into_inner();
    let mut first = ranked.clone();
    first.alternatives.clear();
    assert_eq!(first, answer);
    let want = library.decide_ranked(&core_state(&state), &Closure::default(), 4);
    assert_eq!(ranked.alternatives.len() + 1, want.len());
    assert!(
        !ranked.alternatives.is_empty(),
        "a trained turn has more than one swift positive-Q action"
    );
    for (k, (a, d)) in ranked.alternatives.iter().zip(&want[1..]).enumerate() {
        assert_matches_core(a, d, &ids, &format!("alternative {k}"));
    }
    let rest = server
        .post_ok("/v1/lookup", &json!({ "state": state_body(&state), "alternatives": 3 }))
        .await;
    assert_same(&lookup_json(&ranked), &rest, "lookup with alternatives");

    // BatchLookup answers the same, in order, on both transports.
    let states = vec![state.clone(), fast.clone(), far.clone()];
    let batch = server
        .library()
        .batch_lookup(pb::BatchLookupRequest {
            states: states.clone(),
            closure: None,
        })
        .await
        .expect("BatchLookup")
        .into_inner();
    assert_eq!(batch.results.len(), 3);
    for (r, s) in batch.results.iter().zip(&states) {
        assert_eq!(r, &lookup_grpc(&server, s).await);
    }
    let rest = server
        .post_ok(
            "/v1/lookup/batch",
            &json!({"states": states.iter().map(state_body).collect::<Vec<_>>()}),
        )
        .await;
    let grpc = json!({"results": batch.results.iter().map(lookup_json).collect::<Vec<_>>()});
    assert_same(&grpc, &rest, "batch lookup");

    // A closure from the request: with require_speedup off and a wide ε the
    // fast state is still not confident (40 m/s is far from every state),
    // with ε_u wide enough it is.
    let wide = pb::Closure {
        epsilon_u_mps: Some(100.0),
        epsilon_lambda_m: Some(0.05),
        samples: Some(20),
        require_speedup: Some(true),
    };
    let a = server
        .library()
        .lookup(pb::LookupRequest {
            state: Some(fast.clone()),
            closure: Some(wide),
            ..Default::default()
        })
        .await
        .expect("Lookup")
        .into_inner();
    assert!(a.confident, "ε_u = 100 m/s covers the trained state: {a:?}");
    let closure = Closure {
        epsilon_u_mps: 100.0,
        ..Closure::default()
    };
    let d = library.decide(&core_state(&fast), &closure);
    assert_eq!(a.maneuver_id, d.maneuver_index.map(|i| ids[i]));
    assert_eq!(a.q, d.q);
    let rest = server
        .post_ok(
            "/v1/lookup",
            &json!({"state": state_body(&fast), "closure": {"epsilon_u_mps": 100.0, "epsilon_lambda_m": 0.05, "samples": 20, "require_speedup": true}}),
        )
        .await;
    assert_same(&lookup_json(&a), &rest, "lookup with a closure");
    server.assert_healthy().await;
}

#[tokio::test]
async fn browse_maneuvers_and_primitives_on_both_transports() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let job = train(&server, course_spec("maze", 20, 2)).await;
    let all = all_maneuvers(&server, None, 1000).await;
    assert_eq!(all.len(), job.maneuvers_total as usize);
    assert_eq!(
        all_maneuvers(&server, None, 3).await,
        all,
        "paging gives the same maneuvers"
    );
    assert_eq!(all_maneuvers(&server, Some(job.id), 1000).await, all);
    assert!(all_maneuvers(&server, Some(job.id + 1), 1000).await.is_empty());

    // REST pages: the same records as gRPC's.
    let mut rest = Vec::new();
    let mut token = String::new();
    loop {
        let page = server
            .get_ok(&format!("/v1/maneuvers?page_size=4&page_token={token}"))
            .await;
        rest.extend(page["maneuvers"].as_array().expect("maneuvers").iter().cloned());
        token = page["next_page_token"].as_str().expect("a token").to_string();
        if token.is_empty() {
            break;
        }
    }
    assert_eq!(rest.len(), all.len());
    for (r, m) in rest.iter().zip(&all) {
        let g = json!({
            "id": m.id, "label": m.label, "state": state_json(m.state.as_ref().unwrap()),
            "nominal_duration_s": m.nominal_duration_s, "turn_angle_deg": m.turn_angle_deg,
            "altitude_change_m": m.altitude_change_m, "job_id": m.job_id,
            "primitive_count": m.primitive_count, "best_q": m.best_q,
        });
        assert_same(&g, r, "a listed maneuver");
    }

    // Range filters: exactly the maneuvers inside, on both transports.
    let speeds: Vec<f64> = all.iter().map(|m| m.state.as_ref().unwrap().entry_speed_mps).collect();
    let mut sorted = speeds.clone();
    sorted.sort_by(f64::total_cmp);
    let (lo, hi) = (sorted[sorted.len() / 4], sorted[sorted.len() * 3 / 4]);
    let want: Vec<i64> = all
        .iter()
        .zip(&speeds)
        .filter(|(_, u)| **u >= lo && **u <= hi)
        .map(|(m, _)| m.id)
        .collect();
    assert!(!want.is_empty() && want.len() < all.len());
    let got = server
        .library()
        .list_maneuvers(pb::ListManeuversRequest {
            entry_speed_mps: Some(pb::Range {
                min: Some(lo),
                max: Some(hi),
            }),
            ..Default::default()
        })
        .await
        .expect("ListManeuvers")
        .into_inner();
    assert_eq!(got.maneuvers.iter().map(|m| m.id).collect::<Vec<_>>(), want);
    let page = server
        .get_ok(&format!(
            "/v1/maneuvers?min_entry_speed_mps={lo:?}&max_entry_speed_mps={hi:?}"
        ))
        .await;
    let rest_ids: Vec<i64> = page["maneuvers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["id"].as_i64().unwrap())
        .collect();
    assert_eq!(rest_ids, want);
    let left: Vec<i64> = all.iter().filter(|m| m.turn_angle_deg >= 0.0).map(|m| m.id).collect();
    let got = server
        .library()
        .list_maneuvers(pb::ListManeuversRequest {
            turn_angle_deg: Some(pb::Range {
                min: Some(0.0),
                max: None,
            }),
            ..Default::default()
        })
        .await
        .expect("ListManeuvers")
        .into_inner();
    assert_eq!(got.maneuvers.iter().map(|m| m.id).collect::<Vec<_>>(), left);

    // One maneuver and its primitives: GetManeuver, ListPrimitives and
    // GetPrimitive agree, and REST gives the same records.
    let m = get_maneuver(&server, all[0].id).await;
    assert!(!m.primitives.is_empty());
    let prims = server
        .library()
        .list_primitives(pb::ListPrimitivesRequest {
            maneuver_id: Some(m.id),
            page_size: 1000,
            ..Default::default()
        })
        .await
        .expect("ListPrimitives")
        .into_inner();
    assert_eq!(prims.primitives, m.primitives);
    assert!(m.primitives.iter().enumerate().all(|(i, p)| p.ordinal == i as u32));
    let rest_m = server.get_ok(&format!("/v1/maneuvers/{}", m.id)).await;
    let rest_prims = rest_m["primitives"].as_array().expect("primitives");
    assert_eq!(rest_prims.len(), m.primitives.len());
    for (r, p) in rest_prims.iter().zip(&m.primitives) {
        let g = json!({
            "id": p.id, "maneuver_id": p.maneuver_id, "ordinal": p.ordinal,
            "primitive": primitive_json(p.primitive.as_ref().unwrap()), "q": p.q, "visits": p.visits,
        });
        assert_same(&g, r, "a primitive of GET /v1/maneuvers/{id}");
        let one = server
            .library()
            .get_primitive(pb::GetPrimitiveRequest { id: p.id })
            .await
            .expect("GetPrimitive")
            .into_inner();
        assert_eq!(&one, p);
        assert_same(
            &g,
            &server.get_ok(&format!("/v1/primitives/{}", p.id)).await,
            "GET /v1/primitives/{id}",
        );
    }
    // Primitives by Q over the whole library.
    let positive = server
        .library()
        .list_primitives(pb::ListPrimitivesRequest {
            q: Some(pb::Range {
                min: Some(0.0),
                max: None,
            }),
            page_size: 1000,
            ..Default::default()
        })
        .await
        .expect("ListPrimitives")
        .into_inner();
    assert!(positive.primitives.iter().all(|p| p.q >= 0.0));
    let rest_positive = server.get_ok("/v1/primitives?min_q=0&page_size=1000").await;
    assert_eq!(
        rest_positive["primitives"].as_array().unwrap().len(),
        positive.primitives.len()
    );

    // Stats agree with the listing, on both transports.
    let s = stats(&server).await;
    assert_eq!(s.maneuvers, all.len() as u64);
    assert_eq!(s.index_maneuvers, s.maneuvers);
    assert_eq!(s.primitives, job.primitives_written);
    assert_eq!(s.total_visits, job.episodes_done);
    assert_eq!(
        s.confident_maneuvers,
        all.iter().filter(|m| m.best_q.is_some_and(|q| q > 0.0)).count() as u64
    );
    let rest_stats = server.get_ok("/v1/stats").await;
    assert_same(&stats_json(&s), &rest_stats, "stats");
    server.assert_healthy().await;
}

pub fn stats_json(s: &pb::LibraryStats) -> Value {
    let range = |r: &Option<pb::Range>| {
        let r = r.as_ref().expect("a range");
        json!({"min": r.min, "max": r.max})
    };
    json!({
        "maneuvers": s.maneuvers, "primitives": s.primitives,
        "confident_maneuvers": s.confident_maneuvers, "total_visits": s.total_visits,
        "entry_speed_mps": range(&s.entry_speed_mps), "turn_angle_deg": range(&s.turn_angle_deg),
        "altitude_change_m": range(&s.altitude_change_m), "index_maneuvers": s.index_maneuvers,
    })
}

#[tokio::test]
async fn reported_outcomes_update_q_and_the_switch() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    train(&server, course_spec("maze", 30, 0)).await;
    let ids: Vec<i64> = all_maneuvers(&server, None, 1000).await.iter().map(|m| m.id).collect();
    let mut trained = None;
    for id in &ids {
        let m = get_maneuver(&server, *id).await;
        if swift_positive(&m).is_some() {
            trained = Some(m);
            break;
        }
    }
    let trained = trained.expect("a maneuver with a positive-Q, faster-than-nominal primitive");
    let state = trained.state.clone().unwrap();
    let before = lookup_grpc(&server, &state).await;
    assert!(before.confident);
    let pid = before.primitive_id.unwrap();
    let record = server
        .library()
        .get_primitive(pb::GetPrimitiveRequest { id: pid })
        .await
        .unwrap()
        .into_inner();

    // Eq 7 over gRPC, then over REST, exactly as core computes it.
    let mut want = ActionRecord {
        primitive: swoop_server::grpc::convert::primitive_in(record.primitive.as_ref().unwrap()),
        q: record.q,
        visits: record.visits,
    };
    want.update(10.0);
    let got = server
        .library()
        .report_outcome(pb::ReportOutcomeRequest {
            primitive_id: pid,
            reward: 10.0,
            ..Default::default()
        })
        .await
        .expect("ReportOutcome")
        .into_inner()
        .primitive
        .expect("the primitive");
    assert_eq!((got.q.to_bits(), got.visits), (want.q.to_bits(), want.visits));
    want.update(-100.0);
    let rest = server
        .post_ok("/v1/outcomes", &json!({"primitive_id": pid, "reward": -100.0}))
        .await;
    assert_eq!(
        rest["primitive"]["q"].as_f64().map(f64::to_bits),
        Some(want.q.to_bits()),
        "{rest}"
    );
    assert_eq!(rest["primitive"]["visits"].as_u64(), Some(want.visits));
    assert_eq!(rest["counted"], json!(true), "a report without a key always counts");
    let now = server
        .library()
        .get_primitive(pb::GetPrimitiveRequest { id: pid })
        .await
        .unwrap()
        .into_inner();
    assert_eq!((now.q, now.visits), (want.q, want.visits));

    // Punish it until its Q is negative: the switch stops choosing it, and
    // answers what core's definition over the new export answers.
    while want.q > 0.0 {
        want.update(-100.0);
        server
            .library()
            .report_outcome(pb::ReportOutcomeRequest {
                primitive_id: pid,
                reward: -100.0,
                ..Default::default()
            })
            .await
            .expect("ReportOutcome");
    }
    let after = lookup_grpc(&server, &state).await;
    assert_ne!(after.primitive_id, Some(pid), "{after:?}");
    let library = Library::from_json(&export(&server).await, "export").unwrap();
    assert_matches_core(&after, &expected(&library, &state), &ids, "after outcomes");
    assert_same(
        &lookup_json(&after),
        &lookup_rest(&server, &state).await,
        "after outcomes",
    );
    let s = stats(&server).await;
    let visits: u64 = library.maneuvers.iter().map(|m| m.episodes()).sum();
    assert_eq!(s.total_visits, visits);
    server.assert_healthy().await;
}

/// Outcome reports with an idempotency key count once however often they
/// are retried, over either transport; a measure must give the reward; the
/// same key with a different report is refused and changes nothing.
#[tokio::test]
async fn a_keyed_outcome_counts_once_and_a_measure_must_give_its_reward() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let mut library = server.library();
    library
        .import_library(pb::ImportLibraryRequest {
            library_json: handmade_library().to_json(),
            replace: false,
        })
        .await
        .expect("ImportLibrary");
    let pid = all_primitive_ids(&server).await[0];
    let get = |server: &Server| {
        let mut lib = server.library();
        async move {
            lib.get_primitive(pb::GetPrimitiveRequest { id: pid })
                .await
                .unwrap()
                .into_inner()
        }
    };
    let start = get(&server).await;
    let measure = EpisodeMeasure {
        time_s: 0.8,
        mean_deviation_m: 0.02,
        goal_deviation_m: 0.05,
        crashed: false,
    };
    let reward = RewardSpec::default().reward(&measure).total;
    let request = pb::ReportOutcomeRequest {
        primitive_id: pid,
        reward,
        measure: Some(pb::OutcomeMeasure {
            time_s: measure.time_s,
            mean_deviation_m: measure.mean_deviation_m,
            goal_deviation_m: measure.goal_deviation_m,
            crashed: false,
        }),
        key: Some(pb::OutcomeKey {
            vehicle_id: "v-07".into(),
            flight_id: "f1".into(),
            turn: 3,
        }),
    };
    let mut want = ActionRecord {
        primitive: swoop_server::grpc::convert::primitive_in(start.primitive.as_ref().unwrap()),
        q: start.q,
        visits: start.visits,
    };
    want.update(reward);
    let first = library.report_outcome(request.clone()).await.unwrap().into_inner();
    assert!(first.counted);
    let again = library.report_outcome(request.clone()).await.unwrap().into_inner();
    assert!(!again.counted, "a retry is answered but not counted");
    assert_eq!(again.primitive, first.primitive);
    let body = json!({
        "primitive_id": pid, "reward": reward,
        "measure": {"time_s": 0.8, "mean_deviation_m": 0.02, "goal_deviation_m": 0.05},
        "key": {"vehicle_id": "v-07", "flight_id": "f1", "turn": 3},
    });
    let rest = server.post_ok("/v1/outcomes", &body).await;
    assert_eq!(rest["counted"], json!(false), "{rest}");
    let now = get(&server).await;
    assert_eq!((now.q.to_bits(), now.visits), (want.q.to_bits(), want.visits));

    // The same key for another reward: refused on both transports, nothing counted.
    let mut other = request.clone();
    other.reward = -100.0;
    other.measure = None;
    let refused = library.report_outcome(other).await.unwrap_err();
    assert_eq!(refused.code(), tonic::Code::FailedPrecondition, "{refused:?}");
    assert!(
        refused.message().contains("(v-07, f1, turn 3)"),
        "{}",
        refused.message()
    );
    let mut body_other = body.clone();
    body_other["reward"] = json!(-100.0);
    body_other.as_object_mut().unwrap().remove("measure");
    let (status, error) = server.post_json("/v1/outcomes", &body_other).await;
    assert_eq!(status, reqwest::StatusCode::CONFLICT, "{error}");
    assert_eq!(error["error"]["code"], json!("FAILED_PRECONDITION"));

    // A measure whose reward is not the one reported: refused, naming the reward.
    let mut wrong = request.clone();
    wrong.key.as_mut().unwrap().turn = 4;
    wrong.reward = 1.0;
    let refused = library.report_outcome(wrong).await.unwrap_err();
    assert_eq!(refused.code(), tonic::Code::InvalidArgument);
    assert!(
        refused.message().starts_with("reward: is not eq 10 of the measure"),
        "{}",
        refused.message()
    );

    // Another turn of the same flight counts, and so does a crashed turn's punishment.
    let mut next = request.clone();
    next.key.as_mut().unwrap().turn = 4;
    next.reward = PUNISHMENT;
    next.measure.as_mut().unwrap().crashed = true;
    assert!(library.report_outcome(next).await.unwrap().into_inner().counted);
    want.update(PUNISHMENT);
    let now = get(&server).await;
    assert_eq!((now.q.to_bits(), now.visits), (want.q.to_bits(), want.visits));

    // The keys survive a restart: a retry after it is still not counted.
    let mut server = server;
    server.stop().await;
    let server = Server::start(&dir).await;
    let again = server.library().report_outcome(request).await.unwrap().into_inner();
    assert!(!again.counted);
    assert_eq!(get(&server).await.visits, want.visits);
    server.assert_healthy().await;
}

/// A library built by hand, with awkward numbers: every one must come back
/// bit for bit.
pub fn handmade_library() -> Library {
    let shape = |k: f64| {
        [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.5 * k, 0.1 / 3.0, -0.0),
            Vector3::new(1.0, 0.2 * k, 1e-300),
            Vector3::new(1.2, 0.7, 0.1 + 0.2),
            Vector3::new(1.2, 1.2 + k, 5e-324),
        ]
    };
    let primitive = |d: f64, quadratic: bool| Primitive {
        duration_s: d,
        roll_rad: Profile(if quadratic {
            vec![0.1, -0.2, 0.30000000000000004]
        } else {
            vec![0.1, 1.0 / 3.0]
        }),
        pitch_rad: Profile(vec![-1.5, std::f64::consts::FRAC_PI_2]),
        yaw_rate_radps: Profile(vec![0.0, 2.0 * std::f64::consts::PI, -1e-17]),
    };
    Library {
        maneuvers: vec![
            LearnedManeuver {
                label: "hand-made \"left\" ↺ turn".into(),
                state: ManeuverState {
                    entry_speed_mps: 2.0 / 3.0,
                    shape_m: shape(1.0),
                },
                nominal_duration_s: 1.234567890123,
                actions: vec![
                    ActionRecord {
                        primitive: primitive(0.5, true),
                        q: 0.1 + 0.7,
                        visits: 3,
                    },
                    ActionRecord {
                        primitive: primitive(5.0, false),
                        q: -100.0,
                        visits: 1,
                    },
                    // A whole number and a signed zero: SQLite's REAL columns
                    // would store both as integers and lose the sign.
                    ActionRecord {
                        primitive: primitive(2.0, false),
                        q: -0.0,
                        visits: 2,
                    },
                    ActionRecord {
                        primitive: primitive(0.05, false),
                        q: 5e-324,
                        visits: 9_007_199_254_740_993,
                    },
                ],
            },
            LearnedManeuver {
                label: "no actions".into(),
                state: ManeuverState {
                    entry_speed_mps: -0.0,
                    shape_m: shape(-2.5),
                },
                nominal_duration_s: 1.0,
                actions: vec![],
            },
            LearnedManeuver {
                label: "twin".into(),
                state: ManeuverState {
                    entry_speed_mps: 1e-7,
                    shape_m: shape(1.0),
                },
                nominal_duration_s: 3.0,
                actions: vec![ActionRecord {
                    primitive: primitive(1.0, true),
                    q: 9.999999999999998,
                    visits: 1,
                }],
            },
        ],
    }
}

#[tokio::test]
async fn import_export_round_trip_over_grpc() {
    // A library produced by a job on one server…
    let source_dir = TestDir::new();
    let source = Server::start(&source_dir).await;
    let job = train(&source, course_spec("maze", 20, 5)).await;
    let file = export(&source).await;
    let parsed = Library::from_json(&file, "export").expect("the export is a library file");
    assert_eq!(parsed.maneuvers.len(), job.maneuvers_total as usize);
    assert_eq!(parsed.primitive_count() as u64, job.primitives_written);
    assert_eq!(parsed.to_json(), file, "the export is in the canonical form");
    let source_stats = stats(&source).await;

    // …imported into a fresh one gives back the same bytes.
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    assert_eq!(
        Library::from_json(&export(&server).await, "empty").unwrap(),
        Library::default()
    );
    let mut library = server.library();
    let imported = library
        .import_library(pb::ImportLibraryRequest {
            library_json: file.clone(),
            replace: false,
        })
        .await
        .expect("ImportLibrary")
        .into_inner();
    assert_eq!(imported.maneuvers, parsed.maneuvers.len() as u64);
    assert_eq!(imported.primitives, job.primitives_written);
    assert_eq!(imported.maneuver_ids.len(), parsed.maneuvers.len());
    assert_eq!(
        export(&server).await,
        file,
        "export after import must be byte-identical"
    );
    assert_eq!(stats(&server).await, source_stats);
    let listed = all_maneuvers(&server, None, 1000).await;
    assert_eq!(listed.iter().map(|m| m.id).collect::<Vec<_>>(), imported.maneuver_ids);
    assert!(
        listed.iter().all(|m| m.job_id.is_none()),
        "imported maneuvers have no job"
    );
    for (m, l) in listed.iter().zip(&parsed.maneuvers) {
        assert_eq!(m.label, l.label);
        assert_eq!(m.state, Some(pb_state(&l.state)));
    }
    // The index has them: the same lookup answers as on the source server
    // (ids aside).
    for m in listed.iter().take(5) {
        let state = m.state.clone().unwrap();
        let mut a = lookup_grpc(&server, &state).await;
        let mut b = lookup_grpc(&source, &state).await;
        a.maneuver_id = None;
        a.primitive_id = None;
        b.maneuver_id = None;
        b.primitive_id = None;
        assert_eq!(a, b);
    }

    // Importing again stores nothing twice: every maneuver is reported as a
    // duplicate of the stored one. With replace, the file is all
    // the store holds, under new ids: an id is never given twice.
    let twice = library
        .import_library(pb::ImportLibraryRequest {
            library_json: file.clone(),
            replace: false,
        })
        .await
        .expect("ImportLibrary")
        .into_inner();
    assert_eq!((twice.maneuvers, twice.primitives), (0, 0));
    assert_eq!(twice.duplicates, parsed.maneuvers.len() as u64);
    assert_eq!(twice.maneuver_ids, imported.maneuver_ids);
    assert_eq!(export(&server).await, file, "a second import changes nothing");
    assert_eq!(stats(&server).await.maneuvers, parsed.maneuvers.len() as u64);
    let old_primitives: Vec<i64> = all_primitive_ids(&server).await;
    let replaced = library
        .import_library(pb::ImportLibraryRequest {
            library_json: file.clone(),
            replace: true,
        })
        .await
        .expect("ImportLibrary")
        .into_inner();
    assert_eq!(replaced.maneuvers, parsed.maneuvers.len() as u64);
    assert_eq!(replaced.duplicates, 0);
    assert!(
        replaced
            .maneuver_ids
            .iter()
            .all(|id| !imported.maneuver_ids.contains(id)),
        "maneuver ids reused after a replace: {:?} then {:?}",
        imported.maneuver_ids,
        replaced.maneuver_ids
    );
    let new_primitives = all_primitive_ids(&server).await;
    assert!(
        new_primitives.iter().all(|id| !old_primitives.contains(id)),
        "primitive ids reused after a replace"
    );
    assert_eq!(export(&server).await, file);
    let s = stats(&server).await;
    assert_eq!(
        (s.maneuvers, s.index_maneuvers),
        (source_stats.maneuvers, source_stats.maneuvers)
    );
    source.assert_healthy().await;
    server.assert_healthy().await;
}

#[tokio::test]
async fn import_export_round_trip_over_rest() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let library = handmade_library();
    let file = library.to_json();
    assert_eq!(
        Library::from_json(&file, "handmade").unwrap(),
        library,
        "core's own round trip"
    );
    let (status, imported) = server.post_raw("/v1/library/import", file.clone()).await;
    assert_eq!(status, StatusCode::OK, "{imported}");
    assert_eq!(imported["maneuvers"], 3);
    assert_eq!(imported["primitives"], 5);
    let ids: Vec<i64> = imported["maneuver_ids"]
        .as_array()
        .expect("ids")
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect();
    assert_eq!(ids.len(), 3);

    let resp = server
        .http()
        .get(server.url("/v1/library/export"))
        .send()
        .await
        .expect("GET /v1/library/export");
    assert_eq!(resp.status(), StatusCode::OK);
    let content_type = resp
        .headers()
        .get("content-type")
        .unwrap()
        .to_str()
        .unwrap()
        .to_string();
    assert!(content_type.starts_with("application/json"), "{content_type}");
    let exported = resp.text().await.unwrap();
    assert_eq!(exported, file, "export after import must be byte-identical");
    assert_eq!(export(&server).await, file, "gRPC exports the same bytes");

    // The records say what the file says, bit for bit.
    let first = get_maneuver(&server, ids[0]).await;
    assert_eq!(first.label, library.maneuvers[0].label);
    assert_eq!(first.state, Some(pb_state(&library.maneuvers[0].state)));
    assert_eq!(
        first.nominal_duration_s.to_bits(),
        library.maneuvers[0].nominal_duration_s.to_bits()
    );
    let q: Vec<u64> = first.primitives.iter().map(|p| p.q.to_bits()).collect();
    // proto3 leaves a scalar equal to its default unsent, and -0.0 == 0.0:
    // over gRPC a signed zero arrives as +0.0 (the REST export above kept it).
    let want: Vec<u64> = library.maneuvers[0]
        .actions
        .iter()
        .map(|a| if a.q == 0.0 { 0.0f64 } else { a.q }.to_bits())
        .collect();
    assert_eq!(q, want);
    assert_eq!(first.primitives[3].visits, 9_007_199_254_740_993);
    assert_eq!(get_maneuver(&server, ids[1]).await.primitives, vec![]);
    let s = stats(&server).await;
    assert_eq!((s.maneuvers, s.primitives, s.confident_maneuvers), (3, 5, 2));

    // The index has them: core's decision for each stored state.
    for m in &library.maneuvers {
        let state = pb_state(&m.state);
        let a = lookup_grpc(&server, &state).await;
        assert_matches_core(&a, &library.decide(&m.state, &Closure::default()), &ids, &m.label);
        assert_same(&lookup_json(&a), &lookup_rest(&server, &state).await, &m.label);
    }

    // Twice stores nothing twice; ?replace=true leaves exactly the file.
    let (status, twice) = server.post_raw("/v1/library/import", file.clone()).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(
        (twice["maneuvers"].as_u64(), twice["duplicates"].as_u64()),
        (Some(0), Some(3))
    );
    assert_eq!(twice["maneuver_ids"], imported["maneuver_ids"]);
    assert_eq!(stats(&server).await.maneuvers, 3);
    let (status, replaced) = server.post_raw("/v1/library/import?replace=true", file.clone()).await;
    assert_eq!(status, StatusCode::OK, "{replaced}");
    assert_eq!(replaced["maneuvers"], 3);
    assert_eq!(replaced["primitives"], 5);
    let (_, exported) = server.get_text("/v1/library/export").await;
    assert_eq!(exported, file);
    let (status, _) = server
        .post_raw("/v1/library/import?replace=false", Library::default().to_json())
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(server.get_text("/v1/library/export").await.1, file);
    server.assert_healthy().await;
}

/// The ids of every stored primitive, from each maneuver's record.
pub async fn all_primitive_ids(server: &Server) -> Vec<i64> {
    let mut ids = Vec::new();
    for m in all_maneuvers(server, None, 1000).await {
        ids.extend(get_maneuver(server, m.id).await.primitives.iter().map(|p| p.id));
    }
    ids
}
