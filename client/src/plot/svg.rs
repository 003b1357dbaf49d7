//! A minimal SVG document writer: shapes and text as elements, numbers
//! rounded to what a screen shows. Text is left to the viewer's own
//! `sans-serif`, so drawing needs no font library.

use std::fmt::Write;

/// An SVG document being written, `width_px` × `height_px`.
pub struct Svg {
    body: String,
    width_px: f64,
    height_px: f64,
}

/// Escape text for an SVG text node or attribute.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' => {}
            c => out.push(c),
        }
    }
    out
}

/// A coordinate with two decimals: sub-pixel precision is invisible.
fn px(v: f64) -> String {
    let r = (v * 100.0).round() / 100.0;
    if r == 0.0 {
        "0".into()
    } else {
        format!("{r}")
    }
}

/// Where a text's anchor point sits along it.
#[derive(Clone, Copy)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

impl Anchor {
    fn as_str(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

impl Svg {
    pub fn new(width_px: f64, height_px: f64) -> Self {
        Self {
            body: String::new(),
            width_px,
            height_px,
        }
    }

    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, opacity: f64) {
        let _ = writeln!(
            self.body,
            r#"<rect x="{}" y="{}" width="{}" height="{}" fill="{fill}" fill-opacity="{}"/>"#,
            px(x),
            px(y),
            px(w.max(0.0)),
            px(h.max(0.0)),
            px(opacity)
        );
    }

    pub fn frame(&mut self, x: f64, y: f64, w: f64, h: f64, stroke: &str) {
        let _ = writeln!(
            self.body,
            r#"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="{stroke}" stroke-width="1"/>"#,
            px(x),
            px(y),
            px(w),
            px(h)
        );
    }

    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, stroke: &str, width: f64) {
        let _ = writeln!(
            self.body,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{stroke}" stroke-width="{}"/>"#,
            px(x1),
            px(y1),
            px(x2),
            px(y2),
            px(width)
        );
    }

    /// A polyline through `points`; a non-finite point starts a new piece.
    pub fn path(&mut self, points: &[(f64, f64)], stroke: &str, width: f64, opacity: f64, dashed: bool) {
        let mut d = String::new();
        let mut pen_down = false;
        for &(x, y) in points {
            if !(x.is_finite() && y.is_finite()) {
                pen_down = false;
                continue;
            }
            let _ = write!(d, "{}{} {} ", if pen_down { "L" } else { "M" }, px(x), px(y));
            pen_down = true;
        }
        if d.is_empty() {
            return;
        }
        let dash = if dashed { r#" stroke-dasharray="6 4""# } else { "" };
        let _ = writeln!(
            self.body,
            r#"<path d="{}" fill="none" stroke="{stroke}" stroke-width="{}" stroke-opacity="{}" stroke-linejoin="round" stroke-linecap="round"{dash}/>"#,
            d.trim_end(),
            px(width),
            px(opacity)
        );
    }

    pub fn circle(&mut self, x: f64, y: f64, r: f64, fill: &str, opacity: f64) {
        let _ = writeln!(
            self.body,
            r#"<circle cx="{}" cy="{}" r="{}" fill="{fill}" fill-opacity="{}"/>"#,
            px(x),
            px(y),
            px(r),
            px(opacity)
        );
    }

    pub fn text(&mut self, x: f64, y: f64, size_px: f64, anchor: Anchor, text: &str) {
        let _ = writeln!(
            self.body,
            r#"<text x="{}" y="{}" font-size="{}" text-anchor="{}">{}</text>"#,
            px(x),
            px(y),
            px(size_px),
            anchor.as_str(),
            escape(text)
        );
    }

    /// Text turned a quarter left (a y-axis label).
    pub fn text_vertical(&mut self, x: f64, y: f64, size_px: f64, text: &str) {
        let _ = writeln!(
            self.body,
            r#"<text x="0" y="0" font-size="{}" text-anchor="middle" transform="translate({} {}) rotate(-90)">{}</text>"#,
            px(size_px),
            px(x),
            px(y),
            escape(text)
        );
    }

    /// Everything drawn by `draw` moved by (`dx`, `dy`).
    pub fn group(&mut self, dx: f64, dy: f64, draw: impl FnOnce(&mut Svg)) {
        let _ = writeln!(self.body, r#"<g transform="translate({} {})">"#, px(dx), px(dy));
        draw(self);
        self.body.push_str("</g>\n");
    }

    /// The finished document.
    pub fn finish(self, title: &str) -> String {
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
             <svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
             font-family=\"sans-serif\">\n<title>{}</title>\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{}</svg>\n",
            escape(title),
            self.body,
            w = px(self.width_px),
            h = px(self.height_px),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_control_characters_dropped() {
        assert_eq!(escape("a<b & \"c\"\u{7}"), "a&lt;b &amp; &quot;c&quot;");
    }

    #[test]
    fn a_path_breaks_at_non_finite_points() {
        let mut svg = Svg::new(10.0, 10.0);
        svg.path(
            &[(0.0, 0.0), (1.0, 1.0), (f64::NAN, 0.0), (2.0, 2.0), (3.0, 3.0)],
            "red",
            1.0,
            1.0,
            false,
        );
        let doc = svg.finish("t");
        assert!(doc.contains(r#"d="M0 0 L1 1 M2 2 L3 3""#), "{doc}");
    }
}
