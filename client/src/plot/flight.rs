//! Figs 4–5 of the paper, for swoop's flights: the reference and the flown
//! path from above and from the side, the deviation from the path over time,
//! and each turn's execution time — with the agent's primitive authority
//! shaded wherever it flew.

use super::chart::{Band, Chart, Figure, Series};
use swoop_core::mission::{Authority, FlightReport, Mission, TraceRow};

/// One flight to draw: who flew it and what it recorded.
pub struct Flown<'a> {
    pub label: &'a str,
    pub color: &'static str,
    pub report: &'a FlightReport,
    pub trace: &'a [TraceRow],
}

/// Colour of the shading where a primitive had authority.
pub const PRIMITIVE_SHADE: &str = "#f2a541";
/// The trace is drawn at 100 Hz: finer than any screen shows.
const EVERY_ROWS: usize = 10;

fn sampled(trace: &[TraceRow]) -> impl Iterator<Item = &TraceRow> {
    trace
        .iter()
        .enumerate()
        .filter(|(i, _)| i % EVERY_ROWS == 0 || *i + 1 == trace.len())
        .map(|(_, r)| r)
}

/// Time spans in which a primitive had authority, (start, end) in s.
pub fn primitive_spans(trace: &[TraceRow]) -> Vec<(f64, f64)> {
    let mut spans = Vec::new();
    let mut start = None;
    for row in trace {
        match (row.authority, start) {
            (Authority::Primitive, None) => start = Some(row.t_s),
            (Authority::Geometric, Some(s)) => {
                spans.push((s, row.t_s));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(last)) = (start, trace.last()) {
        spans.push((s, last.t_s));
    }
    spans
}

/// Two coordinates of each sampled row; rows outside `keep` become breaks.
fn projected(trace: &[TraceRow], axes: (usize, usize), keep: impl Fn(&TraceRow) -> bool) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut kept_last = false;
    for row in trace {
        let p = row.state.position_m;
        if keep(row) {
            out.push((p[axes.0], p[axes.1]));
            kept_last = true;
        } else if kept_last {
            out.push((f64::NAN, f64::NAN));
            kept_last = false;
        }
    }
    out
}

fn path_view(mission: &Mission, flights: &[Flown<'_>], axes: (usize, usize), title: &str, y_label: &str) -> Chart {
    let mut chart = Chart::new(title, "x (m)", y_label);
    // From above, a metre is a metre both ways; from the side, height
    // changes would vanish at that scale.
    chart.equal_aspect = axes == (0, 1);
    let nominal_s = mission.plan.trajectory.duration_s();
    let steps = (nominal_s / 0.02).ceil() as usize;
    let reference: Vec<(f64, f64)> = (0..=steps)
        .map(|i| {
            let p = mission.plan.trajectory.sample(nominal_s * i as f64 / steps as f64).pos;
            (p[axes.0], p[axes.1])
        })
        .collect();
    chart
        .series
        .push(Series::line("reference (minimum snap)", "#555555", reference).dashed());
    for f in flights {
        let rows: Vec<TraceRow> = sampled(f.trace).copied().collect();
        if rows.iter().any(|r| r.authority == Authority::Primitive) {
            let flown_by_primitive = projected(&rows, axes, |r| r.authority == Authority::Primitive);
            chart.series.push(
                Series::line(
                    format!("{}: primitive authority", f.label),
                    PRIMITIVE_SHADE,
                    flown_by_primitive,
                )
                .width(9.0)
                .opacity(0.45),
            );
        }
        chart.series.push(Series::line(
            format!("{} flown", f.label),
            f.color,
            projected(&rows, axes, |_| true),
        ));
    }
    let start = mission.course.start;
    let goal = mission.course.goal;
    chart.series.push(Series::points(
        "start / goal",
        "#222222",
        vec![(start[axes.0], start[axes.1]), (goal[axes.0], goal[axes.1])],
    ));
    chart
}

/// The flight figure: top view, side view, deviation over time and (with
/// more than one flight) per-turn execution times.
pub fn flight_figure(mission: &Mission, flights: &[Flown<'_>]) -> Figure {
    let names: Vec<&str> = flights.iter().map(|f| f.label).collect();
    let title = format!(
        "{} at speed scale {:.3}: {}",
        mission.course.name,
        mission.speed_scale,
        names.join(" vs ")
    );
    let mut charts = vec![
        path_view(mission, flights, (0, 1), "Top view: reference and flown paths", "y (m)"),
        path_view(
            mission,
            flights,
            (0, 2),
            "Side view: reference and flown paths",
            "z (m)",
        ),
    ];
    let mut deviation = Chart::new("Deviation from the nominal path", "time (s)", "deviation (m)");
    deviation.y_from_zero = true;
    for f in flights {
        for (x0, x1) in primitive_spans(f.trace) {
            deviation.bands.push(Band {
                x0,
                x1,
                color: PRIMITIVE_SHADE,
                opacity: 0.3,
            });
        }
        let points = sampled(f.trace).map(|r| (r.t_s, r.deviation_m)).collect();
        deviation
            .series
            .push(Series::line(f.label.to_string(), f.color, points));
    }
    if !deviation.bands.is_empty() {
        deviation.band_label = Some(("primitive has authority".into(), PRIMITIVE_SHADE));
    }
    charts.push(deviation);
    charts.push(turn_times(flights));
    Figure {
        title,
        charts,
        columns: 2,
    }
}

/// Each turn's execution time (entry to exit), one bar per flight; a turn a
/// primitive flew is drawn in the primitive's colour.
fn turn_times(flights: &[Flown<'_>]) -> Chart {
    let mut chart = Chart::new("Execution time per turn", "turn", "execution time (s)");
    chart.y_from_zero = true;
    let n = flights.len().max(1) as f64;
    let width = 0.8 / n;
    let turns = flights.first().map_or(0, |f| f.report.turns.len());
    chart.x_categories = Some(
        flights
            .first()
            .map(|f| f.report.turns.iter().map(|t| t.index.to_string()).collect())
            .unwrap_or_default(),
    );
    for (i, f) in flights.iter().enumerate() {
        let offset = (i as f64 - (n - 1.0) / 2.0) * width;
        let bar = |primitive: bool| -> Vec<(f64, f64)> {
            f.report
                .turns
                .iter()
                .enumerate()
                .take(turns)
                .filter(|(_, t)| (t.authority == "primitive") == primitive)
                .filter_map(|(k, t)| t.execution_time_s.map(|s| (k as f64 + offset, s)))
                .collect()
        };
        chart
            .series
            .push(Series::bars(f.label.to_string(), f.color, width * 0.9, bar(false)));
        let by_primitive = bar(true);
        if !by_primitive.is_empty() {
            chart.series.push(Series::bars(
                format!("{}: primitive-flown turn", f.label),
                PRIMITIVE_SHADE,
                width * 0.9,
                by_primitive,
            ));
        }
    }
    chart
}
