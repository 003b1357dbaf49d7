//! Training's pace while vehicles are served. SCHED_IDLE (`low_priority`)
//! hands a woken lookup thread the core at once, but a training thread on
//! the other core still takes the core a lookup thread would have been
//! woken on, and fills the caches the index's search lives in. So while
//! vehicles ask (a lookup or a plan within [`ACTIVE_WINDOW`]), a training
//! thread that used `ran` of CPU since it last went on (its first time: since
//! it started, which covers the refinement of the priors before the first
//! episode) sleeps long enough to use at most its duty share of a core; with
//! no vehicle asking it runs flat out. A job's passes (planning its turns,
//! flying a course between rounds) are paced the same way by the worker.

use crate::app::serving::ServingActivity;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use swoop_core::learning::EpisodeGate;

/// A vehicle's request this recent means vehicles are being served.
pub const ACTIVE_WINDOW: Duration = Duration::from_millis(100);

/// The default share of a core a training thread may use while vehicles ask.
pub const DEFAULT_DUTY: f64 = 0.25;

/// A pause is slept in slices this long, so a canceled job stops within about that.
const PAUSE_SLICE: Duration = Duration::from_millis(20);

/// The longest pause at once, whatever the duty (a bound for absurd ones).
const MAX_PAUSE: Duration = Duration::from_secs(60);

/// The pause after work that used `ran` of CPU, so that the thread uses
/// `duty` of a core (none at a duty of 1 or more, or a NaN one).
pub fn pause_for(ran: Duration, duty: f64) -> Duration {
    if !(duty > 0.0 && duty < 1.0) {
        return Duration::ZERO;
    }
    Duration::try_from_secs_f64(ran.as_secs_f64() * (1.0 - duty) / duty).map_or(MAX_PAUSE, |p| p.min(MAX_PAUSE))
}

/// The gate one training thread asks before each episode: the job's stop
/// flag, then the pause its duty asks for. Made for one new thread, and
/// asked only on it: it charges that thread's CPU from the thread's start.
pub struct DutyGate {
    stop: Arc<AtomicBool>,
    serving: Arc<ServingActivity>,
    duty: f64,
    /// The thread's CPU clock when it last went on (0: its start).
    went_on: Cell<Duration>,
    /// Every pause asked for so far (what a test can check without a clock).
    paused: Cell<Duration>,
}

impl DutyGate {
    pub fn new(stop: Arc<AtomicBool>, serving: Arc<ServingActivity>, duty: f64) -> Self {
        Self {
            stop,
            serving,
            duty,
            went_on: Cell::new(Duration::ZERO),
            paused: Cell::new(Duration::ZERO),
        }
    }

    /// The sum of the pauses this gate has asked for.
    pub fn paused(&self) -> Duration {
        self.paused.get()
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Sleeps `pause` in slices; false if the job stopped meanwhile.
    fn sleep(&self, pause: Duration) -> bool {
        let until = Instant::now() + pause;
        loop {
            if self.stopped() {
                return false;
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return true;
            }
            std::thread::sleep(left.min(PAUSE_SLICE));
        }
    }
}

impl EpisodeGate for DutyGate {
    fn proceed(&self) -> bool {
        if self.stopped() {
            return false;
        }
        let Some(now) = thread_cpu_time() else {
            return true;
        };
        if self.serving.active_within(ACTIVE_WINDOW) {
            let pause = pause_for(now.saturating_sub(self.went_on.get()), self.duty);
            self.paused.set(self.paused.get() + pause);
            if !pause.is_zero() && !self.sleep(pause) {
                return false;
            }
        }
        // Sleeping costs no CPU: `now` is still the thread's clock.
        self.went_on.set(now);
        true
    }
}

/// CPU time the calling thread has used; `None` where the clock is missing
/// (then training is not paced).
pub fn thread_cpu_time() -> Option<Duration> {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid timespec the call writes into; the clock id is a constant.
    let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0;
    (ok && t.tv_sec >= 0).then(|| Duration::new(t.tv_sec as u64, t.tv_nsec as u32))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    /// Burns at least `cpu` of this thread's CPU time.
    fn burn(cpu: Duration) {
        let start = thread_cpu_time().expect("a thread CPU clock on this platform");
        let mut x = 1u64;
        while thread_cpu_time().unwrap() - start < cpu {
            for _ in 0..10_000 {
                x = black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
        }
    }

    #[test]
    fn the_pause_gives_the_duty_share() {
        let ran = Duration::from_millis(10);
        assert_eq!(pause_for(ran, 0.25), Duration::from_millis(30));
        assert_eq!(pause_for(ran, 0.5), ran);
        assert_eq!(pause_for(ran, 1.0), Duration::ZERO);
        assert_eq!(pause_for(ran, f64::NAN), Duration::ZERO);
        assert_eq!(pause_for(Duration::from_millis(100), 0.01), Duration::from_millis(9900));
        assert_eq!(pause_for(Duration::from_secs(1), 0.01), MAX_PAUSE, "99 s, bounded");
        assert_eq!(pause_for(Duration::from_secs(1), 1e-300), MAX_PAUSE, "no overflow");
    }

    #[test]
    fn paces_only_while_vehicles_ask_and_stops_on_the_flag() {
        let stop = Arc::new(AtomicBool::new(false));
        let serving = Arc::new(ServingActivity::new());
        let (stop_in_thread, serving_in_thread) = (Arc::clone(&stop), Arc::clone(&serving));
        // On a thread of its own, as training runs: the gate charges from the thread's start.
        std::thread::spawn(move || paced(stop_in_thread, serving_in_thread))
            .join()
            .unwrap();
    }

    fn paced(stop: Arc<AtomicBool>, serving: Arc<ServingActivity>) {
        let gate = DutyGate::new(Arc::clone(&stop), Arc::clone(&serving), 0.5);
        burn(Duration::from_millis(5));
        assert!(gate.proceed(), "no vehicle has asked");
        assert_eq!(gate.paused(), Duration::ZERO);

        burn(Duration::from_millis(5));
        serving.note_request();
        assert!(gate.proceed());
        // At duty 1/2 the pause is the episode's own CPU time: at least what was burnt.
        assert!(gate.paused() >= Duration::from_millis(5), "{:?}", gate.paused());

        stop.store(true, Ordering::Relaxed);
        assert!(!gate.proceed(), "a stopped job learns no further");
    }

    #[test]
    fn the_first_pause_covers_the_work_before_the_first_episode() {
        let serving = Arc::new(ServingActivity::new());
        let in_thread = Arc::clone(&serving);
        let paused = std::thread::spawn(move || {
            let gate = DutyGate::new(Arc::new(AtomicBool::new(false)), Arc::clone(&in_thread), 0.5);
            burn(Duration::from_millis(5));
            in_thread.note_request();
            assert!(gate.proceed());
            gate.paused()
        })
        .join()
        .unwrap();
        assert!(paused >= Duration::from_millis(5), "{paused:?}");
    }

    #[test]
    fn a_stop_during_a_pause_ends_it() {
        let stop = Arc::new(AtomicBool::new(false));
        let serving = Arc::new(ServingActivity::new());
        let gate = DutyGate::new(Arc::clone(&stop), Arc::clone(&serving), 0.01);
        burn(Duration::from_millis(30));
        serving.note_request();
        let stopper = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(50));
                stop.store(true, Ordering::Relaxed);
            })
        };
        // A pause of ~3 s (30 ms at 1 %) that the stop cuts short.
        assert!(!gate.proceed());
        stopper.join().unwrap();
    }
}
