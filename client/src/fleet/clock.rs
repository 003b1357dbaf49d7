//! Simulated time against the wall clock: `time_scale` simulated seconds
//! pass per wall second (1 is real time).

use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy)]
pub struct Clock {
    start: Instant,
    time_scale: f64,
}

impl Clock {
    pub fn start(time_scale: f64) -> Self {
        Self {
            start: Instant::now(),
            time_scale,
        }
    }

    /// The wall instant at which simulated time `t_s` is due.
    pub fn due(&self, t_s: f64) -> Instant {
        self.start + Duration::from_secs_f64((t_s / self.time_scale).max(0.0))
    }

    /// Sleep until `t_s` is due; `false` if it was already past (an overrun).
    pub fn wait_for(&self, t_s: f64) -> bool {
        let due = self.due(t_s);
        let now = Instant::now();
        if now > due {
            return false;
        }
        std::thread::sleep(due - now);
        true
    }
}
