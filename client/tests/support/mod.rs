//! What the client's tests share: a real swoop server started in the test
//! process (a temporary SQLite file, ephemeral ports, reached over gRPC like
//! any remote server) and running the real `swoop` binary.

#![allow(dead_code)] // each test file uses its own part

pub mod proxy;
pub mod svg;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use swoop_core::library::Library;
use swoop_proto::v1 as pb;
use swoop_proto::v1::library_service_client::LibraryServiceClient;
use swoop_server::server::{start, RunningServer, ServerConfig};

pub struct TestServer {
    pub url: String,
    running: Option<RunningServer>,
    pub runtime: tokio::runtime::Runtime,
    _dir: tempfile::TempDir,
}

impl TestServer {
    pub fn start() -> TestServer {
        let dir = tempfile::tempdir().unwrap();
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        let running = runtime
            .block_on(start(ServerConfig::local(format!(
                "sqlite://{}",
                dir.path().join("library.db").display()
            ))))
            .unwrap();
        TestServer {
            url: format!("http://{}", running.grpc_addr),
            running: Some(running),
            runtime,
            _dir: dir,
        }
    }

    /// Adds `library` over gRPC; returns how many maneuvers it stored.
    pub fn import(&self, library: &Library) -> u64 {
        let url = self.url.clone();
        let library_json = library.to_json();
        self.runtime.block_on(async move {
            let mut client = LibraryServiceClient::connect(url)
                .await
                .unwrap()
                .max_encoding_message_size(64 << 20);
            client
                .import_library(pb::ImportLibraryRequest {
                    library_json,
                    replace: false,
                })
                .await
                .unwrap()
                .into_inner()
                .maneuvers
        })
    }
}

impl TestServer {
    /// Stop the server now (graceful shutdown); the URL then refuses connections.
    pub fn stop(&mut self) {
        if let Some(running) = self.running.take() {
            let _ = self.runtime.block_on(running.shutdown());
        }
    }

    /// The library's counts and total visits, over gRPC.
    pub fn stats(&self) -> pb::LibraryStats {
        let url = self.url.clone();
        self.runtime.block_on(async move {
            LibraryServiceClient::connect(url)
                .await
                .unwrap()
                .get_stats(pb::GetStatsRequest {})
                .await
                .unwrap()
                .into_inner()
        })
    }

    /// Report an outcome over gRPC; the answer's `counted`.
    pub fn report_outcome(&self, request: pb::ReportOutcomeRequest) -> bool {
        let url = self.url.clone();
        self.runtime.block_on(async move {
            LibraryServiceClient::connect(url)
                .await
                .unwrap()
                .report_outcome(request)
                .await
                .unwrap()
                .into_inner()
                .counted
        })
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        if let Some(running) = self.running.take() {
            let _ = self.runtime.block_on(running.shutdown());
        }
    }
}

/// The `swoop` binary with `args`, without the server or key from the environment.
pub fn swoop(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swoop"))
        .args(args)
        .env_remove("SWOOP_SERVER")
        .env_remove("SWOOP_API_KEY")
        .output()
        .expect("run swoop")
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

pub fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "failed: {}", stderr(out));
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

/// A one-line error naming `needle`, a non-zero exit, no panic.
pub fn assert_one_line_error(out: &Output, needle: &str) {
    let err = stderr(out);
    assert!(!out.status.success(), "succeeded, stderr: {err}");
    assert!(err.contains(needle), "{needle:?} not in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("swoop: error: "), "{err}");
}

/// A local port nothing listens on (bound, then freed).
pub fn dead_url() -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    drop(listener);
    format!("http://127.0.0.1:{port}")
}

/// A maze library, trained once for all the tests here (40 episodes per turn, seed 0).
pub fn maze_library() -> &'static Path {
    static LIBRARY: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, path) = LIBRARY.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("maze.swooplib.json");
        let out = swoop(&[
            "train",
            "--course",
            "maze",
            "--iterations",
            "40",
            "--library",
            path.to_str().unwrap(),
            "--json",
        ]);
        json(&out);
        (dir, path)
    });
    path
}

pub fn server_with_maze() -> TestServer {
    let server = TestServer::start();
    assert!(server.import(&Library::load(maze_library()).unwrap()) > 0);
    server
}
