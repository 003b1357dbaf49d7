//! The store's number columns read back fast. Shapes and profiles are JSON
//! arrays the store wrote itself (serde_json: shortest round-trip digits,
//! no spaces). A strict scanner takes exactly JSON's number grammar in that
//! form and parses each number with a correctly rounded parser
//! (`fast_float2`, so the same double as serde_json's `float_roundtrip`
//! parse, at well under half its cost: that parse was most of the start's
//! load). Anything else — spaces, a damaged column — is left to serde_json,
//! whose answer and error message it was before.

/// The number at `text[*at..]` (JSON's grammar, finite), moving `at` past it.
fn number(text: &[u8], at: &mut usize) -> Option<f64> {
    let (value, used): (f64, usize) = fast_float2::parse_partial(&text[*at..]).ok()?;
    let span = &text[*at..*at + used];
    // The parser takes more than JSON: a leading `+`, `inf` and `nan`,
    // leading zeros, `1.` and `.5`. (What it stops before, such as an
    // exponent without digits, the caller finds in place of `,` or `]`.)
    let unsigned = span.strip_prefix(b"-").unwrap_or(span);
    match unsigned {
        [b'0', b'0'..=b'9', ..] => return None,
        [b'0'..=b'9', ..] => {}
        _ => return None,
    }
    if let Some(dot) = span.iter().position(|&b| b == b'.') {
        if !span.get(dot + 1).is_some_and(u8::is_ascii_digit) {
            return None;
        }
    }
    *at += used;
    // Out of range is serde_json's error to give.
    value.is_finite().then_some(value)
}

fn byte(text: &[u8], at: &mut usize, wanted: u8) -> Option<()> {
    (text.get(*at) == Some(&wanted)).then(|| *at += 1)
}

/// `[a,b,…]` at `text[*at..]` (possibly empty), each number to `each`.
fn list(text: &[u8], at: &mut usize, mut each: impl FnMut(f64) -> Option<()>) -> Option<()> {
    byte(text, at, b'[')?;
    if byte(text, at, b']').is_some() {
        return Some(());
    }
    loop {
        each(number(text, at)?)?;
        if byte(text, at, b']').is_some() {
            return Some(());
        }
        byte(text, at, b',')?;
    }
}

/// A flat array of numbers written without spaces, or `None` (then serde_json decides).
pub fn flat(text: &[u8]) -> Option<Vec<f64>> {
    let (mut out, mut at) = (Vec::with_capacity(4), 0);
    list(text, &mut at, |v| {
        out.push(v);
        Some(())
    })?;
    (at == text.len()).then_some(out)
}

/// `N` arrays of 3 numbers in an array, written without spaces, or `None`.
pub fn triples<const N: usize>(text: &[u8]) -> Option<[[f64; 3]; N]> {
    let (mut out, mut at) = ([[0.0; 3]; N], 0);
    byte(text, &mut at, b'[')?;
    for (r, row) in out.iter_mut().enumerate() {
        if r > 0 {
            byte(text, &mut at, b',')?;
        }
        let mut k = 0;
        list(text, &mut at, |v| {
            *row.get_mut(k)? = v;
            k += 1;
            Some(())
        })?;
        (k == 3).then_some(())?;
    }
    byte(text, &mut at, b']')?;
    (at == text.len()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn serde_flat(text: &str) -> Option<Vec<f64>> {
        serde_json::from_str(text).ok()
    }

    #[test]
    fn every_double_the_store_writes_reads_back_as_serde_json_reads_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut values: Vec<f64> = vec![
            0.0,
            -0.0,
            1.0,
            -1.5,
            5e-324,
            -5e-324,
            2.2250738585072014e-308,
            2.225073858507201e-308,
            1.7976931348623157e308,
            -1.7976931348623157e308,
            0.1,
            1e21,
            1e22,
            1e23,
            9007199254740993.0,
            123456789012345680.0,
        ];
        // Any bit pattern (every exponent), and numbers of the shapes' scale.
        values.extend(
            (0..40_000)
                .map(|_| f64::from_bits(rng.random::<u64>()))
                .filter(|v| v.is_finite()),
        );
        values.extend((0..40_000).map(|_| rng.random_range(-3.0..3.0)));
        for chunk in values.chunks(3) {
            let text = serde_json::to_string(chunk).unwrap();
            let (ours, theirs) = (flat(text.as_bytes()).unwrap(), serde_flat(&text).unwrap());
            assert_eq!(ours.len(), theirs.len(), "{text}");
            for (a, b) in ours.iter().zip(&theirs) {
                assert_eq!(a.to_bits(), b.to_bits(), "{text}");
            }
        }
    }

    #[test]
    fn other_number_forms_read_as_serde_json_reads_them() {
        for text in [
            "[1]",
            "[-0]",
            "[1e5]",
            "[1E+5]",
            "[2.5e-3]",
            "[0.000001]",
            "[]",
            "[123456789012345678901234567890]",
        ] {
            let ours = flat(text.as_bytes()).unwrap_or_else(|| panic!("{text}"));
            let theirs = serde_flat(text).unwrap();
            assert_eq!(
                ours.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                theirs.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "{text}"
            );
        }
    }

    #[test]
    fn anything_but_the_strict_form_is_left_to_serde_json() {
        for text in [
            "[1, 2]",
            " [1]",
            "[1] ",
            "[01]",
            "[1.]",
            "[.5]",
            "[-]",
            "[+1]",
            "[1e]",
            "[1e+]",
            "[1e400]",
            "[NaN]",
            "[inf]",
            "[1,]",
            "[,1]",
            "[1",
            "1]",
            "",
            "[[1]]",
            "[1 ]",
            "[0x10]",
            "[1.5.2]",
            "[1.e5]",
            "[-.5]",
            "[-01]",
            "[infinity]",
            "[-inf]",
            "[1.5e]",
            "[1e5.5]",
        ] {
            assert_eq!(flat(text.as_bytes()), None, "{text}");
        }
    }

    #[test]
    fn triples_take_exactly_n_rows_of_three() {
        let shape: [[f64; 3]; 2] = [[0.0, -0.0, 1.25], [3e-7, -2.5, 1e10]];
        let text = serde_json::to_string(&shape).unwrap();
        let read: [[f64; 3]; 2] = triples(text.as_bytes()).unwrap();
        assert_eq!(
            read.as_flattened().iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            shape.as_flattened().iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        for bad in [
            "[[0,0,0]]",
            "[[0,0,0],[1,1,1],[2,2,2]]",
            "[[0,0],[1,1,1]]",
            "[[0,0,0,0],[1,1,1]]",
            "[[0,0,0],[1,1,1]] ",
            "[[0,0,0], [1,1,1]]",
            "[[0,0,0],[1,1,1]",
        ] {
            assert_eq!(triples::<2>(bad.as_bytes()), None, "{bad}");
        }
    }
}
