//! The library of learned maneuvers: their states with the explored actions,
//! Q values and visit counts — in memory, and as one portable file.
//!
//! File format (`*.swooplib.json`, UTF-8 JSON, documented in the README):
//!
//! ```text
//! { "format": "swoop-library", "version": 1,
//!   "maneuvers": [ { "label": "...",
//!                    "state": { "entry_speed_mps": u, "shape_m": [[x,y,z] × 5] },
//!                    "nominal_duration_s": T,
//!                    "actions": [ { "primitive": { "duration_s": T,
//!                                                  "roll_rad": [c0, c1(, c2)],
//!                                                  "pitch_rad": [...],
//!                                                  "yaw_rate_radps": [...] },
//!                                   "q": Q, "visits": n } ] } ] }
//! ```
//!
//! Maneuvers and actions keep their order, and numbers are written with the
//! shortest representation that round-trips, so the same training gives a
//! byte-identical file.

use crate::decision::Decision;
use crate::maneuver::{ManeuverState, StateDistance, DEFAULT_CLOSURE_SAMPLES};
use serde::{Deserialize, Serialize};
use std::path::Path;

mod learned;
mod reader;
mod writer;
pub use learned::{ActionRecord, LearnedManeuver};
pub use reader::{read_maneuvers, ReadError, ReadOptions};
pub use writer::LibraryWriter;

pub const FORMAT: &str = "swoop-library";
pub const VERSION: u32 = 1;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Library {
    pub maneuvers: Vec<LearnedManeuver>,
}

#[derive(Serialize, Deserialize)]
struct LibraryFile {
    format: String,
    version: u32,
    maneuvers: Vec<LearnedManeuver>,
}

#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    #[error("cannot read library {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("cannot write library {path}: {source}")]
    Write { path: String, source: std::io::Error },
    #[error("malformed library {origin}: {message}")]
    Malformed { origin: String, message: String },
    #[error("invalid library {origin}: {message}")]
    Invalid { origin: String, message: String },
}

/// ε of eq (17), and how the switch picks among ε-close states.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Closure {
    /// ε_u: largest entry-speed difference (m/s).
    pub epsilon_u_mps: f64,
    /// ε_λ: largest mean distance between the shape curves (m).
    pub epsilon_lambda_m: f64,
    /// n of eq (16).
    pub samples: usize,
    /// Take authority only with a primitive shorter than the maneuver's
    /// nominal duration: the switch exists to fly turns *swiftly*; a
    /// positive-Q primitive slower than the default controller would only
    /// cost time.
    pub require_speedup: bool,
}

impl Default for Closure {
    fn default() -> Self {
        Self {
            epsilon_u_mps: 0.3,
            epsilon_lambda_m: 0.05,
            samples: DEFAULT_CLOSURE_SAMPLES,
            require_speedup: true,
        }
    }
}

/// What the agent asks for at a turn; implemented by the in-memory library
/// here and, in the service, by the server's index and its remote client.
pub trait PrimitiveSource: Sync {
    fn decide(&self, state: &ManeuverState, closure: &Closure) -> Decision;

    /// The switch's choice followed by the next-best candidates (distinct
    /// ε-close positive-Q actions, by falling Q), at most `limit` in all but
    /// never empty: what the agent falls back on when its safety rollout
    /// vetoes the best one. The first entry is always
    /// [`PrimitiveSource::decide`]'s answer; a source that cannot rank
    /// answers with that alone.
    fn decide_ranked(&self, state: &ManeuverState, closure: &Closure, limit: usize) -> Vec<Decision> {
        let _ = limit;
        vec![self.decide(state, closure)]
    }
}

impl Library {
    pub fn primitive_count(&self) -> usize {
        self.maneuvers.iter().map(|m| m.actions.len()).sum()
    }

    pub fn to_json(&self) -> String {
        let file = LibraryFile {
            format: FORMAT.into(),
            version: VERSION,
            maneuvers: self.maneuvers.clone(),
        };
        serde_json::to_string_pretty(&file).expect("a library always serialises") + "\n"
    }

    pub fn from_json(text: &str, origin: &str) -> Result<Self, LibraryError> {
        let file: LibraryFile = serde_json::from_str(text).map_err(|e| LibraryError::Malformed {
            origin: origin.into(),
            message: e.to_string(),
        })?;
        let invalid = |message: String| LibraryError::Invalid {
            origin: origin.into(),
            message,
        };
        check_header(&file.format, file.version).map_err(invalid)?;
        for (i, m) in file.maneuvers.iter().enumerate() {
            check_maneuver(i, m).map_err(invalid)?;
        }
        Ok(Library {
            maneuvers: file.maneuvers,
        })
    }

