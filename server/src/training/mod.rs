//! Training workers: a bounded number of async tasks that claim jobs from
//! the store's queue and run `core::learning` for them on threads of their
//! own at a lower priority (never on the async runtime, nor on the blocking
//! pool lookups use) and paced while vehicles ask (`duty`), one maneuver at
//! a time, each result written with the job's progress in one transaction.

pub mod duty;
mod low_priority;
mod set;
mod worker;

pub use worker::{spawn_workers, WorkerConfig, Workers};
