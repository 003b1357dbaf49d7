//! Whether a lookup starts with the nearest-state search. Where the library
//! is sparse the nearest state is usually farther than ε_λ, so nothing is
//! ε-close and that state alone is the answer (the search among close states
//! is skipped); in a dense cluster the search soon meets a state within ε_λ
//! and gives up, and its time is lost. Which case a library is in is learned
//! from its lookups' own outcomes. Either order gives the same answer.

use std::cell::Cell;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// 1.0 in the score's fixed point.
const ONE: u32 = 1 << 16;
/// Each outcome moves the score by this share of the way to 0 or 1.
const STEP_DIVISOR: u32 = 16;
/// While the score says no, one lookup in this many (per thread) still
/// tries, so a library that becomes sparse is noticed.
const EXPLORE_EVERY: u32 = 32;

/// A moving average of how often the nearest-first search answered alone.
pub(crate) struct NearestFirst {
    score: AtomicU32,
}

thread_local! {
    static LOOKUPS: Cell<u32> = const { Cell::new(0) };
}

impl NearestFirst {
    /// Whether this lookup should try the nearest-state search first.
    pub fn should_try(&self) -> bool {
        let n = LOOKUPS.with(|c| {
            let n = c.get().wrapping_add(1);
            c.set(n);
            n
        });
        self.score.load(Relaxed) >= ONE / 2 || n % EXPLORE_EVERY == 0
    }

    /// Records whether a try answered the lookup alone.
    pub fn record(&self, answered: bool) {
        let target = if answered { ONE } else { 0 };
        let _ = self
            .score
            .fetch_update(Relaxed, Relaxed, |s| Some(s - s / STEP_DIVISOR + target / STEP_DIVISOR));
    }
}

impl Default for NearestFirst {
    /// Starts by trying: a fresh library is as likely sparse as not.
    fn default() -> Self {
        Self {
            score: AtomicU32::new(ONE),
        }
    }
}

impl Clone for NearestFirst {
    fn clone(&self) -> Self {
        Self {
            score: AtomicU32::new(self.score.load(Relaxed)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tries_while_tries_answer_and_mostly_stops_when_they_do_not() {
        let plan = NearestFirst::default();
        assert!((0..100).all(|_| plan.should_try()));
        for _ in 0..100 {
            plan.record(false);
        }
        let tries = (0..3200).filter(|_| plan.should_try()).count();
        assert_eq!(tries, 3200 / EXPLORE_EVERY as usize);
        for _ in 0..100 {
            plan.record(true);
        }
        assert!((0..100).all(|_| plan.should_try()));
        // Half and half stays near the middle; the score never leaves [0, 1].
        for k in 0..10_000 {
            plan.record(k % 2 == 0);
            assert!(plan.score.load(Relaxed) <= ONE);
        }
        let score = plan.score.load(Relaxed);
        assert!((ONE / 4..=3 * ONE / 4).contains(&score), "{score}");
    }
}
