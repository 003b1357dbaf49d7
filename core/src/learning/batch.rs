//! Training many maneuvers at once: one seeded learner per maneuver, spread
//! over worker threads. Each maneuver's seed depends only on the run's seed
//! and the maneuver's position, so the result does not depend on the number
//! of threads or their timing.

use super::trainer::{learn_maneuver, LearningConfig};
use crate::dynamics::Quadrotor;
use crate::library::{LearnedManeuver, Library};
use crate::maneuver::Maneuver;
use std::sync::atomic::{AtomicUsize, Ordering};

/// SplitMix64: decorrelates the per-maneuver seeds of neighbouring indices.
pub fn maneuver_seed(run_seed: u64, index: usize) -> u64 {
    let mut z = run_seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(index as u64 + 1));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Learn every `(label, maneuver)` on `threads` threads; `progress` is called
/// (from any thread) after each maneuver with the number done so far.
pub fn train_all(
    quad: &Quadrotor,
    maneuvers: &[(String, Maneuver)],
    config: &LearningConfig,
    seed: u64,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Library {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let mut results: Vec<Option<LearnedManeuver>> = vec![None; maneuvers.len()];
    let slots: Vec<std::sync::Mutex<Option<LearnedManeuver>>> =
        (0..maneuvers.len()).map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some((label, m)) = maneuvers.get(i) else { break };
                let learned = learn_maneuver(quad, m, label, config, maneuver_seed(seed, i));
                *slots[i].lock().expect("no learner panics while holding its slot") = Some(learned);
                progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            });
        }
    });
    for (r, slot) in results.iter_mut().zip(slots) {
        *r = slot.into_inner().expect("no learner panicked");
    }
    Library {
        maneuvers: results
            .into_iter()
            .map(|r| r.expect("every maneuver was learned"))
            .collect(),
    }
}
