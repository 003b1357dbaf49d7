//! The server's library as the agent's `PrimitiveSource`: each turn entry
//! asks `LibraryService/Lookup` over gRPC.
//!
//! The core's switch is synchronous, so each call blocks on a tokio runtime
//! through its `Handle`. That is only allowed from a thread that is not
//! itself running async code: fly on a plain thread (e.g. `main` outside any
//! `Runtime::block_on`), never inside one.
//!
//! The agent rolls out its airframes on threads of their own and asks from
//! each (the runtime is multi-threaded, so the calls do not wait on one
//! another). A rollout whose verdict is then dropped has still made its
//! lookups: they count in the call total, and a failure among them fails
//! [`RemoteLibrary::check`] too — the conservative side.

use super::connect::{describe, Remote};
use super::convert::{closure_out, ranked_in, state_out};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;
use swoop_core::decision::Decision;
use swoop_core::library::{Closure, PrimitiveSource};
use swoop_core::maneuver::ManeuverState;
use swoop_proto::v1 as pb;
use tokio::runtime::Handle;

/// Most next-best choices the server gives per lookup (it refuses more:
/// `MAX_ALTERNATIVES` of swoop-server's request validation).
const MAX_ALTERNATIVES: usize = 8;

/// A lookup that takes longer than this is given up: the vehicle is at the
/// turn's entry now, and the baseline can fly the turn without waiting.
pub const LOOKUP_TIMEOUT: Duration = Duration::from_secs(5);

pub struct RemoteLibrary {
    remote: Remote,
    handle: Handle,
    calls: AtomicUsize,
    failures: AtomicUsize,
    first_failure: Mutex<Option<String>>,
}

/// How the remote calls of a command went, for the report at its end.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LookupErrors {
    pub calls: usize,
    pub failures: usize,
    pub first: String,
}

impl RemoteLibrary {
    pub fn new(remote: Remote, handle: Handle) -> Self {
        Self {
            remote,
            handle,
            calls: AtomicUsize::new(0),
            failures: AtomicUsize::new(0),
            first_failure: Mutex::new(None),
        }
    }

    pub fn url(&self) -> &str {
        self.remote.url()
    }

    /// `None` when every lookup was answered.
    pub fn errors(&self) -> Option<LookupErrors> {
        let failures = self.failures.load(Ordering::SeqCst);
        (failures > 0).then(|| LookupErrors {
            calls: self.calls.load(Ordering::SeqCst),
            failures,
            first: self
                .first_failure
                .lock()
                .map(|f| f.clone().unwrap_or_default())
                .unwrap_or_default(),
        })
    }

    /// Fail the command if any lookup failed: the flights it printed had
    /// turns the baseline flew only because the server did not answer.
    pub fn check(&self) -> anyhow::Result<()> {
        match self.errors() {
            None => Ok(()),
            Some(e) => anyhow::bail!(
                "{} of {} lookups at {} failed (first: {}); those turns were flown by the baseline",
                e.failures,
                e.calls,
                self.url(),
                e.first
            ),
        }
    }

    /// The server's choice, then up to `alternatives` next-best ones.
    fn lookup(&self, state: &ManeuverState, closure: &Closure, alternatives: u32) -> Result<Vec<Decision>, String> {
        let request = pb::LookupRequest {
            state: Some(state_out(state)),
            closure: Some(closure_out(closure)),
            alternatives,
        };
        let mut client = self.remote.library();
        let answer = self
            .handle
            .block_on(async { tokio::time::timeout(LOOKUP_TIMEOUT, client.lookup(request)).await });
        match answer {
            Err(_) => Err(format!(
                "server unreachable: no answer from {} within {} s",
                self.url(),
                LOOKUP_TIMEOUT.as_secs()
            )),
            Ok(Err(status)) => Err(describe(self.url(), &status)),
            Ok(Ok(response)) => ranked_in(response.into_inner()).map_err(|e| e.to_string()),
        }
    }
}

impl PrimitiveSource for RemoteLibrary {
    /// Never panics: a failed call is a not-confident decision whose veto
    /// says why, so the geometric controller keeps the turn.
    fn decide(&self, state: &ManeuverState, closure: &Closure) -> Decision {
        self.decide_ranked(state, closure, 1).remove(0)
    }

    /// One call: the server ranks (its index reproduces core's
    /// `Library::decide_ranked`); at most `MAX_ALTERNATIVES` + 1 in all.
    fn decide_ranked(&self, state: &ManeuverState, closure: &Closure, limit: usize) -> Vec<Decision> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        let alternatives = limit.saturating_sub(1).min(MAX_ALTERNATIVES) as u32;
        match self.lookup(state, closure, alternatives) {
            Ok(ranked) => ranked,
            Err(why) => {
                self.failures.fetch_add(1, Ordering::SeqCst);
                if let Ok(mut first) = self.first_failure.lock() {
                    first.get_or_insert_with(|| why.clone());
                }
                vec![Decision {
                    veto: Some(why),
                    ..Decision::not_confident()
                }]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swoop_core::Vector3;
    use swoop_server::server::{start, ServerConfig};

    fn a_state() -> ManeuverState {
        ManeuverState {
            entry_speed_mps: 2.0,
            shape_m: [0.0, 0.25, 0.5, 0.75, 1.0].map(|x| Vector3::new(x, x * x, 0.0)),
        }
    }

    /// The server answers, then goes away mid-"flight": the next decision is
    /// a not-confident one that says why, and the failure is counted.
    #[test]
    fn a_server_that_goes_away_gives_vetoed_decisions_not_panics() {
        let dir = tempfile::tempdir().unwrap();
        let runtime = super::super::runtime().unwrap();
        let server = runtime
            .block_on(start(ServerConfig::local(format!(
                "sqlite://{}",
                dir.path().join("t.db").display()
            ))))
            .unwrap();
        let remote = runtime
            .block_on(Remote::connect(&format!("http://{}", server.grpc_addr)))
            .unwrap();
        let source = RemoteLibrary::new(remote, runtime.handle().clone());
        let closure = Closure::default();

        let empty = source.decide(&a_state(), &closure);
        assert!(!empty.confident && empty.veto.is_none(), "{empty:?}");
        assert!(source.check().is_ok());

        runtime.block_on(server.shutdown()).unwrap();
        let gone = source.decide(&a_state(), &closure);
        assert!(!gone.confident && gone.primitive.is_none());
        let veto = gone.veto.unwrap();
        assert!(veto.contains("unreachable") || veto.contains("unavailable"), "{veto}");
        let errors = source.errors().unwrap();
        assert_eq!((errors.calls, errors.failures), (2, 1));
        let message = source.check().unwrap_err().to_string();
        assert!(message.starts_with("1 of 2 lookups at http://127.0.0.1:"), "{message}");
    }
}
