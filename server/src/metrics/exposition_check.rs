//! Test-only reader of the text exposition format 0.0.4, strict where the
//! format allows slack we never use (blank lines, families without HELP), so
//! the tests can tell "what we render is what Prometheus accepts" instead of
//! matching substrings.

use std::collections::{BTreeMap, HashSet};

#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub name: String,
    pub labels: Vec<(String, String)>,
    pub value: f64,
}

impl Sample {
    pub fn label(&self, name: &str) -> Option<&str> {
        self.labels.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
    }
}

#[derive(Debug, Clone)]
pub struct Family {
    pub name: String,
    pub kind: String,
    pub help: String,
    pub samples: Vec<Sample>,
}

/// Parses and validates a whole exposition: every family opened by `# HELP`
/// then `# TYPE`, its samples contiguous, no duplicate series, histograms
/// with cumulative buckets ending in +Inf equal to `_count`.
pub fn parse(text: &str) -> Result<Vec<Family>, String> {
    if !text.is_empty() && !text.ends_with('\n') {
        return Err("exposition must end with a line feed".into());
    }
    let mut families: Vec<Family> = Vec::new();
    let mut seen_names = HashSet::new();
    let mut seen_series = HashSet::new();
    for (n, line) in text.lines().enumerate() {
        let at = |e: String| format!("line {}: {e}: {line:?}", n + 1);
        if let Some(rest) = line.strip_prefix("# HELP ") {
            let (name, help) = rest.split_once(' ').ok_or_else(|| at("HELP without text".into()))?;
            check_name(name, true).map_err(at)?;
            if !seen_names.insert(name.to_owned()) {
                return Err(at("family declared twice".into()));
            }
            families.push(Family {
                name: name.into(),
                kind: String::new(),
                help: help.into(),
                samples: vec![],
            });
        } else if let Some(rest) = line.strip_prefix("# TYPE ") {
            let (name, kind) = rest.split_once(' ').ok_or_else(|| at("TYPE without kind".into()))?;
            let family = families
                .last_mut()
                .filter(|f| f.name == name && f.kind.is_empty() && f.samples.is_empty());
            let family = family.ok_or_else(|| at("TYPE must directly follow its HELP".into()))?;
            if !["counter", "gauge", "histogram", "summary", "untyped"].contains(&kind) {
                return Err(at("unknown type".into()));
            }
            family.kind = kind.into();
        } else if line.starts_with('#') || line.is_empty() {
            return Err(at("unexpected comment or blank line".into()));
        } else {
            let sample = parse_sample(line).map_err(at)?;
            let family = families
                .last_mut()
                .ok_or_else(|| at("sample before any family".into()))?;
            if family.kind.is_empty() || base_name(&sample.name, &family.kind) != family.name {
                return Err(at(format!("sample outside its family (current: {})", family.name)));
            }
            if !seen_series.insert((sample.name.clone(), sample.labels.clone())) {
                return Err(at("duplicate series".into()));
            }
            family.samples.push(sample);
        }
    }
    for family in families.iter().filter(|f| f.kind == "histogram") {
        check_histogram(family)?;
    }
    Ok(families)
}

fn base_name<'a>(sample: &'a str, kind: &str) -> &'a str {
    if kind == "histogram" {
        for suffix in ["_bucket", "_sum", "_count"] {
            if let Some(base) = sample.strip_suffix(suffix) {
                return base;
            }
        }
    }
    sample
}

fn check_name(name: &str, metric: bool) -> Result<(), String> {
    let ok_first = |c: char| c.is_ascii_alphabetic() || c == '_' || (metric && c == ':');
    let ok_rest = |c: char| ok_first(c) || c.is_ascii_digit();
    let mut chars = name.chars();
    match chars.next() {
        Some(c) if ok_first(c) && chars.all(ok_rest) => Ok(()),
        _ => Err(format!("bad name {name:?}")),
    }
}

fn parse_sample(line: &str) -> Result<Sample, String> {
    let name_end = line.find(['{', ' ']).ok_or("sample without value")?;
    let name = &line[..name_end];
    check_name(name, true)?;
    let mut rest = &line[name_end..];
    let mut labels: Vec<(String, String)> = Vec::new();
    if let Some(mut body) = rest.strip_prefix('{') {
        loop {
            if let Some(after) = body.strip_prefix('}') {
                rest = after;
                break;
            }
            let (label, after) = body.split_once("=\"").ok_or("label without =\"")?;
            check_name(label, false)?;
            if labels.iter().any(|(l, _)| l == label) {
                return Err(format!("label {label} twice"));
            }
            let (value, after) = read_quoted(after)?;
            labels.push((label.to_owned(), value));
            body = match after.strip_prefix(',') {
                Some(next) => next,
                None if after.starts_with('}') => after,
                None => return Err("expected ',' or '}' after label value".into()),
            };
        }
    }
    finish_sample(name, labels, rest)
}

