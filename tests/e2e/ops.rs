//! Health and operations: the gRPC health service and reflection, /healthz,
//! /readyz, /metrics and /openapi.json.

use crate::support::*;
use futures::StreamExt;
use serde_json::Value;
use swoop_proto::v1 as pb;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::HealthCheckRequest;
use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
use tonic_reflection::pb::v1::ServerReflectionRequest;

/// The few fields of `google.protobuf.FileDescriptorProto` checked here.
#[derive(Clone, PartialEq, prost::Message)]
struct FileDescriptor {
    #[prost(string, optional, tag = "1")]
    name: Option<String>,
    #[prost(string, optional, tag = "2")]
    package: Option<String>,
    #[prost(message, repeated, tag = "6")]
    service: Vec<ServiceDescriptor>,
}

#[derive(Clone, PartialEq, prost::Message)]
struct ServiceDescriptor {
    #[prost(string, optional, tag = "1")]
    name: Option<String>,
    #[prost(message, repeated, tag = "2")]
    method: Vec<MethodDescriptor>,
}

#[derive(Clone, PartialEq, prost::Message)]
struct MethodDescriptor {
    #[prost(string, optional, tag = "1")]
    name: Option<String>,
}

/// The value of one exact series (`name{labels}`) of a scrape.
fn metric(scrape: &str, series: &str) -> Option<f64> {
    scrape.lines().find_map(|l| {
        let rest = l.strip_prefix(series)?;
        rest.strip_prefix(' ')?.trim().parse().ok()
    })
}

async fn reflect(server: &Server, request: MessageRequest) -> MessageResponse {
    let mut client = ServerReflectionClient::new(server.channel());
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(request),
    };
    let mut answers = client
        .server_reflection_info(futures::stream::iter(vec![req]))
        .await
        .expect("ServerReflectionInfo")
        .into_inner();
    let answer = answers
        .next()
        .await
        .expect("a reflection answer")
        .expect("a reflection answer");
    answer.message_response.expect("a reflection message")
}

#[tokio::test]
async fn grpc_health_and_reflection() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let mut health = server.health();
    for service in [
        "",
        "swoop.v1.LibraryService",
        "swoop.v1.PlannerService",
        "swoop.v1.TrainingService",
    ] {
        let status = health
            .check(HealthCheckRequest {
                service: service.into(),
            })
            .await
            .unwrap_or_else(|e| panic!("Health/Check {service:?}: {e:?}"))
            .into_inner()
            .status;
        assert_eq!(status, ServingStatus::Serving as i32, "{service:?}");
    }
    let unknown = health
        .check(HealthCheckRequest {
            service: "swoop.v1.Nope".into(),
        })
        .await
        .expect_err("an unknown service has no health");
    assert_eq!(unknown.code(), tonic::Code::NotFound);

    // Reflection lists every service and serves the descriptors.
    let MessageResponse::ListServicesResponse(list) =
        reflect(&server, MessageRequest::ListServices(String::new())).await
    else {
        panic!("not a service list");
    };
    let names: Vec<&str> = list.service.iter().map(|s| s.name.as_str()).collect();
    for want in [
        "swoop.v1.LibraryService",
        "swoop.v1.PlannerService",
        "swoop.v1.TrainingService",
        "grpc.health.v1.Health",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let MessageResponse::FileDescriptorResponse(files) = reflect(
        &server,
        MessageRequest::FileContainingSymbol("swoop.v1.LibraryService".into()),
    )
    .await
    else {
        panic!("not a file descriptor");
    };
    let files: Vec<FileDescriptor> = files
        .file_descriptor_proto
        .iter()
        .map(|b| prost::Message::decode(b.as_slice()).expect("a FileDescriptorProto"))
        .collect();
    let library = files
        .iter()
        .find(|f| f.name.as_deref() == Some("swoop/v1/library.proto"))
        .unwrap_or_else(|| panic!("library.proto not served: {files:?}"));
    assert_eq!(library.package.as_deref(), Some("swoop.v1"));
    let service = &library.service[0];
    assert_eq!(service.name.as_deref(), Some("LibraryService"));
    let methods: Vec<&str> = service.method.iter().filter_map(|m| m.name.as_deref()).collect();
    for want in [
        "Lookup",
        "BatchLookup",
        "ExportLibrary",
        "ImportLibrary",
        "ReportOutcome",
    ] {
        assert!(methods.contains(&want), "{want} missing from {methods:?}");
    }
    let MessageResponse::FileDescriptorResponse(training) = reflect(
        &server,
        MessageRequest::FileContainingSymbol("swoop.v1.TrainingService".into()),
    )
    .await
    else {
        panic!("not a file descriptor");
    };
    assert!(!training.file_descriptor_proto.is_empty());
    // An unknown symbol: NOT_FOUND (as a status of the stream).
    let mut client = ServerReflectionClient::new(server.channel());
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::FileContainingSymbol("swoop.v1.Nope".into())),
    };
    let mut answers = client
        .server_reflection_info(futures::stream::iter(vec![req]))
        .await
        .expect("ServerReflectionInfo")
        .into_inner();
    match answers.next().await {
        Some(Err(s)) => assert_eq!(s.code(), tonic::Code::NotFound, "{s:?}"),
        Some(Ok(r)) => match r.message_response {
            Some(MessageResponse::ErrorResponse(e)) => assert_eq!(e.error_code, tonic::Code::NotFound as i32),
            other => panic!("an unknown symbol was answered: {other:?}"),
        },
        None => panic!("no answer for an unknown symbol"),
    }
    server.assert_healthy().await;
}

