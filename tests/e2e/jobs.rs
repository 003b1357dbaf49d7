//! Training jobs: submit, watch (gRPC stream and REST server-sent events),
//! list, cancel running and queued jobs.

use crate::support::*;
use futures::StreamExt;
use serde_json::{json, Value};
use swoop_proto::v1 as pb;

/// The whole WatchJob stream of a job, until the server ends it.
async fn watch_all(server: &Server, id: i64) -> Vec<pb::Job> {
    let mut stream = server
        .training()
        .watch_job(pb::WatchJobRequest { id })
        .await
        .expect("WatchJob")
        .into_inner();
    within(JOB_TIMEOUT, "the end of WatchJob", async {
        let mut jobs = Vec::new();
        while let Some(item) = stream.next().await {
            jobs.push(item.expect("a job from WatchJob"));
        }
        jobs
    })
    .await
}

/// Jobs of the SSE stream, checking every event is a `job` event.
fn sse_jobs(events: &[(String, String)]) -> Vec<Value> {
    events
        .iter()
        .map(|(name, data)| {
            assert_eq!(name, "job", "unexpected event {name}: {data}");
            serde_json::from_str(data).unwrap_or_else(|e| panic!("event data is not JSON ({e}): {data}"))
        })
        .collect()
}

fn state_name(s: pb::JobState) -> &'static str {
    match s {
        pb::JobState::Unspecified => "unspecified",
        pb::JobState::Queued => "queued",
        pb::JobState::Running => "running",
        pb::JobState::Succeeded => "succeeded",
        pb::JobState::Failed => "failed",
        pb::JobState::Canceled => "canceled",
    }
}

/// The REST form of a job equals the gRPC one (what both carry).
fn assert_job_json(rest: &Value, job: &pb::Job) {
    assert_eq!(rest["id"], json!(job.id));
    assert_eq!(rest["state"], json!(state_name(state_of(job))), "{rest}");
    assert_eq!(rest["maneuvers_total"], json!(job.maneuvers_total));
    assert_eq!(rest["maneuvers_done"], json!(job.maneuvers_done));
    assert_eq!(rest["episodes_total"], json!(job.episodes_total));
    assert_eq!(rest["episodes_done"], json!(job.episodes_done));
    assert_eq!(rest["primitives_written"], json!(job.primitives_written));
    assert_eq!(rest["attempts"], json!(job.attempts));
    assert_eq!(rest["cancel_requested"], json!(job.cancel_requested));
    assert_eq!(rest["error"], json!(job.error));
    assert_eq!(rest["created_at"], json!(job.created_at));
    let opt = |s: &str| if s.is_empty() { Value::Null } else { json!(s) };
    assert_eq!(rest["started_at"], opt(&job.started_at));
    assert_eq!(rest["finished_at"], opt(&job.finished_at));
}

