//! One chart (axes with ticks and units, series, shaded spans, a legend) and
//! a figure of several charts in a grid, written as one SVG.

use super::axis::{nice_range, tick_label, tick_step, Scale};
use super::svg::{Anchor, Svg};

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    Line {
        width_px: f64,
        dashed: bool,
    },
    Points {
        radius_px: f64,
    },
    /// Bars from 0 to y, centred on x, `width` in data units of x.
    Bars {
        width: f64,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub color: &'static str,
    pub opacity: f64,
    pub mark: Mark,
    /// (x, y); a non-finite point breaks a line.
    pub points: Vec<(f64, f64)>,
    /// Listed in the legend (many faint series share one entry).
    pub in_legend: bool,
}

impl Series {
    pub fn line(name: impl Into<String>, color: &'static str, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            color,
            opacity: 1.0,
            mark: Mark::Line {
                width_px: 1.6,
                dashed: false,
            },
            points,
            in_legend: true,
        }
    }

    pub fn dashed(mut self) -> Self {
        if let Mark::Line { dashed, .. } = &mut self.mark {
            *dashed = true;
        }
        self
    }

    pub fn width(mut self, px: f64) -> Self {
        if let Mark::Line { width_px, .. } = &mut self.mark {
            *width_px = px;
        }
        self
    }

    pub fn opacity(mut self, opacity: f64) -> Self {
        self.opacity = opacity;
        self
    }

    pub fn hidden_from_legend(mut self) -> Self {
        self.in_legend = false;
        self
    }

    pub fn points(name: impl Into<String>, color: &'static str, points: Vec<(f64, f64)>) -> Self {
        Self {
            mark: Mark::Points { radius_px: 3.0 },
            ..Self::line(name, color, points)
        }
    }

    pub fn bars(name: impl Into<String>, color: &'static str, width: f64, points: Vec<(f64, f64)>) -> Self {
        Self {
            mark: Mark::Bars { width },
            ..Self::line(name, color, points)
        }
    }
}

/// A shaded span of x (e.g. where the agent's primitive had authority).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub x0: f64,
    pub x1: f64,
    pub color: &'static str,
    pub opacity: f64,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    /// The legend entry for the bands, if they mean something.
    pub band_label: Option<(String, &'static str)>,
    /// Same scale on both axes (a map view).
    pub equal_aspect: bool,
    /// The y axis starts at 0 (bars, counts, times).
    pub y_from_zero: bool,
    /// Tick labels for whole x values (categories) instead of numbers.
    pub x_categories: Option<Vec<String>>,
}

/// Size of one chart in a figure.
pub const CHART_W_PX: f64 = 620.0;
pub const CHART_H_PX: f64 = 380.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 55.0;
const LEGEND_ROW_PX: f64 = 16.0;

