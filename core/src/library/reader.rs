//! The library file read one maneuver at a time from any [`io::Read`], so a
//! file of any size can be imported without holding its text or its parsed
//! maneuvers: each maneuver is parsed, checked as [`Library::from_json`]
//! checks it (same messages) and handed to the caller before the next.
//!
//! Errors point where `from_json` points (serde_json's line and column in
//! the whole file). One difference streaming cannot avoid: a maneuver found
//! invalid is reported at once, before a malformed byte further on would be.

mod prefetch;
mod scanner;

use super::{check_header, check_maneuver, LibraryError};
use super::{ActionRecord, LearnedManeuver};
use crate::maneuver::ManeuverState;
use crate::primitive::Primitive;
use prefetch::{Prefetch, Prefetched};
use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Unexpected, Visitor};
use serde::Deserialize;
use std::fmt;
use std::io::{self, Read};

/// How strictly numbers are read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Take a whole-number float (`3.0`, `1e2`) where the file has an
    /// integer (`version`, `visits`), as JSON Schema counts it an integer;
    /// `from_json` refuses it.
    pub whole_float_integers: bool,
}

/// Why a streamed read stopped.
#[derive(Debug)]
pub enum ReadError<E> {
    /// The file is malformed or invalid (the message `from_json` gives).
    Library(LibraryError),
    /// The caller's `each` refused a maneuver with this.
    Stopped(E),
}

impl<E: fmt::Display> fmt::Display for ReadError<E> {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            ReadError::Library(e) => e.fmt(f),
            ReadError::Stopped(e) => e.fmt(f),
        }
    }
}

/// Buffer between the input (maneuvers mostly replaced by placeholders:
/// `prefetch`) and the parser, which reads byte by byte.
const READ_BUFFER_BYTES: usize = 64 * 1024;

/// Reads the library file from `input`, calling `each(position, maneuver)`
/// for every maneuver in file order once it is parsed and valid; the count
/// of maneuvers when the whole file was read and is valid. Nothing may be
/// taken as final before this returns `Ok`: the header may come after the
/// maneuvers, and the file may turn out malformed after them.
pub fn read_maneuvers<R, E, F>(input: R, origin: &str, options: ReadOptions, each: F) -> Result<usize, ReadError<E>>
where
    R: Read,
    F: FnMut(usize, LearnedManeuver) -> Result<(), E>,
{
    let mut state = State {
        origin,
        options,
        each,
        count: 0,
        format: None,
        version: None,
        header_checked: false,
        stop: None,
        prefetched: Prefetched::default(),
    };
    let input = Prefetch::new(input, options.whole_float_integers, state.prefetched.clone());
    let mut de = serde_json::Deserializer::from_reader(io::BufReader::with_capacity(READ_BUFFER_BYTES, input));
    let parsed = de
        .deserialize_struct("LibraryFile", FIELDS, FileVisitor { state: &mut state })
        .and_then(|()| de.end());
    if let Some(stop) = state.stop.take() {
        return Err(stop);
    }
    parsed.map_err(|e| {
        ReadError::Library(LibraryError::Malformed {
            origin: origin.into(),
            message: e.to_string(),
        })
    })?;
    Ok(state.count)
}

const FIELDS: &[&str] = &["format", "version", "maneuvers"];

struct State<'o, E, F> {
    origin: &'o str,
    options: ReadOptions,
    each: F,
    count: usize,
    format: Option<String>,
    version: Option<u32>,
    header_checked: bool,
    /// Set when the read stops for a reason of ours, not the parser's.
    stop: Option<ReadError<E>>,
    /// Maneuvers parsed ahead; each stands as a placeholder in the text.
    prefetched: Prefetched,
}

