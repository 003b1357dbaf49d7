//! Incremental RL over one maneuver (paper IV-B, V-A): ε-greedy between the
//! best explored action and a fresh sample, each episode's reward folded into
//! that action's Q by eq (7), Q ← Q + (R − Q)/n.

use super::episode::{run_episode, EpisodeConfig};
use super::refine::refined_priors;
use super::reward::RewardSpec;
use super::sampler::{fresh_action, SamplerConfig};
use crate::dynamics::Quadrotor;
use crate::library::{ActionRecord, LearnedManeuver};
use crate::maneuver::Maneuver;
use crate::mission::{Disturbance, DisturbanceLevel};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

/// Asked before each episode whether learning goes on. It may block: a
/// caller that shares the CPU with other work paces learning here.
pub trait EpisodeGate {
    fn proceed(&self) -> bool;
}

/// A stop flag: learning goes on until it is set.
impl EpisodeGate for AtomicBool {
    fn proceed(&self) -> bool {
        !self.load(Ordering::Relaxed)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearningConfig {
    /// Episodes per maneuver (paper V-A: 200).
    pub iterations: usize,
    /// Probability of a fresh sample instead of the best explored action.
    pub epsilon: f64,
    /// Seeded disturbances for every episode, so that eq (7)'s running mean
    /// averages over conditions and the chosen primitive is robust; `None`
    /// makes every episode of an action identical.
    pub disturbance: Option<DisturbanceLevel>,
    pub reward: RewardSpec,
    pub episode: EpisodeConfig,
    pub sampler: SamplerConfig,
}

impl Default for LearningConfig {
    fn default() -> Self {
        Self {
            iterations: 200,
            epsilon: 0.4,
            // The flights' own disturbances: mass, air currents, estimate
            // noise and a 2 cm entry jitter.
            disturbance: Some(DisturbanceLevel::default()),
            reward: RewardSpec::default(),
            episode: EpisodeConfig::default(),
            sampler: SamplerConfig::default(),
        }
    }
}

/// Learn one maneuver from scratch; the same seed gives the same result.
pub fn learn_maneuver(
    quad: &Quadrotor,
    maneuver: &Maneuver,
    label: &str,
    config: &LearningConfig,
    seed: u64,
) -> LearnedManeuver {
    learn_maneuver_until(quad, maneuver, label, config, seed, &AtomicBool::new(false))
        .expect("learning that is never stopped finishes")
}

/// `learn_maneuver`, giving up between episodes once `gate` says so (a
/// canceled job): `None` then, since a partly learned maneuver is not the
/// seed's result.
pub fn learn_maneuver_until(
    quad: &Quadrotor,
    maneuver: &Maneuver,
    label: &str,
    config: &LearningConfig,
    seed: u64,
    gate: &(impl EpisodeGate + ?Sized),
) -> Option<LearnedManeuver> {
    let mut learned = LearnedManeuver {
        label: label.to_string(),
        state: maneuver.state.clone(),
        nominal_duration_s: maneuver.nominal_duration_s,
        actions: Vec::new(),
    };
    continue_learning_until(quad, maneuver, &mut learned, config, seed, gate).then_some(learned)
}

/// More episodes on an already learned maneuver (incremental: Q values and
/// visit counts carry on).
pub fn continue_learning(
    quad: &Quadrotor,
    maneuver: &Maneuver,
    learned: &mut LearnedManeuver,
    config: &LearningConfig,
    seed: u64,
) {
    continue_learning_until(quad, maneuver, learned, config, seed, &AtomicBool::new(false));
}

/// `continue_learning` that asks `gate` before each episode; returns
/// whether every iteration ran.
pub fn continue_learning_until(
    quad: &Quadrotor,
    maneuver: &Maneuver,
    learned: &mut LearnedManeuver,
    config: &LearningConfig,
    seed: u64,
    gate: &(impl EpisodeGate + ?Sized),
) -> bool {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Until some action earns a positive Q, exploration climbs from the action
    // that came closest (smallest σ + δ): −100 says an action failed, not how
    // badly, and a blind search of ten control values rarely lands inside
    // 0.1 m. This guides sampling only; Q stays eq (7)'s running mean.
    let mut closest: Option<(usize, f64)> = None;
    // The refined ladder is proposed first, gentlest first; then the sampler.
    let mut ladder = refined_priors(quad, maneuver, &config.sampler, &config.episode);
    // Learning more on a maneuver does not propose what it already explored.
    ladder.retain(|p| !learned.actions.iter().any(|a| &a.primitive == p));
    ladder.reverse();
    for _ in 0..config.iterations {
        if !gate.proceed() {
            return false;
        }
        let best = learned.best();
        let explore = best.is_none() || rng.random::<f64>() < config.epsilon;
        let index = if explore {
            let base = best
                .filter(|b| learned.actions[*b].q > 0.0)
                .or(closest.map(|(i, _)| i))
                .map(|b| learned.actions[b].primitive.clone());
            let primitive = match ladder.pop() {
                Some(refined) => refined,
                None => fresh_action(maneuver, base.as_ref(), &config.sampler, &mut rng),
            };
            learned.actions.push(ActionRecord {
                primitive,
                q: 0.0,
                visits: 0,
            });
            learned.actions.len() - 1
        } else {
            best.expect("exploitation needs an explored action")
        };
        let episode_seed = rng.next_u64();
        let mut disturbance = config.disturbance.map(|level| Disturbance::new(episode_seed, level));
        let measure = run_episode(
            quad,
            maneuver,
            &learned.actions[index].primitive,
            disturbance.as_mut(),
            &config.episode,
        );
        learned.actions[index].update(config.reward.reward(&measure).total);
        let miss = measure.mean_deviation_m + measure.goal_deviation_m;
        if !measure.crashed && miss.is_finite() && closest.is_none_or(|(_, m)| miss < m) {
            closest = Some((index, miss));
        }
    }
    true
}
