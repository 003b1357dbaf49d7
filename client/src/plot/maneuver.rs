//! Fig. 3 of the paper, for one stored maneuver: every roll, pitch and
//! yaw-rate profile explored for it, fainter the fewer times it was flown,
//! the best (highest Q) drawn bold.

use super::chart::{Chart, Figure, Series};
use swoop_core::primitive::Primitive;

/// An explored action: its profiles, Q and visits.
pub struct Explored<'a> {
    pub primitive: &'a Primitive,
    pub q: f64,
    pub visits: u64,
}

const SAMPLES: usize = 60;
/// A panel: its title, its y label, and the profile value it draws.
type Panel = (&'static str, &'static str, fn(&Primitive, f64) -> f64);
const POSITIVE: &str = "#2b6cb0";
const NEGATIVE: &str = "#9a9a9a";
const BEST: &str = "#d62728";

/// The figure for maneuver `title`: three panels, one per profile.
pub fn maneuver_figure(title: &str, actions: &[Explored<'_>]) -> Figure {
    let most_visits = actions.iter().map(|a| a.visits).max().unwrap_or(0).max(1) as f64;
    let best = actions
        .iter()
        .enumerate()
        .filter(|(_, a)| a.q.is_finite())
        .max_by(|a, b| a.1.q.total_cmp(&b.1.q))
        .map(|(i, _)| i);
    let panels: [Panel; 3] = [
        ("Roll profiles", "roll φ (deg)", |p, t| p.at(t).0.to_degrees()),
        ("Pitch profiles", "pitch θ (deg)", |p, t| p.at(t).1.to_degrees()),
        ("Yaw-rate profiles", "yaw rate ψ̇ (deg/s)", |p, t| {
            p.at(t).2.to_degrees()
        }),
    ];
    let charts = panels
        .iter()
        .map(|(name, y_label, value)| {
            let mut chart = Chart::new(*name, "time into the primitive (s)", *y_label);
            let (mut positive_named, mut negative_named) = (false, false);
            for (i, a) in actions.iter().enumerate() {
                if Some(i) == best {
                    continue;
                }
                let points = curve(a.primitive, *value);
                let opacity = 0.15 + 0.75 * a.visits as f64 / most_visits;
                let (color, named) = if a.q > 0.0 {
                    (POSITIVE, &mut positive_named)
                } else {
                    (NEGATIVE, &mut negative_named)
                };
                let label = if a.q > 0.0 {
                    "explored, Q > 0 (opacity: visits)"
                } else {
                    "explored, Q ≤ 0 (opacity: visits)"
                };
                let mut series = Series::line(label, color, points).opacity(opacity).width(1.2);
                if *named {
                    series = series.hidden_from_legend();
                }
                *named = true;
                chart.series.push(series);
            }
            if let Some(b) = best.map(|i| &actions[i]) {
                chart.series.push(
                    Series::line(
                        format!("best: Q {:.2}, {} visits", b.q, b.visits),
                        BEST,
                        curve(b.primitive, *value),
                    )
                    .width(3.0),
                );
            }
            chart
        })
        .collect();
    Figure {
        title: format!("{title}: {} explored primitives", actions.len()),
        charts,
        columns: 3,
    }
}

fn curve(p: &Primitive, value: fn(&Primitive, f64) -> f64) -> Vec<(f64, f64)> {
    (0..=SAMPLES)
        .map(|i| {
            let t = p.duration_s * i as f64 / SAMPLES as f64;
            (t, value(p, t))
        })
        .collect()
}
