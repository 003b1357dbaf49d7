//! The scanner against serde_json: the same value wherever it takes a
//! maneuver, and a decline or a cut wherever it does not.

use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A double drawn over all finite bit patterns, or over the values a library holds.
fn any_double(rng: &mut ChaCha8Rng) -> f64 {
    if rng.random_bool(0.5) {
        loop {
            let v = f64::from_bits(rng.random());
            if v.is_finite() {
                return v;
            }
        }
    }
    rng.random_range(-3.0..3.0)
}

fn random_maneuver(rng: &mut ChaCha8Rng) -> LearnedManeuver {
    let profile = |rng: &mut ChaCha8Rng| Profile((0..rng.random_range(0..5)).map(|_| any_double(rng)).collect());
    LearnedManeuver {
        label: ["turn 1", "", "é ≠ ascii", "a/b"][rng.random_range(0..4)].into(),
        state: ManeuverState {
            entry_speed_mps: any_double(rng),
            shape_m: std::array::from_fn(|_| Vector3::new(any_double(rng), any_double(rng), any_double(rng))),
        },
        nominal_duration_s: any_double(rng),
        actions: (0..rng.random_range(0..4))
            .map(|_| ActionRecord {
                primitive: Primitive {
                    duration_s: any_double(rng),
                    roll_rad: profile(rng),
                    pitch_rad: profile(rng),
                    yaw_rate_radps: profile(rng),
                },
                q: any_double(rng),
                visits: if rng.random_bool(0.2) {
                    u64::MAX
                } else {
                    rng.random_range(0..1000)
                },
            })
            .collect(),
    }
}

/// What serde_json makes of the maneuver at the start of `text`, and its length.
fn by_serde(text: &[u8]) -> Option<(LearnedManeuver, usize)> {
    let mut stream = serde_json::Deserializer::from_slice(text).into_iter::<LearnedManeuver>();
    match stream.next() {
        Some(Ok(m)) => Some((m, stream.byte_offset())),
        _ => None,
    }
}

/// The scan of `text` agrees with serde_json: the same maneuver and length
/// if scanned (with the text's line breaks counted), serde_json's refusal
/// or an end of text if cut; a decline is always allowed.
fn agrees(text: &[u8], what: &str) -> Scan {
    let scan = maneuver(text);
    match &scan {
        Scan::Scanned(s) => {
            let (m, len) = by_serde(text).unwrap_or_else(|| panic!("{what}: scanned what serde_json refuses"));
            assert_eq!(s.maneuver, m, "{what}");
            // Bit for bit (`==` on doubles takes -0.0 for 0.0).
            assert_eq!(
                serde_json::to_string(&s.maneuver).unwrap(),
                serde_json::to_string(&m).unwrap(),
                "{what}"
            );
            assert_eq!(s.len, len, "{what}");
            let taken = &text[..len];
            assert_eq!(s.line_breaks, taken.iter().filter(|&&b| b == b'\n').count(), "{what}");
            let last_line = taken.iter().rposition(|&b| b == b'\n').map_or(len, |at| len - at - 1);
            assert_eq!(s.last_line_bytes, last_line, "{what}");
        }
        Scan::Cut => assert!(
            by_serde(text).is_none(),
            "{what}: cut where serde_json reads a maneuver"
        ),
        Scan::Declined => {}
    }
    scan
}

#[test]
fn maneuvers_as_serde_json_writes_them_are_scanned_to_the_same_values() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for k in 0..2000 {
        let m = random_maneuver(&mut rng);
        for text in [
            serde_json::to_string(&m).unwrap(),
            serde_json::to_string_pretty(&m).unwrap(),
            serde_json::to_string_pretty(&m)
                .unwrap()
                .replace('\n', "\r\n")
                .replace("  ", "\t"),
        ] {
            // What follows the element in a file is not the scanner's.
            let text = format!("{text},\n    {{");
            match agrees(text.as_bytes(), &format!("maneuver {k}")) {
                Scan::Scanned(_) => {}
                other => panic!("maneuver {k} not scanned ({other:?}): {text}"),
            }
        }
    }
}

#[test]
fn every_cut_short_maneuver_is_cut() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let text = serde_json::to_string_pretty(&random_maneuver(&mut rng)).unwrap();
    for end in 0..text.len() {
        let Some(prefix) = text.get(..end) else { continue };
        match maneuver(prefix.as_bytes()) {
            Scan::Cut => {}
            other => panic!("cut at {end} gave {other:?}"),
        }
    }
}

