//! Synthetic libraries: many learned states drawn around a set of turn
//! families, to measure and test the switch's index at the sizes and
//! densities a fleet's library reaches (issue "Scale"). Deterministic for a
//! seed; the Q values and actions are random, not learned.

use crate::course::{Course, BUILTIN};
use crate::learning::{course_turns, standard_catalog, BEST, PUNISHMENT};
use crate::library::{ActionRecord, Closure, LearnedManeuver};
use crate::maneuver::{Maneuver, ManeuverState, SHAPE_POINTS};
use crate::mission::{Mission, MissionConfig};
use crate::primitive::{Primitive, Profile, MAX_TILT_RAD, MAX_YAW_RATE_RADPS};
use crate::vehicle::Vehicle;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How the states are spread over the state space.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Distribution {
    /// Thousands of states within a few ε of each of (up to) 32 families:
    /// what course training, fleet outcomes and many vehicles meeting the
    /// same turns produce. The hard case for a lookup that visits every
    /// ε-close state.
    Clustered,
    /// Around every family, loosely (entry speed within ±1.5 m/s, shape
    /// points within ±0.5 m): a catalog grown by training.
    Catalog,
    /// Evenly over the box the families span, every coordinate on its own:
    /// the hard case for trees.
    Uniform,
}

impl Distribution {
    pub const ALL: [Distribution; 3] = [Distribution::Clustered, Distribution::Catalog, Distribution::Uniform];

    pub fn as_str(self) -> &'static str {
        match self {
            Distribution::Clustered => "clustered",
            Distribution::Catalog => "catalog",
            Distribution::Uniform => "uniform",
        }
    }

    pub fn parse(s: &str) -> Result<Distribution, String> {
        Distribution::ALL
            .into_iter()
            .find(|d| d.as_str() == s)
            .ok_or_else(|| format!("unknown distribution `{s}`; one of clustered, catalog, uniform"))
    }
}

/// A turn the synthetic states are drawn around.
#[derive(Debug, Clone, PartialEq)]
pub struct Family {
    pub label: String,
    pub state: ManeuverState,
    pub nominal_duration_s: f64,
}

/// The turns of the built-in courses (each as the baseline enters it), then
/// the standard catalog's: the families a synthetic library is drawn around.
pub fn turn_families(vehicle: &Vehicle) -> Result<Vec<Family>, String> {
    let mut out = Vec::new();
    let family = |(label, m): (String, Maneuver)| Family {
        label,
        state: m.state,
        nominal_duration_s: m.nominal_duration_s,
    };
    for (name, text) in BUILTIN {
        let course = Course::parse(text, name).map_err(|e| e.to_string())?;
        let scale = Mission::default_speed_scale(&course);
        let mission = Mission::plan(&course, vehicle, scale, &MissionConfig::default()).map_err(|e| e.to_string())?;
        out.extend(course_turns(&mission).into_iter().map(family));
    }
    out.extend(
        standard_catalog(vehicle)
            .map_err(|e| e.to_string())?
            .into_iter()
            .map(family),
    );
    Ok(out)
}

/// What to synthesise.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSpec {
    pub maneuvers: usize,
    pub distribution: Distribution,
    pub seed: u64,
    /// Actions per maneuver; `None`: 1 to 10, most maneuvers few (mean ≈ 2.5),
    /// as training leaves them.
    pub actions_per_maneuver: Option<usize>,
    /// The ε the clusters are scaled by.
    pub closure: Closure,
}

/// Families a clustered library uses at most.
pub const CLUSTER_FAMILIES: usize = 32;
/// Share of actions with a positive Q (the rest were punished).
const POSITIVE_SHARE: f64 = 0.4;
/// Largest number of actions one maneuver gets.
pub const MAX_ACTIONS: usize = 10;

/// Draws the library's maneuvers one at a time, so a million of them can be
/// written to a file without holding them.
pub struct Synth<'a> {
    spec: SynthSpec,
    families: &'a [Family],
    /// (min, max) per coordinate over the families: speed, then the shape's 15.
    bounds: Vec<(f64, f64)>,
    rng: ChaCha8Rng,
    next: usize,
}