#[tokio::test]
async fn job_watched_to_success_over_grpc_and_sse() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let iterations = 100;
    let job = submit(&server, course_spec("maze", iterations, 1)).await;
    assert!(job.id > 0);
    assert_eq!(state_of(&job), pb::JobState::Queued);
    assert_eq!(job.maneuvers_done, 0);
    assert!(job.started_at.is_empty() && job.finished_at.is_empty());
    let spec = job.spec.as_ref().expect("the job's spec");
    assert_eq!(spec.target, Some(pb::job_spec::Target::Course("maze".into())));
    assert_eq!(
        (spec.iterations, spec.epsilon, spec.seed, spec.passes),
        (Some(100), Some(0.4), Some(1), Some(1))
    );

    let path = format!("/v1/jobs/{}/events", job.id);
    let (watched, events) = tokio::join!(watch_all(&server, job.id), server.sse(&path));

    // The gRPC stream: the job now, then every change, ending at success.
    let first = watched.first().expect("WatchJob gave nothing");
    assert!(
        matches!(state_of(first), pb::JobState::Queued | pb::JobState::Running),
        "{first:?}"
    );
    let last = watched.last().unwrap();
    assert_eq!(state_of(last), pb::JobState::Succeeded, "{last:?}");
    assert!(watched[..watched.len() - 1].iter().all(|j| !is_terminal(j)));
    for w in watched.windows(2) {
        assert_ne!(w[0], w[1], "WatchJob repeated an unchanged job");
        assert!(w[0].maneuvers_done <= w[1].maneuvers_done, "progress went back: {w:?}");
        assert!(w[0].episodes_done <= w[1].episodes_done, "progress went back: {w:?}");
    }
    assert!(last.maneuvers_total >= 8, "the maze has many turns: {last:?}");
    assert_eq!(last.maneuvers_done, last.maneuvers_total);
    assert_eq!(last.episodes_total, last.maneuvers_total as u64 * iterations as u64);
    assert_eq!(last.episodes_done, last.episodes_total);
    assert!(last.primitives_written > 0);
    assert_eq!(last.attempts, 1);
    assert!(last.error.is_empty() && !last.cancel_requested);
    assert!(!last.started_at.is_empty() && !last.finished_at.is_empty());
    assert!(
        watched
            .iter()
            .any(|j| j.maneuvers_done > 0 && j.maneuvers_done < j.maneuvers_total),
        "no progress seen between the start and the end: {watched:?}"
    );

    // The SSE stream: the same job, ending with its `succeeded` event.
    let sse = sse_jobs(&events);
    let end = sse.last().expect("no SSE event");
    assert_eq!(end["state"], "succeeded", "{end}");
    assert!(sse[..sse.len() - 1]
        .iter()
        .all(|j| j["state"] == "queued" || j["state"] == "running"));
    for w in sse.windows(2) {
        assert!(w[0]["maneuvers_done"].as_u64() <= w[1]["maneuvers_done"].as_u64());
    }
    assert_job_json(end, last);

    // Afterwards: GET, the listings of both transports, and a watch of a
    // finished job (one event, then the end).
    assert_job_json(&server.get_ok(&format!("/v1/jobs/{}", job.id)).await, last);
    assert_eq!(&get_job(&server, job.id).await, last);
    let listed = server
        .training()
        .list_jobs(pb::ListJobsRequest {
            state: pb::JobState::Succeeded as i32,
            ..Default::default()
        })
        .await
        .expect("ListJobs")
        .into_inner();
    assert_eq!(listed.jobs, vec![last.clone()]);
    let queued = server
        .training()
        .list_jobs(pb::ListJobsRequest {
            state: pb::JobState::Queued as i32,
            ..Default::default()
        })
        .await
        .expect("ListJobs")
        .into_inner();
    assert!(queued.jobs.is_empty());
    let rest_list = server.get_ok("/v1/jobs?state=succeeded").await;
    let rest_jobs = rest_list["jobs"].as_array().expect("jobs");
    assert_eq!(rest_jobs.len(), 1);
    assert_job_json(&rest_jobs[0], last);
    let again = sse_jobs(&server.sse(&path).await);
    assert_eq!(again.len(), 1);
    assert_job_json(&again[0], last);
    assert_eq!(watch_all(&server, job.id).await, vec![last.clone()]);

    // The maneuvers it learned carry its id.
    let learned = all_maneuvers(&server, Some(job.id), 5).await;
    assert_eq!(learned.len(), last.maneuvers_total as usize);
    assert!(learned.iter().all(|m| m.job_id == Some(job.id)));
    let primitives: u64 = learned.iter().map(|m| m.primitive_count as u64).sum();
    assert_eq!(primitives, last.primitives_written);
    server.assert_healthy().await;
}

