//! The fleet's decision workers: a bounded set of threads that run turn
//! preparations (lookup and safety rollout) earliest deadline first, so the
//! vehicle nearest its turn is served next; work whose deadline has passed
//! is dropped unrun (its vehicle has flown the turn on the baseline already).

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::{Condvar, Mutex};
use std::time::Instant;

/// A preparation to run, and the wall instant after which it is worthless.
pub struct Job<'a> {
    pub deadline: Instant,
    pub run: Box<dyn FnOnce() + Send + 'a>,
}

struct Queued<'a> {
    job: Job<'a>,
    order: u64,
}

impl PartialEq for Queued<'_> {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Queued<'_> {}
impl PartialOrd for Queued<'_> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Queued<'_> {
    /// The max-heap's top is the earliest deadline, then the oldest job.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .job
            .deadline
            .cmp(&self.job.deadline)
            .then(other.order.cmp(&self.order))
    }
}

#[derive(Default)]
struct State<'a> {
    queue: BinaryHeap<Queued<'a>>,
    submitted: u64,
    closed: bool,
}

/// The queue the workers take jobs from.
#[derive(Default)]
pub struct Pool<'a> {
    state: Mutex<State<'a>>,
    ready: Condvar,
}

impl<'a> Pool<'a> {
    pub fn submit(&self, job: Job<'a>) {
        let mut state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let order = state.submitted;
        state.submitted += 1;
        state.queue.push(Queued { job, order });
        self.ready.notify_one();
    }

    /// No more jobs: the workers finish what is queued and return.
    pub fn close(&self) {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).closed = true;
        self.ready.notify_all();
    }

    /// A worker's loop: run jobs until the pool is closed and empty.
    pub fn work(&self) {
        yield_to_control_loops();
        loop {
            let job = {
                let mut state = self.state.lock().unwrap_or_else(|p| p.into_inner());
                loop {
                    if let Some(q) = state.queue.pop() {
                        break q.job;
                    }
                    if state.closed {
                        return;
                    }
                    state = self.ready.wait(state).unwrap_or_else(|p| p.into_inner());
                }
            };
            // Too late to matter: the vehicle decided without it.
            if Instant::now() <= job.deadline {
                (job.run)();
            }
        }
    }
}

/// How much lower a worker runs than the vehicles' control loops (nice
/// steps): a decision may wait a cycle, a control loop may not.
const WORKER_NICENESS: i32 = 10;

/// Lower the calling worker thread's priority below the vehicle threads'.
/// On Linux a thread's nice value is its own, so only the worker moves; where
/// that is not so (or it fails) the worker keeps the default and the fleet
/// runs as before.
fn yield_to_control_loops() {
    #[cfg(target_os = "linux")]
    // SAFETY: nice(2) takes an integer and touches no memory of ours.
    unsafe {
        libc::nice(WORKER_NICENESS);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;
    use std::time::Duration;

    #[test]
    fn jobs_run_earliest_deadline_first_and_late_ones_are_dropped() {
        let ran = Mutex::new(Vec::new());
        let pool = Pool::default();
        let now = Instant::now();
        for (name, offset_s) in [("later", 60), ("soon", 30), ("latest", 90)] {
            let ran = &ran;
            pool.submit(Job {
                deadline: now + Duration::from_secs(offset_s),
                run: Box::new(move || ran.lock().unwrap().push(name)),
            });
        }
        let ran_ref = &ran;
        pool.submit(Job {
            deadline: now - Duration::from_secs(1),
            run: Box::new(move || ran_ref.lock().unwrap().push("past")),
        });
        pool.close();
        pool.work();
        assert_eq!(*ran.lock().unwrap(), vec!["soon", "later", "latest"]);
    }
}