impl<'a> Synth<'a> {
    /// `families` must not be empty; a clustered library uses the first
    /// [`CLUSTER_FAMILIES`] of them.
    pub fn new(spec: SynthSpec, families: &'a [Family]) -> Result<Synth<'a>, String> {
        if families.is_empty() {
            return Err("synthesis needs at least one turn family".into());
        }
        if spec
            .actions_per_maneuver
            .is_some_and(|k| !(1..=MAX_ACTIONS).contains(&k))
        {
            return Err(format!("actions per maneuver must be in 1..={MAX_ACTIONS}"));
        }
        let coords = |s: &ManeuverState| -> Vec<f64> {
            std::iter::once(s.entry_speed_mps)
                .chain(s.shape_m.iter().flat_map(|p| [p.x, p.y, p.z]))
                .collect()
        };
        let mut bounds = vec![(f64::INFINITY, f64::NEG_INFINITY); 1 + 3 * SHAPE_POINTS];
        for f in families {
            for (b, v) in bounds.iter_mut().zip(coords(&f.state)) {
                *b = (b.0.min(v), b.1.max(v));
            }
        }
        Ok(Synth {
            rng: ChaCha8Rng::seed_from_u64(spec.seed),
            spec,
            families,
            bounds,
            next: 0,
        })
    }

    fn draw(&mut self) -> LearnedManeuver {
        let k = self.next;
        let Closure {
            epsilon_u_mps: eu,
            epsilon_lambda_m: el,
            ..
        } = self.spec.closure;
        let (label, state, nominal_duration_s) = match self.spec.distribution {
            Distribution::Clustered => {
                let f = &self.families[k % self.families.len().min(CLUSTER_FAMILIES)];
                // Speeds within ±3 ε_u, inner control points within ±2 ε_λ per
                // coordinate: most states are ε-close to many others.
                let state = jitter(&mut self.rng, &f.state, 3.0 * eu, 2.0 * el, 0.0);
                (format!("{} #{k}", f.label), state, f.nominal_duration_s)
            }
            Distribution::Catalog => {
                let f = &self.families[k % self.families.len()];
                let state = jitter(&mut self.rng, &f.state, 1.5, 0.5, 0.25);
                (format!("{} #{k}", f.label), state, f.nominal_duration_s)
            }
            Distribution::Uniform => {
                let mut v = self
                    .bounds
                    .iter()
                    .map(|&(lo, hi)| if hi > lo { self.rng.random_range(lo..=hi) } else { lo });
                let speed = v.next().expect("speed bound");
                let mut shape = self.families[0].state.shape_m;
                for p in shape.iter_mut() {
                    for c in 0..3 {
                        p[c] = v.next().expect("shape bound");
                    }
                }
                let f = &self.families[k % self.families.len()];
                let state = ManeuverState {
                    entry_speed_mps: speed.max(0.1),
                    shape_m: shape,
                };
                (format!("uniform #{k}"), state, f.nominal_duration_s)
            }
        };
        let nominal_duration_s = (nominal_duration_s * self.rng.random_range(0.9..1.1)).clamp(0.2, 5.0);
        let n = match self.spec.actions_per_maneuver {
            Some(n) => n,
            // 1 + a geometric count with mean 1.5, capped.
            None => {
                let mut n = 1;
                while n < MAX_ACTIONS && self.rng.random_bool(0.6) {
                    n += 1;
                }
                n
            }
        };
        let actions = (0..n).map(|_| action(&mut self.rng, nominal_duration_s)).collect();
        self.next += 1;
        LearnedManeuver {
            label,
            state,
            nominal_duration_s,
            actions,
        }
    }
}

impl Iterator for Synth<'_> {
    type Item = LearnedManeuver;

    fn next(&mut self) -> Option<LearnedManeuver> {
        (self.next < self.spec.maneuvers).then(|| self.draw())
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.spec.maneuvers - self.next;
        (left, Some(left))
    }
}

/// `n` lookup states the way vehicles ask: one of `stored` with its speed
/// and inner points moved by up to ±`reach_eps` times the closure's ε, or
/// (one in five, or always when `stored` is empty) one of `fresh`. Seeded.
pub fn vehicle_queries(
    stored: &[&ManeuverState],
    fresh: &[&ManeuverState],
    n: usize,
    reach_eps: f64,
    closure: &Closure,
    seed: u64,
) -> Vec<ManeuverState> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (du, dl) = (reach_eps * closure.epsilon_u_mps, reach_eps * closure.epsilon_lambda_m);
    (0..n)
        .map_while(|_| {
            if stored.is_empty() || (!fresh.is_empty() && rng.random_bool(0.2)) {
                return (!fresh.is_empty()).then(|| fresh[rng.random_range(0..fresh.len())].clone());
            }
            let base = stored[rng.random_range(0..stored.len())];
            Some(jitter(&mut rng, base, du, dl, dl))
        })
        .collect()
}

/// `state` with its speed moved by up to ±`du`, its inner control points by
/// up to ±`dl` per coordinate and its last point by up to ±`dend`. The first
/// point is the canonical frame's origin and stays.
fn jitter(rng: &mut ChaCha8Rng, state: &ManeuverState, du: f64, dl: f64, dend: f64) -> ManeuverState {
    let mut s = state.clone();
    s.entry_speed_mps = (s.entry_speed_mps + rng.random_range(-du..=du)).max(0.1);
    let last = SHAPE_POINTS - 1;
    for (i, p) in s.shape_m.iter_mut().enumerate().skip(1) {
        let d = if i == last { dend } else { dl };
        if d > 0.0 {
            for c in 0..3 {
                p[c] += rng.random_range(-d..=d);
            }
        }
    }
    s
}

