//! Training jobs on a server: submit one, watch it to its end with a
//! progress bar, summarise it. Shared by `swoop train --server` and `demo`.

use super::connect::Remote;
use anyhow::{anyhow, bail, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use std::time::Instant;
use swoop_proto::convert::{job_state_is_terminal, job_state_name};
use swoop_proto::v1 as pb;

/// What to learn, as the CLI names it.
#[derive(Debug, Clone)]
pub enum Target {
    Course(String),
    Catalog(String),
}

#[derive(Debug, Clone)]
pub struct JobRequest {
    pub target: Target,
    pub iterations: u32,
    pub seed: u64,
    /// Course jobs only (the server refuses passes for a catalog).
    pub passes: Option<u32>,
}

/// A finished job as `train --server --json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct JobSummary {
    pub server: String,
    pub job_id: i64,
    pub state: String,
    pub training_set: String,
    pub maneuvers: u32,
    pub episodes: u64,
    pub primitives: u64,
    /// Maneuvers of this job with a positive-Q action (`None` if the count failed).
    pub positive_q_maneuvers: Option<usize>,
    pub iterations: u32,
    pub seed: u64,
    pub passes: Option<u32>,
    pub attempts: u32,
    pub error: Option<String>,
    pub created_at: String,
    pub started_at: String,
    pub finished_at: String,
    /// From submission to the end, as this client saw it.
    pub wall_time_s: f64,
}

pub fn state_name(state: i32) -> &'static str {
    pb::JobState::try_from(state)
        .ok()
        .and_then(job_state_name)
        .unwrap_or("unknown")
}

fn is_terminal(state: i32) -> bool {
    pb::JobState::try_from(state).is_ok_and(job_state_is_terminal)
}

fn training_set(target: &Target) -> String {
    match target {
        Target::Course(c) => format!("turns of {c}"),
        Target::Catalog(c) => format!("{c} catalog"),
    }
}

pub async fn submit(remote: &Remote, request: &JobRequest) -> Result<pb::Job> {
    let target = match &request.target {
        Target::Course(c) => pb::job_spec::Target::Course(c.clone()),
        Target::Catalog(c) => pb::job_spec::Target::Catalog(c.clone()),
    };
    let spec = pb::JobSpec {
        target: Some(target),
        iterations: Some(request.iterations),
        epsilon: None,
        seed: Some(request.seed),
        passes: request.passes,
    };
    let job = remote
        .training()
        .submit_job(pb::SubmitJobRequest { spec: Some(spec) })
        .await
        .map_err(|s| remote.error(s))?;
    Ok(job.into_inner())
}

/// Follow the job until it ends, drawing `maneuvers_done / maneuvers_total`
/// on stderr. Ctrl-C stops watching only: the job keeps running on the
/// server (the server never cancels a job because a watcher left).
pub async fn watch(remote: &Remote, job_id: i64) -> Result<pb::Job> {
    let bar = ProgressBar::new(0);
    bar.set_draw_target(ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("job {prefix} {msg:8} {bar:40} {pos}/{len} maneuvers {elapsed_precise}")
            .expect("a valid template"),
    );
    bar.set_prefix(job_id.to_string());
    super::interrupt::install(&tokio::runtime::Handle::current());
    super::interrupt::set_note(Some(format!(
        "stopped watching job {job_id}; it keeps running on the server at {}",
        remote.url()
    )));
    let result = follow(remote, job_id, &bar).await;
    super::interrupt::set_note(None);
    bar.finish_and_clear();
    result
}

async fn follow(remote: &Remote, job_id: i64, bar: &ProgressBar) -> Result<pb::Job> {
    let mut stream = remote
        .training()
        .watch_job(pb::WatchJobRequest { id: job_id })
        .await
        .map_err(|s| remote.error(s))?
        .into_inner();
    let mut last: Option<pb::Job> = None;
    loop {
        match stream.message().await {
            Ok(Some(job)) => {
                bar.set_length(u64::from(job.maneuvers_total));
                bar.set_position(u64::from(job.maneuvers_done));
                bar.set_message(state_name(job.state));
                let end = is_terminal(job.state);
                last = Some(job);
                if end {
                    break;
                }
            }
            Ok(None) => break,
            Err(status) => {
                return Err(anyhow!(
                    "lost the watch of job {job_id}: {}; the job keeps its progress on the server",
                    super::connect::describe(remote.url(), &status)
                ))
            }
        }
    }
    match last {
        Some(job) if is_terminal(job.state) => Ok(job),
        Some(job) => bail!(
            "the server ended the watch of job {job_id} while it was {}",
            state_name(job.state)
        ),
        None => bail!("the server sent nothing for job {job_id}"),
    }
}

/// Count this job's maneuvers with a positive-Q action, paging the list.
async fn positive_q_maneuvers(remote: &Remote, job_id: i64) -> Result<usize> {
    let mut client = remote.library();
    let mut token = String::new();
    let mut count = 0;
    loop {
        let page = client
            .list_maneuvers(pb::ListManeuversRequest {
                page_size: 1000,
                page_token: token,
                job_id: Some(job_id),
                ..Default::default()
            })
            .await
            .map_err(|s| remote.error(s))?
            .into_inner();
        count += page
            .maneuvers
            .iter()
            .filter(|m| m.best_q.is_some_and(|q| q > 0.0))
            .count();
        if page.next_page_token.is_empty() {
            return Ok(count);
        }
        token = page.next_page_token;
    }
}

pub async fn summarise(remote: &Remote, request: &JobRequest, job: &pb::Job, started: Instant) -> JobSummary {
    let spec = job.spec.as_ref();
    JobSummary {
        server: remote.url().to_string(),
        job_id: job.id,
        state: state_name(job.state).to_string(),
        training_set: training_set(&request.target),
        maneuvers: job.maneuvers_done,
        episodes: job.episodes_done,
        primitives: job.primitives_written,
        positive_q_maneuvers: positive_q_maneuvers(remote, job.id).await.ok(),
        // As the server stored them, defaults filled in.
        iterations: spec.and_then(|s| s.iterations).unwrap_or(request.iterations),
        seed: spec.and_then(|s| s.seed).unwrap_or(request.seed),
        passes: spec.and_then(|s| s.passes).or(request.passes),
        attempts: job.attempts,
        error: (!job.error.is_empty()).then(|| job.error.clone()),
        created_at: job.created_at.clone(),
        started_at: job.started_at.clone(),
        finished_at: job.finished_at.clone(),
        wall_time_s: started.elapsed().as_secs_f64(),
    }
}

/// A job that did not succeed is the command's failure.
pub fn require_success(summary: &JobSummary) -> Result<()> {
    match summary.state.as_str() {
        "succeeded" => Ok(()),
        "canceled" => bail!(
            "job {} was canceled after {} maneuvers (they stay in the library)",
            summary.job_id,
            summary.maneuvers
        ),
        state => bail!(
            "job {} {state}: {}",
            summary.job_id,
            summary.error.as_deref().unwrap_or("no reason given")
        ),
    }
}

/// The human-readable line of a finished job.
pub fn summary_line(s: &JobSummary) -> String {
    format!(
        "job {} {}: trained {} ({} maneuvers, {} episodes, {} primitives{}) in {:.2} s on {}",
        s.job_id,
        s.state,
        s.training_set,
        s.maneuvers,
        s.episodes,
        s.primitives,
        s.positive_q_maneuvers
            .map(|n| format!(", {n} with a positive-Q primitive"))
            .unwrap_or_default(),
        s.wall_time_s,
        s.server
    )
}
