//! How far behind the runtime runs: how late a task that asked to wake after
//! [`TICK`] is actually run. On a saturated server every request waits about
//! that long for its turn — in the runtime's queue, or unread in its
//! connection — before any handler sees it, and a count of requests in
//! flight cannot see that wait. The guards shed while it is over
//! `max_queue_wait`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often the lag is measured.
pub const TICK: Duration = Duration::from_millis(10);

#[derive(Debug, Default)]
pub struct Saturation {
    /// A decaying maximum of the recent lags (µs): a spike is remembered
    /// for a few ticks, so shedding does not flap at every tick.
    lag_us: AtomicU64,
}

impl Saturation {
    pub fn lag(&self) -> Duration {
        Duration::from_micros(self.lag_us.load(Ordering::Relaxed))
    }

    fn observe(&self, late: Duration) {
        let now = late.as_micros().min(u64::MAX as u128) as u64;
        let before = self.lag_us.load(Ordering::Relaxed);
        self.lag_us.store(now.max(before / 2), Ordering::Relaxed);
    }

    /// Measures on the current runtime for as long as the `Saturation` lives.
    pub fn monitor(self: &Arc<Self>) {
        let weak = Arc::downgrade(self);
        tokio::spawn(async move {
            loop {
                let asked = Instant::now();
                tokio::time::sleep(TICK).await;
                let late = asked.elapsed().saturating_sub(TICK);
                match weak.upgrade() {
                    Some(s) => s.observe(late),
                    None => return,
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spike_is_remembered_and_then_forgotten() {
        let s = Saturation::default();
        s.observe(Duration::from_millis(400));
        assert_eq!(s.lag(), Duration::from_millis(400));
        s.observe(Duration::from_millis(1));
        assert_eq!(s.lag(), Duration::from_millis(200));
        for _ in 0..20 {
            s.observe(Duration::ZERO);
        }
        assert!(s.lag() < Duration::from_millis(1));
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn a_blocked_runtime_shows_as_lag() {
        let s = Arc::new(Saturation::default());
        s.monitor();
        tokio::time::sleep(TICK * 2).await;
        // Hold the only worker thread: the monitor cannot run meanwhile.
        tokio::spawn(async { std::thread::sleep(Duration::from_millis(150)) })
            .await
            .unwrap();
        // Let the monitor run once: it wakes ~140 ms late.
        tokio::time::sleep(Duration::from_millis(2)).await;
        assert!(s.lag() >= Duration::from_millis(50), "{:?}", s.lag());
    }
}
