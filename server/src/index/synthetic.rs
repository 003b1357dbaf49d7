//! Synthetic libraries (core's `synth`) as the index takes them:
//! for the exactness tests, the criterion bench and the latency sweep.

use super::IndexedManeuver;
use std::sync::LazyLock;
use swoop_core::library::Closure;
use swoop_core::synth::{turn_families, Distribution, Family, Synth, SynthSpec};
use swoop_core::vehicle::Vehicle;

static FAMILIES: LazyLock<Result<Vec<Family>, String>> = LazyLock::new(|| turn_families(&Vehicle::default()));

/// `n` maneuvers of `distribution` for `seed` around the default airframe's
/// turn families, maneuver ids `id_step`·i + 1 and primitive ids from 1.
pub fn synthetic(
    n: usize,
    distribution: Distribution,
    seed: u64,
    id_step: i64,
) -> Result<Vec<IndexedManeuver>, String> {
    let families = FAMILIES.as_ref().map_err(Clone::clone)?;
    let spec = SynthSpec {
        maneuvers: n,
        distribution,
        seed,
        actions_per_maneuver: None,
        closure: Closure::default(),
    };
    let mut next_primitive = 1;
    Ok(Synth::new(spec, families)?
        .zip(0..)
        .map(|(m, i)| {
            let first = next_primitive;
            next_primitive += m.actions.len() as i64;
            IndexedManeuver::from_learned(id_step * i + 1, first.., m)
        })
        .collect())
}
