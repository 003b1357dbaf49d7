//! Offline learning of motion primitives (paper IV-B, V-A): episodes in an
//! obstacle-free world, the reward of eqs (10)–(13), the incremental update
//! of eq (7) under ε-greedy exploration.

mod batch;
mod catalog;
mod course;
mod episode;
mod guide;
mod refine;
mod reward;
mod sampler;
mod trainer;

pub use batch::{maneuver_seed, train_all};
pub use catalog::{course_turns, standard_catalog, synthetic_turn};
pub use course::{pass_agent, pass_seed, states_met, train_course};
pub use episode::{attitude_for, entry_state, run_episode, EpisodeConfig};
pub use refine::{refine_prior, refined_priors, RefineConfig};
pub use reward::{Bounds, EpisodeMeasure, Reward, RewardSpec, BEST, PUNISHMENT};
pub use sampler::{flatness_prior, flatness_profiles, fresh_action, perturb, SamplerConfig};
pub use trainer::{
    continue_learning, continue_learning_until, learn_maneuver, learn_maneuver_until, EpisodeGate, LearningConfig,
};
