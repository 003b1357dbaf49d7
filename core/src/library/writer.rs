//! The library file written one maneuver at a time, byte for byte what
//! [`Library::to_json`] gives for the same maneuvers, so a library of any
//! size can be written (synthesised, exported) without holding its text.

use super::{LearnedManeuver, Library, FORMAT, VERSION};
use serde::Serialize;
use std::io::{self, Write};

/// Writes `{"format", "version", "maneuvers": [...]}` as serde_json's pretty
/// printer does: each maneuver printed by `ElementFormatter`, the pretty
/// printer started at the array's depth (its output does not depend on
/// context otherwise), into a reused buffer that goes to `out` in one write
/// (the printer's many small writes cost more through an `io::Write` that
/// does any work per call).
pub struct LibraryWriter<W: Write> {
    out: W,
    written: usize,
    element: Vec<u8>,
}

/// The array's elements' depth, in levels of [`INDENT`].
const ELEMENT_DEPTH: usize = 2;
const INDENT: &[u8] = b"  ";
/// A comma, a line break and the indentation of up to 31 levels: every
/// line break of the printer is one slice of it.
const BREAK: &[u8; 64] = b",\n                                                              ";

/// serde_json's `PrettyFormatter` (two spaces a level), started at a given
/// depth, which that one cannot be: an element printed by it is the
/// whole-file printer's text for that element, without printing it apart
/// and indenting its lines afterwards.
struct ElementFormatter {
    depth: usize,
    has_value: bool,
}

impl ElementFormatter {
    fn newline_and_indent<W: ?Sized + Write>(&self, out: &mut W, first: bool) -> io::Result<()> {
        self.line_break(out, usize::from(first))
    }

    /// `BREAK[from..]` cut at this depth's indentation: from 0 with the
    /// comma, from 1 without.
    fn line_break<W: ?Sized + Write>(&self, out: &mut W, from: usize) -> io::Result<()> {
        let end = 2 + INDENT.len() * self.depth;
        if end <= BREAK.len() {
            return out.write_all(&BREAK[from..end]);
        }
        out.write_all(&BREAK[from..2])?;
        for _ in 0..self.depth {
            out.write_all(INDENT)?;
        }
        Ok(())
    }

    fn open<W: ?Sized + Write>(&mut self, out: &mut W, bracket: &[u8]) -> io::Result<()> {
        self.depth += 1;
        self.has_value = false;
        out.write_all(bracket)
    }

    fn close<W: ?Sized + Write>(&mut self, out: &mut W, bracket: &[u8]) -> io::Result<()> {
        self.depth -= 1;
        if self.has_value {
            self.line_break(out, 1)?;
        }
        out.write_all(bracket)
    }
}

impl serde_json::ser::Formatter for ElementFormatter {
    fn begin_array<W: ?Sized + Write>(&mut self, out: &mut W) -> io::Result<()> {
        self.open(out, b"[")
    }

    fn end_array<W: ?Sized + Write>(&mut self, out: &mut W) -> io::Result<()> {
        self.close(out, b"]")
    }

    fn begin_array_value<W: ?Sized + Write>(&mut self, out: &mut W, first: bool) -> io::Result<()> {
        self.newline_and_indent(out, first)
    }

    fn end_array_value<W: ?Sized + Write>(&mut self, _out: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }

    fn begin_object<W: ?Sized + Write>(&mut self, out: &mut W) -> io::Result<()> {
        self.open(out, b"{")
    }

    fn end_object<W: ?Sized + Write>(&mut self, out: &mut W) -> io::Result<()> {
        self.close(out, b"}")
    }

    fn begin_object_key<W: ?Sized + Write>(&mut self, out: &mut W, first: bool) -> io::Result<()> {
        self.newline_and_indent(out, first)
    }

    fn begin_object_value<W: ?Sized + Write>(&mut self, out: &mut W) -> io::Result<()> {
        out.write_all(b": ")
    }

    fn end_object_value<W: ?Sized + Write>(&mut self, _out: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }
}

