//! Training's CPU work on threads of its own, at a lower priority than the
//! runtime's and the blocking pool's (SCHED_IDLE and nice 10 on Linux), so lookups keep the
//! CPU while a job learns (at the same priority a job took a core from them:
//! open-loop lookup p99 10.8 → 140 ms on 2 cores, BENCHMARKS.md). An
//! unprivileged thread cannot raise its priority again, so this work never
//! runs on a pool thread lookups share.

use std::panic::{catch_unwind, AssertUnwindSafe};
use tokio::sync::oneshot;

/// How much lower training runs than the server's other threads.
pub const TRAINING_NICENESS: i32 = 10;

/// Run `f` on a new thread at [`TRAINING_NICENESS`]; the receiver gets its
/// result, or the panic's message as the error. Dropping the receiver does
/// not stop `f` (learning stops through its own flag).
pub fn spawn<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<oneshot::Receiver<Result<T, String>>, String> {
    let (tx, rx) = oneshot::channel();
    std::thread::Builder::new()
        .name("swoop-training".into())
        .spawn(move || {
            lower_priority();
            let result = catch_unwind(AssertUnwindSafe(f)).map_err(|panic| {
                panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic without a message".into())
            });
            // The job may have stopped and dropped the receiver: nothing to tell.
            let _ = tx.send(result);
        })
        .map_err(|e| format!("cannot start a training thread: {e}"))?;
    Ok(rx)
}

/// Await a [`spawn`]ed result as the job's error type.
pub async fn join<T>(rx: oneshot::Receiver<Result<T, String>>) -> Result<T, String> {
    answer(rx.await)
}

/// What a [`spawn`]ed receiver gave, as the job's error type.
pub fn answer<T>(received: Result<Result<T, String>, oneshot::error::RecvError>) -> Result<T, String> {
    match received {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(panic)) => Err(format!("learning task failed: {panic}")),
        Err(_) => Err("learning task failed: its thread ended without an answer".into()),
    }
}

#[cfg(target_os = "linux")]
fn lower_priority() {
    // SAFETY: nice(2) takes an integer and touches no memory of ours. On
    // Linux it applies to the calling thread only. A failure (a limit on
    // niceness) leaves the thread at the server's priority, as training ran
    // before this module: lookups then share the CPU with it, nothing breaks.
    unsafe {
        libc::nice(TRAINING_NICENESS);
    }
    // SCHED_IDLE as well: a woken thread of normal policy preempts an idle-
    // policy one at once, where a nice thread may still run out its slice
    // (milliseconds) before a lookup's thread gets the core. Any thread may
    // lower itself to it; a failure leaves it at nice 10.
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param for the call's duration.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_IDLE, &param);
    }
}

#[cfg(not(target_os = "linux"))]
fn lower_priority() {}

#[cfg(test)]
mod tests {
    use super::*;

    fn niceness_of_this_thread() -> i32 {
        // SAFETY: getpriority reads the calling thread's nice value (who = 0).
        unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) }
    }

    #[tokio::test]
    async fn work_runs_at_the_lower_priority_and_the_caller_keeps_its_own() {
        let before = niceness_of_this_thread();
        let rx = spawn(niceness_of_this_thread).unwrap();
        let inside = join(rx).await.unwrap();
        if cfg!(target_os = "linux") {
            assert_eq!(inside, (before + TRAINING_NICENESS).min(19));
        }
        #[cfg(target_os = "linux")]
        {
            // SAFETY: sched_getscheduler reads the calling thread's policy (pid 0).
            let policy = || unsafe { libc::sched_getscheduler(0) };
            let before = policy();
            assert_eq!(join(spawn(policy).unwrap()).await.unwrap(), libc::SCHED_IDLE);
            assert_eq!(policy(), before);
        }
        assert_eq!(niceness_of_this_thread(), before);
    }

    #[tokio::test]
    async fn a_panic_becomes_the_error() {
        let rx = spawn(|| -> u32 { panic!("boom") }).unwrap();
        let err = join(rx).await.unwrap_err();
        assert!(err.contains("boom"), "{err}");
    }
}
