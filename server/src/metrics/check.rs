//! Test-only reader of the Prometheus text format 0.0.4: checks the shape a
//! scraper relies on (HELP then TYPE opening each family once, every sample
//! inside its family, well-formed escaped labels, numeric values) and gives
//! the samples back to be counted by label.

/// One sample line.
#[derive(Debug, PartialEq)]
pub struct Sample {
    pub name: String,
    pub labels: Vec<(String, String)>,
    pub value: f64,
}

impl Sample {
    pub fn label(&self, name: &str) -> Option<&str> {
        self.labels.iter().find(|(l, _)| l == name).map(|(_, v)| v.as_str())
    }
}

/// A parsed scrape: `(name, type)` of each family in order, and all samples.
#[derive(Debug, Default)]
pub struct Exposition {
    pub families: Vec<(String, String)>,
    pub samples: Vec<Sample>,
}

impl Exposition {
    fn matching<'a>(&'a self, name: &'a str, labels: &'a [(&str, &str)]) -> impl Iterator<Item = &'a Sample> {
        self.samples
            .iter()
            .filter(move |s| s.name == name && labels.iter().all(|(l, v)| s.label(l) == Some(*v)))
    }

    /// Sum of the samples named `name` that carry all of `labels`.
    pub fn sum(&self, name: &str, labels: &[(&str, &str)]) -> f64 {
        self.matching(name, labels).map(|s| s.value).sum()
    }

    /// How many samples are named `name`.
    pub fn count(&self, name: &str) -> usize {
        self.matching(name, &[]).count()
    }
}

pub fn parse(text: &str) -> Result<Exposition, String> {
    let mut e = Exposition::default();
    let mut help: Option<&str> = None;
    for (n, line) in text.lines().enumerate() {
        let at = |msg: &str| format!("line {}: {msg}: {line:?}", n + 1);
        if let Some(rest) = line.strip_prefix("# HELP ") {
            let (name, text) = rest.split_once(' ').ok_or_else(|| at("HELP without text"))?;
            if text.is_empty() || e.families.iter().any(|(f, _)| f == name) {
                return Err(at("empty or repeated HELP"));
            }
            help = Some(name);
        } else if let Some(rest) = line.strip_prefix("# TYPE ") {
            let (name, kind) = rest.split_once(' ').ok_or_else(|| at("TYPE without a type"))?;
            if help.take() != Some(name) || !["counter", "gauge", "histogram"].contains(&kind) {
                return Err(at("TYPE not after its HELP, or unknown type"));
            }
            e.families.push((name.to_owned(), kind.to_owned()));
        } else {
            let sample = parse_sample(line).ok_or_else(|| at("malformed sample"))?;
            let (family, kind) = e.families.last().ok_or_else(|| at("sample before any TYPE"))?;
            let suffix = sample.name.strip_prefix(family.as_str());
            let fits = match kind.as_str() {
                "histogram" => matches!(suffix, Some("_bucket" | "_sum" | "_count")),
                _ => suffix == Some(""),
            };
            if !fits {
                return Err(at("sample outside its family"));
            }
            e.samples.push(sample);
        }
    }
    Ok(e)
}

/// `name{label="value",...} value`, the braces optional.
fn parse_sample(line: &str) -> Option<Sample> {
    let name_end = line.find(['{', ' '])?;
    let (name, mut rest) = line.split_at(name_end);
    let mut labels = Vec::new();
    if let Some(mut inner) = rest.strip_prefix('{') {
        while !inner.starts_with('}') {
            let (label, after) = inner.split_once("=\"")?;
            let mut value = String::new();
            let mut chars = after.char_indices();
            let end = loop {
                match chars.next()? {
                    (i, '"') => break i,
                    (_, '\\') => value.push(match chars.next()?.1 {
                        'n' => '\n',
                        c @ ('\\' | '"') => c,
                        _ => return None,
                    }),
                    (_, c) => value.push(c),
                }
            };
            labels.push((label.to_owned(), value));
            inner = &after[end + 1..];
            inner = inner.strip_prefix(',').unwrap_or(inner);
        }
        rest = &inner[1..];
    }
    let value = match rest.strip_prefix(' ')? {
        "+Inf" => f64::INFINITY,
        "-Inf" => f64::NEG_INFINITY,
        v => v.parse().ok()?,
    };
    let valid_name = !name.is_empty() && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_');
    valid_name.then(|| Sample {
        name: name.to_owned(),
        labels,
        value,
    })
}

#[test]
fn reads_escapes_and_rejects_broken_scrapes() {
    let ok = "# HELP a_total A.\n# TYPE a_total counter\na_total{r=\"x\\\"\\\\\\n\",s=\"2\"} 3\n";
    let e = parse(ok).unwrap();
    assert_eq!(e.samples[0].label("r"), Some("x\"\\\n"));
    assert_eq!(e.sum("a_total", &[("s", "2")]), 3.0);
    for broken in [
        "a_total 1\n",
        "# TYPE a_total counter\na_total 1\n",
        "# HELP a_total A.\n# TYPE a_total counter\nb_total 1\n",
        "# HELP a_total A.\n# TYPE a_total counter\na_total{r=\"x} 1\n",
        "# HELP a_total A.\n# TYPE a_total counter\na_total one\n",
    ] {
        assert!(parse(broken).is_err(), "{broken}");
    }
}
