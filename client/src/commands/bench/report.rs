//! What a bench measured: the tally kept while it runs, its percentiles, and
//! the report as aligned text or one JSON object.

use crate::output::{emit, emit_json};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;
use tonic::{Code, Status};

/// Error kind of a lookup refused because `--max-in-flight` were outstanding.
pub const CLIENT_BACKLOG: &str = "client_backlog";
/// Error kind of a lookup unanswered within `--deadline-ms`.
pub const DEADLINE: &str = "deadline_exceeded";
/// Error kind of a lookup task that ended without an answer (a panic).
pub const CLIENT_TASK: &str = "client_task_failed";

/// What one lookup came to.
pub enum Outcome {
    Ok {
        confident: bool,
    },
    /// A kind (`unavailable`, `client_backlog`, ...) and, for a gRPC error,
    /// the status in words.
    Failed {
        kind: &'static str,
        message: Option<String>,
    },
}

/// Counts and latencies, kept by each driver (or worker) and merged at the end.
#[derive(Default)]
pub struct Tally {
    pub requests: u64,
    pub ok: u64,
    pub confident: u64,
    /// Of successful lookups only.
    pub latency_ms: Vec<f64>,
    /// Open loop: how late each lookup left after its intended send time.
    pub send_lag_ms: Vec<f64>,
    pub errors: BTreeMap<&'static str, u64>,
    /// The first message seen of each error kind, to say why.
    pub error_examples: BTreeMap<&'static str, String>,
}

impl Tally {
    pub fn record(&mut self, outcome: Outcome, latency_ms: f64) {
        self.requests += 1;
        match outcome {
            Outcome::Ok { confident } => {
                self.ok += 1;
                self.confident += u64::from(confident);
                self.latency_ms.push(latency_ms);
            }
            Outcome::Failed { kind, message } => {
                *self.errors.entry(kind).or_default() += 1;
                if let Some(message) = message {
                    self.error_examples.entry(kind).or_insert(message);
                }
            }
        }
    }

    pub fn merge(&mut self, other: Tally) {
        self.requests += other.requests;
        self.ok += other.ok;
        self.confident += other.confident;
        self.latency_ms.extend(other.latency_ms);
        self.send_lag_ms.extend(other.send_lag_ms);
        for (kind, n) in other.errors {
            *self.errors.entry(kind).or_default() += n;
        }
        for (kind, message) in other.error_examples {
            self.error_examples.entry(kind).or_insert(message);
        }
    }
}

/// A gRPC status as an error kind: the code's name in snake case. tonic's
/// own deadline (the `grpc-timeout` it enforces on the client side) comes
/// back as CANCELLED "Timeout expired"; it is counted as what it is.
pub fn error_kind(status: &Status) -> &'static str {
    match status.code() {
        Code::Cancelled if status.message() == tonic::TimeoutExpired(()).to_string() => DEADLINE,
        Code::Ok => "ok",
        Code::Cancelled => "cancelled",
        Code::Unknown => "unknown",
        Code::InvalidArgument => "invalid_argument",
        Code::DeadlineExceeded => DEADLINE,
        Code::NotFound => "not_found",
        Code::AlreadyExists => "already_exists",
        Code::PermissionDenied => "permission_denied",
        Code::ResourceExhausted => "resource_exhausted",
        Code::FailedPrecondition => "failed_precondition",
        Code::Aborted => "aborted",
        Code::OutOfRange => "out_of_range",
        Code::Unimplemented => "unimplemented",
        Code::Internal => "internal",
        Code::Unavailable => "unavailable",
        Code::DataLoss => "data_loss",
        Code::Unauthenticated => "unauthenticated",
    }
}

pub use crate::percentiles::{round_us, Percentiles};

/// How the load was applied, for the report.
pub struct Setup {
    /// `open_loop`, `closed_loop` or `sequential`.
    pub mode: &'static str,
    pub server: String,
    pub connections: u32,
    pub target_rate_per_s: Option<f64>,
    pub concurrency: Option<u32>,
    pub deadline_ms: u64,
    pub states: String,
}

#[derive(Serialize)]
pub struct BenchView {
    mode: &'static str,
    server: String,
    connections: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    target_rate_per_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    concurrency: Option<u32>,
    deadline_ms: u64,
    states: String,
    /// Every lookup attempted (in open loop: every intended send time): ok + errors.
    requests: u64,
    ok: u64,
    /// Successful lookups the switch answered with a primitive.
    confident: u64,
    /// From the first send to the last answer; in open loop at least `--duration`.
    duration_s: f64,
    /// `ok / duration_s`.
    achieved_rate_per_s: f64,
    /// Of successful lookups; in open loop from the intended send time.
    latency_ms: Percentiles,
    /// Open loop: how late lookups left after their intended time (the client's own lag).
    #[serde(skip_serializing_if = "Option::is_none")]
    send_lag_ms: Option<Percentiles>,
    errors: BTreeMap<&'static str, u64>,
    error_examples: BTreeMap<&'static str, String>,
}

