//! The harness: a temp dir with a fresh SQLite file, the real `swoop-server`
//! binary started on port 0 (the listening line parsed from its stdout, its
//! logs kept in a file), gRPC and HTTP clients for it, SIGTERM / SIGKILL,
//! and wait helpers. Every wait has a generous timeout so a broken server
//! fails the test instead of hanging it; no test asserts on elapsed time.

use serde_json::{json, Value};
use std::future::Future;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::Duration;
use swoop_proto::v1 as pb;
use tonic::transport::{Channel, Endpoint};

pub use pb::library_service_client::LibraryServiceClient;
pub use pb::planner_service_client::PlannerServiceClient;
pub use pb::training_service_client::TrainingServiceClient;
pub use reqwest::StatusCode;

pub const BIN: &str = env!("CARGO_BIN_EXE_swoop-server");

/// Until the listening line appears.
pub const START_TIMEOUT: Duration = Duration::from_secs(60);
/// A job (or any wait for a job's state).
pub const JOB_TIMEOUT: Duration = Duration::from_secs(300);
/// From SIGTERM / SIGKILL to the process's exit.
pub const EXIT_TIMEOUT: Duration = Duration::from_secs(60);
/// One request.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(120);

const POLL: Duration = Duration::from_millis(50);
/// A whole library travels in one gRPC message.
const MAX_MESSAGE: usize = 256 * 1024 * 1024;

/// `fut`, or a panic naming `what` once `limit` has passed.
pub async fn within<T>(limit: Duration, what: &str, fut: impl Future<Output = T>) -> T {
    match tokio::time::timeout(limit, fut).await {
        Ok(v) => v,
        Err(_) => panic!("timed out after {limit:?} waiting for {what}"),
    }
}

/// A temp dir holding one SQLite database and the logs of every server
/// started on it; removed on drop.
pub struct TestDir {
    dir: tempfile::TempDir,
    starts: AtomicU32,
}

impl TestDir {
    pub fn new() -> TestDir {
        TestDir {
            dir: tempfile::Builder::new()
                .prefix("swoop-e2e-")
                .tempdir()
                .expect("a temp dir"),
            starts: AtomicU32::new(0),
        }
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    pub fn database_url(&self) -> String {
        format!("sqlite://{}", self.path().join("swoop.db").display())
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    pub workers: usize,
    pub lease_s: f64,
    /// More flags for the binary (`--max-connections 200`, …).
    pub args: Vec<String>,
    /// Environment of the binary (`SWOOP_API_KEYS`, …).
    pub env: Vec<(String, String)>,
    /// Both listeners serve TLS; the clients trust this CA (PEM).
    pub tls_ca: Option<Vec<u8>>,
    /// Both listeners' host (port 0); default 127.0.0.1.
    pub host: &'static str,
    /// The process may exit instead of listening; the caller checks `exit_status`.
    pub expect_exit: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            workers: 1,
            lease_s: 15.0,
            args: Vec::new(),
            env: Vec::new(),
            tls_ca: None,
            host: "127.0.0.1",
            expect_exit: false,
        }
    }
}

/// A running `swoop-server` child; killed (SIGKILL) on drop if still running,
/// so a failing test leaves no process behind.
pub struct Server {
    child: Mutex<Child>,
    exit: Option<ExitStatus>,
    pub grpc_addr: SocketAddr,
    pub http_addr: SocketAddr,
    stdout_path: PathBuf,
    stderr_path: PathBuf,
    channel: Channel,
    http: reqwest::Client,
    /// "https" when the server serves TLS.
    scheme: &'static str,
}

/// An HTTP client that trusts `ca` (PEM) when given.
pub fn http_client(ca: Option<&[u8]>) -> reqwest::Client {
    // reqwest is built without a crypto provider of its own: use ring's.
    #[allow(deprecated)]
    let _ = rustls::crypto::ring::default_provider().install_default();
    let mut builder = reqwest::Client::builder().no_proxy().timeout(REQUEST_TIMEOUT);
    if let Some(ca) = ca {
        let cert = reqwest::Certificate::from_pem(ca).expect("the test CA is PEM");
        builder = builder.tls_certs_only([cert]);
    }
    builder.build().expect("an HTTP client")
}

