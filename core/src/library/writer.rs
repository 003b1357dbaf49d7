//! The library file written one maneuver at a time, byte for byte what
//! [`Library::to_json`] gives for the same maneuvers, so a library of any
//! size can be written (synthesised, exported) without holding its text.

use super::{LearnedManeuver, Library, FORMAT, VERSION};
use std::io::{self, Write};

/// Writes `{"format", "version", "maneuvers": [...]}` as serde_json's pretty
/// printer does: each maneuver pretty-printed on its own and indented by the
/// array's depth (the printer's output does not depend on context otherwise).
pub struct LibraryWriter<W: Write> {
    out: W,
    written: usize,
}

/// Indentation of the array's elements: two levels of two spaces.
const ELEMENT_INDENT: &str = "    ";

impl<W: Write> LibraryWriter<W> {
    /// Writes the file's head.
    pub fn new(mut out: W) -> io::Result<Self> {
        write!(
            out,
            "{{\n  \"format\": {},\n  \"version\": {VERSION},\n  \"maneuvers\": [",
            serde_json::to_string(FORMAT).expect("a string serialises")
        )?;
        Ok(Self { out, written: 0 })
    }

    pub fn push(&mut self, m: &LearnedManeuver) -> io::Result<()> {
        let text = serde_json::to_string_pretty(m).map_err(io::Error::other)?;
        self.out.write_all(if self.written == 0 { b"\n" } else { b",\n" })?;
        for (i, line) in text.split('\n').enumerate() {
            if i > 0 {
                self.out.write_all(b"\n")?;
            }
            self.out.write_all(ELEMENT_INDENT.as_bytes())?;
            self.out.write_all(line.as_bytes())?;
        }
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
        for n in [0, 1, 3] {
            let library = Library {
                maneuvers: (0..n).map(|i| maneuver(&format!("m \"{i}\""), i)).collect(),
            };
            let streamed = String::from_utf8(library.write_json(Vec::new()).unwrap()).unwrap();
            assert_eq!(streamed, library.to_json(), "{n} maneuvers");
        }
    }
}
