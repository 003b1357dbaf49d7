//! `swoop train --server URL`: the training runs as a job on the server;
//! this command submits it, watches it to its end and summarises it.

use crate::args::{Catalog, TrainArgs};
use crate::output::{emit, emit_json};
use crate::remote::job::{self, JobRequest, JobSummary, Target};
use crate::remote::{self, Remote};
use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;
use swoop_proto::v1 as pb;

#[derive(Serialize)]
struct RemoteTrainSummary {
    #[serde(flatten)]
    job: JobSummary,
    /// Where the server's whole library was exported, if asked.
    library: Option<String>,
}

pub fn run(args: &TrainArgs, url: &str) -> Result<()> {
    if args.threads.is_some() {
        bail!("--threads applies to training here; a server trains with its own workers");
    }
    if args.primitive_feedback.is_some() {
        bail!("--primitive-feedback applies to training here; a server trains with its own default (on)");
    }
    if args.vehicle.is_some() {
        bail!("--vehicle applies to training here; a server trains its own airframe");
    }
    let target = match (&args.set.course, args.set.catalog) {
        (Some(course), _) => Target::Course(course.clone()),
        (None, Some(Catalog::Standard)) => Target::Catalog("standard".into()),
        (None, None) => unreachable!("clap requires --course or --catalog"),
    };
    let request = JobRequest {
        iterations: args.iterations,
        seed: args.seed,
        passes: matches!(target, Target::Course(_)).then_some(args.passes),
        target,
    };
    if let Some(path) = &args.library {
        // Fail on an unwritable path before spending the training time.
        std::fs::write(path, b"").with_context(|| format!("cannot write library {}", path.display()))?;
    }
    let runtime = remote::runtime()?;
    let summary = runtime.block_on(async {
        let remote = Remote::connect(url).await?;
        let started = Instant::now();
        let submitted = job::submit(&remote, &request).await?;
        eprintln!("swoop: job {} submitted to {}", submitted.id, remote.url());
        let finished = job::watch(&remote, submitted.id).await?;
        let summary = job::summarise(&remote, &request, &finished, started).await;
        let library = match (&args.library, summary.state.as_str()) {
            (Some(path), "succeeded") => Some(export(&remote, path).await?),
            _ => None,
        };
        anyhow::Ok(RemoteTrainSummary { job: summary, library })
    })?;
    if args.json {
        emit_json(&summary)?;
    } else {
        let wrote = summary
            .library
            .as_ref()
            .map(|p| format!("; wrote the server's library to {p}"))
            .unwrap_or_default();
        emit(&format!("{}{wrote}\n", job::summary_line(&summary.job)))?;
    }
    job::require_success(&summary.job)
}

/// Write the server's whole library to `path`, exactly as exported.
pub async fn export(remote: &Remote, path: &Path) -> Result<String> {
    let exported = remote
        .library()
        .export_library(pb::ExportLibraryRequest {})
        .await
        .map_err(|s| remote.error(s))?
        .into_inner();
    std::fs::write(path, exported.library_json).with_context(|| format!("cannot write library {}", path.display()))?;
    Ok(path.display().to_string())
}
