//! The record of one switch decision (eq 14): whether the library was
//! confident at a turn, with what, and why the agent kept the geometric
//! controller if it did. Beneath `mission`, which reports it per turn, and
//! `library`, which makes it.

use crate::maneuver::StateDistance;
use crate::primitive::Primitive;
use serde::{Deserialize, Serialize};

/// Why the switch decided as it did for one state (eq 14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// ξ: an ε-close state with a positive-Q action exists.
    pub confident: bool,
    /// The stored maneuver used (or the nearest one, when not confident).
    pub maneuver_index: Option<usize>,
    pub maneuver_label: Option<String>,
    pub distance: Option<StateDistance>,
    pub q: Option<f64>,
    pub visits: Option<u64>,
    pub primitive: Option<Primitive>,
    /// The primitive's id in the service's store, when it came from one: an
    /// outcome flown with it is reported against this id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub primitive_id: Option<i64>,
    /// Set when the switch was confident but the agent kept the geometric
    /// controller anyway, and why (see `agent`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub veto: Option<String>,
}

impl Decision {
    /// No stored state qualifies, and none is named.
    pub fn not_confident() -> Decision {
        Decision {
            confident: false,
            maneuver_index: None,
            maneuver_label: None,
            distance: None,
            q: None,
            visits: None,
            primitive: None,
            primitive_id: None,
            veto: None,
        }
    }
}
