//! The worker loop: claim, hold the lease, learn item by item, finish.

use super::duty::{self, DutyGate};
use super::low_priority;
use super::set::{first_pass, later_pass, learning_config};
use crate::app::App;
use crate::model::{JobRecord, JobState};
use crate::store::{ClaimedJob, ItemCommit, StoreError};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use swoop_core::dynamics::Quadrotor;
use swoop_core::learning::{learn_maneuver_until, maneuver_seed, pass_seed};
use swoop_core::library::Library;
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// A maneuver learning on its training thread.
type LearningThread = tokio::sync::oneshot::Receiver<Result<Option<swoop_core::library::LearnedManeuver>, String>>;

/// How often a worker looks for a cancel while a maneuver learns.
const STOP_POLL: Duration = Duration::from_millis(250);

/// Sets its flag when dropped, however the job's run ends.
struct SetOnDrop(Arc<AtomicBool>);

impl Drop for SetOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

#[derive(Debug, Clone)]
pub struct WorkerConfig {
    pub workers: usize,
    /// How long a claimed job stays ours without a renewal; a job whose
    /// worker died is taken over once this has passed.
    pub lease: Duration,
    /// Maneuvers of one job learned at once (each on its own blocking thread).
    pub threads_per_job: usize,
    /// The share of a core each of those threads may use while vehicles ask (`duty`).
    pub training_duty: f64,
}

/// The running workers; `shutdown` asks them to stop after their current
/// maneuver and give their jobs back to the queue.
pub struct Workers {
    stop: watch::Sender<bool>,
    handles: Vec<JoinHandle<()>>,
}

impl Workers {
    pub async fn shutdown(self) {
        let _ = self.stop.send(true);
        for h in self.handles {
            let _ = h.await;
        }
    }
}

pub fn spawn_workers(app: Arc<App>, config: WorkerConfig) -> Workers {
    let (stop, _) = watch::channel(false);
    let instance = format!("{}-{}", std::process::id(), crate::store::time::now_ms());
    let handles = (0..config.workers)
        .map(|i| {
            let worker = Worker {
                app: Arc::clone(&app),
                owner: format!("worker-{instance}-{i}"),
                lease: config.lease,
                threads_per_job: config.threads_per_job.max(1),
                training_duty: config.training_duty,
                stop: stop.subscribe(),
            };
            tokio::spawn(worker.run())
        })
        .collect();
    Workers { stop, handles }
}

struct Worker {
    app: Arc<App>,
    owner: String,
    lease: Duration,
    threads_per_job: usize,
    training_duty: f64,
    stop: watch::Receiver<bool>,
}

/// How one run of a job ended.
enum Outcome {
    Finished(JobState, String),
    /// Shutting down: the job goes back to the queue.
    Released,
    /// Someone else holds the job now; leave it alone.
    LeaseLost,
}

impl Worker {
    fn stopping(&self) -> bool {
        *self.stop.borrow()
    }

    async fn run(mut self) {
        let mut changes = self.app.job_changes.subscribe();
        while !self.stopping() {
            match self
                .app
                .store
                .claim_job(&self.owner, self.lease.as_millis() as i64)
                .await
            {
                Ok(Some(claimed)) => self.work(claimed).await,
                Ok(None) => {
                    // Wake on a new job, on shutdown, or to look for leases run out.
                    tokio::select! {
                        _ = changes.changed() => {}
                        _ = self.stop.changed() => {}
                        _ = tokio::time::sleep(self.lease.min(Duration::from_secs(1))) => {}
                    }
                }
                Err(StoreError::Busy) => {
                    tracing::warn!(worker = %self.owner, "the store is busy with a long write; claiming jobs later");
                    tokio::time::sleep(Duration::from_secs(1)).await;
                }
                Err(e) => {
                    tracing::error!(worker = %self.owner, error = %e, "cannot claim a job");
                    tokio::time::sleep(Duration::from_secs(1)).await;
                }
            }
        }
    }

