//! Latency percentiles by nearest rank, as `bench` and `fleet` report them.

use serde::Serialize;

/// Latency percentiles (ms) by nearest rank; all `None` without samples.
#[derive(Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub p99: Option<f64>,
    pub p999: Option<f64>,
    pub max: Option<f64>,
}

impl Percentiles {
    /// Sorts `samples_ms`; values are rounded to the microsecond.
    pub fn of(samples_ms: &mut [f64]) -> Percentiles {
        if samples_ms.is_empty() {
            return Percentiles::default();
        }
        samples_ms.sort_unstable_by(f64::total_cmp);
        let at = |per_mille| Some(round_us(nearest_rank(samples_ms, per_mille)));
        Percentiles {
            p50: at(500),
            p90: at(900),
            p99: at(990),
            p999: at(999),
            max: samples_ms.last().copied().map(round_us),
        }
    }
}

/// The smallest sample with at least `per_mille` / 1000 of the samples at or
/// below it, ranked in integers (99.9 % of 1000 in floats is 999.0000000000001,
/// one rank too many). `sorted` is not empty.
fn nearest_rank(sorted: &[f64], per_mille: usize) -> f64 {
    let rank = (per_mille * sorted.len()).div_ceil(1000);
    sorted[rank.clamp(1, sorted.len()) - 1]
}

pub fn round_us(ms: f64) -> f64 {
    (ms * 1000.0).round() / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_ranks_and_ordered() {
        let mut samples: Vec<f64> = (1..=1000).rev().map(f64::from).collect();
        let p = Percentiles::of(&mut samples);
        assert_eq!(p.p50, Some(500.0));
        assert_eq!(p.p90, Some(900.0));
        assert_eq!(p.p99, Some(990.0));
        assert_eq!(p.p999, Some(999.0));
        assert_eq!(p.max, Some(1000.0));
        let mut one = vec![2.5];
        let p = Percentiles::of(&mut one);
        assert_eq!((p.p50, p.p999, p.max), (Some(2.5), Some(2.5), Some(2.5)));
        assert_eq!(Percentiles::of(&mut []), Percentiles::default());
    }
}
