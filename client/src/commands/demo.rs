//! `swoop demo`: the whole service loop on one machine. A server starts
//! in-process (its library API, a temporary SQLite file, ephemeral ports),
//! and everything after that goes over real gRPC as with a remote server:
//! a training job for the course's turns, watched to its end, then baseline
//! and agent flown with the agent asking the server at each turn, compared
//! as `swoop compare` prints it. The server is shut down gracefully and the
//! temporary database removed, whatever happened in between.

use super::closure;
use super::compare::{compare, render, Comparison};
use crate::args::DemoArgs;
use crate::output::{emit, emit_json};
use crate::remote::job::{self, JobRequest, JobSummary, Target};
use crate::remote::{self, interrupt, Remote, RemoteLibrary};
use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::time::Instant;
use swoop_core::course::{Course, BUILTIN};
use swoop_core::mission::{Mission, MissionConfig};
use swoop_core::vehicle::Vehicle;
use swoop_server::server::{start, RunningServer, ServerConfig};
use tokio::runtime::Runtime;

#[derive(Serialize)]
struct Addresses {
    grpc: String,
    http: String,
}

#[derive(Serialize)]
struct DemoReport {
    #[serde(flatten)]
    comparison: Comparison,
    server: Addresses,
    job: JobSummary,
    /// The SVG of the nominal flights.
    plot: std::path::PathBuf,
}

pub fn run(args: DemoArgs) -> Result<()> {
    if !BUILTIN.iter().any(|(name, _)| *name == args.course) {
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        bail!(
            "--course `{}`: the demo's server trains built-in courses: {}",
            args.course,
            names.join(", ")
        );
    }
    // Headers go to stderr with --json so stdout stays one JSON object.
    let say = |text: String| {
        if args.json {
            eprintln!("{text}");
        } else {
            let _ = emit(&(text + "\n"));
        }
    };
    let runtime = remote::runtime()?;
    interrupt::install(runtime.handle());
    let dir = tempfile::Builder::new()
        .prefix("swoop-demo-")
        .tempdir()
        .context("cannot create a temporary directory for the demo's database")?;
    interrupt::remove_on_interrupt(dir.path().to_path_buf());
    let database = format!("sqlite://{}", dir.path().join("library.db").display());
    say(format!("== starting a swoop server in-process (database {database})"));
    let server = runtime.block_on(start(ServerConfig::local(database)))?;
    say(format!(
        "   gRPC on http://{}, REST on http://{}",
        server.grpc_addr, server.http_addr
    ));
    let result = steps(&args, &runtime, &server, &say);
    say("== shutting the server down".to_string());
    let stopped = runtime.block_on(server.shutdown());
    drop(dir);
    let report = result?;
    stopped.context("stopping the demo's server")?;
    if args.json {
        emit_json(&report)?;
    }
    Ok(())
}

/// Everything between start and shutdown, so shutdown runs whatever fails.
fn steps(args: &DemoArgs, runtime: &Runtime, server: &RunningServer, say: &dyn Fn(String)) -> Result<DemoReport> {
    let url = format!("http://{}", server.grpc_addr);
    let remote = runtime.block_on(Remote::connect(&url))?;
    say(format!("== connected to {url} over gRPC"));
    let request = JobRequest {
        target: Target::Course(args.course.clone()),
        iterations: args.iterations,
        seed: args.seed,
        passes: Some(args.passes),
    };
    let started = Instant::now();
    let summary = runtime.block_on(async {
        let submitted = job::submit(&remote, &request).await?;
        say(format!(
            "== training job {} submitted: the turns of {}, {} iterations per maneuver, {} pass{}, seed {}",
            submitted.id,
            args.course,
            args.iterations,
            args.passes,
            if args.passes == 1 { "" } else { "es" },
            args.seed
        ));
        let finished = job::watch(&remote, submitted.id).await?;
        anyhow::Ok(job::summarise(&remote, &request, &finished, started).await)
    })?;
    say(format!("   {}", job::summary_line(&summary)));
    job::require_success(&summary)?;

    let course = Course::load(&args.course)?;
    let scale = Mission::default_speed_scale(&course);
    let mission = Mission::plan(&course, &Vehicle::fpv250(), scale, &MissionConfig::default())?;
    say(format!(
        "== flying baseline and agent on {} at speed scale {scale:.3}{}; the agent asks {url} at each turn",
        course.name,
        if args.seeds > 0 {
            format!(", nominal and disturbance seeds 1..={}", args.seeds)
        } else {
            String::new()
        }
    ));
    // Flights run on this plain thread: the source blocks on the runtime.
    let source = RemoteLibrary::new(remote, runtime.handle().clone());
    let comparison = compare(
        &mission,
        &source,
        &closure(&args.closure),
        swoop_core::agent::AgentConfig::default(),
        args.seeds,
        true,
    );
    if !args.json {
        emit(&render(&comparison))?;
    }
    source.check()?;
    let plot = comparison.plot(&mission, &args.plot)?;
    say(format!(
        "== the two flights drawn (top and side view, deviation, turn times): {}",
        plot.display()
    ));
    Ok(DemoReport {
        comparison,
        server: Addresses {
            grpc: format!("http://{}", server.grpc_addr),
            http: format!("http://{}", server.http_addr),
        },
        job: summary,
        plot,
    })
}