impl<E, F: FnMut(usize, LearnedManeuver) -> Result<(), E>> State<'_, E, F> {
    fn invalid(&mut self, message: String) -> ReadError<E> {
        ReadError::Library(LibraryError::Invalid {
            origin: self.origin.into(),
            message,
        })
    }

    /// Format and version, once both are known; an error stops the read.
    fn check_header<D: de::Error>(&mut self) -> Result<(), D> {
        if self.header_checked {
            return Ok(());
        }
        let (Some(format), Some(version)) = (&self.format, self.version) else {
            return Ok(());
        };
        self.header_checked = true;
        match check_header(format, version) {
            Ok(()) => Ok(()),
            Err(message) => Err(self.stop_with(message)),
        }
    }

    fn stop_with<D: de::Error>(&mut self, message: String) -> D {
        let e = self.invalid(message);
        self.stop = Some(e);
        D::custom("the read stopped")
    }

    fn take<D: de::Error>(&mut self, m: LearnedManeuver) -> Result<(), D> {
        let at = self.count;
        if let Err(message) = check_maneuver(at, &m) {
            return Err(self.stop_with(message));
        }
        if let Err(e) = (self.each)(at, m) {
            self.stop = Some(ReadError::Stopped(e));
            return Err(D::custom("the read stopped"));
        }
        self.count += 1;
        Ok(())
    }
}

#[derive(Deserialize)]
#[serde(field_identifier, rename_all = "lowercase")]
enum Field {
    Format,
    Version,
    Maneuvers,
    #[serde(other)]
    Other,
}

struct FileVisitor<'s, 'o, E, F> {
    state: &'s mut State<'o, E, F>,
}

impl<'de, E, F: FnMut(usize, LearnedManeuver) -> Result<(), E>> Visitor<'de> for FileVisitor<'_, '_, E, F> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("struct LibraryFile")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let state = self.state;
        let mut maneuvers_seen = false;
        while let Some(key) = map.next_key::<Field>()? {
            match key {
                Field::Format => {
                    if state.format.is_some() {
                        return Err(de::Error::duplicate_field("format"));
                    }
                    state.format = Some(map.next_value()?);
                }
                Field::Version => {
                    if state.version.is_some() {
                        return Err(de::Error::duplicate_field("version"));
                    }
                    state.version = Some(map.next_value_seed(Integer::<u32>::new(state.options))?);
                }
                Field::Maneuvers => {
                    if maneuvers_seen {
                        return Err(de::Error::duplicate_field("maneuvers"));
                    }
                    maneuvers_seen = true;
                    state.check_header()?;
                    map.next_value_seed(Maneuvers { state: &mut *state })?;
                }
                Field::Other => {
                    map.next_value::<IgnoredAny>()?;
                }
            }
        }
        if state.format.is_none() {
            return Err(de::Error::missing_field("format"));
        }
        if state.version.is_none() {
            return Err(de::Error::missing_field("version"));
        }
        if !maneuvers_seen {
            return Err(de::Error::missing_field("maneuvers"));
        }
        state.check_header()
    }

    /// The array form serde's derive also takes: `[format, version, maneuvers]`.
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let state = self.state;
        let expected = &"struct LibraryFile with 3 elements";
        state.format = Some(
            seq.next_element()?
                .ok_or_else(|| de::Error::invalid_length(0, expected))?,
        );
        state.version = Some(
            seq.next_element_seed(Integer::<u32>::new(state.options))?
                .ok_or_else(|| de::Error::invalid_length(1, expected))?,
        );
        state.check_header()?;
        seq.next_element_seed(Maneuvers { state: &mut *state })?
            .ok_or_else(|| de::Error::invalid_length(2, expected))?;
        Ok(())
    }
}

/// The `maneuvers` array, handed on element by element.
struct Maneuvers<'s, 'o, E, F> {
    state: &'s mut State<'o, E, F>,
}

impl<'de, E, F: FnMut(usize, LearnedManeuver) -> Result<(), E>> DeserializeSeed<'de> for Maneuvers<'_, '_, E, F> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de, E, F: FnMut(usize, LearnedManeuver) -> Result<(), E>> Visitor<'de> for Maneuvers<'_, '_, E, F> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a sequence")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let state = self.state;
        loop {
            let element = Element {
                prefetched: &state.prefetched,
                lenient: state.options.whole_float_integers,
            };
            match seq.next_element_seed(element)? {
                Some(m) => state.take(m)?,
                None => return Ok(()),
            }
        }
    }
}

