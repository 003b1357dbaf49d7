//! `swoop bench lookup`: a load generator for the server's gRPC Lookup, the
//! call every flying vehicle makes at each turn. The arguments become a
//! plan (the load and the states), the connections are opened before the
//! clock starts, and errors during the run are counted, not fatal: only an
//! unreachable server or bad arguments end the command with an error.

mod load;
mod report;
mod states;

use crate::args::{BenchArgs, BenchCommand, BenchLookupArgs};
use crate::remote::{self, Remote};
use anyhow::{bail, Result};
use load::{Client, Job};
use report::{BenchView, Setup};
use std::sync::Arc;
use std::time::Duration;

/// Most lookups one run may plan: the latencies are kept (8 bytes each).
const MAX_REQUESTS: u64 = 100_000_000;

pub fn run(args: BenchArgs) -> Result<()> {
    match args.command {
        BenchCommand::Lookup(lookup) => run_lookup(&lookup),
    }
}

/// The load a run applies, from exactly one of the three flag sets.
enum Load {
    Open {
        rate_per_s: f64,
        duration_s: f64,
        requests: u64,
        max_in_flight: u64,
        connections: u32,
    },
    Closed {
        concurrency: u32,
        requests: u64,
        connections: u32,
    },
    Sequential {
        requests: u64,
    },
}

impl Load {
    fn from_args(args: &BenchLookupArgs) -> Result<Load> {
        let load = match (
            args.rate,
            args.duration,
            args.concurrency,
            args.requests,
            args.sequential,
        ) {
            (Some(rate_per_s), Some(duration_s), None, None, None) => {
                // Every intended time k / rate in [0, duration); the slack keeps
                // 0.1 /s for 30 s at 3 lookups despite rounding.
                let planned = (rate_per_s * duration_s - 1e-9).ceil().max(1.0);
                if planned > MAX_REQUESTS as f64 {
                    bail!("--rate {rate_per_s} for --duration {duration_s} s is over {MAX_REQUESTS} lookups");
                }
                Load::Open {
                    rate_per_s,
                    duration_s,
                    requests: planned as u64,
                    max_in_flight: args.max_in_flight,
                    connections: args.connections,
                }
            }
            (None, None, Some(concurrency), Some(requests), None) => Load::Closed {
                concurrency,
                requests: requests.min(MAX_REQUESTS),
                // A connection no worker uses is not opened.
                connections: args.connections.min(concurrency),
            },
            (None, None, None, None, Some(requests)) => Load::Sequential {
                requests: requests.min(MAX_REQUESTS),
            },
            // clap's group and `requires` admit only the three shapes above.
            _ => bail!("give exactly one of --rate R --duration S, --concurrency C --requests N, --sequential N"),
        };
        Ok(load)
    }

    fn requests(&self) -> u64 {
        match *self {
            Load::Open { requests, .. } | Load::Closed { requests, .. } | Load::Sequential { requests } => requests,
        }
    }

    fn connections(&self) -> u32 {
        match *self {
            Load::Open { connections, .. } | Load::Closed { connections, .. } => connections,
            Load::Sequential { .. } => 1,
        }
    }
}

fn run_lookup(args: &BenchLookupArgs) -> Result<()> {
    let load = Load::from_args(args)?;
    // Files and synthesis before the runtime: none of it may block a worker.
    let states = match &args.states {
        Some(path) => states::from_file(path, args.shuffle, args.seed, args.reach_eps)?,
        None => states::synthetic(
            args.distribution,
            args.seed,
            load.requests(),
            args.shuffle,
            args.reach_eps,
        )?,
    };
    // One vehicle's lookups run as its control loop would, on one thread
    // (no hand-over between threads per call; BENCHMARKS.md); the loads of
    // many vehicles keep both workers.
    let runtime = match load {
        Load::Sequential { .. } => remote::single_thread_runtime()?,
        Load::Open { .. } | Load::Closed { .. } => remote::runtime()?,
    };
    runtime.block_on(async {
        let (remote, clients) = connect(&args.server, load.connections()).await?;
        let server = remote.url().to_string();
        let job = Arc::new(Job {
            server: server.clone(),
            states,
            alternatives: args.alternatives,
            deadline: Duration::from_millis(args.deadline_ms),
        });
        let (mode, target_rate_per_s, concurrency, (tally, wall)) = match load {
            Load::Open {
                rate_per_s,
                duration_s,
                requests,
                max_in_flight,
                ..
            } => {
                let (tally, wall) =
                    load::open_loop(&clients, Arc::clone(&job), rate_per_s, requests, max_in_flight).await;
                // The run lasts its whole sending window even when the last
                // answer comes before the window's end.
                let wall = wall.max(Duration::from_secs_f64(duration_s));
                ("open_loop", Some(rate_per_s), None, (tally, wall))
            }
            Load::Closed {
                concurrency, requests, ..
            } => (
                "closed_loop",
                None,
                Some(concurrency),
                load::closed_loop(&clients, Arc::clone(&job), concurrency, requests).await,
            ),
            Load::Sequential { requests } => (
                "sequential",
                None,
                None,
                load::sequential(&clients[0], &job, requests).await,
            ),
        };
        let setup = Setup {
            mode,
            server,
            connections: load.connections(),
            target_rate_per_s,
            concurrency,
            deadline_ms: args.deadline_ms,
            states: job.states.origin.clone(),
        };
        BenchView::new(setup, tally, wall.as_secs_f64()).emit(args.json)
    })
}

/// `n` separate connections (each its own HTTP/2 channel), all opened before
/// the run so an unreachable server fails at once and the handshakes are not
/// timed; with the first `Remote` for its normalised URL.
async fn connect(url: &str, n: u32) -> Result<(Remote, Vec<Client>)> {
    let first = Remote::connect(url).await?;
    let mut clients = vec![first.library()];
    for _ in 1..n {
        clients.push(Remote::connect(url).await?.library());
    }
    Ok((first, clients))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args::{Cli, Command};
    use clap::Parser;

    fn load(flags: &[&str]) -> Result<Load> {
        let cli = Cli::try_parse_from(["swoop", "bench", "lookup"].iter().chain(flags))?;
        let Command::Bench(BenchArgs {
            command: BenchCommand::Lookup(args),
        }) = cli.command
        else {
            panic!("not bench lookup");
        };
        Load::from_args(&args)
    }

    #[test]
    fn an_open_loop_sends_at_every_intended_time_of_its_window() {
        let requests = |rate: &str, duration: &str| load(&["--rate", rate, "--duration", duration]).unwrap().requests();
        assert_eq!(requests("200", "1"), 200);
        assert_eq!(requests("0.1", "30"), 3);
        assert_eq!(requests("0.5", "1"), 1);
        assert_eq!(requests("1.5", "1"), 2);
        assert!(load(&["--rate", "1e9", "--duration", "1e9"]).is_err());
    }

    #[test]
    fn exactly_one_load_is_given() {
        assert!(load(&[]).is_err());
        assert!(load(&["--rate", "1"]).is_err());
        assert!(load(&["--concurrency", "2"]).is_err());
        assert!(load(&["--sequential", "2", "--concurrency", "2", "--requests", "3"]).is_err());
        assert!(load(&["--sequential", "2", "--max-in-flight", "3"]).is_err());
        let closed = load(&["--concurrency", "2", "--requests", "3"]).unwrap();
        assert_eq!((closed.requests(), closed.connections()), (3, 2));
        assert_eq!(load(&["--sequential", "7"]).unwrap().connections(), 1);
    }
}