    async fn work(&self, claimed: ClaimedJob) {
        let job = claimed.job;
        tracing::info!(job = job.id, worker = %self.owner, attempt = job.attempts, "job started");
        self.app.notify_job_change();
        let lost = Arc::new(AtomicBool::new(false));
        let heartbeat = self.spawn_heartbeat(job.id, Arc::clone(&lost));
        let outcome = match self.learn(&job, &lost).await {
            Ok(o) => o,
            Err(message) => Outcome::Finished(JobState::Failed, message),
        };
        heartbeat.abort();
        let store = &self.app.store;
        let result = match &outcome {
            Outcome::Finished(state, error) => store.finish_job(job.id, &self.owner, *state, error).await,
            Outcome::Released => store.release_job(job.id, &self.owner).await,
            Outcome::LeaseLost => Ok(false),
        };
        match (&outcome, result) {
            (Outcome::Finished(state, error), Ok(true)) => {
                tracing::info!(job = job.id, state = state.as_str(), error = %error, "job ended")
            }
            (Outcome::Released, Ok(true)) => tracing::info!(job = job.id, "job checkpointed and released"),
            (_, Err(e)) => tracing::error!(job = job.id, error = %e, "cannot record the job's end"),
            _ => tracing::warn!(job = job.id, worker = %self.owner, "job lease lost; another worker has it"),
        }
        self.app.notify_job_change();
    }