impl Drop for Server {
    fn drop(&mut self) {
        if std::thread::panicking() {
            // The test failed: show what the server logged (the temp dir goes).
            let err = self.stderr();
            let lines: Vec<&str> = err.lines().collect();
            let tail = lines[lines.len().saturating_sub(60)..].join("\n");
            eprintln!(
                "--- swoop-server (grpc={} http={}) stderr, last lines ---\n{tail}",
                self.grpc_addr, self.http_addr
            );
        }
        if self.exit.is_none() {
            let child = self.child.get_mut().unwrap_or_else(PoisonError::into_inner);
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// `swoop-server listening grpc=HOST:PORT http=HOST:PORT`
fn parse_listening(line: &str) -> Option<(SocketAddr, SocketAddr)> {
    let rest = line.strip_prefix("swoop-server listening ")?;
    let mut parts = rest.split(' ');
    let grpc = parts.next()?.strip_prefix("grpc=")?.parse().ok()?;
    let http = parts.next()?.strip_prefix("http=")?.parse().ok()?;
    if parts.next().is_some() {
        return None;
    }
    Some((grpc, http))
}

impl Server {
    pub async fn start(dir: &TestDir) -> Server {
        Server::start_with(dir, Options::default()).await
    }

    /// Start the binary on `dir`'s database, both listeners on port 0, and
    /// wait for its one listening line.
    pub async fn start_with(dir: &TestDir, options: Options) -> Server {
        let n = dir.starts.fetch_add(1, Ordering::SeqCst);
        let stdout_path = dir.path().join(format!("server-{n}.stdout"));
        let stderr_path = dir.path().join(format!("server-{n}.stderr"));
        let stdout = std::fs::File::create(&stdout_path).expect("stdout file");
        let stderr = std::fs::File::create(&stderr_path).expect("stderr file");
        let child = Command::new(BIN)
            .arg("--database")
            .arg(dir.database_url())
            .arg("--grpc-addr")
            .arg(format!("{}:0", options.host))
            .arg("--http-addr")
            .arg(format!("{}:0", options.host))
            .arg("--workers")
            .arg(options.workers.to_string())
            .arg("--lease-s")
            .arg(options.lease_s.to_string())
            // Tests run many servers at once on a few cores: shed on a
            // lagging runtime only where a test asks (its own args win).
            .args(["--max-queue-wait-s", "30"])
            .args(&options.args)
            .envs(options.env.iter().map(|(k, v)| (k, v)))
            .env("SWOOP_LOG", "info")
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(stderr)
            .spawn()
            .expect("spawn swoop-server");
        let mut server = Server {
            child: Mutex::new(child),
            exit: None,
            grpc_addr: "127.0.0.1:0".parse().unwrap(),
            http_addr: "127.0.0.1:0".parse().unwrap(),
            stdout_path,
            stderr_path,
            channel: Endpoint::from_static("http://127.0.0.1:1").connect_lazy(),
            http: http_client(options.tls_ca.as_deref()),
            scheme: if options.tls_ca.is_some() { "https" } else { "http" },
        };
        let deadline = tokio::time::Instant::now() + START_TIMEOUT;
        let (grpc, http) = loop {
            let out = server.stdout();
            if let Some(line) = out.lines().next().filter(|_| out.contains('\n')) {
                break parse_listening(line)
                    .unwrap_or_else(|| panic!("unexpected first stdout line {line:?}; stderr:\n{}", server.stderr()));
            }
            if let Some(status) = server.exited() {
                server.exit = Some(status);
                if options.expect_exit {
                    return server;
                }
                panic!(
                    "swoop-server exited with {status} before listening; stderr:\n{}",
                    server.stderr()
                );
            }
            if tokio::time::Instant::now() > deadline {
                panic!(
                    "no listening line within {START_TIMEOUT:?}; stderr:\n{}",
                    server.stderr()
                );
            }
            tokio::time::sleep(POLL).await;
        };
        server.grpc_addr = grpc;
        server.http_addr = http;
        let mut endpoint = Endpoint::from_shared(format!("{}://localhost:{}", server.scheme, grpc.port()))
            .expect("an endpoint")
            .timeout(REQUEST_TIMEOUT)
            .connect_timeout(Duration::from_secs(30));
        if let Some(ca) = &options.tls_ca {
            let tls = tonic::transport::ClientTlsConfig::new()
                .ca_certificate(tonic::transport::Certificate::from_pem(ca))
                .domain_name("localhost");
            endpoint = endpoint.tls_config(tls).expect("a TLS client config");
        }
        server.channel = endpoint.connect_lazy();
        server
    }

    /// The exit status, once the process has ended (`Options::expect_exit`).
    pub fn exit_status(&self) -> Option<ExitStatus> {
        self.exit
    }

    fn exited(&self) -> Option<ExitStatus> {
        let mut child = self.child.lock().unwrap_or_else(PoisonError::into_inner);
        child.try_wait().expect("try_wait")
    }

    fn pid(&self) -> u32 {
        self.child.lock().unwrap_or_else(PoisonError::into_inner).id()
    }

    pub fn stdout(&self) -> String {
        std::fs::read_to_string(&self.stdout_path).unwrap_or_default()
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }

    // ---- gRPC ----

    pub fn channel(&self) -> Channel {
        self.channel.clone()
    }

    pub fn library(&self) -> LibraryServiceClient<Channel> {
        LibraryServiceClient::new(self.channel())
            .max_decoding_message_size(MAX_MESSAGE)
            .max_encoding_message_size(MAX_MESSAGE)
    }

    pub fn training(&self) -> TrainingServiceClient<Channel> {
        TrainingServiceClient::new(self.channel())
    }

    pub fn planner(&self) -> PlannerServiceClient<Channel> {
        PlannerServiceClient::new(self.channel()).max_decoding_message_size(MAX_MESSAGE)
    }

    pub fn health(&self) -> tonic_health::pb::health_client::HealthClient<Channel> {
        tonic_health::pb::health_client::HealthClient::new(self.channel())
    }

    // ---- HTTP ----

    pub fn url(&self, path: &str) -> String {
        match self.scheme {
            // The test certificate names `localhost`.
            "https" => format!("https://localhost:{}{}", self.http_addr.port(), path),
            _ => format!("http://{}{}", self.http_addr, path),
        }
    }

    pub fn http(&self) -> &reqwest::Client {
        &self.http
    }

    async fn answer(resp: reqwest::Response, what: &str) -> (StatusCode, String) {
        let status = resp.status();
        let text = resp
            .text()
            .await
            .unwrap_or_else(|e| panic!("{what}: reading the body: {e}"));
        (status, text)
    }

    fn json_of(what: &str, status: StatusCode, text: &str) -> Value {
        serde_json::from_str(text).unwrap_or_else(|e| panic!("{what}: answer {status} is not JSON ({e}): {text:?}"))
    }

    /// Any request; the status and the body as text.
    pub async fn send(&self, method: reqwest::Method, path: &str, body: Option<String>) -> (StatusCode, String) {
        let what = format!("{method} {path}");
        let mut req = self.http.request(method, self.url(path));
        if let Some(body) = body {
            req = req.header("content-type", "application/json").body(body);
        }
        let resp = req.send().await.unwrap_or_else(|e| panic!("{what}: {e}"));
        Server::answer(resp, &what).await
    }

    pub async fn get_text(&self, path: &str) -> (StatusCode, String) {
        self.send(reqwest::Method::GET, path, None).await
    }

    pub async fn get_json(&self, path: &str) -> (StatusCode, Value) {
        let (status, text) = self.get_text(path).await;
        (status, Server::json_of(&format!("GET {path}"), status, &text))
    }

    pub async fn post_raw(&self, path: &str, body: impl Into<String>) -> (StatusCode, Value) {
        let (status, text) = self.send(reqwest::Method::POST, path, Some(body.into())).await;
        (status, Server::json_of(&format!("POST {path}"), status, &text))
    }

    pub async fn post_json(&self, path: &str, body: &Value) -> (StatusCode, Value) {
        self.post_raw(path, body.to_string()).await
    }

    pub async fn delete_json(&self, path: &str) -> (StatusCode, Value) {
        let (status, text) = self.send(reqwest::Method::DELETE, path, None).await;
        (status, Server::json_of(&format!("DELETE {path}"), status, &text))
    }

    /// A JSON answer that must be 2xx.
    pub async fn get_ok(&self, path: &str) -> Value {
        let (status, v) = self.get_json(path).await;
        assert!(status.is_success(), "GET {path}: {status} {v}");
        v
    }

    pub async fn post_ok(&self, path: &str, body: &Value) -> Value {
        let (status, v) = self.post_json(path, body).await;
        assert!(status.is_success(), "POST {path} {body}: {status} {v}");
        v
    }

    /// Server-sent events of `path` until the server ends the stream:
    /// (event name, data) in order.
    pub async fn sse(&self, path: &str) -> Vec<(String, String)> {
        use futures::StreamExt;
        let resp = self
            .http
            .get(self.url(path))
            .timeout(JOB_TIMEOUT)
            .send()
            .await
            .unwrap_or_else(|e| panic!("GET {path}: {e}"));
        assert_eq!(resp.status(), StatusCode::OK, "GET {path}");
        let content_type = resp
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string();
        assert!(
            content_type.starts_with("text/event-stream"),
            "content-type {content_type}"
        );
        let mut body = resp.bytes_stream();
        let mut buffer = String::new();
        let mut events = Vec::new();
        within(JOB_TIMEOUT, "the end of the event stream", async {
            while let Some(chunk) = body.next().await {
                let chunk = chunk.unwrap_or_else(|e| panic!("GET {path}: reading the stream: {e}"));
                buffer.push_str(std::str::from_utf8(&chunk).expect("UTF-8 events"));
                while let Some(end) = buffer.find("\n\n") {
                    let block: String = buffer.drain(..end + 2).collect();
                    let mut name = String::from("message");
                    let mut data: Vec<&str> = Vec::new();
                    for line in block.lines() {
                        if let Some(v) = line.strip_prefix("event:") {
                            name = v.trim_start().to_string();
                        } else if let Some(v) = line.strip_prefix("data:") {
                            data.push(v.strip_prefix(' ').unwrap_or(v));
                        }
                    }
                    // Blocks of comments only are keep-alives.
                    if !data.is_empty() {
                        events.push((name, data.join("\n")));
                    }
                }
            }
        })
        .await;
        assert!(buffer.trim().is_empty(), "unterminated event at the end: {buffer:?}");
        events
    }

    // ---- lifecycle ----

    async fn wait_exit(&mut self) -> ExitStatus {
        let status = within(EXIT_TIMEOUT, "swoop-server to exit", async {
            loop {
                if let Some(s) = self.exited() {
                    return s;
                }
                tokio::time::sleep(POLL).await;
            }
        })
        .await;
        self.exit = Some(status);
        status
    }

    /// SIGTERM, then wait for the exit.
    pub async fn terminate(&mut self) -> ExitStatus {
        assert!(self.exit.is_none(), "the server has already exited");
        // SAFETY: kill(2) on the pid of our own, not yet reaped, child.
        let rc = unsafe { libc::kill(self.pid() as libc::pid_t, libc::SIGTERM) };
        assert_eq!(rc, 0, "kill(SIGTERM) failed");
        self.wait_exit().await
    }

    /// SIGKILL, then wait for the exit.
    pub async fn kill(&mut self) -> ExitStatus {
        assert!(self.exit.is_none(), "the server has already exited");
        self.child
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
            .kill()
            .expect("SIGKILL");
        self.wait_exit().await
    }

    /// SIGTERM must end the server cleanly: exit 0, one stdout line, no panic.
    pub async fn stop(&mut self) {
        let status = self.terminate().await;
        assert!(
            status.success(),
            "swoop-server exited with {status} after SIGTERM; stderr:\n{}",
            self.stderr()
        );
        self.assert_clean_output();
    }

    /// Exactly the listening line on stdout, and no panic in the logs.
    pub fn assert_clean_output(&self) {
        let out = self.stdout();
        assert_eq!(out.lines().count(), 1, "stdout must be one line, got {out:?}");
        assert!(parse_listening(out.lines().next().unwrap()).is_some(), "stdout {out:?}");
        let err = self.stderr();
        assert!(!err.contains("panicked"), "the server panicked:\n{err}");
    }

    /// Still answering on both transports, and no panic so far.
    pub async fn assert_healthy(&self) {
        assert!(self.exit.is_none(), "the server has exited");
        if let Some(status) = self.exited() {
            panic!("the server exited with {status}; stderr:\n{}", self.stderr());
        }
        let (status, body) = self.get_text("/healthz").await;
        assert_eq!(status, StatusCode::OK, "/healthz: {body}");
        let serving = self
            .health()
            .check(tonic_health::pb::HealthCheckRequest { service: String::new() })
            .await
            .expect("gRPC health check")
            .into_inner()
            .status;
        assert_eq!(
            serving,
            tonic_health::pb::health_check_response::ServingStatus::Serving as i32
        );
        self.assert_clean_output();
    }
}

// ---- jobs ----

pub fn course_spec(course: &str, iterations: u32, seed: u64) -> pb::JobSpec {
    pb::JobSpec {
        target: Some(pb::job_spec::Target::Course(course.into())),
        iterations: Some(iterations),
        epsilon: None,
        seed: Some(seed),
        passes: None,
    }
}

pub fn catalog_spec(iterations: u32, seed: u64) -> pb::JobSpec {
    pb::JobSpec {
        target: Some(pb::job_spec::Target::Catalog("standard".into())),
        iterations: Some(iterations),
        epsilon: None,
        seed: Some(seed),
        passes: None,
    }
}

pub fn state_of(job: &pb::Job) -> pb::JobState {
    pb::JobState::try_from(job.state).unwrap_or_else(|_| panic!("unknown job state {}", job.state))
}

pub fn is_terminal(job: &pb::Job) -> bool {
    matches!(
        state_of(job),
        pb::JobState::Succeeded | pb::JobState::Failed | pb::JobState::Canceled
    )
}

pub async fn submit(server: &Server, spec: pb::JobSpec) -> pb::Job {
    server
        .training()
        .submit_job(pb::SubmitJobRequest { spec: Some(spec) })
        .await
        .expect("SubmitJob")
        .into_inner()
}

pub async fn get_job(server: &Server, id: i64) -> pb::Job {
    server
        .training()
        .get_job(pb::GetJobRequest { id })
        .await
        .expect("GetJob")
        .into_inner()
}

/// Poll the job until `done` holds; panics if it ends (or time runs out) first.
pub async fn wait_job(server: &Server, id: i64, what: &str, done: impl Fn(&pb::Job) -> bool) -> pb::Job {
    within(JOB_TIMEOUT, &format!("job {id}: {what}"), async {
        loop {
            let job = get_job(server, id).await;
            if done(&job) {
                return job;
            }
            assert!(!is_terminal(&job), "job {id} ended before {what}: {job:?}");
            tokio::time::sleep(POLL).await;
        }
    })
    .await
}

/// Poll the job until it ends.
pub async fn wait_end(server: &Server, id: i64) -> pb::Job {
    within(JOB_TIMEOUT, &format!("job {id} to end"), async {
        loop {
            let job = get_job(server, id).await;
            if is_terminal(&job) {
                return job;
            }
            tokio::time::sleep(POLL).await;
        }
    })
    .await
}

/// Submit and wait for success.
pub async fn train(server: &Server, spec: pb::JobSpec) -> pb::Job {
    let job = submit(server, spec).await;
    let done = wait_end(server, job.id).await;
    assert_eq!(state_of(&done), pb::JobState::Succeeded, "job failed: {done:?}");
    done
}

// ---- library ----

pub async fn export(server: &Server) -> String {
    server
        .library()
        .export_library(pb::ExportLibraryRequest {})
        .await
        .expect("ExportLibrary")
        .into_inner()
        .library_json
}

pub async fn stats(server: &Server) -> pb::LibraryStats {
    server
        .library()
        .get_stats(pb::GetStatsRequest {})
        .await
        .expect("GetStats")
        .into_inner()
}

/// Every maneuver (optionally of one job), page by page, by id.
pub async fn all_maneuvers(server: &Server, job_id: Option<i64>, page_size: u32) -> Vec<pb::Maneuver> {
    let mut out: Vec<pb::Maneuver> = Vec::new();
    let mut token = String::new();
    loop {
        let page = server
            .library()
            .list_maneuvers(pb::ListManeuversRequest {
                page_size,
                page_token: token.clone(),
                job_id,
                ..Default::default()
            })
            .await
            .expect("ListManeuvers")
            .into_inner();
        assert!(page.maneuvers.len() <= page_size as usize);
        out.extend(page.maneuvers);
        if page.next_page_token.is_empty() {
            break;
        }
        token = page.next_page_token;
        assert!(out.len() < 1_000_000, "paging does not end");
    }
    assert!(out.windows(2).all(|w| w[0].id < w[1].id), "maneuvers out of id order");
    out
}

pub async fn get_maneuver(server: &Server, id: i64) -> pb::Maneuver {
    server
        .library()
        .get_maneuver(pb::GetManeuverRequest { id })
        .await
        .expect("GetManeuver")
        .into_inner()
}

// ---- proto → the REST JSON shape, to compare the transports exactly ----

pub fn vec3_json(v: &Option<pb::Vec3>) -> Value {
    let v = v.as_ref().expect("a Vec3");
    json!([v.x, v.y, v.z])
}

pub fn state_json(s: &pb::ManeuverState) -> Value {
    json!({
        "entry_speed_mps": s.entry_speed_mps,
        "shape_m": s.shape_m.iter().map(|p| json!([p.x, p.y, p.z])).collect::<Vec<_>>(),
    })
}

pub fn primitive_json(p: &pb::Primitive) -> Value {
    json!({
        "duration_s": p.duration_s,
        "roll_rad": p.roll_rad,
        "pitch_rad": p.pitch_rad,
        "yaw_rate_radps": p.yaw_rate_radps,
    })
}

pub fn lookup_json(r: &pb::LookupResponse) -> Value {
    let mut json = json!({
        "confident": r.confident,
        "maneuver_id": r.maneuver_id,
        "maneuver_label": r.maneuver_label,
        "distance": r.distance.as_ref().map(|d| json!({"du_mps": d.du_mps, "dlambda_m": d.dlambda_m})),
        "primitive_id": r.primitive_id,
        "primitive": r.primitive.as_ref().map(primitive_json),
        "q": r.q,
        "visits": r.visits,
    });
    if !r.alternatives.is_empty() {
        json["alternatives"] = Value::Array(r.alternatives.iter().map(lookup_json).collect());
    }
    json
}

pub fn plan_json(p: &pb::PlanResponse) -> Value {
    json!({
        "speed_scale": p.speed_scale,
        "duration_s": p.duration_s,
        "length_m": p.length_m,
        "waypoints_m": p.waypoints_m.iter().map(|w| json!([w.x, w.y, w.z])).collect::<Vec<_>>(),
        "samples": p.samples.iter().map(|s| json!({
            "t_s": s.t_s,
            "position_m": vec3_json(&s.position_m),
            "velocity_mps": vec3_json(&s.velocity_mps),
            "acceleration_mps2": vec3_json(&s.acceleration_mps2),
        })).collect::<Vec<_>>(),
        "turns": p.turns.iter().map(|t| json!({
            "index": t.index,
            "corner_m": vec3_json(&t.corner_m),
            "turn_angle_deg": t.turn_angle_deg,
            "entry_time_s": t.entry_time_s,
            "exit_time_s": t.exit_time_s,
            "state": t.state.as_ref().map(state_json),
            "decision": t.decision.as_ref().map(lookup_json),
        })).collect::<Vec<_>>(),
    })
}

/// The gRPC and REST answers must be equal field by field (floats exactly);
/// on a difference, name the first differing path.
pub fn assert_same(grpc: &Value, rest: &Value, what: &str) {
    fn diff(a: &Value, b: &Value, path: &str) -> Option<String> {
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => diff(p, q, &format!("{path}.{k}")),
                    (p, q) => Some(format!("{path}.{k}: {p:?} vs {q:?}")),
                })
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
                .iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (p, q))| diff(p, q, &format!("{path}[{i}]"))),
            (Value::Number(x), Value::Number(y)) => {
                let same = if x.is_f64() || y.is_f64() {
                    x.as_f64().map(f64::to_bits) == y.as_f64().map(f64::to_bits)
                } else {
                    x == y
                };
                (!same).then(|| format!("{path}: {x} vs {y}"))
            }
            _ => (a != b).then(|| format!("{path}: {a} vs {b}")),
        }
    }
    if let Some(d) = diff(grpc, rest, "") {
        panic!("{what}: gRPC and REST answers differ at {d}");
    }
}