#[tokio::test]
async fn job_submitted_over_rest() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let url = server.url("/v1/jobs");
    let resp = server
        .http()
        .post(url)
        .json(&json!({"spec": {"course": "lab", "iterations": 10, "seed": 3, "epsilon": 0.5}}))
        .send()
        .await
        .expect("POST /v1/jobs");
    assert_eq!(resp.status(), StatusCode::CREATED);
    let location = resp
        .headers()
        .get("location")
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    let created: Value = resp.json().await.expect("a JSON job");
    let id = created["id"].as_i64().expect("an id");
    assert_eq!(location.as_deref(), Some(format!("/v1/jobs/{id}").as_str()));
    assert_eq!(created["state"], "queued");
    assert_eq!(
        created["spec"],
        json!({"course": "lab", "iterations": 10, "epsilon": 0.5, "seed": 3, "passes": 1})
    );
    let events = sse_jobs(&server.sse(&format!("/v1/jobs/{id}/events")).await);
    let end = events.last().expect("events");
    assert_eq!(end["state"], "succeeded");
    assert_eq!(end["maneuvers_done"], end["maneuvers_total"]);
    assert_eq!(
        end["episodes_done"],
        json!(end["maneuvers_total"].as_u64().unwrap() * 10)
    );
    let job = get_job(&server, id).await;
    assert_job_json(end, &job);
    let spec = job.spec.expect("spec");
    assert_eq!(
        (spec.iterations, spec.epsilon, spec.seed),
        (Some(10), Some(0.5), Some(3))
    );
    server.assert_healthy().await;
}

/// A big job that runs for a long time if nothing stops it.
fn long_spec() -> pb::JobSpec {
    catalog_spec(2000, 0)
}

/// After a cancel: the job's learned maneuvers stay, exactly as counted.
async fn assert_canceled_midway(server: &Server, job: &pb::Job) {
    assert_eq!(state_of(job), pb::JobState::Canceled, "{job:?}");
    assert!(job.cancel_requested);
    assert!(job.maneuvers_done >= 1, "{job:?}");
    assert!(
        job.maneuvers_done < job.maneuvers_total,
        "the cancel came after the end: {job:?}"
    );
    assert_eq!(job.episodes_done, job.maneuvers_done as u64 * 2000);
    assert!(!job.finished_at.is_empty());
    let kept = all_maneuvers(server, Some(job.id), 1000).await;
    assert_eq!(kept.len(), job.maneuvers_done as usize);
    let primitives: u64 = kept.iter().map(|m| m.primitive_count as u64).sum();
    assert_eq!(primitives, job.primitives_written);
    assert_eq!(stats(server).await.maneuvers, job.maneuvers_done as u64);
}

/// A queued job canceled: canceled at once, never started, nothing learned.
fn assert_canceled_queued(job: &pb::Job) {
    assert_eq!(state_of(job), pb::JobState::Canceled, "{job:?}");
    assert!(job.cancel_requested);
    assert_eq!((job.maneuvers_done, job.attempts), (0, 0), "{job:?}");
    assert!(job.started_at.is_empty() && !job.finished_at.is_empty(), "{job:?}");
}