    fn spawn_heartbeat(&self, job_id: i64, lost: Arc<AtomicBool>) -> JoinHandle<()> {
        let app = Arc::clone(&self.app);
        let owner = self.owner.clone();
        let lease = self.lease;
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(lease / 3);
            loop {
                tick.tick().await;
                match app.store.renew_lease(job_id, &owner, lease.as_millis() as i64).await {
                    Ok(true) => {}
                    Ok(false) => {
                        lost.store(true, Ordering::SeqCst);
                        return;
                    }
                    Err(e) => tracing::warn!(job = job_id, error = %e, "lease renewal failed; retrying"),
                }
            }
        })
    }

    /// Learn every item of every pass not yet stored.
    async fn learn(&self, job: &JobRecord, lost: &AtomicBool) -> Result<Outcome, String> {
        let store = &self.app.store;
        let spec = job.spec.clone();
        let vehicle = self.app.vehicle.clone();
        let (planned, cpu) = blocking(move || first_pass(&spec, &vehicle)).await?;
        let (ground, first) = planned?;
        if let Some(stop) = self.pace(job.id, lost, cpu).await? {
            return Ok(stop);
        }
        let ground = Arc::new(ground);
        let config = Arc::new(learning_config(&job.spec));
        let quad = Arc::new(Quadrotor::new(self.app.vehicle.clone()));
        let iterations = job.spec.iterations as u64;
        let mut done = store.job_items_done(job.id).await.map_err(|e| e.to_string())?;
        let mut offset: u32 = 0;
        let mut items = first;
        for pass in 1..=job.spec.passes {
            if pass > 1 {
                let so_far = Library {
                    maneuvers: store
                        .job_results(job.id)
                        .await
                        .map_err(|e| e.to_string())?
                        .into_iter()
                        .map(|(_, m)| m)
                        .collect(),
                };
                let g = Arc::clone(&ground);
                let c = Arc::clone(&config);
                let cpu;
                (items, cpu) = blocking(move || later_pass(&g, &so_far, &c, pass)).await?;
                if let Some(stop) = self.pace(job.id, lost, cpu).await? {
                    return Ok(stop);
                }
                if items.is_empty() {
                    break;
                }
            }
            let total = offset + items.len() as u32;
            if !store
                .set_job_totals(job.id, &self.owner, total, total as u64 * iterations)
                .await
                .map_err(|e| e.to_string())?
            {
                return Ok(Outcome::LeaseLost);
            }
            self.app.notify_job_change();
            let run_seed = pass_seed(job.spec.seed, pass as usize);
            // Up to `threads_per_job` maneuvers learn at once on the blocking
            // pool; results are written strictly in item order, so the store
            // (and its ids) look the same whatever the parallelism.
            let todo: Vec<usize> = (0..items.len())
                .filter(|i| !done.contains(&(offset + *i as u32)))
                .collect();
            let mut running: VecDeque<(u32, LearningThread)> = VecDeque::new();
            // Set when the job stops: maneuvers still learning give up at
            // their next episode instead of running to the end for nothing.
            let abandon = Arc::new(AtomicBool::new(false));
            let _abandon_on_exit = SetOnDrop(Arc::clone(&abandon));
            let mut next = 0;
            loop {
                while running.len() < self.threads_per_job && next < todo.len() {
                    let i = todo[next];
                    next += 1;
                    let (label, maneuver) = &items[i];
                    let (q, m, l, c) = (Arc::clone(&quad), maneuver.clone(), label.clone(), Arc::clone(&config));
                    let seed = maneuver_seed(run_seed, i);
                    let gate = DutyGate::new(Arc::clone(&abandon), Arc::clone(&self.app.serving), self.training_duty);
                    let handle = low_priority::spawn(move || learn_maneuver_until(&q, &m, &l, &c, seed, &gate))?;
                    running.push_back((offset + i as u32, handle));
                }
                let Some((item, handle)) = running.pop_front() else {
                    break;
                };
                // While the maneuver learns, look for a cancel, a shutdown
                // or a lost lease every `STOP_POLL`, so a canceled job stops
                // within about that; what was still learning is dropped and
                // nothing of it is written.
                let mut handle = handle;
                let learned = loop {
                    if let Some(stop) = self.interrupted(job.id, lost).await? {
                        return Ok(stop);
                    }
                    tokio::select! {
                        done = &mut handle => break low_priority::answer(done)?,
                        _ = tokio::time::sleep(STOP_POLL) => {}
                    }
                };
                let Some(learned) = learned else {
                    return Err("learning stopped without a cancel or a shutdown".into());
                };
                let _writes = self.app.library_writes.lock().await;
                match store
                    .commit_job_item(job.id, &self.owner, item, &learned)
                    .await
                    .map_err(|e| e.to_string())?
                {
                    ItemCommit::Written(stored) => self.app.index.insert(vec![stored]),
                    ItemCommit::AlreadyWritten => {}
                    ItemCommit::LeaseLost => return Ok(Outcome::LeaseLost),
                }
                drop(_writes);
                done.insert(item);
                self.app.notify_job_change();
            }
            offset = total;
        }
        Ok(Outcome::Finished(JobState::Succeeded, String::new()))
    }

    /// After a job's pass took `cpu` on a training thread, the pause its duty
    /// asks for while vehicles ask (as after an episode, `duty`), watching
    /// for a cancel, a shutdown or a lost lease every `STOP_POLL`.
    async fn pace(&self, job_id: i64, lost: &AtomicBool, cpu: Duration) -> Result<Option<Outcome>, String> {
        if !self.app.serving.active_within(duty::ACTIVE_WINDOW) {
            return Ok(None);
        }
        let until = tokio::time::Instant::now() + duty::pause_for(cpu, self.training_duty);
        loop {
            if let Some(stop) = self.interrupted(job_id, lost).await? {
                return Ok(Some(stop));
            }
            let left = until.saturating_duration_since(tokio::time::Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            tokio::time::sleep(left.min(STOP_POLL)).await;
        }
    }

    /// Between maneuvers: stop for a cancel, a shutdown or a lost lease.
    async fn interrupted(&self, job_id: i64, lost: &AtomicBool) -> Result<Option<Outcome>, String> {
        if lost.load(Ordering::SeqCst) {
            return Ok(Some(Outcome::LeaseLost));
        }
        if self.stopping() {
            return Ok(Some(Outcome::Released));
        }
        if self
            .app
            .store
            .cancel_requested(job_id)
            .await
            .map_err(|e| e.to_string())?
        {
            return Ok(Some(Outcome::Finished(JobState::Canceled, String::new())));
        }
        Ok(None)
    }
}

/// Run CPU work on a training thread (`low_priority`): its result and the
/// CPU time it took; a panic inside becomes the job's error.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<(T, Duration), String> {
    low_priority::join(low_priority::spawn(move || {
        let done = f();
        (done, duty::thread_cpu_time().unwrap_or_default())
    })?)
    .await
}
