//! One maneuver of a library file scanned by hand, ahead of serde_json: the
//! prefetch's first try at each element of the `maneuvers` array.
//!
//! Why: a library file is almost all maneuvers, and serde_json's generic
//! walk over one (derived visitors, a `Vec` grown per profile) cost more
//! than the rest of an import's parse stage. This scanner knows the one
//! shape a maneuver has and reads it in a single pass.
//!
//! Exactness: it takes only a strict subset of what serde_json takes, and
//! for that subset gives the same value — keys unescaped, each once, none
//! unknown; strings without escapes or control characters; numbers in
//! JSON's grammar, floats with a fraction or an exponent (parsed by the
//! standard library, correctly rounded as serde_json's `float_roundtrip`
//! is), integers (`visits`) as plain digits within `u64`. Anything else is
//! [`Scan::Declined`] and goes to serde_json, which then says what it says
//! of it. Line breaks can only stand in the whitespace between tokens (a
//! raw one inside a string is declined), so the scan counts them there for
//! the placeholder.

use crate::library::{ActionRecord, LearnedManeuver};
use crate::maneuver::{ManeuverState, SHAPE_POINTS};
use crate::primitive::{Primitive, Profile};
use nalgebra::Vector3;

/// A maneuver scanned whole.
#[derive(Debug)]
pub(super) struct Scanned {
    pub maneuver: LearnedManeuver,
    /// Bytes of the text it took, from its `{` to its `}`.
    pub len: usize,
    /// Line breaks in them.
    pub line_breaks: usize,
    /// Bytes after the last line break (the whole length without one).
    pub last_line_bytes: usize,
}

/// What the scan made of the text at an element.
// Returned once per maneuver and moved on at once: a box would be one more
// allocation per maneuver for nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub(super) enum Scan {
    Scanned(Scanned),
    /// The text ended before the element did.
    Cut,
    /// Not of the subset taken here: for serde_json to read.
    Declined,
}

/// Scans the maneuver whose `{` is `text[0]`.
pub(super) fn maneuver(text: &[u8]) -> Scan {
    let mut c = Cursor {
        text,
        at: 0,
        line_breaks: 0,
        last_break: None,
    };
    match c.maneuver() {
        Ok(maneuver) => Scan::Scanned(Scanned {
            maneuver,
            len: c.at,
            line_breaks: c.line_breaks,
            last_line_bytes: match c.last_break {
                Some(at) => c.at - at - 1,
                None => c.at,
            },
        }),
        Err(Stop::Cut) => Scan::Cut,
        Err(Stop::Declined) => Scan::Declined,
    }
}

enum Stop {
    Cut,
    Declined,
}

type Step<T> = Result<T, Stop>;

struct Cursor<'t> {
    text: &'t [u8],
    at: usize,
    line_breaks: usize,
    last_break: Option<usize>,
}

impl<'t> Cursor<'t> {
    /// The next byte that is not whitespace, not consumed.
    fn peek(&mut self) -> Step<u8> {
        loop {
            let &b = self.text.get(self.at).ok_or(Stop::Cut)?;
            match b {
                b' ' => {
                    self.at += 1;
                    // A pretty-printed file's indentation: eight at a time.
                    while let Some(eight) = self.text.get(self.at..self.at + 8) {
                        if eight != b"        " {
                            break;
                        }
                        self.at += 8;
                    }
                }
                b'\t' | b'\r' => self.at += 1,
                b'\n' => {
                    self.line_breaks += 1;
                    self.last_break = Some(self.at);
                    self.at += 1;
                }
                _ => return Ok(b),
            }
        }
    }

    /// Consumes `want`, the next byte that is not whitespace.
    fn expect(&mut self, want: u8) -> Step<()> {
        if self.peek()? != want {
            return Err(Stop::Declined);
        }
        self.at += 1;
        Ok(())
    }

    /// After a member: true at the object's or array's `close`, false at a comma.
    fn more(&mut self, close: u8) -> Step<bool> {
        let b = self.peek()?;
        self.at += 1;
        match b {
            b',' => Ok(true),
            _ if b == close => Ok(false),
            _ => Err(Stop::Declined),
        }
    }