impl BenchView {
    pub fn new(setup: Setup, mut tally: Tally, duration_s: f64) -> BenchView {
        let open = setup.target_rate_per_s.is_some();
        BenchView {
            mode: setup.mode,
            server: setup.server,
            connections: setup.connections,
            target_rate_per_s: setup.target_rate_per_s,
            concurrency: setup.concurrency,
            deadline_ms: setup.deadline_ms,
            states: setup.states,
            requests: tally.requests,
            ok: tally.ok,
            confident: tally.confident,
            duration_s: round_us(duration_s),
            achieved_rate_per_s: if duration_s > 0.0 {
                (tally.ok as f64 / duration_s * 10.0).round() / 10.0
            } else {
                0.0
            },
            latency_ms: Percentiles::of(&mut tally.latency_ms),
            send_lag_ms: open.then(|| Percentiles::of(&mut tally.send_lag_ms)),
            errors: tally.errors,
            error_examples: tally.error_examples,
        }
    }

    pub fn emit(&self, json: bool) -> anyhow::Result<()> {
        if json {
            return emit_json(self);
        }
        emit(&self.text())?;
        Ok(())
    }

    fn text(&self) -> String {
        let mut out = String::new();
        let load = match (self.target_rate_per_s, self.concurrency) {
            (Some(rate), _) => format!("open loop at {rate} /s, {} connections", self.connections),
            (None, Some(c)) => format!("closed loop, concurrency {c}, {} connections", self.connections),
            (None, None) => "sequential, 1 connection".to_string(),
        };
        let _ = writeln!(out, "lookup bench   {load}, against {}", self.server);
        let _ = writeln!(out, "states         {}", self.states);
        let _ = writeln!(
            out,
            "requests       {} sent, {} ok ({} confident), deadline {} ms",
            self.requests, self.ok, self.confident, self.deadline_ms
        );
        let _ = writeln!(
            out,
            "rate           {:.1} ok/s over {:.3} s",
            self.achieved_rate_per_s, self.duration_s
        );
        let _ = writeln!(out, "latency (ms)   {}", percentiles_text(&self.latency_ms));
        if let Some(lag) = &self.send_lag_ms {
            let _ = writeln!(out, "send lag (ms)  {}", percentiles_text(lag));
        }
        if self.errors.is_empty() {
            let _ = writeln!(out, "errors         none");
        } else {
            let counts: Vec<String> = self.errors.iter().map(|(k, n)| format!("{k} {n}")).collect();
            let _ = writeln!(out, "errors         {}", counts.join(", "));
            for (kind, message) in &self.error_examples {
                let _ = writeln!(out, "               {kind}: {message}");
            }
        }
        out
    }
}

fn percentiles_text(p: &Percentiles) -> String {
    let v = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.3}"));
    format!(
        "p50 {}  p90 {}  p99 {}  p99.9 {}  max {}",
        v(p.p50),
        v(p.p90),
        v(p.p99),
        v(p.p999),
        v(p.max)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tallies_merge_and_count_every_request() {
        let mut a = Tally::default();
        a.record(Outcome::Ok { confident: true }, 1.0);
        a.record(
            Outcome::Failed {
                kind: CLIENT_BACKLOG,
                message: None,
            },
            0.0,
        );
        let mut b = Tally::default();
        b.record(Outcome::Ok { confident: false }, 2.0);
        b.record(
            Outcome::Failed {
                kind: "unavailable",
                message: Some("shed".into()),
            },
            0.0,
        );
        a.merge(b);
        assert_eq!((a.requests, a.ok, a.confident), (4, 2, 1));
        assert_eq!(a.errors.values().sum::<u64>() + a.ok, a.requests);
        assert_eq!(a.latency_ms, [1.0, 2.0]);
        assert_eq!(a.error_examples["unavailable"], "shed");
    }

    #[test]
    fn the_clients_own_timeout_counts_as_a_deadline() {
        assert_eq!(error_kind(&Status::cancelled("Timeout expired")), "deadline_exceeded");
        assert_eq!(error_kind(&Status::cancelled("gone")), "cancelled");
        assert_eq!(error_kind(&Status::resource_exhausted("full")), "resource_exhausted");
        assert_eq!(error_kind(&Status::unavailable("shed")), "unavailable");
    }
}
