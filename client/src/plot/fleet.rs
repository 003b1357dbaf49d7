//! A fleet run at a glance: each vehicle's navigation times, and how the
//! lookup latency was distributed.

use super::chart::{Chart, Figure, Series};

/// What one vehicle flew: its navigation time per flight (None: crashed or
/// did not finish).
pub struct VehicleTimes<'a> {
    pub vehicle: &'a str,
    pub times_s: &'a [Option<f64>],
}

/// The fleet figure: per-vehicle navigation times and the latency histogram.
pub fn fleet_figure(title: &str, vehicles: &[VehicleTimes<'_>], latencies_ms: &[f64]) -> Figure {
    let mut times = Chart::new("Navigation time per vehicle", "vehicle", "navigation time (s)");
    let mut flown = Vec::new();
    let mut means = Vec::new();
    let mut failed = Vec::new();
    for (i, v) in vehicles.iter().enumerate() {
        let done: Vec<f64> = v.times_s.iter().flatten().copied().collect();
        flown.extend(done.iter().map(|t| (i as f64, *t)));
        if !done.is_empty() {
            means.push((i as f64, done.iter().sum::<f64>() / done.len() as f64));
        }
        if v.times_s.iter().any(Option::is_none) {
            failed.push(i as f64);
        }
    }
    let lowest = flown.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    times
        .series
        .push(Series::points("flight", "#2b6cb0", flown).opacity(0.6));
    times.series.push(Series::points("vehicle mean", "#d62728", means));
    if !failed.is_empty() {
        let y = if lowest.is_finite() { lowest } else { 0.0 };
        times.series.push(Series::points(
            "a flight not completed",
            "#111111",
            failed.into_iter().map(|x| (x, y)).collect(),
        ));
    }
    if vehicles.len() <= 30 {
        times.x_categories = Some(vehicles.iter().map(|v| v.vehicle.to_string()).collect());
    }
    let mut histogram = Chart::new("Lookup latency (as the vehicle measured it)", "latency (ms)", "lookups");
    histogram.y_from_zero = true;
    let (bins, width) = bin(latencies_ms, 40);
    histogram.series.push(Series::bars(
        format!("{} lookups", latencies_ms.len()),
        "#2b6cb0",
        width,
        bins,
    ));
    Figure {
        title: title.to_string(),
        charts: vec![times, histogram],
        columns: 2,
    }
}

/// A histogram of `values` over [0, max] in `count` bins: (centre, count), width.
fn bin(values: &[f64], count: usize) -> (Vec<(f64, f64)>, f64) {
    let max = values.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
    let width = if max > 0.0 { max / count as f64 } else { 1.0 };
    let mut counts = vec![0usize; count];
    for v in values.iter().filter(|v| v.is_finite()) {
        counts[((v / width) as usize).min(count - 1)] += 1;
    }
    let bins = counts
        .into_iter()
        .enumerate()
        .map(|(i, n)| ((i as f64 + 0.5) * width, n as f64))
        .collect();
    (bins, width)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_value_lands_in_one_bin() {
        let (bins, width) = bin(&[0.0, 0.5, 1.0, 1.0, f64::NAN], 4);
        assert_eq!(width, 0.25);
        assert_eq!(bins.iter().map(|b| b.1).sum::<f64>(), 4.0);
        assert_eq!(bins[3].1, 2.0, "the maximum falls in the last bin");
    }
}
