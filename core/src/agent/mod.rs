//! The agent (paper IV-C): fly the nominal trajectory with the geometric
//! controller; at each turn the library is confident about (eq 14), hand
//! authority to the best learned primitive; when it ends, hand authority back
//! at the local goal, with the rest of the reference shifted in time.

mod ahead;
mod choice;
mod config;
mod meter;
mod parallel;
mod pilot;
mod rollout;

pub use ahead::{EntryError, Prediction, PreparedTurn, MAX_PREDICTION_S};
pub use config::AgentConfig;
pub use meter::TurnOutcome;
pub use pilot::AgentPilot;
pub use rollout::MAX_ROLLOUT_RECOVERY_S;

use crate::dynamics::State;

/// A predicted entry state at a later turn: (turn index, state).
pub(crate) type TurnEntry = (usize, State);

/// Says a rollout's verdict is no longer wanted (a parallel sibling before
/// it vetoed already), so it may stop.
pub(crate) type Abandoned<'a> = dyn Fn() -> bool + Sync + 'a;
