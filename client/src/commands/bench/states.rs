//! The states a bench looks up: a library file's maneuvers or synthetic ones,
//! converted to messages once, before the clock starts, so the measured path
//! is the RPC alone.

use crate::remote::convert::state_out;
use anyhow::{anyhow, bail, Result};
use std::path::Path;
use swoop_core::library::{Closure, Library};
use swoop_core::maneuver::ManeuverState;
use swoop_core::synth::{turn_families, vehicle_queries, Distribution, Synth, SynthSpec};
use swoop_core::vehicle::Vehicle;
use swoop_proto::v1 as pb;

/// Most distinct synthetic states drawn: enough that the server's answers are
/// not all the same few, few enough to draw in a blink.
const MAX_SYNTH_STATES: u64 = 10_000;

/// The states request `k` cycles through (`k % len`), and where they came from.
pub struct States {
    pub messages: Vec<pb::ManeuverState>,
    /// For the report: "file lib.json (in order)", "synthetic clustered, seed 0".
    pub origin: String,
}

impl States {
    /// The state of request `k`.
    pub fn get(&self, k: u64) -> &pb::ManeuverState {
        // `messages` is never empty (see `from_file` and `synthetic`).
        &self.messages[(k % self.messages.len() as u64) as usize]
    }
}

/// Every maneuver's state of a library file, in file order or shuffled by
/// `seed`, each moved by up to `reach_eps` ε (0: as stored).
pub fn from_file(path: &Path, shuffle: bool, seed: u64, reach_eps: f64) -> Result<States> {
    let library = Library::load(path).map_err(|e| anyhow!("--states {}: {e}", path.display()))?;
    if library.maneuvers.is_empty() {
        bail!("--states {}: the library holds no maneuvers to look up", path.display());
    }
    let states: Vec<ManeuverState> = library.maneuvers.into_iter().map(|m| m.state).collect();
    let order = if shuffle { "shuffled" } else { "in order" };
    let origin = format!(
        "file {} ({}, {order}{})",
        path.display(),
        count(states.len()),
        reached(reach_eps)
    );
    Ok(States {
        origin,
        messages: arrange(moved(states, reach_eps, seed), shuffle, seed),
    })
}

/// `min(needed, MAX_SYNTH_STATES)` states drawn as `swoop library synth`
/// draws a library's (same seed, distribution and default actions: the same
/// states), around the FPV250's turn families.
pub fn synthetic(distribution: Distribution, seed: u64, needed: u64, shuffle: bool, reach_eps: f64) -> Result<States> {
    let families = turn_families(&Vehicle::fpv250()).map_err(|e| anyhow!("cannot build the turn families: {e}"))?;
    let spec = SynthSpec {
        maneuvers: needed.clamp(1, MAX_SYNTH_STATES) as usize,
        distribution,
        seed,
        actions_per_maneuver: None,
        closure: Closure::default(),
    };
    let states: Vec<ManeuverState> = Synth::new(spec, &families)
        .map_err(anyhow::Error::msg)?
        .map(|m| m.state)
        .collect();
    let order = if shuffle { ", shuffled" } else { "" };
    Ok(States {
        origin: format!(
            "synthetic {}, seed {seed} ({}{order}{})",
            distribution.as_str(),
            count(states.len()),
            reached(reach_eps)
        ),
        messages: arrange(moved(states, reach_eps, seed), shuffle, seed),
    })
}

/// Each state moved by up to `reach_eps` ε as core's `vehicle_queries` moves them.
fn moved(states: Vec<ManeuverState>, reach_eps: f64, seed: u64) -> Vec<ManeuverState> {
    if reach_eps == 0.0 {
        return states;
    }
    let refs: Vec<&ManeuverState> = states.iter().collect();
    vehicle_queries(&refs, &[], states.len(), reach_eps, &Closure::default(), seed)
}

fn reached(reach_eps: f64) -> String {
    if reach_eps == 0.0 {
        String::new()
    } else {
        format!(", moved by up to {reach_eps} ε")
    }
}

fn count(n: usize) -> String {
    if n == 1 {
        "1 state".to_string()
    } else {
        format!("{n} states")
    }
}

fn arrange(mut states: Vec<ManeuverState>, shuffle: bool, seed: u64) -> Vec<pb::ManeuverState> {
    if shuffle {
        shuffle_seeded(&mut states, seed);
    }
    states.iter().map(state_out).collect()
}

/// Fisher-Yates driven by SplitMix64: the same seed gives the same order on
/// every machine, with no random-number crate needed for one permutation.
fn shuffle_seeded<T>(items: &mut [T], seed: u64) {
    let mut x = seed;
    let mut next = move || {
        x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = x;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    for i in (1..items.len()).rev() {
        // Modulo bias is below 2^-40 for any slice that fits in memory.
        let j = (next() % (i as u64 + 1)) as usize;
        items.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seeded_shuffle_is_a_repeatable_permutation() {
        let mut a: Vec<u32> = (0..100).collect();
        let mut b = a.clone();
        shuffle_seeded(&mut a, 7);
        shuffle_seeded(&mut b, 7);
        assert_eq!(a, b);
        assert_ne!(a, (0..100).collect::<Vec<_>>());
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..100).collect::<Vec<_>>());
        let mut c: Vec<u32> = (0..100).collect();
        shuffle_seeded(&mut c, 8);
        assert_ne!(a, c);
    }

    #[test]
    fn requests_cycle_through_the_states() {
        let s = |u| pb::ManeuverState {
            entry_speed_mps: u,
            shape_m: Vec::new(),
        };
        let states = States {
            messages: vec![s(1.0), s(2.0)],
            origin: String::new(),
        };
        assert_eq!(states.get(0).entry_speed_mps, 1.0);
        assert_eq!(states.get(3).entry_speed_mps, 2.0);
    }
}