    /// A string's bytes between its quotes, which hold no escape and no control character.
    fn raw_string(&mut self) -> Step<&'t [u8]> {
        self.expect(b'"')?;
        let start = self.at;
        loop {
            let &b = self.text.get(self.at).ok_or(Stop::Cut)?;
            self.at += 1;
            match b {
                b'"' => return Ok(&self.text[start..self.at - 1]),
                b'\\' | 0..=0x1f => return Err(Stop::Declined),
                _ => {}
            }
        }
    }

    fn string(&mut self) -> Step<String> {
        let bytes = self.raw_string()?;
        std::str::from_utf8(bytes)
            .map(str::to_owned)
            .map_err(|_| Stop::Declined)
    }

    /// An object's key and the colon after it.
    fn key(&mut self) -> Step<&'t [u8]> {
        let key = self.raw_string()?;
        self.expect(b':')?;
        Ok(key)
    }

    /// Digits from `at`, accumulated into `number`; their count.
    fn digits(&mut self, number: &mut Decimal) -> Step<usize> {
        let start = self.at;
        while let Some(eight) = self.text.get(self.at..self.at + 8) {
            let Some(value) = eight_digits(eight) else { break };
            number.push_eight_digits(value);
            self.at += 8;
        }
        loop {
            match self.text.get(self.at) {
                Some(&d @ b'0'..=b'9') => {
                    number.push_digit(d - b'0');
                    self.at += 1;
                }
                Some(_) => return Ok(self.at - start),
                // A number may go on in the text not yet read.
                None => return Err(Stop::Cut),
            }
        }
    }

    /// JSON's `int` part: `0` or digits without a leading zero.
    fn int_part(&mut self, number: &mut Decimal) -> Step<()> {
        match self.text.get(self.at) {
            Some(b'0') => {
                self.at += 1;
                number.push_digit(0);
                match self.text.get(self.at) {
                    Some(b'0'..=b'9') => Err(Stop::Declined),
                    Some(_) => Ok(()),
                    None => Err(Stop::Cut),
                }
            }
            Some(b'1'..=b'9') => self.digits(number).map(|_| ()),
            Some(_) => Err(Stop::Declined),
            None => Err(Stop::Cut),
        }
    }

    /// A float written with a fraction or an exponent, finite.
    fn float(&mut self) -> Step<f64> {
        self.peek()?;
        let start = self.at;
        let mut number = Decimal::default();
        let negative = self.text[self.at] == b'-';
        if negative {
            self.at += 1;
        }
        self.int_part(&mut number)?;
        let mut shaped_as_float = false;
        if self.text.get(self.at) == Some(&b'.') {
            self.at += 1;
            let fraction_digits = self.digits(&mut number)?;
            if fraction_digits == 0 {
                return Err(Stop::Declined);
            }
            number.exponent -= fraction_digits as i64;
            shaped_as_float = true;
        }
        if let Some(b'e' | b'E') = self.text.get(self.at) {
            self.at += 1;
            let sign = match self.text.get(self.at) {
                Some(b'-') => -1,
                Some(b'+') => 1,
                _ => 0,
            };
            if sign != 0 {
                self.at += 1;
            }
            let mut exponent = Decimal::default();
            if self.digits(&mut exponent)? == 0 {
                return Err(Stop::Declined);
            }
            // A long exponent only matters to the slow path, which reads the
            // token; held to a size no sum here can overflow.
            number.exact &= exponent.exact;
            let magnitude = exponent.mantissa.min(1 << 40) as i64;
            number.exponent += if sign < 0 { -magnitude } else { magnitude };
            shaped_as_float = true;
        }
        if !shaped_as_float {
            // An integer where a float goes: serde_json's integer path decides.
            return Err(Stop::Declined);
        }
        let value = match number.fast_value() {
            Some(v) if negative => -v,
            Some(v) => v,
            None => {
                // ASCII by the grammar just checked.
                let token = std::str::from_utf8(&self.text[start..self.at]).map_err(|_| Stop::Declined)?;
                token.parse::<f64>().map_err(|_| Stop::Declined)?
            }
        };
        if !value.is_finite() {
            return Err(Stop::Declined);
        }
        Ok(value)
    }

    /// An integer of plain digits within `u64`.
    fn count(&mut self) -> Step<u64> {
        self.peek()?;
        let start = self.at;
        self.int_part(&mut Decimal::default())?;
        match self.text.get(self.at) {
            Some(b'.' | b'e' | b'E') => return Err(Stop::Declined),
            Some(_) => {}
            None => return Err(Stop::Cut),
        }
        let token = std::str::from_utf8(&self.text[start..self.at]).map_err(|_| Stop::Declined)?;
        token.parse::<u64>().map_err(|_| Stop::Declined)
    }

    /// `[f, f, …]`, possibly empty.
    fn floats(&mut self, into: &mut Vec<f64>) -> Step<()> {
        self.expect(b'[')?;
        if self.peek()? == b']' {
            self.at += 1;
            return Ok(());
        }
        loop {
            into.push(self.float()?);
            if !self.more(b']')? {
                return Ok(());
            }
        }
    }

    /// Exactly `N` floats in brackets.
    fn float_array<const N: usize>(&mut self) -> Step<[f64; N]> {
        self.expect(b'[')?;
        let mut values = [0.0; N];
        for (k, v) in values.iter_mut().enumerate() {
            *v = self.float()?;
            let more = self.more(b']')?;
            if more != (k + 1 < N) {
                return Err(Stop::Declined);
            }
        }
        Ok(values)
    }

    /// An object's members, each key handed to `member` (which reads its
    /// value, or declines an unknown key).
    fn object(&mut self, mut member: impl FnMut(&mut Self, &'t [u8]) -> Step<()>) -> Step<()> {
        self.expect(b'{')?;
        if self.peek()? == b'}' {
            self.at += 1;
            return Ok(());
        }
        loop {
            let key = self.key()?;
            member(self, key)?;
            if !self.more(b'}')? {
                return Ok(());
            }
        }
    }

    fn maneuver(&mut self) -> Step<LearnedManeuver> {
        let (mut label, mut state, mut nominal, mut actions) = (None, None, None, None);
        self.object(|c, key| match key {
            b"label" => once(&mut label, c.string()?),
            b"state" => once(&mut state, c.state()?),
            b"nominal_duration_s" => once(&mut nominal, c.float()?),
            b"actions" => once(&mut actions, c.actions()?),
            _ => Err(Stop::Declined),
        })?;
        Ok(LearnedManeuver {
            label: label.ok_or(Stop::Declined)?,
            state: state.ok_or(Stop::Declined)?,
            nominal_duration_s: nominal.ok_or(Stop::Declined)?,
            actions: actions.ok_or(Stop::Declined)?,
        })
    }

    fn state(&mut self) -> Step<ManeuverState> {
        let (mut speed, mut shape) = (None, None);
        self.object(|c, key| match key {
            b"entry_speed_mps" => once(&mut speed, c.float()?),
            b"shape_m" => once(&mut shape, c.shape()?),
            _ => Err(Stop::Declined),
        })?;
        Ok(ManeuverState {
            entry_speed_mps: speed.ok_or(Stop::Declined)?,
            shape_m: shape.ok_or(Stop::Declined)?,
        })
    }

    fn shape(&mut self) -> Step<[Vector3<f64>; SHAPE_POINTS]> {
        self.expect(b'[')?;
        let mut shape = [Vector3::zeros(); SHAPE_POINTS];
        for (k, point) in shape.iter_mut().enumerate() {
            *point = Vector3::from(self.float_array::<3>()?);
            let more = self.more(b']')?;
            if more != (k + 1 < SHAPE_POINTS) {
                return Err(Stop::Declined);
            }
        }
        Ok(shape)
    }

    fn actions(&mut self) -> Step<Vec<ActionRecord>> {
        self.expect(b'[')?;
        let mut actions = Vec::new();
        if self.peek()? == b']' {
            self.at += 1;
            return Ok(actions);
        }
        loop {
            actions.push(self.action()?);
            if !self.more(b']')? {
                return Ok(actions);
            }
        }
    }

    fn action(&mut self) -> Step<ActionRecord> {
        let (mut primitive, mut q, mut visits) = (None, None, None);
        self.object(|c, key| match key {
            b"primitive" => once(&mut primitive, c.primitive()?),
            b"q" => once(&mut q, c.float()?),
            b"visits" => once(&mut visits, c.count()?),
            _ => Err(Stop::Declined),
        })?;
        Ok(ActionRecord {
            primitive: primitive.ok_or(Stop::Declined)?,
            q: q.ok_or(Stop::Declined)?,
            visits: visits.ok_or(Stop::Declined)?,
        })
    }

    fn primitive(&mut self) -> Step<Primitive> {
        let (mut duration, mut roll, mut pitch, mut yaw_rate) = (None, None, None, None);
        self.object(|c, key| match key {
            b"duration_s" => once(&mut duration, c.float()?),
            b"roll_rad" => once(&mut roll, c.profile()?),
            b"pitch_rad" => once(&mut pitch, c.profile()?),
            b"yaw_rate_radps" => once(&mut yaw_rate, c.profile()?),
            _ => Err(Stop::Declined),
        })?;
        Ok(Primitive {
            duration_s: duration.ok_or(Stop::Declined)?,
            roll_rad: roll.ok_or(Stop::Declined)?,
            pitch_rad: pitch.ok_or(Stop::Declined)?,
            yaw_rate_radps: yaw_rate.ok_or(Stop::Declined)?,
        })
    }

    fn profile(&mut self) -> Step<Profile> {
        // Profiles are linear or quadratic: three values rarely grow it.
        let mut values = Vec::with_capacity(3);
        self.floats(&mut values)?;
        Ok(Profile(values))
    }
}

