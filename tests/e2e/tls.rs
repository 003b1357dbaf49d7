//! TLS on both listeners with a certificate the test makes: a client that
//! trusts the test CA connects over REST and gRPC; a plain-text client is
//! refused on both ports.

use crate::support::*;

/// A CA and a `localhost` leaf it signed, as PEM files in `dir`; the CA's PEM.
fn make_certificates(dir: &std::path::Path) -> Vec<u8> {
    let ca_key = rcgen::KeyPair::generate().unwrap();
    let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
    ca_params
        .distinguished_name
        .push(rcgen::DnType::CommonName, "swoop test CA");
    let ca = ca_params.self_signed(&ca_key).unwrap();
    let issuer = rcgen::Issuer::new(ca_params, ca_key);
    let leaf_key = rcgen::KeyPair::generate().unwrap();
    let leaf_params = rcgen::CertificateParams::new(vec!["localhost".to_string()]).unwrap();
    let leaf = leaf_params.signed_by(&leaf_key, &issuer).unwrap();
    std::fs::write(dir.join("server.pem"), leaf.pem()).unwrap();
    std::fs::write(dir.join("server.key"), leaf_key.serialize_pem()).unwrap();
    ca.pem().into_bytes()
}

#[tokio::test]
async fn both_listeners_serve_tls_and_refuse_plain_text() {
    let dir = TestDir::new();
    let ca = make_certificates(dir.path());
    let options = Options {
        args: vec![
            "--tls-cert".into(),
            dir.path().join("server.pem").display().to_string(),
            "--tls-key".into(),
            dir.path().join("server.key").display().to_string(),
        ],
        tls_ca: Some(ca.clone()),
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let (status, body) = server.get_text("/healthz").await;
    assert_eq!((status, body.as_str()), (StatusCode::OK, "ok\n"));
    let stats = server.get_ok("/v1/stats").await;
    assert_eq!(stats["maneuvers"], 0);
    let health = server
        .health()
        .check(tonic_health::pb::HealthCheckRequest::default())
        .await
        .expect("gRPC health over TLS");
    assert_eq!(health.into_inner().status, 1);
    server
        .library()
        .get_stats(swoop_proto::v1::GetStatsRequest {})
        .await
        .expect("GetStats over TLS");

    // Plain text to the TLS ports: no answer.
    let plain = http_client(None);
    let refused = plain
        .get(format!("http://127.0.0.1:{}/healthz", server.http_addr.port()))
        .send()
        .await;
    assert!(
        refused.as_ref().map_or(true, |r| !r.status().is_success()),
        "plain HTTP answered: {refused:?}"
    );
    let channel = tonic::transport::Endpoint::from_shared(format!("http://{}", server.grpc_addr))
        .unwrap()
        .timeout(std::time::Duration::from_secs(10))
        .connect_lazy();
    let err = tonic_health::pb::health_client::HealthClient::new(channel)
        .check(tonic_health::pb::HealthCheckRequest::default())
        .await;
    assert!(err.is_err(), "plain gRPC answered: {err:?}");
    // A client that does not trust the CA is refused too.
    let untrusting = reqwest::Client::builder().no_proxy().build().unwrap();
    assert!(untrusting.get(server.url("/healthz")).send().await.is_err());
    server.stop().await;
}