#[tokio::test]
async fn cancel_running_and_queued_jobs_over_rest() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let body = |spec: Value| json!({ "spec": spec });
    let (status, big) = server
        .post_json("/v1/jobs", &body(json!({"catalog": "standard", "iterations": 2000})))
        .await;
    assert_eq!(status, StatusCode::CREATED, "{big}");
    let (status, small) = server
        .post_json("/v1/jobs", &body(json!({"course": "lab", "iterations": 10})))
        .await;
    assert_eq!(status, StatusCode::CREATED, "{small}");
    let (big, small) = (big["id"].as_i64().unwrap(), small["id"].as_i64().unwrap());

    // One worker: the big job runs, the small one waits.
    wait_job(&server, big, "running with a maneuver learned", |j| {
        state_of(j) == pb::JobState::Running && j.maneuvers_done >= 1
    })
    .await;
    assert_eq!(state_of(&get_job(&server, small).await), pb::JobState::Queued);

    let (status, canceled) = server.delete_json(&format!("/v1/jobs/{small}")).await;
    assert_eq!(status, StatusCode::OK, "{canceled}");
    assert_eq!(canceled["state"], "canceled", "a queued job ends at once: {canceled}");
    assert_canceled_queued(&get_job(&server, small).await);

    let (status, canceling) = server.delete_json(&format!("/v1/jobs/{big}")).await;
    assert_eq!(status, StatusCode::OK, "{canceling}");
    assert_eq!(canceling["cancel_requested"], true);
    assert!(
        canceling["state"] == "running" || canceling["state"] == "canceled",
        "{canceling}"
    );
    let events = sse_jobs(&server.sse(&format!("/v1/jobs/{big}/events")).await);
    assert_eq!(events.last().unwrap()["state"], "canceled");
    let job = get_job(&server, big).await;
    assert_canceled_midway(&server, &job).await;

    // A second cancel changes nothing; the canceled queued job never runs;
    // the worker is free for the next job.
    let (status, again) = server.delete_json(&format!("/v1/jobs/{big}")).await;
    assert_eq!(status, StatusCode::OK);
    assert_job_json(&again, &job);
    let next = train(&server, course_spec("lab", 10, 0)).await;
    assert_eq!(next.attempts, 1);
    assert_canceled_queued(&get_job(&server, small).await);
    server.assert_healthy().await;
}

#[tokio::test]
async fn cancel_running_and_queued_jobs_over_grpc() {
    let dir = TestDir::new();
    let server = Server::start(&dir).await;
    let big = submit(&server, long_spec()).await;
    let small = submit(&server, course_spec("lab", 10, 0)).await;
    wait_job(&server, big.id, "running with a maneuver learned", |j| {
        state_of(j) == pb::JobState::Running && j.maneuvers_done >= 1
    })
    .await;
    let mut training = server.training();

    assert_eq!(state_of(&get_job(&server, small.id).await), pb::JobState::Queued);
    let canceled = training
        .cancel_job(pb::CancelJobRequest { id: small.id })
        .await
        .expect("CancelJob")
        .into_inner();
    assert_canceled_queued(&canceled);
    assert_eq!(get_job(&server, small.id).await, canceled);

    // Watch the big job while canceling it: the stream ends with the cancel.
    let watch = tokio::spawn({
        let mut client = server.training();
        let id = big.id;
        async move {
            let mut stream = client
                .watch_job(pb::WatchJobRequest { id })
                .await
                .expect("WatchJob")
                .into_inner();
            let mut last = None;
            while let Some(job) = stream.next().await {
                last = Some(job.expect("a job"));
            }
            last
        }
    });
    let canceling = training
        .cancel_job(pb::CancelJobRequest { id: big.id })
        .await
        .expect("CancelJob")
        .into_inner();
    assert!(canceling.cancel_requested);
    assert!(matches!(
        state_of(&canceling),
        pb::JobState::Running | pb::JobState::Canceled
    ));
    let watched = within(JOB_TIMEOUT, "the watch of a canceled job", watch)
        .await
        .expect("the watch task")
        .expect("a watched job");
    let job = wait_end(&server, big.id).await;
    assert_eq!(watched, job);
    assert_canceled_midway(&server, &job).await;

    let after = training
        .cancel_job(pb::CancelJobRequest { id: big.id })
        .await
        .expect("CancelJob")
        .into_inner();
    assert_eq!(after, job, "canceling an ended job changes nothing");
    let next = train(&server, course_spec("lab", 10, 0)).await;
    let unchanged = training
        .cancel_job(pb::CancelJobRequest { id: next.id })
        .await
        .expect("CancelJob")
        .into_inner();
    assert_eq!(state_of(&unchanged), pb::JobState::Succeeded);
    assert!(!unchanged.cancel_requested);
    assert_canceled_queued(&get_job(&server, small.id).await);
    server.assert_healthy().await;
}
