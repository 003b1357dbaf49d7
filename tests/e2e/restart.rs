//! Restarts on the same database file: a graceful one (SIGTERM) keeps the
//! library intact; a job interrupted by SIGTERM or by SIGKILL resumes and
//! completes with no maneuver or primitive lost or duplicated, learning
//! exactly what an uninterrupted run learns.

use crate::library::stats_json;
use crate::support::*;
use std::collections::BTreeSet;
use swoop_proto::v1 as pb;

#[tokio::test]
async fn library_survives_a_graceful_restart() {
    let dir = TestDir::new();
    let mut server = Server::start(&dir).await;
    let job = train(&server, course_spec("maze", 20, 4)).await;
    // Change a Q after training, so the restart must keep written outcomes too.
    let m = get_maneuver(&server, all_maneuvers(&server, None, 1000).await[0].id).await;
    server
        .library()
        .report_outcome(pb::ReportOutcomeRequest {
            primitive_id: m.primitives[0].id,
            reward: 3.25,
            ..Default::default()
        })
        .await
        .expect("ReportOutcome");
    let before = export(&server).await;
    let stats_before = stats(&server).await;
    let maneuvers_before = all_maneuvers(&server, None, 1000).await;
    let rest_export_before = server.get_text("/v1/library/export").await.1;
    assert_eq!(rest_export_before, before);
    let lookup_before = server
        .library()
        .lookup(pb::LookupRequest {
            state: m.state.clone(),
            closure: None,
            ..Default::default()
        })
        .await
        .expect("Lookup")
        .into_inner();
    server.stop().await;
    drop(server);
    assert!(
        !dir.path().join("swoop.db-wal").exists()
            || std::fs::metadata(dir.path().join("swoop.db-wal")).unwrap().len() == 0,
        "the WAL is checkpointed at shutdown"
    );

    let server = Server::start(&dir).await;
    assert_eq!(export(&server).await, before, "the export changed across the restart");
    assert_eq!(server.get_text("/v1/library/export").await.1, before);
    let stats_after = stats(&server).await;
    assert_eq!(stats_after, stats_before);
    assert_eq!(
        stats_after.index_maneuvers, stats_after.maneuvers,
        "the index is loaded"
    );
    assert_same(
        &stats_json(&stats_before),
        &server.get_ok("/v1/stats").await,
        "stats after the restart",
    );
    assert_eq!(all_maneuvers(&server, None, 1000).await, maneuvers_before);
    assert_eq!(
        get_maneuver(&server, m.id).await.primitives[0].visits,
        m.primitives[0].visits + 1
    );
    let lookup_after = server
        .library()
        .lookup(pb::LookupRequest {
            state: m.state.clone(),
            closure: None,
            ..Default::default()
        })
        .await
        .expect("Lookup")
        .into_inner();
    assert_eq!(lookup_after, lookup_before);
    assert_eq!(get_job(&server, job.id).await, job, "the job record is kept");
    server.assert_healthy().await;
}

/// How a running job's server is stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Interruption {
    Terminate,
    Kill,
}

async fn interrupted_job_resumes(how: Interruption) {
    let spec = || catalog_spec(150, 11);
    // The reference: the same job run without interruption elsewhere.
    let reference = async {
        let dir = TestDir::new();
        let server = Server::start(&dir).await;
        let job = train(&server, spec()).await;
        let file = export(&server).await;
        server.assert_healthy().await;
        (job, file)
    };
    let interrupted = async {
        let dir = TestDir::new();
        let options = Options {
            workers: 1,
            lease_s: 1.0,
            ..Options::default()
        };
        let mut server = Server::start_with(&dir, options.clone()).await;
        let job = submit(&server, spec()).await;
        let running = wait_job(&server, job.id, "three maneuvers learned", |j| {
            state_of(j) == pb::JobState::Running && j.maneuvers_done >= 3
        })
        .await;
        match how {
            Interruption::Terminate => server.stop().await,
            Interruption::Kill => {
                server.kill().await;
            }
        }
        drop(server);

        let server = Server::start_with(&dir, options).await;
        let resumed = get_job(&server, job.id).await;
        assert!(resumed.maneuvers_done >= running.maneuvers_done, "{resumed:?}");
        if !is_terminal(&resumed) {
            match how {
                // Given back to the queue after the current maneuver (and
                // perhaps taken again already).
                Interruption::Terminate => assert!(
                    matches!(state_of(&resumed), pb::JobState::Queued | pb::JobState::Running),
                    "{resumed:?}"
                ),
                // Held by the dead worker until its lease runs out.
                Interruption::Kill => assert_eq!(state_of(&resumed), pb::JobState::Running, "{resumed:?}"),
            }
        }
        let done = wait_end(&server, job.id).await;
        let file = export(&server).await;
        (server, dir, resumed, done, file)
    };
    let ((ref_job, ref_file), (server, _dir, resumed, done, file)) = tokio::join!(reference, interrupted);

    assert_eq!(state_of(&done), pb::JobState::Succeeded, "{done:?}");
    // Taken once by each server: the first did not finish it.
    assert_eq!(done.attempts, 2, "{how:?} must come while the job runs: {done:?}");
    assert!(done.error.is_empty());
    assert_eq!(done.maneuvers_total, ref_job.maneuvers_total);
    assert_eq!(done.maneuvers_done, done.maneuvers_total);
    assert_eq!(done.episodes_total, ref_job.episodes_total);
    assert_eq!(done.episodes_done, done.episodes_total);
    assert_eq!(done.primitives_written, ref_job.primitives_written);
    assert_eq!(done.created_at, resumed.created_at);
    assert_eq!(done.started_at, resumed.started_at, "started once, resumed after");

    // Exactly one maneuver per job item, and every primitive counted once.
    let maneuvers = all_maneuvers(&server, Some(done.id), 7).await;
    assert_eq!(maneuvers.len(), done.maneuvers_total as usize);
    let labels: BTreeSet<&str> = maneuvers.iter().map(|m| m.label.as_str()).collect();
    assert_eq!(labels.len(), maneuvers.len(), "a job item was written twice");
    let mut primitives = 0u64;
    let mut ids = BTreeSet::new();
    for m in &maneuvers {
        let full = get_maneuver(&server, m.id).await;
        assert_eq!(full.job_id, Some(done.id));
        assert_eq!(full.primitives.len(), m.primitive_count as usize);
        assert!(full
            .primitives
            .iter()
            .all(|p| p.maneuver_id == m.id && ids.insert(p.id)));
        primitives += full.primitives.len() as u64;
    }
    assert_eq!(primitives, done.primitives_written);
    let s = stats(&server).await;
    assert_eq!((s.maneuvers, s.primitives), (done.maneuvers_total as u64, primitives));
    assert_eq!(s.total_visits, done.episodes_done);
    // Deterministic per (seed, item): the very library of the uninterrupted run.
    assert_eq!(file, ref_file, "the resumed job learned something else");
    server.assert_healthy().await;
}

#[tokio::test]
async fn job_killed_with_sigkill_completes_after_restart() {
    interrupted_job_resumes(Interruption::Kill).await;
}

#[tokio::test]
async fn job_stopped_with_sigterm_completes_after_restart() {
    interrupted_job_resumes(Interruption::Terminate).await;
}