impl<W: Write> LibraryWriter<W> {
    /// Writes the file's head.
    pub fn new(mut out: W) -> io::Result<Self> {
        write!(
            out,
            "{{\n  \"format\": {},\n  \"version\": {VERSION},\n  \"maneuvers\": [",
            serde_json::to_string(FORMAT).expect("a string serialises")
        )?;
        Ok(Self {
            out,
            written: 0,
            element: Vec::new(),
        })
    }

    pub fn push(&mut self, m: &LearnedManeuver) -> io::Result<()> {
        let formatter = ElementFormatter {
            depth: ELEMENT_DEPTH,
            has_value: false,
        };
        self.element.clear();
        formatter.newline_and_indent(&mut self.element, self.written == 0)?;
        m.serialize(&mut serde_json::Serializer::with_formatter(
            &mut self.element,
            formatter,
        ))
        .map_err(io::Error::other)?;
        self.out.write_all(&self.element)?;
        self.written += 1;
        Ok(())
    }

    /// How many maneuvers have been written.
    pub fn count(&self) -> usize {
        self.written
    }

    /// Writes the file's tail and hands back the writer.
    pub fn finish(mut self) -> io::Result<W> {
        if self.written > 0 {
            self.out.write_all(b"\n  ")?;
        }
        self.out.write_all(b"]\n}\n")?;
        self.out.flush()?;
        Ok(self.out)
    }
}

impl Library {
    /// The file of these maneuvers into `out`, as [`Library::to_json`] would give it.
    pub fn write_json<W: Write>(&self, out: W) -> io::Result<W> {
        let mut w = LibraryWriter::new(out)?;
        for m in &self.maneuvers {
            w.push(m)?;
        }
        w.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::library::ActionRecord;
    use crate::maneuver::ManeuverState;
    use crate::primitive::{Primitive, Profile};
    use nalgebra::Vector3;

    fn maneuver(label: &str, actions: usize) -> LearnedManeuver {
        let p = Primitive {
            duration_s: 0.75,
            roll_rad: Profile(vec![0.1, -0.25, 1e-17]),
            pitch_rad: Profile(vec![-0.0, 0.5]),
            yaw_rate_radps: Profile(vec![0.0, 1.5, -2.0]),
        };
        LearnedManeuver {
            label: label.into(),
            state: ManeuverState {
                entry_speed_mps: 2.5,
                shape_m: [
                    Vector3::zeros(),
                    Vector3::new(0.5, 0.0, 0.0),
                    Vector3::new(1.0, 0.2, -0.0),
                    Vector3::new(1.2, 0.7, 0.0),
                    Vector3::new(1.2, 1.2, 0.1),
                ],
            },
            nominal_duration_s: 1.1,
            actions: (0..actions)
                .map(|i| ActionRecord {
                    primitive: p.clone(),
                    q: -2.5 + i as f64,
                    visits: 3 + i as u64,
                })
                .collect(),
        }
    }

    #[test]
    fn streamed_files_are_byte_identical_to_to_json() {
        for n in [0, 1, 2, 3] {
            let library = Library {
                // Escapes (a newline, a tab, a quote) and non-ASCII in the
                // labels, none or several actions: the printer's indentation
                // must match the whole-file printer's everywhere.
                maneuvers: (0..n).map(|i| maneuver(&format!("m \"{i}\"\n\tvirage é"), i)).collect(),
            };
            let streamed = String::from_utf8(library.write_json(Vec::new()).unwrap()).unwrap();
            assert_eq!(streamed, library.to_json(), "{n} maneuvers");
        }
    }

    #[test]
    fn the_printer_is_serde_jsons_at_any_depth() {
        // Nested past what one slice of `BREAK` indents, and with objects.
        let mut value = serde_json::json!([1.5, {"a": [], "b": {}}]);
        for depth in 0..40 {
            value = serde_json::json!([value, {"k": depth}]);
        }
        let mut printed = Vec::new();
        let formatter = ElementFormatter {
            depth: 0,
            has_value: false,
        };
        value
            .serialize(&mut serde_json::Serializer::with_formatter(&mut printed, formatter))
            .unwrap();
        assert_eq!(
            String::from_utf8(printed).unwrap(),
            serde_json::to_string_pretty(&value).unwrap()
        );
    }
}