/// Numbers at the edges of JSON's grammar and of the doubles: scanned to
/// serde_json's value or declined, never another value.
#[test]
fn numbers_are_read_as_serde_json_reads_them() {
    let tokens = [
        "0.0",
        "-0.0",
        "1.5",
        "1e0",
        "1E5",
        "1e+5",
        "1e-5",
        "-1.25e-3",
        "0.1e1",
        "1e22",
        "1e23",
        "9007199254740992.0",
        "9007199254740993.0",
        "9007199254740995.0",
        "123456789012345678.0",
        "12345678901234567890123.5",
        "0.30000000000000004",
        "2.2250738585072011e-308",
        "4.9e-324",
        "2e-324",
        "1e-400",
        "1.7976931348623157e308",
        "1.7976931348623159e308",
        "1e309",
        "00.5",
        "01.5",
        "1.",
        ".5",
        "-",
        "-.5",
        "+1.5",
        "1e",
        "1e+",
        "1.5e-",
        "5",
        "-0",
        "1.5.5",
        "0x10",
        "1_0.0",
        "NaN",
        "Infinity",
        "12345678.87654321",
        "0.000000000000000000001",
        "100000000000000000000000000000000000000000.0",
        "-0e-5",
        "0e0",
        "1e99999999999999999999",
        "1.5e-99999999999999999999999",
        "-1e-9223372036854775808",
        "1e18446744073709551616",
        "0.00000000000000000000000000000000000000000000000001e50",
    ];
    let template = serde_json::to_string(&random_maneuver(&mut ChaCha8Rng::seed_from_u64(9))).unwrap();
    let field = template.find("\"nominal_duration_s\":").unwrap() + "\"nominal_duration_s\":".len();
    let end = field + template[field..].find(',').unwrap();
    let mut scanned = 0;
    for token in tokens {
        let text = format!("{}{token}{}", &template[..field], &template[end..]);
        if let Scan::Scanned(s) = agrees(text.as_bytes(), token) {
            scanned += 1;
            assert_eq!(
                s.maneuver.nominal_duration_s.to_bits(),
                token.parse::<f64>().unwrap().to_bits(),
                "{token}"
            );
        }
    }
    assert!(scanned >= 20, "only {scanned} of the well-formed floats scanned");
    // Many digits, both paths: the fast one (Clinger's) and the standard library's.
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    for _ in 0..20_000 {
        let digits: String = (0..rng.random_range(1..25))
            .map(|_| char::from(b'0' + rng.random_range(0..10)))
            .collect();
        let digits = digits.trim_start_matches('0');
        let digits = if digits.is_empty() { "0" } else { digits };
        let token = format!("{digits}.{}e{}", rng.random_range(0..1000), rng.random_range(-30..30));
        let text = format!("{}{token}{}", &template[..field], &template[end..]);
        match agrees(text.as_bytes(), &token) {
            Scan::Scanned(_) => {}
            other => panic!("{token}: {other:?}"),
        }
    }
}

/// What is outside the subset is declined, for serde_json to read (or refuse).
#[test]
fn what_serde_json_would_read_differently_is_declined() {
    let m = random_maneuver(&mut ChaCha8Rng::seed_from_u64(11));
    let mut m = m;
    m.label = "turn".into();
    m.actions.truncate(1);
    while m.actions.is_empty() {
        m = random_maneuver(&mut ChaCha8Rng::seed_from_u64(12));
        m.label = "turn".into();
    }
    let good = serde_json::to_string(&m).unwrap();
    let visits = format!("\"visits\":{}", m.actions[0].visits);
    let cases = [
        ("an escape in the label", good.replace("\"turn\"", "\"tu\\u0072n\"")),
        ("a raw line break in the label", good.replace("\"turn\"", "\"tu\nrn\"")),
        ("an escaped key", good.replace("\"label\"", "\"l\\u0061bel\"")),
        ("an unknown key", good.replacen('{', "{\"note\":1,", 1)),
        ("a duplicate key", good.replacen('{', "{\"label\":\"x\",", 1)),
        ("a missing key", good.replace("\"label\":\"turn\",", "")),
        ("whole-float visits", good.replace(&visits, "\"visits\":3.0")),
        ("negative visits", good.replace(&visits, "\"visits\":-3")),
        (
            "visits past u64",
            good.replace(&visits, "\"visits\":18446744073709551616"),
        ),
        ("a point of four", good.replacen("]]", ",1.0]]", 1)),
        ("a shape of four points", {
            let first_point_end = good.find("],[").unwrap() + 2;
            let second_point_end = first_point_end + good[first_point_end..].find("],[").unwrap() + 2;
            format!("{}{}", &good[..first_point_end], &good[second_point_end..])
        }),
        ("the array form", "[\"turn\",{},1.0,[]]".into()),
    ];
    let mut cases: Vec<(&str, Vec<u8>)> = cases
        .into_iter()
        .map(|(what, text)| (what, text.into_bytes()))
        .collect();
    let mut invalid = good.clone().into_bytes();
    invalid[good.find("turn").unwrap()] = 0xff;
    cases.push(("invalid UTF-8", invalid));
    for (what, text) in cases {
        assert_ne!(text, good.as_bytes(), "{what}: the case changes the text");
        let shown = String::from_utf8_lossy(&text).into_owned();
        assert!(matches!(agrees(&text, what), Scan::Declined), "{what}: {shown}");
    }
}

/// Random damage anywhere in a maneuver: never a value serde_json would not give.
#[test]
fn damaged_maneuvers_are_never_misread() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let alphabet = b" \n\t{}[],:\"\\-+.0123456789eEx";
    for k in 0..300 {
        let good = serde_json::to_string_pretty(&random_maneuver(&mut rng))
            .unwrap()
            .into_bytes();
        for _ in 0..40 {
            let mut text = good.clone();
            let at = rng.random_range(0..text.len());
            match rng.random_range(0..3) {
                0 => text[at] = alphabet[rng.random_range(0..alphabet.len())],
                1 => {
                    text.remove(at);
                }
                _ => text.insert(at, alphabet[rng.random_range(0..alphabet.len())]),
            }
            text.extend_from_slice(b"\n]");
            agrees(&text, &format!("maneuver {k}, damage at {at}"));
        }
    }
}
