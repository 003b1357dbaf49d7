use super::*;
use crate::library::Library;
use crate::primitive::Profile;
use nalgebra::Vector3;

fn maneuver(k: usize, actions: usize) -> LearnedManeuver {
    LearnedManeuver {
        // Plain labels go through the scanner, escaped ones through serde_json.
        label: if k % 2 == 0 {
            format!("turn {k}")
        } else {
            format!("turn \"{k}\"")
        },
        state: ManeuverState {
            entry_speed_mps: 2.0 + k as f64 * 0.25,
            shape_m: [
                Vector3::zeros(),
                Vector3::new(0.5, 0.0, 0.0),
                Vector3::new(1.0, 0.2 * k as f64, -0.0),
                Vector3::new(1.2, 0.7, 1e-300),
                Vector3::new(1.2, 1.2, 0.1),
            ],
        },
        nominal_duration_s: 1.1,
        actions: (0..actions)
            .map(|j| ActionRecord {
                primitive: Primitive {
                    duration_s: 0.75,
                    roll_rad: Profile(vec![0.1, -0.25, 1.0 / 3.0]),
                    pitch_rad: Profile(vec![-0.0, 0.5]),
                    yaw_rate_radps: Profile(vec![0.0, 1.5, -2.0]),
                },
                q: -2.5 + j as f64,
                visits: 3 + j as u64,
            })
            .collect(),
    }
}

fn library(n: usize) -> Library {
    Library {
        maneuvers: (0..n).map(|k| maneuver(k, k % 4)).collect(),
    }
}

/// Hands out at most `step` bytes per read, as a network body does.
struct Trickle<'a> {
    bytes: &'a [u8],
    step: usize,
}

impl Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.step.min(buf.len()).min(self.bytes.len());
        buf[..n].copy_from_slice(&self.bytes[..n]);
        self.bytes = &self.bytes[n..];
        Ok(n)
    }
}

/// The read of `text` arriving 7 bytes at a time, as a network body does;
/// checked against the read of it all at once (where the fast path runs
/// far ahead of the streaming parser).
fn read_all(text: &str, options: ReadOptions) -> Result<Vec<LearnedManeuver>, LibraryError> {
    let trickled = read_from(
        Trickle {
            bytes: text.as_bytes(),
            step: 7,
        },
        options,
    );
    let at_once = read_from(text.as_bytes(), options);
    assert_eq!(
        trickled.as_ref().map_err(|e| e.to_string()),
        at_once.as_ref().map_err(|e| e.to_string()),
        "trickled and at once"
    );
    trickled
}

fn read_from(input: impl Read, options: ReadOptions) -> Result<Vec<LearnedManeuver>, LibraryError> {
    let mut out = Vec::new();
    let n = read_maneuvers(input, "test", options, |at, m| {
        assert_eq!(at, out.len(), "positions in file order");
        out.push(m);
        Ok::<(), ()>(())
    })
    .map_err(|e| match e {
        ReadError::Library(e) => e,
        ReadError::Stopped(()) => unreachable!("the test's consumer never stops"),
    })?;
    assert_eq!(n, out.len());
    Ok(out)
}

#[test]
fn a_streamed_read_gives_what_from_json_gives() {
    for n in [0, 1, 5] {
        let lib = library(n);
        let text = lib.to_json();
        assert_eq!(read_all(&text, ReadOptions::default()).unwrap(), lib.maneuvers, "{n}");
        // Other field orders and unknown fields, as serde's derive takes them.
        let reordered = format!(
            "{{\"note\": {{\"a\": [1, 2]}}, \"maneuvers\": {}, \"version\": 1, \"format\": \"swoop-library\"}}",
            serde_json::to_string(&lib.maneuvers).unwrap()
        );
        assert_eq!(Library::from_json(&reordered, "test").unwrap(), lib);
        assert_eq!(read_all(&reordered, ReadOptions::default()).unwrap(), lib.maneuvers);
    }
}

