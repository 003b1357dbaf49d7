//! API keys and roles over both transports, key rotation by SIGHUP, the
//! refusal to serve a public address without keys, and cross-site safety.

use crate::support::*;
use reqwest::Method;
use swoop_proto::v1 as pb;
use tonic::Code;

/// (method, path, JSON body, role needed). Bodies are harmless for the
/// roles allowed (a bad spec, an unknown id), so nothing is changed.
fn rest_table() -> Vec<(Method, &'static str, Option<&'static str>, &'static str)> {
    vec![
        (Method::GET, "/v1/stats", None, "reader"),
        (Method::GET, "/v1/maneuvers", None, "reader"),
        (Method::GET, "/v1/maneuvers/999", None, "reader"),
        (Method::GET, "/v1/primitives", None, "reader"),
        (Method::GET, "/v1/primitives/999", None, "reader"),
        (Method::GET, "/v1/jobs", None, "reader"),
        (Method::GET, "/v1/jobs/999", None, "reader"),
        (Method::GET, "/v1/jobs/999/events", None, "reader"),
        (Method::POST, "/v1/lookup", Some("{}"), "vehicle"),
        (Method::POST, "/v1/lookup/batch", Some("{}"), "vehicle"),
        (Method::POST, "/v1/plans", Some("{}"), "vehicle"),
        (
            Method::POST,
            "/v1/outcomes",
            Some(r#"{"primitive_id": 999, "reward": 1}"#),
            "vehicle",
        ),
        (
            Method::POST,
            "/v1/jobs",
            Some(r#"{"spec": {"course": "nowhere"}}"#),
            "operator",
        ),
        (Method::DELETE, "/v1/jobs/999", None, "operator"),
        (Method::GET, "/v1/library/export", None, "operator"),
        (Method::POST, "/v1/library/import", Some("not a library"), "operator"),
    ]
}

fn rank(role: &str) -> u8 {
    match role {
        "reader" => 0,
        "vehicle" => 1,
        "operator" => 2,
        other => panic!("unknown role {other}"),
    }
}

#[tokio::test]
async fn every_rest_route_family_allows_exactly_its_roles() {
    let dir = TestDir::new();
    let options = Options {
        env: vec![three_keys()],
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let keys = [
        ("reader", READER_KEY),
        ("vehicle", VEHICLE_KEY),
        ("operator", OPERATOR_KEY),
    ];
    for (method, path, body, needed) in rest_table() {
        let body = body.map(|b| ("application/json", b.to_string()));
        let (status, headers, text) = server.send_as(None, method.clone(), path, body.clone()).await;
        assert_eq!(
            status,
            StatusCode::UNAUTHORIZED,
            "{method} {path} without a key: {text}"
        );
        assert!(text.contains(&format!("role {needed}")), "{method} {path}: {text}");
        assert_eq!(headers.get("www-authenticate").unwrap(), "Bearer");
        let (status, _, text) = server
            .send_as(Some("not-a-key-0123456789"), method.clone(), path, body.clone())
            .await;
        assert_eq!(
            status,
            StatusCode::UNAUTHORIZED,
            "{method} {path} with a wrong key: {text}"
        );
        for (role, key) in keys {
            let (status, _, text) = server.send_as(Some(key), method.clone(), path, body.clone()).await;
            if rank(role) >= rank(needed) {
                assert!(
                    status != StatusCode::UNAUTHORIZED && status != StatusCode::FORBIDDEN && !status.is_server_error(),
                    "{method} {path} as {role}: {status} {text}"
                );
            } else {
                assert_eq!(status, StatusCode::FORBIDDEN, "{method} {path} as {role}: {text}");
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                assert_eq!(v["error"]["code"], "PERMISSION_DENIED");
                let message = v["error"]["message"].as_str().unwrap();
                assert!(message.contains(&format!("needs role {needed}")), "{message}");
            }
        }
    }
    // The x-api-key header works as well as the bearer token.
    let resp = server
        .http()
        .get(server.url("/v1/stats"))
        .header("x-api-key", READER_KEY)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
    // Probes, the contract and metrics stay open.
    for path in ["/healthz", "/readyz", "/openapi.json", "/metrics"] {
        let (status, _, text) = server.send_as(None, Method::GET, path, None).await;
        assert_eq!(status, StatusCode::OK, "{path}: {text}");
    }
    let (_, metrics) = server.get_text("/metrics").await;
    assert!(
        metrics.contains(r#"swoop_requests_denied_total{transport="http",reason="unauthenticated"}"#),
        "{metrics}"
    );
    // The key's name, never its secret, is logged with mutating requests.
    let logs = server.stderr();
    assert!(
        logs.contains("key=ops") || logs.contains(r#"key="ops""#) || logs.contains(r#""key":"ops""#),
        "no key name in the logs"
    );
    for secret in [READER_KEY, VEHICLE_KEY, OPERATOR_KEY] {
        assert!(!logs.contains(secret), "a secret is in the logs");
    }
    server.stop().await;
}

#[tokio::test]
async fn every_rpc_family_allows_exactly_its_roles() {
    let dir = TestDir::new();
    let options = Options {
        env: vec![three_keys()],
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    for key in [
        None,
        Some("not-a-key-0123456789"),
        Some(READER_KEY),
        Some(VEHICLE_KEY),
        Some(OPERATOR_KEY),
    ] {
        let role = match key {
            Some(READER_KEY) => Some(0),
            Some(VEHICLE_KEY) => Some(1),
            Some(OPERATOR_KEY) => Some(2),
            _ => None,
        };
        let expect = |what: &str, result: Result<(), tonic::Status>, needed: u8| {
            let code = result.err().map(|s| (s.code(), s.message().to_string()));
            match role {
                None => assert!(
                    matches!(&code, Some((Code::Unauthenticated, _))),
                    "{what} with {key:?}: {code:?}"
                ),
                Some(r) if r < needed => assert!(
                    matches!(&code, Some((Code::PermissionDenied, m)) if m.contains("needs role")),
                    "{what} with {key:?}: {code:?}"
                ),
                Some(_) => assert!(
                    !matches!(
                        code,
                        Some((
                            Code::Unauthenticated | Code::PermissionDenied | Code::Internal | Code::Unknown,
                            _
                        ))
                    ),
                    "{what} with {key:?}: {code:?}"
                ),
            }
        };
        let mut lib = server.library();
        let r = lib
            .get_stats(with_key(tonic::Request::new(pb::GetStatsRequest {}), key))
            .await;
        expect("GetStats", r.map(|_| ()), 0);
        let r = lib
            .get_maneuver(with_key(tonic::Request::new(pb::GetManeuverRequest { id: 999 }), key))
            .await;
        expect("GetManeuver", r.map(|_| ()), 0);
        let r = lib
            .lookup(with_key(tonic::Request::new(pb::LookupRequest::default()), key))
            .await;
        expect("Lookup", r.map(|_| ()), 1);
        let outcome = pb::ReportOutcomeRequest {
            primitive_id: 999,
            reward: 1.0,
            ..Default::default()
        };
        let r = lib.report_outcome(with_key(tonic::Request::new(outcome), key)).await;
        expect("ReportOutcome", r.map(|_| ()), 1);
        let import = pb::ImportLibraryRequest {
            library_json: "not a library".into(),
            replace: true,
        };
        let r = lib.import_library(with_key(tonic::Request::new(import), key)).await;
        expect("ImportLibrary", r.map(|_| ()), 2);
        let r = lib
            .export_library(with_key(tonic::Request::new(pb::ExportLibraryRequest {}), key))
            .await;
        expect("ExportLibrary", r.map(|_| ()), 2);
        let mut planner = server.planner();
        let r = planner
            .plan(with_key(tonic::Request::new(pb::PlanRequest::default()), key))
            .await;
        expect("Plan", r.map(|_| ()), 1);
        let mut training = server.training();
        let r = training
            .list_jobs(with_key(tonic::Request::new(pb::ListJobsRequest::default()), key))
            .await;
        expect("ListJobs", r.map(|_| ()), 0);
        let r = training
            .submit_job(with_key(tonic::Request::new(pb::SubmitJobRequest::default()), key))
            .await;
        expect("SubmitJob", r.map(|_| ()), 2);
        let r = training
            .cancel_job(with_key(tonic::Request::new(pb::CancelJobRequest { id: 999 }), key))
            .await;
        expect("CancelJob", r.map(|_| ()), 2);
    }
    // Health stays open.
    let health = server
        .health()
        .check(tonic_health::pb::HealthCheckRequest::default())
        .await
        .expect("health without a key");
    assert_eq!(health.into_inner().status, 1);
    server.stop().await;
}

#[tokio::test]
async fn a_key_is_rotated_by_sighup_without_a_restart() {
    let dir = TestDir::new();
    let config = dir.path().join("server.toml");
    let old = "old-operator-secret-0123";
    let new = "new-operator-secret-4567";
    let write = |keys: &[(&str, &str)]| {
        let mut text = String::new();
        for (name, secret) in keys {
            text.push_str(&format!(
                "[[api_keys]]\nname = \"{name}\"\nrole = \"operator\"\nsecret = \"{secret}\"\n\n"
            ));
        }
        std::fs::write(&config, text).unwrap();
    };
    write(&[("old", old), ("new", new)]);
    let options = Options {
        args: vec!["--config".into(), config.display().to_string()],
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    for key in [old, new] {
        let (status, _, text) = server.send_as(Some(key), Method::GET, "/v1/stats", None).await;
        assert_eq!(status, StatusCode::OK, "{text}");
    }
    // One gRPC connection, kept open across the reload.
    let mut lib = server.library();
    lib.get_stats(with_key(tonic::Request::new(pb::GetStatsRequest {}), Some(old)))
        .await
        .expect("the old key before the reload");

    // A broken file leaves the keys as they were.
    std::fs::write(
        &config,
        "[[api_keys]]\nname = \"x\"\nrole = \"root\"\nsecret = \"whatever-0123456789\"\n",
    )
    .unwrap();
    server.hangup();
    within(JOB_TIMEOUT, "the failed reload to be logged", async {
        while !server.stderr().contains("API keys not reloaded") {
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
    })
    .await;
    let (status, _, _) = server.send_as(Some(old), Method::GET, "/v1/stats", None).await;
    assert_eq!(status, StatusCode::OK, "a bad reload must keep the old keys");

    write(&[("new", new)]);
    server.hangup();
    within(JOB_TIMEOUT, "the old key to be refused", async {
        loop {
            let (status, _, _) = server.send_as(Some(old), Method::GET, "/v1/stats", None).await;
            if status == StatusCode::UNAUTHORIZED {
                break;
            }
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
    })
    .await;
    let (status, _, _) = server.send_as(Some(new), Method::GET, "/v1/stats", None).await;
    assert_eq!(status, StatusCode::OK);
    let refused = lib
        .get_stats(with_key(tonic::Request::new(pb::GetStatsRequest {}), Some(old)))
        .await
        .unwrap_err();
    assert_eq!(refused.code(), Code::Unauthenticated);
    lib.get_stats(with_key(tonic::Request::new(pb::GetStatsRequest {}), Some(new)))
        .await
        .expect("the new key on the same connection");
    server.stop().await;
}

#[tokio::test]
async fn no_keys_and_a_public_address_refuses_to_start_unless_insecure() {
    let dir = TestDir::new();
    let options = Options {
        host: "0.0.0.0",
        expect_exit: true,
        ..Options::default()
    };
    let server = Server::start_with(&dir, options.clone()).await;
    let status = server.exit_status().expect("the server must refuse to start");
    assert!(!status.success());
    let err = server.stderr();
    assert!(err.contains("refusing to listen on 0.0.0.0"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");

    let options = Options {
        host: "0.0.0.0",
        args: vec!["--insecure".into()],
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let (status, _) = server.get_text("/healthz").await;
    assert_eq!(status, StatusCode::OK);
    assert!(
        server.stderr().contains("--insecure"),
        "no warning: {}",
        server.stderr()
    );
    server.stop().await;
}

#[tokio::test]
async fn cross_site_writes_are_refused() {
    let dir = TestDir::new();
    let mut server = Server::start(&dir).await;
    // A form post from another site: text/plain, a foreign Origin.
    let resp = server
        .http()
        .post(server.url("/v1/jobs"))
        .header("content-type", "text/plain")
        .header("origin", "http://evil.example")
        .body(r#"{"spec": {"course": "maze"}}"#)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE);
    assert!(resp.headers().get("access-control-allow-origin").is_none());
    let v: serde_json::Value = resp.json().await.unwrap();
    assert_eq!(v["error"]["code"], "UNSUPPORTED_MEDIA_TYPE");
    let (status, _, _) = server
        .send_as(
            None,
            Method::POST,
            "/v1/library/import?replace=true",
            Some(("text/plain", "{}".into())),
        )
        .await;
    assert_eq!(status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    let jobs = server.get_ok("/v1/jobs").await;
    assert_eq!(jobs["jobs"].as_array().unwrap().len(), 0, "no job was submitted");
    // No CORS unless configured: a preflight gets no allow-origin.
    let resp = server
        .http()
        .request(Method::OPTIONS, server.url("/v1/jobs"))
        .header("origin", "http://evil.example")
        .header("access-control-request-method", "POST")
        .send()
        .await
        .unwrap();
    assert!(resp.headers().get("access-control-allow-origin").is_none());
    server.stop().await;

    let options = Options {
        args: vec!["--cors-origin".into(), "https://console.example".into()],
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let preflight = |origin: &'static str| {
        server
            .http()
            .request(Method::OPTIONS, server.url("/v1/jobs"))
            .header("origin", origin)
            .header("access-control-request-method", "POST")
            .send()
    };
    let resp = preflight("https://console.example").await.unwrap();
    assert_eq!(
        resp.headers().get("access-control-allow-origin").unwrap(),
        "https://console.example"
    );
    let resp = preflight("http://evil.example").await.unwrap();
    assert!(resp.headers().get("access-control-allow-origin").is_none());
    server.stop().await;
}