impl Chart {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Self::default()
        }
    }

    fn xs(&self) -> impl Iterator<Item = f64> + '_ {
        let bar_pad = self.series.iter().map(|s| match s.mark {
            Mark::Bars { width } => width / 2.0,
            _ => 0.0,
        });
        let pad = bar_pad.fold(0.0, f64::max);
        self.series
            .iter()
            .flat_map(move |s| s.points.iter().flat_map(move |p| [p.0 - pad, p.0 + pad]))
            .chain(self.bands.iter().flat_map(|b| [b.x0, b.x1]))
    }

    fn ys(&self) -> impl Iterator<Item = f64> + '_ {
        self.series.iter().flat_map(|s| s.points.iter().map(|p| p.1))
    }

    /// Draw into `svg` at the origin, `w` × `h` px.
    pub fn draw(&self, svg: &mut Svg, w: f64, h: f64) {
        let legend_rows = self.series.iter().filter(|s| s.in_legend).count() + usize::from(self.band_label.is_some());
        let legend_columns = 3;
        let legend_h = legend_rows.div_ceil(legend_columns) as f64 * LEGEND_ROW_PX;
        let plot_w = w - LEFT - RIGHT;
        let plot_h = h - TOP - BOTTOM - legend_h;
        let (mut x_lo, mut x_hi, mut x_ticks) = nice_range(self.xs(), false);
        let (mut y_lo, mut y_hi, mut y_ticks) = nice_range(self.ys(), self.y_from_zero);
        if self.equal_aspect {
            // Widen the tighter axis so one metre is as long on both.
            let per_px = ((x_hi - x_lo) / plot_w).max((y_hi - y_lo) / plot_h);
            let (cx, cy) = ((x_lo + x_hi) / 2.0, (y_lo + y_hi) / 2.0);
            (x_lo, x_hi) = (cx - per_px * plot_w / 2.0, cx + per_px * plot_w / 2.0);
            (y_lo, y_hi) = (cy - per_px * plot_h / 2.0, cy + per_px * plot_h / 2.0);
            x_ticks = ticks_within(x_lo, x_hi);
            y_ticks = ticks_within(y_lo, y_hi);
        }
        if let Some(categories) = &self.x_categories {
            // One slot per category, centred on its index.
            (x_lo, x_hi) = (-0.6, categories.len() as f64 - 0.4);
            x_ticks = (0..categories.len()).map(|i| i as f64).collect();
        }
        let sx = Scale {
            lo: x_lo,
            hi: x_hi,
            px_lo: LEFT,
            px_hi: LEFT + plot_w,
        };
        let sy = Scale {
            lo: y_lo,
            hi: y_hi,
            px_lo: TOP + plot_h,
            px_hi: TOP,
        };
        svg.text(w / 2.0, 22.0, 15.0, Anchor::Middle, &self.title);
        for band in &self.bands {
            let (a, b) = (sx.to_px(band.x0.max(x_lo)), sx.to_px(band.x1.min(x_hi)));
            svg.rect(a, TOP, b - a, plot_h, band.color, band.opacity);
        }
        // Grid and ticks.
        let x_step = step_of(&x_ticks);
        for &t in &x_ticks {
            let x = sx.to_px(t);
            svg.line(x, TOP, x, TOP + plot_h, "#e4e4e4", 1.0);
            svg.line(x, TOP + plot_h, x, TOP + plot_h + 5.0, "#333", 1.0);
            let label = match &self.x_categories {
                Some(c) => c.get(t as usize).cloned().unwrap_or_default(),
                None => tick_label(t, x_step),
            };
            svg.text(x, TOP + plot_h + 18.0, 11.0, Anchor::Middle, &label);
        }
        let y_step = step_of(&y_ticks);
        for &t in &y_ticks {
            let y = sy.to_px(t);
            svg.line(LEFT, y, LEFT + plot_w, y, "#e4e4e4", 1.0);
            svg.line(LEFT - 5.0, y, LEFT, y, "#333", 1.0);
            svg.text(LEFT - 8.0, y + 4.0, 11.0, Anchor::End, &tick_label(t, y_step));
        }
        for s in &self.series {
            match s.mark {
                Mark::Line { width_px, dashed } => {
                    let pts: Vec<(f64, f64)> = s.points.iter().map(|&(x, y)| (sx.to_px(x), sy.to_px(y))).collect();
                    svg.path(&pts, s.color, width_px, s.opacity, dashed);
                }
                Mark::Points { radius_px } => {
                    for &(x, y) in s.points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
                        svg.circle(sx.to_px(x), sy.to_px(y), radius_px, s.color, s.opacity);
                    }
                }
                Mark::Bars { width } => {
                    for &(x, y) in s.points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
                        let (a, b) = (sx.to_px(x - width / 2.0), sx.to_px(x + width / 2.0));
                        let (top, base) = (sy.to_px(y.max(0.0)), sy.to_px(y.min(0.0)));
                        svg.rect(a, top, b - a, base - top, s.color, s.opacity);
                    }
                }
            }
        }
        svg.frame(LEFT, TOP, plot_w, plot_h, "#333");
        svg.text(
            LEFT + plot_w / 2.0,
            TOP + plot_h + 38.0,
            12.0,
            Anchor::Middle,
            &self.x_label,
        );
        svg.text_vertical(18.0, TOP + plot_h / 2.0, 12.0, &self.y_label);
        // Legend under the x label.
        let mut entries: Vec<(&str, &str, bool)> = self
            .series
            .iter()
            .filter(|s| s.in_legend)
            .map(|s| {
                (
                    s.name.as_str(),
                    s.color,
                    matches!(s.mark, Mark::Line { dashed: true, .. }),
                )
            })
            .collect();
        if let Some((label, color)) = &self.band_label {
            entries.push((label.as_str(), color, false));
        }
        let column_w = plot_w / legend_columns as f64;
        for (i, (name, color, dashed)) in entries.into_iter().enumerate() {
            let x = LEFT + (i % legend_columns) as f64 * column_w;
            let y = TOP + plot_h + BOTTOM + (i / legend_columns) as f64 * LEGEND_ROW_PX - 4.0;
            if dashed {
                svg.path(&[(x, y - 4.0), (x + 18.0, y - 4.0)], color, 2.0, 1.0, true);
            } else {
                svg.rect(x, y - 9.0, 18.0, 9.0, color, 0.8);
            }
            svg.text(x + 24.0, y, 11.0, Anchor::Start, name);
        }
    }
}

fn step_of(ticks: &[f64]) -> f64 {
    match ticks {
        [a, b, ..] => b - a,
        _ => 1.0,
    }
}

fn ticks_within(lo: f64, hi: f64) -> Vec<f64> {
    let step = tick_step(hi - lo, 6);
    let first = (lo / step).ceil() * step;
    (0..)
        .map(|i| first + i as f64 * step)
        .take_while(|t| *t <= hi + 1e-9 * step)
        .collect()
}

/// Several charts in a grid under one title: one SVG document.
pub struct Figure {
    pub title: String,
    pub charts: Vec<Chart>,
    pub columns: usize,
}

impl Figure {
    pub fn to_svg(&self) -> String {
        let columns = self.columns.max(1);
        let rows = self.charts.len().div_ceil(columns).max(1);
        let head_px = 36.0;
        let mut svg = Svg::new(
            CHART_W_PX * columns.min(self.charts.len().max(1)) as f64,
            head_px + CHART_H_PX * rows as f64,
        );
        let width = CHART_W_PX * columns.min(self.charts.len().max(1)) as f64;
        svg.text(width / 2.0, 24.0, 18.0, Anchor::Middle, &self.title);
        for (i, chart) in self.charts.iter().enumerate() {
            let (dx, dy) = (
                (i % columns) as f64 * CHART_W_PX,
                head_px + (i / columns) as f64 * CHART_H_PX,
            );
            svg.group(dx, dy, |svg| chart.draw(svg, CHART_W_PX, CHART_H_PX));
        }
        svg.finish(&self.title)
    }
}