#[tokio::test]
async fn http_health_metrics_and_openapi() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let (status, body) = server.get_text("/healthz").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(body.trim(), "ok");
    let (status, ready) = server.get_json("/readyz").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(ready["status"], "ready");

    // Some traffic on both transports, and a job.
    let job = train(&server, course_spec("lab", 10, 0)).await;
    let maneuvers = all_maneuvers(&server, None, 1000).await;
    let id = maneuvers[0].id;
    server.get_ok("/v1/stats").await;
    server.get_ok("/v1/stats").await;
    server.get_ok(&format!("/v1/maneuvers/{id}")).await;
    server.get_ok(&format!("/v1/maneuvers/{}", maneuvers[1].id)).await;
    let (status, _) = server.get_json("/v1/maneuvers/999999").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (status, _) = server.get_json("/v1/no/such/route").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    stats(&server).await;
    let mut library = server.library();
    library
        .lookup(pb::LookupRequest {
            state: maneuvers[0].state.clone(),
            closure: None,
            ..Default::default()
        })
        .await
        .expect("Lookup");
    let missing = library.get_maneuver(pb::GetManeuverRequest { id: 999_999 }).await;
    assert_eq!(missing.unwrap_err().code(), tonic::Code::NotFound);
    let s = stats(&server).await;

    let resp = server
        .http()
        .get(server.url("/metrics"))
        .send()
        .await
        .expect("GET /metrics");
    assert_eq!(resp.status(), StatusCode::OK);
    let content_type = resp.headers()["content-type"].to_str().unwrap().to_string();
    assert!(content_type.starts_with("text/plain"), "{content_type}");
    let scrape = resp.text().await.unwrap();
    let count = |series: &str| metric(&scrape, series).unwrap_or_else(|| panic!("{series} missing from:\n{scrape}"));
    assert!(scrape.contains("# TYPE swoop_requests_total counter"));
    // HTTP by route template (not the raw path), gRPC by method.
    assert_eq!(
        count("swoop_requests_total{transport=\"http\",route=\"/v1/stats\",status=\"200\"}"),
        2.0
    );
    assert_eq!(
        count("swoop_requests_total{transport=\"http\",route=\"/v1/maneuvers/{id}\",status=\"200\"}"),
        2.0
    );
    assert_eq!(
        count("swoop_requests_total{transport=\"http\",route=\"/v1/maneuvers/{id}\",status=\"404\"}"),
        1.0
    );
    assert!(
        !scrape.contains(&format!("/v1/maneuvers/{id}\"")),
        "a raw path became a label"
    );
    assert!(
        !scrape.contains("/v1/no/such/route"),
        "an unmatched path became a label"
    );
    assert!(
        count("swoop_requests_total{transport=\"grpc\",route=\"/swoop.v1.LibraryService/GetStats\",status=\"OK\"}")
            >= 2.0
    );
    assert_eq!(
        count("swoop_requests_total{transport=\"grpc\",route=\"/swoop.v1.LibraryService/Lookup\",status=\"OK\"}"),
        1.0
    );
    assert_eq!(
        count(
            "swoop_requests_total{transport=\"grpc\",route=\"/swoop.v1.LibraryService/GetManeuver\",status=\"NOT_FOUND\"}"
        ),
        1.0
    );
    assert!(
        count("swoop_requests_total{transport=\"grpc\",route=\"/swoop.v1.TrainingService/SubmitJob\",status=\"OK\"}")
            >= 1.0
    );
    assert!(count("swoop_request_duration_seconds_count{transport=\"http\",route=\"/v1/stats\"}") >= 2.0);
    // Gauges.
    assert_eq!(count("swoop_jobs{state=\"succeeded\"}"), 1.0);
    assert_eq!(count("swoop_jobs{state=\"running\"}"), 0.0);
    assert_eq!(count("swoop_jobs{state=\"queued\"}"), 0.0);
    assert_eq!(count("swoop_library_maneuvers"), s.maneuvers as f64);
    assert_eq!(count("swoop_library_primitives"), job.primitives_written as f64);
    assert_eq!(count("swoop_index_maneuvers"), s.maneuvers as f64);
    assert!(
        count("swoop_lookups_total{result=\"confident\"}") + count("swoop_lookups_total{result=\"not_confident\"}")
            >= 1.0
    );

    let resp = server
        .http()
        .get(server.url("/openapi.json"))
        .send()
        .await
        .expect("GET /openapi.json");
    assert_eq!(resp.status(), StatusCode::OK);
    let content_type = resp.headers()["content-type"].to_str().unwrap().to_string();
    assert!(content_type.starts_with("application/json"), "{content_type}");
    let doc: Value = serde_json::from_str(&resp.text().await.unwrap()).expect("/openapi.json is JSON");
    assert!(
        doc["openapi"].as_str().is_some_and(|v| v.starts_with("3.")),
        "{}",
        doc["openapi"]
    );
    assert!(doc["paths"].is_object());
    assert!(doc["info"]["title"].is_string());
    server.assert_healthy().await;
}
