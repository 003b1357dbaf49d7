//! End-to-end tests of `swoop-server`: the real binary (`CARGO_BIN_EXE`),
//! started on port 0 over a fresh SQLite file in a temp dir per test, driven
//! with real gRPC (tonic) and HTTP (reqwest) clients. No mocks.
//!
//! Run with `cargo test -p swoop-server --test e2e`.

mod auth;
mod bad_input;
mod jobs;
mod library;
mod limits;
mod ops;
mod plan;
mod restart;
mod stream;
mod support;
mod tls;
