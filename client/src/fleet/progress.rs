//! The live line on stderr while a fleet flies: flights done, crashes,
//! overruns, late decisions and lookups so far.

use super::vehicle::FlightResult;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

#[derive(Default)]
pub struct Progress {
    pub flights_done: AtomicU64,
    pub crashed: AtomicU64,
    pub overruns: AtomicU64,
    pub late_decisions: AtomicU64,
    pub primitive_turns: AtomicU64,
}

impl Progress {
    pub fn flight_done(&self, result: &FlightResult) {
        self.flights_done.fetch_add(1, Ordering::Relaxed);
        if result.report.crashed {
            self.crashed.fetch_add(1, Ordering::Relaxed);
        }
        self.late_decisions.fetch_add(result.late_decisions, Ordering::Relaxed);
        self.primitive_turns
            .fetch_add(result.primitive_turns, Ordering::Relaxed);
    }

    fn line(&self, lookups: usize) -> String {
        format!(
            "{} crashed · {} primitive turns · {lookups} lookups · {} cycle overruns · {} late decisions",
            self.crashed.load(Ordering::Relaxed),
            self.primitive_turns.load(Ordering::Relaxed),
            self.overruns.load(Ordering::Relaxed),
            self.late_decisions.load(Ordering::Relaxed),
        )
    }
}

/// A progress bar of `flights` on stderr (drawn only on a terminal).
pub fn bar(flights: u64) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(flights), ProgressDrawTarget::stderr_with_hz(4));
    bar.set_style(
        ProgressStyle::with_template("fleet [{elapsed_precise}] {bar:30} {pos}/{len} flights · {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Refresh `bar` from `progress` until every flight is done.
pub fn follow(bar: &ProgressBar, progress: &Progress, flights: u64, lookups: impl Fn() -> usize) {
    loop {
        let done = progress.flights_done.load(Ordering::Relaxed);
        bar.set_position(done);
        bar.set_message(progress.line(lookups()));
        if done >= flights {
            break;
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    bar.finish_and_clear();
}
