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
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};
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
    /// How long a lookup may take before the turn goes to the baseline.
    timeout: Duration,
    calls: AtomicUsize,
    failures: AtomicUsize,
    first_failure: Mutex<Option<String>>,
    /// Round trip of every answered call (µs), in the order answered.
    latencies_us: Mutex<Vec<u64>>,
    /// Failed calls by kind: `deadline` (no answer in time), a gRPC code
    /// (`unavailable`, `resource_exhausted`, …) or `invalid_answer`.
    errors_by_kind: Mutex<BTreeMap<String, usize>>,
}

/// What a source's lookups measured, for a fleet's report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LookupStats {
    pub calls: usize,
    pub latencies_us: Vec<u64>,
    pub errors_by_kind: BTreeMap<String, usize>,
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
            timeout: LOOKUP_TIMEOUT,
            calls: AtomicUsize::new(0),
            failures: AtomicUsize::new(0),
            first_failure: Mutex::new(None),
            latencies_us: Mutex::new(Vec::new()),
            errors_by_kind: Mutex::new(BTreeMap::new()),
        }
    }

    /// Give up on a lookup after `timeout` (a vehicle on a clock has a cycle's deadline).
    pub fn with_timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        self
    }

    /// Calls, latencies and errors so far.
    pub fn stats(&self) -> LookupStats {
        LookupStats {
            calls: self.calls.load(Ordering::SeqCst),
            latencies_us: self.latencies_us.lock().map(|l| l.clone()).unwrap_or_default(),
            errors_by_kind: self.errors_by_kind.lock().map(|e| e.clone()).unwrap_or_default(),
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

    /// The server's choice, then up to `alternatives` next-best ones; an
    /// error is (kind, why).
    fn lookup(
        &self,
        state: &ManeuverState,
        closure: &Closure,
        alternatives: u32,
    ) -> Result<Vec<Decision>, (String, String)> {
        let request = pb::LookupRequest {
            state: Some(state_out(state)),
            closure: Some(closure_out(closure)),
            alternatives,
        };
        let mut client = self.remote.library();
        let sent = Instant::now();
        let answer = self
            .handle
            .block_on(async { tokio::time::timeout(self.timeout, client.lookup(request)).await });
        if answer.is_ok() {
            if let Ok(mut l) = self.latencies_us.lock() {
                l.push(sent.elapsed().as_micros() as u64);
            }
        }
        match answer {
            Err(_) => Err((
                "deadline".into(),
                format!(
                    "server unreachable: no answer from {} within {:.0} ms",
                    self.url(),
                    self.timeout.as_secs_f64() * 1e3
                ),
            )),
            Ok(Err(status)) => Err((code_name(status.code()), describe(self.url(), &status))),
            Ok(Ok(response)) => ranked_in(response.into_inner()).map_err(|e| ("invalid_answer".into(), e.to_string())),
        }
    }
}

/// A gRPC code as the fleet report names it: `unavailable`, `resource_exhausted`, ….
pub fn code_name(code: tonic::Code) -> String {
    let words = format!("{code:?}");
    let mut out = String::new();
    for (i, c) in words.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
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
            Err((kind, why)) => {
                self.failures.fetch_add(1, Ordering::SeqCst);
                if let Ok(mut errors) = self.errors_by_kind.lock() {
                    *errors.entry(kind).or_default() += 1;
                }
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
        let stats = source.stats();
        assert_eq!(stats.calls, 2);
        assert_eq!(stats.errors_by_kind.values().sum::<usize>(), 1, "{stats:?}");
        assert!(stats.latencies_us.len() <= 2);
        assert_eq!(code_name(tonic::Code::ResourceExhausted), "resource_exhausted");
        let message = source.check().unwrap_err().to_string();
        assert!(message.starts_with("1 of 2 lookups at http://127.0.0.1:"), "{message}");
    }
}
