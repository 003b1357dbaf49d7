//! The typed remote client: a connection to a swoop server over gRPC, the
//! server's library as a `PrimitiveSource`, and training jobs watched to
//! their end.

pub mod connect;
pub mod convert;
pub mod credentials;
pub mod interrupt;
pub mod job;
pub mod source;

pub use connect::{Remote, DEFAULT_SERVER};
pub use source::RemoteLibrary;

use anyhow::{Context, Result};

/// The runtime remote commands run their calls on. Two workers: the calls
/// are I/O, and a flight blocking on a lookup must not starve the stream of
/// a job being watched (or, in `demo`, the in-process server).
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("swoop-remote")
        .enable_all()
        .build()
        .context("cannot start the async runtime")
}

/// A runtime on the calling thread alone, for one sequence of calls made
/// one after another (one vehicle's lookups): the call, the channel's tasks
/// and the socket then share a thread, where on [`runtime`] each call hands
/// over between threads and back (a wake-up each way).
pub fn single_thread_runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")
}

/// The server to use for a command that can also work from a local file:
/// `--server` if given, else `SWOOP_SERVER` when no local file was given
/// (an explicit `--library FILE` beats the environment).
pub fn server_or_env(server: &Option<String>, local_given: bool) -> Option<String> {
    server.clone().or_else(|| {
        if local_given {
            None
        } else {
            std::env::var("SWOOP_SERVER").ok().filter(|s| !s.trim().is_empty())
        }
    })
}
