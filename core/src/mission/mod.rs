//! Flying a whole course with one controller and measuring what the paper
//! measures: navigation time, per-turn time, deviation from the nominal path,
//! max speed and crashes — the same numbers for every controller.

mod crash;
mod disturbance;
mod flight;
mod limit;
mod maneuvers;
mod path;
mod pilot;
mod report;
mod setup;
mod trace;
mod turns;

pub use crash::{check_crash, check_crash_with_margin};
pub use disturbance::{Disturbance, DisturbanceLevel};
pub use flight::{fly, Flight, FlightOptions};
pub use limit::{default_scenarios, find_speed_limit, LimitSearch, LimitSearchResult, Scenario};
pub use path::{NominalPath, PathTracker, PATH_SPACING_M};
pub use pilot::{Authority, BaselinePilot, Command, Pilot};
pub use report::{CrashReason, FlightReport, TurnReport};
pub use setup::{Mission, MissionConfig, MissionError};
pub use trace::TraceRow;
pub use turns::{find_turns, Turn, TurnRules};
