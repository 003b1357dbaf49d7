//! The pieces of the Prometheus text exposition format 0.0.4 that we write:
//! family headers, samples with escaped label values, and Prometheus's
//! spelling of floats. Metric and label *names* are our own constants, so
//! only label values and help text need escaping.

use std::fmt::{self, Write};

/// A sample value: counters and gauges are integers, sums are floats.
#[derive(Clone, Copy, Debug)]
pub enum Value {
    Int(u64),
    Float(f64),
}

impl From<u64> for Value {
    fn from(v: u64) -> Self {
        Value::Int(v)
    }
}

impl From<f64> for Value {
    fn from(v: f64) -> Self {
        Value::Float(v)
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Value::Int(v) => write!(f, "{v}"),
            Value::Float(v) => write_float(f, v),
        }
    }
}

/// Rust's `Display` for f64 is already a valid Go-parsable float with no
/// exponent ("0.0005", "1", "2.5"); only the non-finite values differ.
fn write_float(f: &mut impl Write, v: f64) -> fmt::Result {
    if v.is_nan() {
        f.write_str("NaN")
    } else if v == f64::INFINITY {
        f.write_str("+Inf")
    } else if v == f64::NEG_INFINITY {
        f.write_str("-Inf")
    } else {
        write!(f, "{v}")
    }
}

/// `le` label text of a histogram bound, spelled like the value format so a
/// scraper sees "0.0005" and "1", never "1.0" or "5e-4".
pub fn bound_label(le: f64) -> String {
    let mut s = String::new();
    let _ = write_float(&mut s, le);
    s
}

/// The `# HELP` and `# TYPE` lines that open a family.
pub fn header(out: &mut String, name: &str, kind: &str, help: &str) {
    out.push_str("# HELP ");
    out.push_str(name);
    out.push(' ');
    escape_help(out, help);
    out.push('\n');
    let _ = writeln!(out, "# TYPE {name} {kind}");
}

/// One sample line: `name{label="value",...} value`.
pub fn sample(out: &mut String, name: &str, labels: &[(&str, &str)], value: impl Into<Value>) {
    out.push_str(name);
    if !labels.is_empty() {
        out.push('{');
        for (i, (label, value)) in labels.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            out.push_str(label);
            out.push_str("=\"");
            escape_label_value(out, value);
            out.push('"');
        }
        out.push('}');
    }
    let _ = writeln!(out, " {}", value.into());
}

/// Label values may hold anything (a route template, an odd URI path):
/// backslash, double quote and line feed must be escaped or the line breaks.
pub fn escape_label_value(out: &mut String, value: &str) {
    for c in value.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
}

/// Help text escapes backslash and line feed (a quote is fine there).
fn escape_help(out: &mut String, help: &str) {
    for c in help.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn label_values_are_escaped() {
        let mut out = String::new();
        escape_label_value(&mut out, "a\\b\"c\nd/{id}");
        assert_eq!(out, r#"a\\b\"c\nd/{id}"#);
    }

    #[test]
    fn samples_and_headers() {
        let mut out = String::new();
        header(&mut out, "x_total", "counter", "Things.\nWith a \\ and \"quotes\".");
        sample(&mut out, "x_total", &[("route", "/a\"b"), ("status", "200")], 3u64);
        sample(&mut out, "x_seconds_sum", &[], 0.25);
        assert_eq!(
            out,
            "# HELP x_total Things.\\nWith a \\\\ and \"quotes\".\n\
             # TYPE x_total counter\n\
             x_total{route=\"/a\\\"b\",status=\"200\"} 3\n\
             x_seconds_sum 0.25\n"
        );
    }

    #[test]
    fn floats_use_prometheus_spelling() {
        let f = |v: f64| Value::Float(v).to_string();
        assert_eq!(f(1.0), "1");
        assert_eq!(f(0.0005), "0.0005");
        assert_eq!(f(1e-7), "0.0000001");
        assert_eq!(f(f64::INFINITY), "+Inf");
        assert_eq!(f(f64::NEG_INFINITY), "-Inf");
        assert_eq!(f(f64::NAN), "NaN");
        assert_eq!(bound_label(10.0), "10");
        assert_eq!(bound_label(2.5), "2.5");
    }
}
