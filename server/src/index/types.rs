//! The index's public data: what goes in (maneuvers with their actions, as
//! the store keeps them, with store ids) and what a lookup answers.

use swoop_core::library::LearnedManeuver;
use swoop_core::maneuver::{ManeuverState, StateDistance};
use swoop_core::primitive::{Primitive, Profile};

/// One stored action (primitive) as the index sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexedAction {
    /// The store's id of this action; `update_action` finds it by this id.
    pub primitive_id: i64,
    pub primitive: Primitive,
    /// Running mean of the rewards (eq 7).
    pub q: f64,
    pub visits: u64,
}

impl IndexedAction {
    /// An action as the index reads it: its primitive's duration without the
    /// profiles (answers name the primitive by id; the store holds it).
    pub fn without_profiles(primitive_id: i64, duration_s: f64, q: f64, visits: u64) -> Self {
        IndexedAction {
            primitive_id,
            primitive: Primitive {
                duration_s,
                roll_rad: Profile(Vec::new()),
                pitch_rad: Profile(Vec::new()),
                yaw_rate_radps: Profile(Vec::new()),
            },
            q,
            visits,
        }
    }
}

/// One stored maneuver (state) with its actions, in store order (actions by ordinal).
#[derive(Debug, Clone, PartialEq)]
pub struct IndexedManeuver {
    /// The store's id; the index orders maneuvers by it, as core's library orders them by position.
    pub id: i64,
    pub label: String,
    pub state: ManeuverState,
    /// Nominal duration of the maneuver, for `Closure::require_speedup`.
    pub nominal_duration_s: f64,
    pub actions: Vec<IndexedAction>,
}

impl IndexedManeuver {
    /// Only what the index reads: the label and the primitives' profiles
    /// dropped (answers name them by id and the store holds them), so a
    /// large batch waiting to be indexed costs a fraction of its file.
    pub fn without_details(self) -> Self {
        IndexedManeuver {
            label: String::new(),
            actions: self
                .actions
                .into_iter()
                .map(|a| IndexedAction::without_profiles(a.primitive_id, a.primitive.duration_s, a.q, a.visits))
                .collect(),
            ..self
        }
    }

    /// A learned maneuver (as a library file holds it) under store ids: the
    /// maneuver's `id` and one of `primitive_ids` per action, in order.
    pub fn from_learned(id: i64, mut primitive_ids: impl Iterator<Item = i64>, m: LearnedManeuver) -> Self {
        IndexedManeuver {
            id,
            label: m.label,
            state: m.state,
            nominal_duration_s: m.nominal_duration_s,
            actions: m
                .actions
                .into_iter()
                .map(|a| IndexedAction {
                    primitive_id: primitive_ids.next().expect("an id for every action"),
                    primitive: a.primitive,
                    q: a.q,
                    visits: a.visits,
                })
                .collect(),
        }
    }
}

/// The answer to a lookup: same content as core's `Decision`, with store ids.
/// Serialised as is in REST answers. The index itself leaves
/// `maneuver_label` and `primitive` empty (it does not hold them); the
/// application fills them from the store by id before answering.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
#[schema(as = LookupResponse)]
pub struct Lookup {
    /// ξ: an ε-close state with a qualifying positive-Q action exists.
    pub confident: bool,
    /// The chosen maneuver, or the nearest one (by shape distance) when not
    /// confident; null when the library is empty.
    pub maneuver_id: Option<i64>,
    pub maneuver_label: Option<String>,
    /// Distance from the query to that maneuver's state.
    #[schema(value_type = Option<crate::rest::schema::StateDistance>)]
    pub distance: Option<StateDistance>,
    /// The chosen primitive; null when not confident.
    pub primitive_id: Option<i64>,
    #[schema(value_type = Option<crate::rest::schema::Primitive>)]
    pub primitive: Option<Primitive>,
    /// The chosen primitive's Q; null when not confident.
    pub q: Option<f64>,
    pub visits: Option<u64>,
    /// The next-best confident choices, best first, when asked for: what a
    /// pilot falls back on when its own safety check vetoes the choice.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    #[schema(no_recursion)]
    pub alternatives: Vec<Lookup>,
}

impl Lookup {
    /// The answer of an empty index: not confident, nothing nearest.
    pub(crate) fn nothing() -> Self {
        Self {
            confident: false,
            maneuver_id: None,
            maneuver_label: None,
            distance: None,
            primitive_id: None,
            primitive: None,
            q: None,
            visits: None,
            alternatives: Vec::new(),
        }
    }
}