/// One element of the `maneuvers` array: a maneuver parsed ahead (its
/// placeholder is read and dropped) or, past those, the element's own text.
struct Element<'p> {
    prefetched: &'p Prefetched,
    lenient: bool,
}

impl<'de> DeserializeSeed<'de> for Element<'_> {
    type Value = LearnedManeuver;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<LearnedManeuver, D::Error> {
        let ahead = self.prefetched.borrow_mut().pop_front();
        match ahead {
            Some(m) => {
                IgnoredAny::deserialize(d)?;
                Ok(m)
            }
            None if self.lenient => lenient::Maneuver::deserialize(d).map(Into::into),
            None => LearnedManeuver::deserialize(d),
        }
    }
}

/// An unsigned integer field, also as a whole float when the options say so.
struct Integer<T> {
    options: ReadOptions,
    _type: std::marker::PhantomData<T>,
}

impl<T> Integer<T> {
    fn new(options: ReadOptions) -> Self {
        Integer {
            options,
            _type: std::marker::PhantomData,
        }
    }
}

impl<'de, T: TryFrom<u64> + Deserialize<'de>> DeserializeSeed<'de> for Integer<T> {
    type Value = T;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<T, D::Error> {
        if self.options.whole_float_integers {
            d.deserialize_u64(self)
        } else {
            T::deserialize(d)
        }
    }
}

impl<'de, T: TryFrom<u64>> Visitor<'de> for Integer<T> {
    type Value = T;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        // The word serde's own integer visitors use (`u32`, `u64`).
        let name = std::any::type_name::<T>();
        f.write_str(name.rsplit("::").next().unwrap_or(name))
    }

    fn visit_u64<D: de::Error>(self, v: u64) -> Result<T, D> {
        T::try_from(v).map_err(|_| D::invalid_value(Unexpected::Unsigned(v), &self))
    }

    fn visit_i64<D: de::Error>(self, v: i64) -> Result<T, D> {
        u64::try_from(v)
            .ok()
            .and_then(|v| T::try_from(v).ok())
            .ok_or_else(|| D::invalid_value(Unexpected::Signed(v), &self))
    }

    fn visit_f64<D: de::Error>(self, v: f64) -> Result<T, D> {
        // -0.0 stays a float, as the server's rewrite of whole floats keeps it.
        let whole = v.is_finite() && v.fract() == 0.0 && !(v == 0.0 && v.is_sign_negative());
        if whole && (0.0..18_446_744_073_709_551_616.0).contains(&v) {
            return T::try_from(v as u64).map_err(|_| D::invalid_value(Unexpected::Float(v), &self));
        }
        Err(D::invalid_type(Unexpected::Float(v), &self))
    }
}

/// A maneuver whose integers may be whole floats: the same fields and
/// names (so the same messages) as [`LearnedManeuver`].
mod lenient {
    use super::*;

    #[derive(Deserialize)]
    #[serde(rename = "LearnedManeuver")]
    pub(super) struct Maneuver {
        label: String,
        state: ManeuverState,
        nominal_duration_s: f64,
        actions: Vec<Action>,
    }

    #[derive(Deserialize)]
    #[serde(rename = "ActionRecord")]
    struct Action {
        primitive: Primitive,
        q: f64,
        #[serde(deserialize_with = "visits")]
        visits: u64,
    }

    fn visits<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        Integer::<u64>::new(ReadOptions {
            whole_float_integers: true,
        })
        .deserialize(d)
    }

    impl From<Maneuver> for LearnedManeuver {
        fn from(m: Maneuver) -> Self {
            LearnedManeuver {
                label: m.label,
                state: m.state,
                nominal_duration_s: m.nominal_duration_s,
                actions: m
                    .actions
                    .into_iter()
                    .map(|a| ActionRecord {
                        primitive: a.primitive,
                        q: a.q,
                        visits: a.visits,
                    })
                    .collect(),
            }
        }
    }
}

#[cfg(test)]
mod tests;
