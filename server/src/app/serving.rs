//! When a vehicle last asked the server for something it flies by (a lookup,
//! a plan): training paces itself by it (`training::duty`), stepping aside
//! while vehicles are served. Job and library requests do not count: a user
//! watching a job must not slow it down.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

#[derive(Debug)]
pub struct ServingActivity {
    origin: Instant,
    /// Microseconds from `origin` to the last such request; 0 for none yet.
    last_request_us: AtomicU64,
}

impl ServingActivity {
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
            last_request_us: AtomicU64::new(0),
        }
    }

    /// Records a vehicle's request, now.
    pub fn note_request(&self) {
        // At least 1, so "none yet" stays distinct from a request at the origin.
        let us = (self.origin.elapsed().as_micros() as u64).max(1);
        self.last_request_us.store(us, Ordering::Relaxed);
    }

    /// Whether a vehicle asked within the last `window`.
    pub fn active_within(&self, window: Duration) -> bool {
        let last = self.last_request_us.load(Ordering::Relaxed);
        last != 0 && self.origin.elapsed().saturating_sub(Duration::from_micros(last)) <= window
    }
}

impl Default for ServingActivity {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::input::{LookupInput, StateInput};
    use crate::app::App;
    use crate::auth::Authority;
    use crate::limits::Limits;
    use crate::metrics::Metrics;
    use crate::store::Store;
    use std::sync::Arc;

    #[tokio::test]
    async fn a_lookup_counts_as_a_vehicle_asking_and_a_stats_request_does_not() {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("swoop.db").display());
        let store = Store::open(&url).await.unwrap();
        let app = App::new(store, Arc::new(Metrics::new()), Authority::open(), Limits::default())
            .await
            .unwrap();
        let hour = Duration::from_secs(3600);
        app.stats().await.unwrap();
        assert!(!app.serving.active_within(hour), "a stats request is not a vehicle's");
        let lookup = LookupInput {
            state: Some(StateInput {
                entry_speed_mps: 3.0,
                shape_m: vec![
                    [0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0],
                    [2.0, 0.5, 0.0],
                    [2.5, 1.5, 0.0],
                    [2.5, 2.5, 0.0],
                ],
            }),
            closure: None,
            alternatives: None,
        };
        app.lookup(&lookup).await.unwrap();
        assert!(app.serving.active_within(hour), "a lookup is");
    }

    #[test]
    fn idle_until_a_request_then_active_for_the_window() {
        let serving = ServingActivity::new();
        assert!(!serving.active_within(Duration::from_secs(3600)), "no request yet");
        serving.note_request();
        assert!(serving.active_within(Duration::from_secs(3600)));
        std::thread::sleep(Duration::from_millis(5));
        assert!(
            !serving.active_within(Duration::ZERO),
            "5 ms after the last request it is outside a window of zero"
        );
    }
}
