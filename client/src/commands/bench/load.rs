//! The three ways of loading the server's Lookup: open loop (a fixed rate,
//! whatever the answers do), closed loop (C workers back to back) and one
//! vehicle (sequential). Each returns its tally and its wall time.

use super::report::{error_kind, Outcome, Tally, CLIENT_BACKLOG, CLIENT_TASK, DEADLINE};
use super::states::States;
use crate::remote::connect::{describe, AuthedChannel};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use swoop_proto::v1 as pb;
use swoop_proto::v1::library_service_client::LibraryServiceClient;
use tokio::task::JoinSet;
use tokio::time::Instant;

pub type Client = LibraryServiceClient<AuthedChannel>;

/// What every lookup of a run carries.
pub struct Job {
    /// For the error messages.
    pub server: String,
    pub states: States,
    pub alternatives: u32,
    pub deadline: Duration,
}

impl Job {
    /// Lookup `k` (its state is the `k`-th of the cycle), ready to send.
    fn request(&self, k: u64) -> pb::LookupRequest {
        pb::LookupRequest {
            state: Some(self.states.get(k).clone()),
            closure: None,
            alternatives: self.alternatives,
        }
    }
}

/// One lookup with the run's deadline: sent to the server as `grpc-timeout`
/// and kept here too, so a lookup stuck in the client's queue ends as well.
async fn lookup(client: &mut Client, request: pb::LookupRequest, deadline: Duration, server: &str) -> Outcome {
    let mut request = tonic::Request::new(request);
    request.set_timeout(deadline);
    match tokio::time::timeout(deadline, client.lookup(request)).await {
        Ok(Ok(answer)) => Outcome::Ok {
            confident: answer.into_inner().confident,
        },
        Ok(Err(status)) => {
            let kind = error_kind(&status);
            // tonic's own timer says only "Timeout expired"; the server's
            // DEADLINE_EXCEEDED keeps its words.
            let message = if kind == DEADLINE && status.code() != tonic::Code::DeadlineExceeded {
                missed(deadline)
            } else {
                describe(server, &status)
            };
            Outcome::Failed {
                kind,
                message: Some(message),
            }
        }
        Err(_) => Outcome::Failed {
            kind: DEADLINE,
            message: Some(missed(deadline)),
        },
    }
}