/// A decimal number's digits as an integer and a power of ten, while both are exact.
#[derive(Default)]
struct Decimal {
    mantissa: u64,
    exponent: i64,
    /// False once a digit did not fit (the slow path then reads the token).
    exact: bool,
    started: bool,
}

impl Decimal {
    fn push_digit(&mut self, d: u8) {
        if !self.started {
            self.started = true;
            self.exact = true;
        }
        match self.mantissa.checked_mul(10).and_then(|m| m.checked_add(u64::from(d))) {
            Some(m) => self.mantissa = m,
            None => self.exact = false,
        }
    }

    fn push_eight_digits(&mut self, value: u32) {
        if !self.started {
            self.started = true;
            self.exact = true;
        }
        match self
            .mantissa
            .checked_mul(100_000_000)
            .and_then(|m| m.checked_add(u64::from(value)))
        {
            Some(m) => self.mantissa = m,
            None => self.exact = false,
        }
    }

    /// The value when Clinger's fast path gives it correctly rounded: a
    /// mantissa below 2^53 and a power of ten up to 10^22 are both exact
    /// doubles, and one IEEE multiplication or division of exact operands
    /// rounds correctly — the same double any correct parser gives.
    fn fast_value(&self) -> Option<f64> {
        const POWERS: [f64; 23] = [
            1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18,
            1e19, 1e20, 1e21, 1e22,
        ];
        if !self.exact || self.mantissa > 1 << 53 || self.exponent.unsigned_abs() > 22 {
            return None;
        }
        let m = self.mantissa as f64;
        let power = POWERS[self.exponent.unsigned_abs() as usize];
        Some(if self.exponent < 0 { m / power } else { m * power })
    }
}