/// A state as the REST body wants it.
pub fn state_body(s: &pb::ManeuverState) -> Value {
    state_json(s)
}

/// Keys of the three roles, as `SWOOP_API_KEYS` takes them.
pub const READER_KEY: &str = "reader-secret-0123456789";
pub const VEHICLE_KEY: &str = "vehicle-secret-0123456789";
pub const OPERATOR_KEY: &str = "operator-secret-0123456789";

pub fn three_keys() -> (String, String) {
    (
        "SWOOP_API_KEYS".to_string(),
        format!("ro:reader:{READER_KEY},car:vehicle:{VEHICLE_KEY},ops:operator:{OPERATOR_KEY}"),
    )
}

/// `req` with `authorization: Bearer key` when a key is given.
pub fn with_key<T>(mut req: tonic::Request<T>, key: Option<&str>) -> tonic::Request<T> {
    if let Some(key) = key {
        req.metadata_mut()
            .insert("authorization", format!("Bearer {key}").parse().expect("an ASCII key"));
    }
    req
}

impl Server {
    /// Any request with an optional key and content type; the status, headers and body.
    pub async fn send_as(
        &self,
        key: Option<&str>,
        method: reqwest::Method,
        path: &str,
        body: Option<(&str, String)>,
    ) -> (StatusCode, reqwest::header::HeaderMap, String) {
        let what = format!("{method} {path}");
        let mut req = self.http.request(method, self.url(path));
        if let Some(key) = key {
            req = req.bearer_auth(key);
        }
        if let Some((content_type, body)) = body {
            req = req.header("content-type", content_type).body(body);
        }
        let resp = req.send().await.unwrap_or_else(|e| panic!("{what}: {e}"));
        let headers = resp.headers().clone();
        let (status, text) = Server::answer(resp, &what).await;
        (status, headers, text)
    }

    /// The server's resident memory in KiB, from /proc.
    pub fn rss_kib(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.pid())).expect("/proc/PID/status");
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .expect("VmRSS in /proc/PID/status")
    }

    /// The process's peak resident memory so far (VmHWM), KiB.
    pub fn peak_rss_kib(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.pid())).expect("/proc/PID/status");
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .expect("VmHWM in /proc/PID/status")
    }

    /// SIGHUP: reload the keys.
    pub fn hangup(&self) {
        // SAFETY: kill(2) on the pid of our own, not yet reaped, child.
        let rc = unsafe { libc::kill(self.pid() as libc::pid_t, libc::SIGHUP) };
        assert_eq!(rc, 0, "kill(SIGHUP) failed");
    }
}

/// Raise this test process's descriptor limit (many sockets at once).
pub fn raise_nofile() -> u64 {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit/setrlimit only read and write the struct we pass.
    unsafe {
        libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim);
        lim.rlim_cur = lim.rlim_max;
        libc::setrlimit(libc::RLIMIT_NOFILE, &lim);
        libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim);
    }
    #[allow(clippy::unnecessary_cast)] // rlim_t is not u64 on every unix
    let n = lim.rlim_cur as u64;
    n
}