fn missed(deadline: Duration) -> String {
    format!(
        "no answer within the {} ms deadline (--deadline-ms)",
        deadline.as_millis()
    )
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// A finished open-loop lookup, timed against its intended send time.
struct Sent {
    intended: Instant,
    started: Instant,
    finished: Instant,
    outcome: Outcome,
}

fn record_sent(tally: &mut Tally, joined: Result<Sent, tokio::task::JoinError>) {
    match joined {
        Ok(s) => {
            tally.send_lag_ms.push(ms(s.started - s.intended));
            tally.record(s.outcome, ms(s.finished - s.intended));
        }
        Err(e) => tally.record(
            Outcome::Failed {
                kind: CLIENT_TASK,
                message: Some(e.to_string()),
            },
            0.0,
        ),
    }
}

/// Open loop: lookup `k` is due at `start + k / rate_per_s` and is sent then
/// on its own task, answered or not the ones before; its latency runs from
/// that intended time, so a server (or a client) falling behind shows in the
/// latency instead of silently lowering the rate. When `max_in_flight` are
/// outstanding the due lookup is counted as `client_backlog`, not delayed.
pub async fn open_loop(
    clients: &[Client],
    job: Arc<Job>,
    rate_per_s: f64,
    requests: u64,
    max_in_flight: u64,
) -> (Tally, Duration) {
    let mut tally = Tally::default();
    let mut in_flight: JoinSet<Sent> = JoinSet::new();
    let start = Instant::now();
    let due = move |k: u64| start + Duration::from_secs_f64(k as f64 / rate_per_s);
    let mut pacer = pace(requests, move |k| due(k).into_std());
    while let Some(k) = pacer.recv().await {
        let intended = due(k);
        while let Some(joined) = in_flight.try_join_next() {
            record_sent(&mut tally, joined);
        }
        if in_flight.len() as u64 >= max_in_flight {
            tally.record(
                Outcome::Failed {
                    kind: CLIENT_BACKLOG,
                    message: Some(format!("{max_in_flight} lookups outstanding (--max-in-flight)")),
                },
                0.0,
            );
            continue;
        }
        let mut client = clients[(k % clients.len() as u64) as usize].clone();
        let request = job.request(k);
        let job = Arc::clone(&job);
        in_flight.spawn(async move {
            let started = Instant::now();
            let outcome = lookup(&mut client, request, job.deadline, &job.server).await;
            Sent {
                intended,
                started,
                finished: Instant::now(),
                outcome,
            }
        });
    }
    while let Some(joined) = in_flight.join_next().await {
        record_sent(&mut tally, joined);
    }
    (tally, start.elapsed())
}

/// Names each lookup `k` of `0..requests` when it is due (`due(k)`), from
/// an OS thread of its own. Why not tokio's timer: it ticks in whole
/// milliseconds, so lookups due within one would leave together up to a
/// millisecond late, and the open loop would charge that lateness to the
/// server; a thread's sleep wakes within tens of microseconds. Dropping the
/// receiver ends the thread at its next lookup.
fn pace(
    requests: u64,
    due: impl Fn(u64) -> std::time::Instant + Send + 'static,
) -> tokio::sync::mpsc::UnboundedReceiver<u64> {
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    std::thread::spawn(move || {
        for k in 0..requests {
            let wait = due(k).saturating_duration_since(std::time::Instant::now());
            if !wait.is_zero() {
                std::thread::sleep(wait);
            }
            if tx.send(k).is_err() {
                break;
            }
        }
    });
    rx
}

/// Closed loop: `concurrency` workers, each sending the next lookup as soon
/// as its last is answered, until `requests` in all: the rate the server
/// sustains (with this many callers), latency from each send.
pub async fn closed_loop(clients: &[Client], job: Arc<Job>, concurrency: u32, requests: u64) -> (Tally, Duration) {
    let next = Arc::new(AtomicU64::new(0));
    let mut workers = JoinSet::new();
    let start = Instant::now();
    for w in 0..concurrency {
        let mut client = clients[w as usize % clients.len()].clone();
        let job = Arc::clone(&job);
        let next = Arc::clone(&next);
        workers.spawn(async move {
            let mut tally = Tally::default();
            loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= requests {
                    return tally;
                }
                let sent = Instant::now();
                let outcome = lookup(&mut client, job.request(k), job.deadline, &job.server).await;
                tally.record(outcome, ms(sent.elapsed()));
            }
        });
    }
    let mut tally = Tally::default();
    while let Some(joined) = workers.join_next().await {
        match joined {
            Ok(worker) => tally.merge(worker),
            Err(e) => tally.record(
                Outcome::Failed {
                    kind: CLIENT_TASK,
                    message: Some(e.to_string()),
                },
                0.0,
            ),
        }
    }
    (tally, start.elapsed())
}

/// One vehicle: `requests` lookups one after another over one connection.
pub async fn sequential(client: &Client, job: &Job, requests: u64) -> (Tally, Duration) {
    let mut client = client.clone();
    let mut tally = Tally::default();
    let start = Instant::now();
    for k in 0..requests {
        let sent = Instant::now();
        let outcome = lookup(&mut client, job.request(k), job.deadline, &job.server).await;
        tally.record(outcome, ms(sent.elapsed()));
    }
    (tally, start.elapsed())
}

#[cfg(test)]
mod tests {
    use super::pace;
    use std::time::{Duration, Instant};

    /// Every lookup is named once, in order, and never before it is due.
    #[tokio::test]
    async fn the_pacer_names_each_lookup_in_order_once_it_is_due() {
        let start = Instant::now();
        let due = move |k: u64| start + Duration::from_micros(300 * k);
        let mut pacer = pace(40, due);
        let mut named = Vec::new();
        while let Some(k) = pacer.recv().await {
            assert!(Instant::now() >= due(k), "lookup {k} named early");
            named.push(k);
        }
        assert_eq!(named, (0..40).collect::<Vec<_>>());
    }
}