/// Eight ASCII digits as their value, or `None` if any byte is not a digit:
/// the digits tested and combined pairwise in one 64-bit word (the SWAR
/// method of simdjson and fast_float), first digit in the lowest byte.
fn eight_digits(bytes: &[u8]) -> Option<u32> {
    let word = u64::from_le_bytes(bytes.try_into().ok()?);
    let all_digits = (word & 0xF0F0_F0F0_F0F0_F0F0)
        | (((word.wrapping_add(0x0606_0606_0606_0606)) & 0xF0F0_F0F0_F0F0_F0F0) >> 4)
        == 0x3333_3333_3333_3333;
    if !all_digits {
        return None;
    }
    const LOW_BYTES: u64 = 0x0000_00FF_0000_00FF;
    // 100 + (1_000_000 << 32) and 1 + (10_000 << 32).
    const HUNDREDS: u64 = 0x000F_4240_0000_0064;
    const UNITS: u64 = 0x0000_2710_0000_0001;
    let mut v = word - 0x3030_3030_3030_3030;
    v = v * 10 + (v >> 8);
    v = (v & LOW_BYTES)
        .wrapping_mul(HUNDREDS)
        .wrapping_add(((v >> 16) & LOW_BYTES).wrapping_mul(UNITS))
        >> 32;
    Some(v as u32)
}

/// A member's value, refused the second time (serde_json names the duplicate).
fn once<T>(slot: &mut Option<T>, value: T) -> Step<()> {
    if slot.is_some() {
        return Err(Stop::Declined);
    }
    *slot = Some(value);
    Ok(())
}

#[cfg(test)]
#[path = "scanner_tests.rs"]
mod tests;
