//! Finding the baseline's limit (paper V-B): the fastest speed scale at which
//! the geometric controller still completes the course without a crash.

use super::disturbance::DisturbanceLevel;
use super::flight::{fly, FlightOptions};
use super::pilot::BaselinePilot;
use super::setup::{Mission, MissionError};
use serde::Serialize;

#[derive(Debug, Clone, PartialEq)]
pub struct LimitSearch {
    /// First scale tried; it must succeed.
    pub start_scale: f64,
    /// Scan factor: scales grow geometrically by it until a flight fails.
    pub growth: f64,
    /// Bisection steps between the last success and the first failure.
    pub bisections: usize,
    /// Stop scanning here even if the baseline still succeeds.
    pub max_scale: f64,
    /// A scale succeeds only if every one of these flights does. A limit that
    /// one gust or a few millimetres of sensor noise breaks is not one to
    /// compare against.
    pub scenarios: Vec<Scenario>,
}

/// One flight of the limit search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scenario {
    /// Disturbance seed; `None` is the nominal flight.
    pub seed: Option<u64>,
    /// The airframe's true mass, pinned (see [`FlightOptions::mass_scale`]).
    pub mass_scale: Option<f64>,
}

impl Scenario {
    pub fn options(&self, base: &FlightOptions) -> FlightOptions {
        FlightOptions {
            seed: self.seed,
            mass_scale: self.mass_scale,
            ..base.clone()
        }
    }
}

impl std::fmt::Display for Scenario {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.seed {
            Some(s) => write!(f, "seed {s}")?,
            None => write!(f, "nominal")?,
        }
        if let Some(k) = self.mass_scale {
            write!(f, ", mass {:+.0}%", (k - 1.0) * 100.0)?;
        }
        Ok(())
    }
}

/// The default scenarios: the nominal flight, seeds 1–5, and the two corners
/// of the disturbance model's mass error (±`mass_fraction`), the heavy one
/// with three seeds' gusts and noise. Seeds 1–5 alone left the limit where
/// 9% (maze) and 12% (racing) of other seeds crashed — every one of them a
/// seed that drew a mass 4–5% heavy; the corners are what a random handful
/// of seeds misses.
pub fn default_scenarios(level: &DisturbanceLevel) -> Vec<Scenario> {
    let plain = |seed| Scenario { seed, mass_scale: None };
    let heavy = Some(1.0 + level.mass_fraction);
    let light = Some(1.0 - level.mass_fraction);
    let mut out: Vec<Scenario> = std::iter::once(None).chain((1..=5).map(Some)).map(plain).collect();
    out.extend((1..=3).map(|s| Scenario {
        seed: Some(s),
        mass_scale: heavy,
    }));
    out.push(Scenario {
        seed: Some(1),
        mass_scale: light,
    });
    out
}

impl Default for LimitSearch {
    fn default() -> Self {
        Self {
            start_scale: 0.5,
            growth: 1.1,
            bisections: 7,
            max_scale: 20.0,
            scenarios: default_scenarios(&DisturbanceLevel::default()),
        }
    }
}

impl LimitSearch {
    /// What a scale must survive, in words (for the course file and RESULTS).
    pub fn describe(&self) -> String {
        let list: Vec<String> = self.scenarios.iter().map(|s| s.to_string()).collect();
        list.join("; ")
    }

    /// `Err` names the first scenario in which the baseline does not
    /// complete `mission` without a crash; `Ok` carries the nominal flight's
    /// navigation time.
    pub fn check(&self, mission: &Mission, options: &FlightOptions) -> Result<Option<f64>, String> {
        let mut nominal = None;
        for scenario in &self.scenarios {
            let (report, _) = fly(mission, &mut BaselinePilot::new(mission), &scenario.options(options));
            if scenario.seed.is_none() && scenario.mass_scale.is_none() {
                nominal = report.navigation_time_s;
            }
            if !report.succeeded() {
                let why = report
                    .crash_reason
                    .clone()
                    .unwrap_or_else(|| "did not reach the goal".into());
                return Err(format!("{scenario}: {why}"));
            }
        }
        Ok(nominal)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trial {
    pub speed_scale: f64,
    pub succeeded: bool,
    pub navigation_time_s: Option<f64>,
    pub crash_reason: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LimitSearchResult {
    /// The fastest scale that succeeded, rounded down to 3 decimals.
    pub speed_scale: f64,
    /// The slowest scale that failed.
    pub first_failure_scale: f64,
    pub trials: Vec<Trial>,
}

#[derive(Debug, thiserror::Error)]
pub enum LimitError {
    #[error(transparent)]
    Mission(#[from] MissionError),
    #[error("the baseline does not complete the course even at speed scale {0}: {1}")]
    NeverSucceeds(f64, String),
}

impl Mission {
    /// The same mission flown at another speed scale. Minimum snap is
    /// invariant under uniform time scaling, so only time is rescaled.
    pub fn at_speed_scale(&self, speed_scale: f64) -> Result<Mission, MissionError> {
        if !(speed_scale.is_finite() && speed_scale > 0.0) {
            return Err(MissionError::SpeedScale(speed_scale));
        }
        let mut plan = self.plan.clone();
        plan.trajectory = self
            .plan
            .trajectory
            .time_scaled(speed_scale / self.speed_scale)
            .map_err(MissionError::Plan)?;
        let path = super::path::NominalPath::from_trajectory(&plan.trajectory);
        let turns = super::turns::find_turns(
            &path,
            plan.trajectory.waypoints(),
            plan.trajectory.knot_times(),
            &self.turn_rules,
        );
        Ok(Mission {
            plan,
            path,
            turns,
            speed_scale,
            ..self.clone()
        })
    }
}

/// Scan upward geometrically until the baseline fails, then bisect.
pub fn find_speed_limit(
    mission: &Mission,
    search: &LimitSearch,
    options: &FlightOptions,
) -> Result<LimitSearchResult, LimitError> {
    let mut trials = Vec::new();
    let attempt = |scale: f64, trials: &mut Vec<Trial>| -> Result<bool, MissionError> {
        let m = mission.at_speed_scale(scale)?;
        let outcome = search.check(&m, options);
        trials.push(Trial {
            speed_scale: scale,
            succeeded: outcome.is_ok(),
            navigation_time_s: outcome.as_ref().ok().copied().flatten(),
            crash_reason: outcome.as_ref().err().cloned(),
        });
        Ok(outcome.is_ok())
    };
    let mut lo = search.start_scale;
    if !attempt(lo, &mut trials)? {
        let why = trials[0]
            .crash_reason
            .clone()
            .unwrap_or_else(|| "did not reach the goal".into());
        return Err(LimitError::NeverSucceeds(lo, why));
    }
    let mut hi = lo * search.growth;
    while attempt(hi, &mut trials)? {
        lo = hi;
        hi *= search.growth;
        if hi > search.max_scale {
            return Ok(LimitSearchResult {
                speed_scale: lo,
                first_failure_scale: f64::INFINITY,
                trials,
            });
        }
    }
    for _ in 0..search.bisections {
        let mid = 0.5 * (lo + hi);
        if attempt(mid, &mut trials)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let rounded = (lo * 1000.0).floor() / 1000.0;
    // Rounding down must not land on a failing scale of a non-monotone boundary.
    let speed_scale = if rounded != lo && !attempt(rounded, &mut trials)? {
        lo
    } else {
        rounded
    };
    Ok(LimitSearchResult {
        speed_scale,
        first_failure_scale: hi,
        trials,
    })
}