    pub fn load(path: &Path) -> Result<Self, LibraryError> {
        let text = std::fs::read_to_string(path).map_err(|source| LibraryError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_json(&text, &path.display().to_string())
    }

    pub fn save(&self, path: &Path) -> Result<(), LibraryError> {
        std::fs::write(path, self.to_json()).map_err(|source| LibraryError::Write {
            path: path.display().to_string(),
            source,
        })
    }
}

/// The file's format and version are ones this build reads; the message otherwise.
fn check_header(format: &str, version: u32) -> Result<(), String> {
    if format != FORMAT {
        return Err(format!("field `format` must be \"{FORMAT}\", got \"{format}\""));
    }
    if version != VERSION {
        return Err(format!(
            "field `version`: this build reads version {VERSION}, got {version}"
        ));
    }
    Ok(())
}

/// The file's maneuver at position `i` holds only what a library may: a
/// finite state, valid primitives, finite Q values; the message otherwise.
fn check_maneuver(i: usize, m: &LearnedManeuver) -> Result<(), String> {
    if !m.state.is_finite() {
        return Err(format!("maneuvers[{i}].state must be finite"));
    }
    for (j, a) in m.actions.iter().enumerate() {
        a.primitive
            .validate()
            .map_err(|e| format!("maneuvers[{i}].actions[{j}]: {e}"))?;
        if !a.q.is_finite() {
            return Err(format!("maneuvers[{i}].actions[{j}].q must be finite"));
        }
    }
    Ok(())
}

/// A stored action (maneuver position, action position) and its state's distance.
type Candidate = (usize, usize, StateDistance);
/// A stored maneuver's position and its state's distance.
type Nearest = (usize, StateDistance);

impl Library {
    /// The switch's pick (eq 14) among the ε-close positive-Q (and swift,
    /// when the closure asks) actions not in `taken`: scanned in storage
    /// order, an action replaces the best only when strictly better (higher
    /// Q, or equal Q and a closer state) — the service's index resolves every
    /// tie, and an odd value such as a NaN Q, the same way.
    fn pick(
        &self,
        state: &ManeuverState,
        closure: &Closure,
        taken: &[(usize, usize)],
    ) -> (Option<Candidate>, Option<Nearest>) {
        let mut best: Option<Candidate> = None;
        let mut nearest: Option<Nearest> = None;
        for (i, m) in self.maneuvers.iter().enumerate() {
            let d = state.distance(&m.state, closure.samples);
            if nearest.is_none_or(|(_, n)| d.dlambda_m < n.dlambda_m) {
                nearest = Some((i, d));
            }
            if d.du_mps > closure.epsilon_u_mps || d.dlambda_m > closure.epsilon_lambda_m {
                continue;
            }
            for (j, a) in m.actions.iter().enumerate() {
                let swift = !closure.require_speedup || a.primitive.duration_s < m.nominal_duration_s;
                if a.q <= 0.0 || !swift || taken.contains(&(i, j)) {
                    continue;
                }
                let better = match best {
                    None => true,
                    Some((bi, bj, bd)) => {
                        let bq = self.maneuvers[bi].actions[bj].q;
                        a.q > bq || (a.q == bq && d.dlambda_m < bd.dlambda_m)
                    }
                };
                if better {
                    best = Some((i, j, d));
                }
            }
        }
        (best, nearest)
    }

    fn confident_decision(&self, (i, j, d): Candidate) -> Decision {
        let m = &self.maneuvers[i];
        let a = &m.actions[j];
        Decision {
            confident: true,
            maneuver_index: Some(i),
            maneuver_label: Some(m.label.clone()),
            distance: Some(d),
            q: Some(a.q),
            visits: Some(a.visits),
            primitive: Some(a.primitive.clone()),
            primitive_id: None,
            veto: None,
        }
    }
}

impl PrimitiveSource for Library {
    /// Brute force over every stored state: the definition the service's
    /// index must reproduce. Among ε-close states, the positive-Q action with
    /// the highest Q wins (ties: the closer state, then the earlier one).
    fn decide(&self, state: &ManeuverState, closure: &Closure) -> Decision {
        self.decide_ranked(state, closure, 1).remove(0)
    }

    /// The choice, then the choice among what is left, and so on.
    fn decide_ranked(&self, state: &ManeuverState, closure: &Closure, limit: usize) -> Vec<Decision> {
        let (first, nearest) = self.pick(state, closure, &[]);
        let Some(first) = first else {
            return vec![Decision {
                confident: false,
                maneuver_index: nearest.map(|(i, _)| i),
                maneuver_label: nearest.map(|(i, _)| self.maneuvers[i].label.clone()),
                distance: nearest.map(|(_, d)| d),
                q: None,
                visits: None,
                primitive: None,
                primitive_id: None,
                veto: None,
            }];
        };
        let mut taken = vec![(first.0, first.1)];
        let mut ranked = vec![self.confident_decision(first)];
        while ranked.len() < limit {
            let Some(next) = self.pick(state, closure, &taken).0 else {
                break;
            };
            taken.push((next.0, next.1));
            ranked.push(self.confident_decision(next));
        }
        ranked
    }
}