/// Every refusal is word for word `from_json`'s, position included.
#[test]
fn refusals_match_from_json() {
    let good = library(3).to_json();
    let cut = good.len() / 2;
    let broken: Vec<(&str, String)> = vec![
        ("empty", String::new()),
        ("not JSON", "this is not a library".into()),
        ("an empty array", "[]".into()),
        ("a number", "42".into()),
        ("malformed midway", format!("{}#{}", &good[..cut], &good[cut + 1..])),
        ("ends early", good[..cut].to_string()),
        ("trailing bytes", format!("{good}]")),
        ("wrong format", good.replace("swoop-library", "zip")),
        ("version 2", good.replace("\"version\": 1", "\"version\": 2")),
        ("version 1.0", good.replace("\"version\": 1", "\"version\": 1.0")),
        ("visits 3.0", good.replace("\"visits\": 3", "\"visits\": 3.0")),
        ("negative visits", good.replace("\"visits\": 3", "\"visits\": -3")),
        ("no maneuvers", r#"{"format": "swoop-library", "version": 1}"#.into()),
        ("no format", r#"{"version": 1, "maneuvers": []}"#.into()),
        (
            "a duplicate field",
            r#"{"format": "swoop-library", "format": "x", "version": 1, "maneuvers": []}"#.into(),
        ),
        (
            "a too long primitive",
            good.replacen("\"duration_s\": 0.75", "\"duration_s\": 60.0", 2),
        ),
        (
            "a string speed",
            good.replace("\"entry_speed_mps\": 2.25", "\"entry_speed_mps\": \"fast\""),
        ),
        ("4 shape points", {
            let mut v: serde_json::Value = serde_json::from_str(&good).unwrap();
            v["maneuvers"][1]["state"]["shape_m"].as_array_mut().unwrap().pop();
            v.to_string()
        }),
        (
            "a wrong format after the maneuvers",
            r#"{"maneuvers": [], "version": 1, "format": "zip"}"#.into(),
        ),
        ("the array form", r#"["swoop-library", 1, []]"#.into()),
        ("a short array form", r#"["swoop-library", 1]"#.into()),
        // Where the fast path (`prefetch`) hands over to the streaming parser.
        (
            "a byte after a maneuver",
            good.replacen("\n    },\n    {", "\n    }#,\n    {", 1),
        ),
        ("a trailing comma in maneuvers", good.replace("}\n  ]", "},\n  ]")),
        (
            "a placeholder's look-alike",
            good.replacen("\n    {", "\n    0,\n    {", 2),
        ),
        ("an escaped key", good.replace("\"maneuvers\"", "\"man\\u0065uvers\"")),
        ("an escaped key, then the key again", {
            let ms = serde_json::to_string(&library(3).maneuvers).unwrap();
            let too_long = ms.replace("\"duration_s\":0.75", "\"duration_s\":60.0");
            format!("{{\"format\": \"swoop-library\", \"version\": 1, \"man\\u0065uvers\": {ms}, \"maneuvers\": {too_long}}}")
        }),
        (
            "the maneuvers twice",
            good.replace("\n  \"maneuvers\": [", "\n  \"maneuvers\": [],\n  \"maneuvers\": ["),
        ),
        ("nesting past the recursion limit in an unknown field", {
            let deep = format!("{}{}", "[".repeat(140), "]".repeat(140));
            good.replacen("\"label\": ", &format!("\"deep\": {deep}, \"label\": "), 2)
        }),
        ("nesting past the recursion limit in the header", {
            let deep = format!("{}{}", "[".repeat(140), "]".repeat(140));
            good.replace("\"version\": 1", &format!("\"deep\": {deep}, \"version\": 1"))
        }),
        (
            "line ends with returns",
            good.replace('\n', "\r\n").replacen("\"q\": -2.5", "\"q\": x", 1),
        ),
        (
            "a string among the header's values",
            good.replace("\"version\": 1", "\"note\": \"maneuvers\", \"version\": 1"),
        ),
    ];
    for (what, text) in broken {
        assert_ne!(text, good, "{what}: the case changes the file");
        let whole = Library::from_json(&text, "test")
            .map(|l| l.maneuvers)
            .map_err(|e| e.to_string());
        let streamed = read_all(&text, ReadOptions::default()).map_err(|e| e.to_string());
        match (&streamed, &whole) {
            (Err(s), Err(w)) => assert!(same_place(s, w), "{what}: streamed `{s}`, whole `{w}`"),
            _ => assert_eq!(streamed, whole, "{what}"),
        }
    }
}

/// The same message at the same place, give or take the one byte serde_json's
/// reader has peeked past a number of the wrong type (the next column, or
/// the start of the next line) where its string parser has not.
fn same_place(a: &str, b: &str) -> bool {
    let split = |m: &str| -> (String, Option<(u64, u64)>) {
        match m.rsplit_once(" at line ") {
            Some((text, at)) => {
                let mut it = at.split(" column ").map(|n| n.parse::<u64>().unwrap_or(0));
                (text.to_string(), Some((it.next().unwrap_or(0), it.next().unwrap_or(0))))
            }
            None => (m.to_string(), None),
        }
    };
    match (split(a), split(b)) {
        ((ta, Some((la, ca))), (tb, Some((lb, cb)))) => {
            ta == tb && ((la == lb && ca.abs_diff(cb) <= 1) || (la == lb + 1 && ca == 0))
        }
        (x, y) => x == y,
    }
}

/// The fast path takes every maneuver of a well-formed file and leaves the
/// rest of the text, line for line and column for column, as it was.
#[test]
fn maneuvers_are_parsed_ahead_and_stand_in_the_text_as_placeholders() {
    use super::prefetch::{Prefetch, Prefetched};
    let lib = library(6);
    let text = lib.to_json();
    let ahead = Prefetched::default();
    let mut out = String::new();
    let input = Trickle {
        bytes: text.as_bytes(),
        step: 7,
    };
    Prefetch::new(input, false, ahead.clone())
        .read_to_string(&mut out)
        .unwrap();
    assert_eq!(Vec::from(ahead.take()), lib.maneuvers);
    assert!(out.len() < text.len() / 4, "{out}");
    let head = text.find("[\n").unwrap() + 1;
    assert_eq!(out[..head], text[..head]);
    let lines: Vec<(usize, usize)> = text.lines().zip(out.lines()).map(|(a, b)| (a.len(), b.len())).collect();
    assert_eq!(text.lines().count(), out.lines().count());
    // Each maneuver's last line (`    }` or `    },`) is as long as its placeholder's.
    assert!(lines.iter().filter(|(a, b)| a == b).count() >= 6 + 4, "{lines:?}");
    assert!(out.ends_with("\n  ]\n}\n"), "{out}");
}

/// The fast path parses no further ahead than what one read of input
/// holds, however the input is cut: the maneuvers waiting for the parser
/// are bounded, not the file.
#[test]
fn the_fast_path_runs_a_bounded_way_ahead() {
    use super::prefetch::{Prefetch, Prefetched};
    let lib = library(2000);
    let text = lib.to_json();
    for step in [4096, 4099] {
        let ahead = Prefetched::default();
        let input = Trickle {
            bytes: text.as_bytes(),
            step,
        };
        let mut prefetch = Prefetch::new(input, false, ahead.clone());
        let (mut placeholders, mut most_ahead) = (0, 0);
        let mut buf = [0u8; 64];
        loop {
            let n = prefetch.read(&mut buf).unwrap();
            if n == 0 {
                break;
            }
            // The head has no `0`: each one read is a placeholder.
            placeholders += buf[..n].iter().filter(|&&b| b == b'0').count();
            most_ahead = most_ahead.max(ahead.borrow().len() - placeholders);
        }
        assert_eq!(ahead.borrow().len(), 2000);
        assert_eq!(placeholders, 2000);
        assert!(
            most_ahead <= 8,
            "step {step}: {most_ahead} maneuvers parsed ahead of the reader"
        );
    }
}

#[test]
fn an_invalid_maneuver_is_named_by_its_position() {
    let mut lib = library(4);
    lib.maneuvers[2].actions[1].primitive.pitch_rad = Profile(vec![0.0, 3.0]);
    let e = read_all(&lib.to_json(), ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("invalid library test: maneuvers[2].actions[1]: "), "{e}");
    assert_eq!(e, Library::from_json(&lib.to_json(), "test").unwrap_err().to_string());
}

#[test]
fn whole_floats_are_integers_when_asked() {
    let lib = library(3);
    let text = lib
        .to_json()
        .replace("\"version\": 1", "\"version\": 1.0")
        .replace("\"visits\": 3", "\"visits\": 3e0");
    let lenient = ReadOptions {
        whole_float_integers: true,
    };
    assert_eq!(read_all(&text, lenient).unwrap(), lib.maneuvers);
    for (bad, field) in [("3.5", "visits"), ("-1", "visits"), ("-0.0", "visits")] {
        let text = lib.to_json().replace("\"visits\": 3", &format!("\"visits\": {bad}"));
        let e = read_all(&text, lenient).unwrap_err().to_string();
        assert!(e.starts_with("malformed library test: "), "{field} {bad}: {e}");
        assert!(e.contains("expected u64"), "{field} {bad}: {e}");
    }
    let e = read_all(&lib.to_json().replace("\"version\": 1", "\"version\": 1.5"), lenient).unwrap_err();
    assert!(e.to_string().contains("expected u32"), "{e}");
}

#[test]
fn the_consumer_can_stop_the_read() {
    let text = library(5).to_json();
    let mut seen = 0;
    let r = read_maneuvers(text.as_bytes(), "test", ReadOptions::default(), |at, _| {
        seen += 1;
        if at == 2 {
            Err("enough")
        } else {
            Ok(())
        }
    });
    assert!(matches!(r, Err(ReadError::Stopped("enough"))), "{r:?}");
    assert_eq!(seen, 3, "nothing is parsed past the stop");
}

#[test]
fn a_failing_input_is_a_malformed_library_naming_the_cause() {
    struct Broken;
    impl Read for Broken {
        fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
            Err(io::Error::other("the connection dropped"))
        }
    }
    let e = read_maneuvers(Broken, "test", ReadOptions::default(), |_, _| Ok::<(), String>(())).unwrap_err();
    assert!(e.to_string().contains("the connection dropped"), "{e}");
}
