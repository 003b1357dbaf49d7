//! Axis ranges and tick positions at round numbers (1, 2 or 5 × 10ⁿ).

/// A data range mapped onto a pixel range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    pub lo: f64,
    pub hi: f64,
    pub px_lo: f64,
    pub px_hi: f64,
}

impl Scale {
    pub fn to_px(self, v: f64) -> f64 {
        self.px_lo + (v - self.lo) / (self.hi - self.lo) * (self.px_hi - self.px_lo)
    }
}

/// A round step giving about `target` ticks over `span`.
pub fn tick_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let fraction = raw / magnitude;
    let nice = if fraction <= 1.0 {
        1.0
    } else if fraction <= 2.0 {
        2.0
    } else if fraction <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * magnitude
}

/// The range of `values` (finite ones) widened to round ticks, with the ticks.
/// An empty or flat range is widened to one unit around its value.
pub fn nice_range(values: impl Iterator<Item = f64>, include_zero: bool) -> (f64, f64, Vec<f64>) {
    let (mut lo, mut hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if include_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if hi - lo < 1e-12 {
        lo -= 0.5;
        hi += 0.5;
    }
    let step = tick_step(hi - lo, 6);
    let lo = (lo / step).floor() * step;
    let hi = (hi / step).ceil() * step;
    let ticks = (0..)
        .map(|i| lo + i as f64 * step)
        .take_while(|t| *t <= hi + step * 1e-9)
        .collect();
    (lo, hi, ticks)
}

/// A tick label with as many decimals as the step needs.
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        format!("{:.decimals$}", 0.0)
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_land_on_round_numbers_covering_the_data() {
        let (lo, hi, ticks) = nice_range([0.13, 9.7].into_iter(), false);
        assert_eq!((lo, hi), (0.0, 10.0));
        assert_eq!(ticks, vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let (lo, hi, _) = nice_range([-0.031, 0.012].into_iter(), false);
        assert!(lo <= -0.031 && hi >= 0.012 && hi - lo < 0.1, "{lo} {hi}");
    }

    #[test]
    fn empty_and_flat_data_still_give_an_axis() {
        let (lo, hi, ticks) = nice_range(std::iter::empty(), false);
        assert!(hi > lo && ticks.len() >= 2);
        let (lo, hi, _) = nice_range([3.0, 3.0, f64::NAN].into_iter(), false);
        assert!(lo < 3.0 && hi > 3.0);
    }

    #[test]
    fn labels_have_the_decimals_of_their_step() {
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(20.0, 5.0), "20");
        assert_eq!(tick_label(-0.0000001, 0.1), "0.0");
    }
}
