//! Limits and shedding against the real binary: bodies refused before they
//! are read, the connection cap with idle eviction, a burst shed at once, the
//! job queue and watch-stream caps, a cancel that takes effect, and a replace
//! refused while a job runs. Counts by status; no timing assertions beyond
//! generous bounds.

use crate::support::*;
use reqwest::Method;
use std::time::{Duration, Instant};
use swoop_proto::v1 as pb;
use tokio::io::AsyncReadExt;
use tonic::Code;

#[tokio::test]
async fn a_chunked_import_over_the_limit_is_a_json_413() {
    let dir = TestDir::new();
    let options = Options {
        args: ["--max-import-bytes", "4096"].map(String::from).to_vec(),
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    // A small body: one chunk, well under the limit, lands; many chunks over it do not.
    let chunks = |n: usize| -> Vec<Result<Vec<u8>, std::io::Error>> { (0..n).map(|_| Ok(vec![b' '; 1000])).collect() };
    let resp = server
        .http()
        .post(server.url("/v1/library/import"))
        .header("content-type", "application/json")
        .body(reqwest::Body::wrap_stream(futures::stream::iter(chunks(8))))
        .send()
        .await
        .expect("a small over-limit body is read to the end");
    assert_eq!(resp.status(), StatusCode::PAYLOAD_TOO_LARGE);
    assert!(resp
        .headers()
        .get("content-type")
        .is_some_and(|t| t.to_str().unwrap().starts_with("application/json")));
    let v: serde_json::Value = resp.json().await.unwrap();
    assert_eq!(v["error"]["code"], "RESOURCE_EXHAUSTED", "{v}");
    assert_eq!(v["error"]["field"], "body", "{v}");
    let (_, metrics) = server.get_text("/metrics").await;
    assert!(
        metrics.contains(r#"swoop_requests_denied_total{transport="http",reason="too_large"}"#),
        "{metrics}"
    );
    server.stop().await;
}

#[tokio::test]
async fn an_oversized_body_is_413_before_it_is_parsed() {
    let dir = TestDir::new();
    let mut server = Server::start(&dir).await;
    let before = server.rss_kib();
    // Headers announcing 10 MB, and not one byte of the body: the answer
    // must come from the headers alone.
    for _ in 0..4 {
        let mut tcp = tokio::net::TcpStream::connect(server.http_addr).await.unwrap();
        use tokio::io::AsyncWriteExt;
        tcp.write_all(
            b"POST /v1/lookup HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: 10000000\r\n\r\n",
        )
        .await
        .unwrap();
        let mut answer = Vec::new();
        let mut buf = [0u8; 4096];
        within(REQUEST_TIMEOUT, "the 413", async {
            while !answer.windows(4).any(|w| w == b"\r\n\r\n") {
                let n = tcp.read(&mut buf).await.unwrap();
                assert!(n > 0, "closed without an answer");
                answer.extend_from_slice(&buf[..n]);
            }
        })
        .await;
        let head = String::from_utf8_lossy(&answer);
        assert!(head.starts_with("HTTP/1.1 413"), "{head}");
    }
    // Without Content-Length (chunked): counted as it arrives.
    let chunks: Vec<Result<Vec<u8>, std::io::Error>> = (0..100).map(|_| Ok(vec![b' '; 100_000])).collect();
    let resp = server
        .http()
        .post(server.url("/v1/lookup"))
        .header("content-type", "application/json")
        .body(reqwest::Body::wrap_stream(futures::stream::iter(chunks)))
        .send()
        .await;
    if let Ok(resp) = resp {
        // The server may answer and close before the client has sent it all.
        assert_eq!(resp.status(), StatusCode::PAYLOAD_TOO_LARGE);
    }
    let after = server.rss_kib();
    assert!(
        after < before + 64 * 1024,
        "RSS grew from {before} to {after} KiB on refused bodies"
    );
    // gRPC: a lookup message far over the lookup's own limit.
    let state = pb::ManeuverState {
        entry_speed_mps: 1.0,
        shape_m: vec![pb::Vec3::default(); 100_000],
    };
    let err = server
        .library()
        .lookup(pb::LookupRequest {
            state: Some(state),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::ResourceExhausted, "{err:?}");
    assert!(err.message().contains("Lookup"), "{err:?}");
    let (_, metrics) = server.get_text("/metrics").await;
    assert!(metrics.contains(r#"reason="too_large""#), "{metrics}");
    server.stop().await;
}

#[tokio::test]
async fn idle_connections_cannot_lock_out_health_and_are_closed_when_idle() {
    let nofile = raise_nofile();
    assert!(
        nofile > 2400,
        "this test needs 2,400 descriptors, the limit is {nofile}"
    );
    let dir = TestDir::new();
    let options = Options {
        args: ["--max-connections", "200", "--idle-timeout-s", "3"]
            .map(String::from)
            .to_vec(),
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let mut idle = Vec::new();
    for i in 0..1000 {
        let addr = if i % 2 == 0 { server.http_addr } else { server.grpc_addr };
        idle.push(tokio::net::TcpStream::connect(addr).await.expect("connect"));
    }
    let (status, body) = server.get_text("/healthz").await;
    assert_eq!((status, body.as_str()), (StatusCode::OK, "ok\n"));
    let health = server
        .health()
        .check(tonic_health::pb::HealthCheckRequest::default())
        .await
        .expect("gRPC health with 1,000 idle connections open");
    assert_eq!(health.into_inner().status, 1);
    // Every idle connection is closed by the server: evicted, or idle for
    // longer than the timeout.
    within(JOB_TIMEOUT, "the idle connections to be closed", async {
        for mut s in idle {
            let mut buf = [0u8; 64];
            loop {
                match s.read(&mut buf).await {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {} // an HTTP/2 settings frame or a 408
                }
            }
        }
    })
    .await;
    // The test client's own pooled connection was idle as long, and the
    // server may have closed it just as it is reused: ask on new ones.
    let fresh = reqwest::Client::builder()
        .pool_max_idle_per_host(0)
        .build()
        .expect("an HTTP client");
    let get = |path: &'static str| {
        let (fresh, url) = (fresh.clone(), server.url(path));
        async move {
            let resp = fresh
                .get(url)
                .send()
                .await
                .unwrap_or_else(|e| panic!("GET {path}: {e}"));
            let status = resp.status();
            (status, resp.text().await.unwrap_or_else(|e| panic!("GET {path}: {e}")))
        }
    };
    let (status, _) = get("/healthz").await;
    assert_eq!(status, StatusCode::OK);
    let (_, metrics) = get("/metrics").await;
    assert!(
        metrics.contains(r#"reason="connection_cap""#),
        "evictions are counted: {metrics}"
    );
    server.stop().await;
}

#[tokio::test]
async fn a_request_that_waited_too_long_for_a_thread_is_shed() {
    // With no wait allowed, every request that needs a key is shed (it
    // always waited a little, and the runtime always runs a little behind):
    // a deterministic check that the budget is enforced on both transports.
    // Health and metrics are never shed.
    let dir = TestDir::new();
    let options = Options {
        args: ["--max-queue-wait-s", "0"].map(String::from).to_vec(),
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let (status, v) = server.get_json("/v1/stats").await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{v}");
    assert!(v["error"]["message"].as_str().unwrap().contains("saturated"), "{v}");
    let err = server.library().get_stats(pb::GetStatsRequest {}).await.unwrap_err();
    assert_eq!(err.code(), Code::Unavailable, "{err:?}");
    assert_eq!(
        err.metadata().get("swoop-reason").map(|v| v.to_str().unwrap()),
        Some("overloaded")
    );
    let (status, _) = server.get_text("/healthz").await;
    assert_eq!(status, StatusCode::OK);
    server
        .health()
        .check(tonic_health::pb::HealthCheckRequest::default())
        .await
        .expect("gRPC health is never shed");
    server.stop().await;

    // The flag is checked.
    let options = Options {
        args: ["--max-queue-wait-s", "61"].map(String::from).to_vec(),
        expect_exit: true,
        ..Options::default()
    };
    let dir = TestDir::new();
    let refused = Server::start_with(&dir, options).await;
    let status = refused.exit_status().expect("a wait above a minute must be refused");
    assert!(!status.success());
    assert!(refused.stderr().contains("max_queue_wait_s"), "{}", refused.stderr());
}

#[tokio::test]
async fn a_burst_far_above_capacity_is_shed_at_once_and_the_server_recovers() {
    let dir = TestDir::new();
    let options = Options {
        args: ["--max-concurrent-requests", "2"].map(String::from).to_vec(),
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let plan = r#"{"course": "maze"}"#;
    let mut calls = Vec::new();
    for _ in 0..120 {
        let client = server.http().clone();
        let url = server.url("/v1/plans");
        calls.push(tokio::spawn(async move {
            let resp = client
                .post(url)
                .header("content-type", "application/json")
                .body(plan)
                .send()
                .await
                .expect("an answer");
            let retry = resp.headers().get("retry-after").is_some();
            (resp.status(), retry)
        }));
    }
    let (mut ok, mut shed) = (0, 0);
    for call in calls {
        match call.await.unwrap() {
            (StatusCode::OK, _) => ok += 1,
            (StatusCode::SERVICE_UNAVAILABLE, true) => shed += 1,
            other => panic!("unexpected answer {other:?}"),
        }
    }
    assert!(ok >= 1 && shed >= 1, "ok {ok}, shed {shed}");
    // gRPC sheds the same way.
    let mut grpc = Vec::new();
    for _ in 0..60 {
        let mut planner = server.planner();
        grpc.push(tokio::spawn(async move {
            let req = pb::PlanRequest {
                world: Some(pb::plan_request::World::Course("maze".into())),
                ..Default::default()
            };
            planner.plan(req).await.map(|_| ()).map_err(|s| s.code())
        }));
    }
    let (mut ok, mut shed) = (0, 0);
    for call in grpc {
        match call.await.unwrap() {
            Ok(()) => ok += 1,
            Err(Code::Unavailable) => shed += 1,
            Err(other) => panic!("unexpected code {other:?}"),
        }
    }
    assert!(ok >= 1 && shed >= 1, "gRPC ok {ok}, shed {shed}");
    // Recovered: one request at a time is served.
    let (status, v) = server
        .post_json("/v1/plans", &serde_json::json!({"course": "maze"}))
        .await;
    assert_eq!(status, StatusCode::OK, "{v}");
    let (_, metrics) = server.get_text("/metrics").await;
    assert!(metrics.contains(r#"reason="overloaded""#), "{metrics}");
    server.stop().await;
}

async fn job_state(server: &Server, id: i64) -> String {
    server.get_ok(&format!("/v1/jobs/{id}")).await["state"]
        .as_str()
        .unwrap()
        .to_string()
}

#[tokio::test]
async fn the_queue_and_the_watch_streams_are_capped() {
    let dir = TestDir::new();
    let options = Options {
        args: ["--max-queued-jobs", "2", "--max-watch-streams", "2"]
            .map(String::from)
            .to_vec(),
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let spec = serde_json::json!({"spec": {"catalog": "standard", "iterations": 500}});
    let mut accepted = Vec::new();
    let mut refused = 0;
    for _ in 0..6 {
        let (status, v) = server.post_json("/v1/jobs", &spec).await;
        match status {
            StatusCode::OK | StatusCode::CREATED => accepted.push(v["id"].as_i64().unwrap()),
            StatusCode::TOO_MANY_REQUESTS => {
                assert_eq!(v["error"]["code"], "RESOURCE_EXHAUSTED");
                assert!(v["error"]["message"].as_str().unwrap().contains("queue is full"));
                refused += 1;
            }
            other => panic!("submit: {other} {v}"),
        }
    }
    // Two wait, at most one more is running.
    assert!((2..=3).contains(&accepted.len()), "accepted {accepted:?}");
    assert_eq!(refused, 6 - accepted.len());
    let err = server
        .training()
        .submit_job(pb::SubmitJobRequest {
            spec: Some(pb::JobSpec {
                target: Some(pb::job_spec::Target::Catalog("standard".into())),
                iterations: Some(500),
                ..Default::default()
            }),
        })
        .await;
    if accepted.len() == 3 || err.is_err() {
        assert_eq!(err.unwrap_err().code(), Code::ResourceExhausted);
    }

    // Watch streams: two open on the last (queued) job, the third refused.
    let last = *accepted.last().unwrap();
    let mut open = Vec::new();
    for _ in 0..2 {
        let resp = server
            .http()
            .get(server.url(&format!("/v1/jobs/{last}/events")))
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), StatusCode::OK);
        open.push(resp);
    }
    let (status, v) = server.get_json(&format!("/v1/jobs/{last}/events")).await;
    assert_eq!(status, StatusCode::TOO_MANY_REQUESTS, "{v}");
    let err = server
        .training()
        .watch_job(pb::WatchJobRequest { id: last })
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::ResourceExhausted);
    assert_eq!(
        err.metadata().get("swoop-reason").map(|v| v.to_str().unwrap()),
        Some("watch_streams_full")
    );
    // The service's own refusals are counted with the guards', by transport.
    let (_, metrics) = server.get_text("/metrics").await;
    for (transport, reason) in [
        ("http", "queue_full"),
        ("grpc", "queue_full"),
        ("http", "watch_streams_full"),
        ("grpc", "watch_streams_full"),
    ] {
        let series = format!(r#"swoop_requests_denied_total{{transport="{transport}",reason="{reason}"}}"#);
        assert!(metrics.contains(&series), "{series} missing: {metrics}");
    }
    drop(open);
    // Closed streams give their places back.
    within(JOB_TIMEOUT, "a watch place to free up", async {
        loop {
            if server
                .training()
                .watch_job(pb::WatchJobRequest { id: last })
                .await
                .is_ok()
            {
                break;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
    for id in accepted {
        server.delete_json(&format!("/v1/jobs/{id}")).await;
    }
    server.stop().await;
}

#[tokio::test]
async fn a_canceled_running_job_stops_promptly_and_a_replace_waits_for_it() {
    let dir = TestDir::new();
    let mut server = Server::start(&dir).await;
    let job = server
        .post_ok(
            "/v1/jobs",
            &serde_json::json!({"spec": {"catalog": "standard", "iterations": 2000}}),
        )
        .await;
    let id = job["id"].as_i64().unwrap();
    within(JOB_TIMEOUT, "the job to run", async {
        while job_state(&server, id).await != "running" {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    // A replace now would leave the job's next result in the new library.
    let library = r#"{"format": "swoop-library", "version": 1, "maneuvers": []}"#;
    let (status, _, text) = server
        .send_as(
            None,
            Method::POST,
            "/v1/library/import?replace=true",
            Some(("application/json", library.into())),
        )
        .await;
    assert_eq!(status, StatusCode::CONFLICT, "{text}");
    assert!(
        text.contains("FAILED_PRECONDITION") && text.contains(&format!("jobs {id}")),
        "{text}"
    );
    let err = server
        .library()
        .import_library(pb::ImportLibraryRequest {
            library_json: library.into(),
            replace: true,
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition);

    let asked = Instant::now();
    server.delete_json(&format!("/v1/jobs/{id}")).await;
    within(Duration::from_secs(20), "the canceled job to stop", async {
        while job_state(&server, id).await != "canceled" {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    eprintln!("cancel took effect after {:?}", asked.elapsed());
    let (status, _, text) = server
        .send_as(
            None,
            Method::POST,
            "/v1/library/import?replace=true",
            Some(("application/json", library.into())),
        )
        .await;
    assert_eq!(status, StatusCode::OK, "{text}");
    server.stop().await;
}

/// An outcome report while a long import holds the library's writes is
/// answered UNAVAILABLE at once on both transports, naming why, instead of
/// being held; once the import is done the same report counts.
#[tokio::test]
async fn a_report_during_a_long_import_is_unavailable_then_counts_after_it() {
    let dir = TestDir::new();
    let mut server = Server::start(&dir).await;
    let text = crate::library::handmade_library().to_json();
    let (status, _) = server.post_raw("/v1/library/import", text.clone()).await;
    assert_eq!(status, StatusCode::OK);
    let pid = crate::library::all_primitive_ids(&server).await[0];

    // The same file again, its body stopped halfway: the import holds the
    // library's writes while it waits for the rest.
    let (rest_tx, rest_rx) = futures::channel::mpsc::unbounded::<Result<Vec<u8>, std::io::Error>>();
    let half = text.len() / 2;
    rest_tx.unbounded_send(Ok(text.as_bytes()[..half].to_vec())).unwrap();
    let import = {
        let request = server
            .http()
            .post(server.url("/v1/library/import"))
            .header("content-type", "application/json")
            .body(reqwest::Body::wrap_stream(rest_rx));
        tokio::spawn(async move { request.send().await })
    };
    let report = serde_json::json!({"primitive_id": pid, "reward": 1.0});
    let refused = within(Duration::from_secs(60), "a report to be turned away", async {
        loop {
            let (status, v) = server.post_json("/v1/outcomes", &report).await;
            if status == StatusCode::SERVICE_UNAVAILABLE {
                break v;
            }
            // Before the import began.
            assert_eq!(status, StatusCode::OK, "{v}");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    let message = refused["error"]["message"].as_str().unwrap_or_default();
    assert!(message.contains("busy with a long write"), "{refused}");
    assert_eq!(refused["error"]["code"], "UNAVAILABLE", "{refused}");
    let grpc = server
        .library()
        .report_outcome(pb::ReportOutcomeRequest {
            primitive_id: pid,
            reward: 1.0,
            measure: None,
            key: None,
        })
        .await
        .unwrap_err();
    assert_eq!(grpc.code(), Code::Unavailable, "{grpc:?}");
    assert!(grpc.message().contains("busy with a long write"), "{grpc:?}");

    // The rest of the body: the import ends (every maneuver a duplicate)
    // and the report counts.
    rest_tx.unbounded_send(Ok(text.as_bytes()[half..].to_vec())).unwrap();
    drop(rest_tx);
    let answer = import.await.unwrap().expect("the import answers");
    assert_eq!(answer.status(), StatusCode::OK);
    let (status, v) = server.post_json("/v1/outcomes", &report).await;
    assert_eq!(status, StatusCode::OK, "{v}");
    assert_eq!(v["counted"], true, "{v}");
    server.stop().await;
}