/// Reads an escaped label value up to its closing quote; returns it and what follows.
fn read_quoted(s: &str) -> Result<(String, &str), String> {
    let mut value = String::new();
    let mut chars = s.char_indices();
    while let Some((i, c)) = chars.next() {
        match c {
            '\\' => match chars.next().map(|(_, c)| c) {
                Some('\\') => value.push('\\'),
                Some('"') => value.push('"'),
                Some('n') => value.push('\n'),
                other => return Err(format!("bad escape {other:?}")),
            },
            '"' => return Ok((value, &s[i + 1..])),
            c => value.push(c),
        }
    }
    Err("unterminated label value".into())
}

fn finish_sample(name: &str, labels: Vec<(String, String)>, rest: &str) -> Result<Sample, String> {
    let rest = rest.strip_prefix(' ').ok_or("value must follow one space")?;
    let mut fields = rest.split(' ');
    let value = parse_value(fields.next().unwrap_or_default())?;
    if let Some(ts) = fields.next() {
        ts.parse::<i64>().map_err(|_| format!("bad timestamp {ts:?}"))?;
    }
    if fields.next().is_some() {
        return Err("trailing fields".into());
    }
    Ok(Sample {
        name: name.into(),
        labels,
        value,
    })
}

fn parse_value(s: &str) -> Result<f64, String> {
    match s {
        "+Inf" => Ok(f64::INFINITY),
        "-Inf" => Ok(f64::NEG_INFINITY),
        "NaN" => Ok(f64::NAN),
        _ if s.contains(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E') => Err(format!("bad value {s:?}")),
        _ => s.parse().map_err(|_| format!("bad value {s:?}")),
    }
}

fn check_histogram(family: &Family) -> Result<(), String> {
    type Key = Vec<(String, String)>;
    #[derive(Default)]
    struct Series {
        buckets: Vec<(f64, f64)>,
        sum: Option<f64>,
        count: Option<f64>,
    }
    let mut series: BTreeMap<Key, Series> = BTreeMap::new();
    for s in &family.samples {
        let key: Key = s.labels.iter().filter(|(l, _)| l != "le").cloned().collect();
        let entry = series.entry(key).or_default();
        match &s.name[family.name.len()..] {
            "_bucket" => {
                let le = s.label("le").ok_or("bucket without le")?;
                entry.buckets.push((parse_value(le)?, s.value));
            }
            "_sum" => entry.sum = Some(s.value),
            "_count" => entry.count = Some(s.value),
            other => return Err(format!("{}: unexpected histogram sample suffix {other:?}", family.name)),
        }
    }
    for (key, s) in &series {
        let ctx = format!("{}{key:?}", family.name);
        let (sum, count) = (
            s.sum.ok_or(format!("{ctx}: no _sum"))?,
            s.count.ok_or(format!("{ctx}: no _count"))?,
        );
        if !s.buckets.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 <= w[1].1) {
            return Err(format!("{ctx}: buckets not sorted by le or not cumulative"));
        }
        match s.buckets.last() {
            Some(&(le, n)) if le == f64::INFINITY && n == count => {}
            _ => return Err(format!("{ctx}: last bucket must be +Inf and equal _count")),
        }
        if sum.is_nan() || sum < 0.0 {
            return Err(format!("{ctx}: bad _sum {sum}"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_a_valid_exposition() {
        let text = "# HELP a_total A.\n# TYPE a_total counter\na_total{x=\"1\",y=\"q\\\"\\n\\\\\"} 2\n\
                    # HELP h H.\n# TYPE h histogram\nh_bucket{le=\"1\"} 1\nh_bucket{le=\"+Inf\"} 2\nh_sum 3.5\nh_count 2\n";
        let families = parse(text).unwrap();
        assert_eq!(families.len(), 2);
        let s = &families[0].samples[0];
        assert_eq!(s.label("y"), Some("q\"\n\\"));
        assert_eq!(s.value, 2.0);
        assert_eq!(families[1].samples.len(), 4);
    }

    #[test]
    fn rejects_broken_expositions() {
        let bad = [
            "a 1\n",                                                                          // no family
            "# HELP a A.\n# TYPE a gauge\na 1",                                               // no final LF
            "# HELP a A.\n# TYPE a gauge\na{x=\"1\"} 1\na{x=\"1\"} 2\n",                      // duplicate
            "# HELP a A.\n# TYPE a gauge\na{x=\"\\t\"} 1\n",                                  // bad escape
            "# HELP a A.\n# TYPE a gauge\na{x=\"1} 1\n",                                      // unterminated
            "# HELP a A.\n# TYPE a gauge\nb 1\n",                                             // wrong family
            "# HELP h H.\n# TYPE h histogram\nh_bucket{le=\"+Inf\"} 2\nh_sum 1\nh_count 3\n", // +Inf != count
            "# HELP h H.\n# TYPE h histogram\nh_bucket{le=\"1\"} 2\nh_bucket{le=\"+Inf\"} 1\nh_sum 1\nh_count 1\n",
        ];
        for text in bad {
            assert!(parse(text).is_err(), "accepted {text:?}");
        }
    }
}
