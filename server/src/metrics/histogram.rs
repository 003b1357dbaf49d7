//! A fixed-bucket latency histogram. Counts are kept per bucket (not
//! cumulative) so an observation touches one slot; the cumulative form that
//! Prometheus wants is produced only when rendering.

/// Upper bounds (seconds) of `swoop_request_duration_seconds`, +Inf implied.
/// From half a millisecond (a warm index lookup) to ten seconds (a large
/// batch or a slow store), roughly 1-2.5-5 per decade.
pub const BUCKETS: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Histogram {
    /// `counts[i]` holds observations in `(BUCKETS[i-1], BUCKETS[i]]`; the
    /// extra last slot holds those above every bound (only in +Inf).
    counts: [u64; BUCKETS.len() + 1],
    sum: f64,
    count: u64,
}

/// Where an observation goes, computed before taking any lock. A negative or
/// NaN duration cannot come from a clock but is clamped to 0 rather than
/// poisoning `_sum` with NaN.
pub fn slot(seconds: f64) -> (usize, f64) {
    let seconds = seconds.max(0.0);
    let index = BUCKETS.iter().position(|&le| seconds <= le).unwrap_or(BUCKETS.len());
    (index, seconds)
}

impl Histogram {
    /// Records one observation placed by [`slot`].
    pub fn record(&mut self, (index, seconds): (usize, f64)) {
        self.counts[index] += 1;
        self.sum += seconds;
        self.count += 1;
    }

    pub fn sum(&self) -> f64 {
        self.sum
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// `(upper bound, cumulative count)` for every finite bucket, in order;
    /// the +Inf bucket is [`Histogram::count`].
    pub fn cumulative(&self) -> impl Iterator<Item = (f64, u64)> + '_ {
        BUCKETS.iter().zip(&self.counts).scan(0u64, |running, (&le, &n)| {
            *running += n;
            Some((le, *running))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_inclusive_and_sorted() {
        assert!(BUCKETS.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(slot(0.0005).0, 0, "le is an inclusive upper bound");
        assert_eq!(slot(0.00051).0, 1);
        assert_eq!(slot(10.0).0, BUCKETS.len() - 1);
        assert_eq!(slot(10.1).0, BUCKETS.len(), "above every bound: only +Inf");
    }

    #[test]
    fn counts_accumulate_across_buckets() {
        let mut h = Histogram::default();
        for s in [0.0001, 0.0004, 0.003, 0.003, 0.2, 0.9, 42.0] {
            h.record(slot(s));
        }
        let cumulative: Vec<(f64, u64)> = h.cumulative().collect();
        assert_eq!(cumulative.len(), BUCKETS.len());
        let at = |le: f64| cumulative.iter().find(|(b, _)| *b == le).unwrap().1;
        assert_eq!(at(0.0005), 2);
        assert_eq!(at(0.001), 2);
        assert_eq!(at(0.0025), 2);
        assert_eq!(at(0.005), 4);
        assert_eq!(at(0.25), 5);
        assert_eq!(at(1.0), 6);
        assert_eq!(at(10.0), 6, "42 s is only in +Inf");
        assert_eq!(h.count(), 7);
        assert!((h.sum() - 43.1065).abs() < 1e-9);
        assert!(cumulative.windows(2).all(|w| w[0].1 <= w[1].1), "monotone");
    }

    #[test]
    fn impossible_durations_are_clamped() {
        let mut h = Histogram::default();
        h.record(slot(-1.0));
        h.record(slot(f64::NAN));
        assert_eq!(h.count(), 2);
        assert_eq!(h.sum(), 0.0);
        assert_eq!(h.cumulative().next(), Some((0.0005, 2)));
    }
}