/// A random valid primitive around the nominal duration, with a Q that is
/// positive for about [`POSITIVE_SHARE`] of the actions.
fn action(rng: &mut ChaCha8Rng, nominal_duration_s: f64) -> ActionRecord {
    let mut profile = |max: f64| Profile((0..3).map(|_| rng.random_range(-max..=max)).collect());
    let primitive = Primitive {
        duration_s: 0.0,
        roll_rad: profile(0.4 * MAX_TILT_RAD),
        pitch_rad: profile(0.4 * MAX_TILT_RAD),
        yaw_rate_radps: profile(0.3 * MAX_YAW_RATE_RADPS),
    };
    let primitive = Primitive {
        duration_s: (nominal_duration_s * rng.random_range(0.6..1.1)).clamp(0.1, 5.0),
        ..primitive
    };
    let q = if rng.random_bool(POSITIVE_SHARE) {
        rng.random_range(0.01..BEST)
    } else {
        rng.random_range(PUNISHMENT..0.0)
    };
    ActionRecord {
        primitive,
        q,
        visits: rng.random_range(1..=40),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::library::Library;
    use nalgebra::Vector3;

    fn families() -> Vec<Family> {
        (0..40)
            .map(|i| {
                let a = (i as f64 * 9.0).to_radians();
                Family {
                    label: format!("f{i}"),
                    state: ManeuverState {
                        entry_speed_mps: 1.0 + 0.1 * i as f64,
                        shape_m: [
                            Vector3::zeros(),
                            Vector3::new(0.5, 0.0, 0.0),
                            Vector3::new(1.0, 0.0, 0.0),
                            Vector3::new(1.0 + 0.5 * a.cos(), 0.5 * a.sin(), 0.0),
                            Vector3::new(1.0 + a.cos(), a.sin(), 0.1),
                        ],
                    },
                    nominal_duration_s: 1.0,
                }
            })
            .collect()
    }

    fn spec(distribution: Distribution, seed: u64) -> SynthSpec {
        SynthSpec {
            maneuvers: 500,
            distribution,
            seed,
            actions_per_maneuver: None,
            closure: Closure::default(),
        }
    }

    #[test]
    fn a_seed_gives_the_same_library_and_a_valid_file() {
        let f = families();
        for d in Distribution::ALL {
            let a: Vec<_> = Synth::new(spec(d, 7), &f).unwrap().collect();
            let b: Vec<_> = Synth::new(spec(d, 7), &f).unwrap().collect();
            let c: Vec<_> = Synth::new(spec(d, 8), &f).unwrap().collect();
            assert_eq!(a, b, "{d:?}");
            assert_ne!(a, c, "{d:?}");
            assert_eq!(a.len(), 500);
            let library = Library { maneuvers: a };
            let back = Library::from_json(&library.to_json(), "synth").expect("a valid file");
            assert_eq!(back, library);
            let n = library.primitive_count() as f64 / 500.0;
            assert!((1.8..3.5).contains(&n), "{d:?}: {n} actions per maneuver");
            let positive = library
                .maneuvers
                .iter()
                .flat_map(|m| &m.actions)
                .filter(|a| a.q > 0.0)
                .count();
            let share = positive as f64 / library.primitive_count() as f64;
            assert!((0.3..0.5).contains(&share), "{d:?}: {share} positive");
        }
    }

    #[test]
    fn clustered_states_crowd_within_a_few_epsilon_of_their_family() {
        let f = families();
        let closure = Closure::default();
        let states: Vec<_> = Synth::new(spec(Distribution::Clustered, 1), &f)
            .unwrap()
            .map(|m| m.state)
            .collect();
        // States of family 0 (every 32nd): many pairs ε-close.
        let own: Vec<_> = states.iter().step_by(CLUSTER_FAMILIES).collect();
        let family = &f[0].state;
        for s in &own {
            let d = s.distance(family, closure.samples);
            assert!(d.du_mps <= 3.0 * closure.epsilon_u_mps + 1e-12);
            assert!(d.dlambda_m <= 2.0 * closure.epsilon_lambda_m * 3f64.sqrt());
        }
        let close = own
            .iter()
            .filter(|s| {
                let d = s.distance(own[0], closure.samples);
                d.du_mps <= closure.epsilon_u_mps && d.dlambda_m <= closure.epsilon_lambda_m
            })
            .count();
        assert!(close >= 2, "only {close} states ε-close to the first");
    }

    #[test]
    fn uniform_states_stay_in_the_families_box() {
        let f = families();
        for m in Synth::new(spec(Distribution::Uniform, 3), &f).unwrap() {
            assert!((0.1..=1.0 + 0.1 * 39.0 + 1e-9).contains(&m.state.entry_speed_mps));
            assert_eq!(m.state.shape_m[0], Vector3::zeros());
            assert!(m.state.shape_m[4].y >= -1.0 - 1e-9 && m.state.shape_m[4].y <= 1.0 + 1e-9);
        }
    }

    #[test]
    fn bad_specs_are_refused() {
        assert!(Synth::new(spec(Distribution::Uniform, 0), &[]).is_err_and(|e| e.contains("turn family")));
        let mut s = spec(Distribution::Uniform, 0);
        s.actions_per_maneuver = Some(11);
        let err = Synth::new(s, &families()).err().expect("refused");
        assert!(err.contains("1..=10"), "{err}");
        assert_eq!(Distribution::parse("clustered"), Ok(Distribution::Clustered));
        assert!(Distribution::parse("dense")
            .unwrap_err()
            .contains("clustered, catalog, uniform"));
    }
}
