//! The flight loop: physics at a fixed step, the pilot at the control rate,
//! crash and completion checks every physics step. A [`Flight`] advances
//! step by step, so a caller can run it as fast as the CPU allows ([`fly`])
//! or on a clock (the client's real-time vehicle).

use super::crash::check_crash;
use super::disturbance::{Disturbance, DisturbanceLevel};
use super::path::PathTracker;
use super::pilot::{Authority, Command, Pilot};
use super::report::{CrashReason, FlightReport, TurnReport};
use super::setup::Mission;
use super::trace::TraceRow;
use crate::dynamics::{Environment, Quadrotor, State};
use nalgebra::{UnitQuaternion, Vector3};

#[derive(Debug, Clone, PartialEq)]
pub struct FlightOptions {
    /// Physics step: 1 kHz, twenty times the paper's 50 Hz planning cycle and
    /// fine enough for RK4 to resolve the 20 ms motor lag.
    pub physics_dt_s: f64,
    /// Physics steps per control update: 4 → the controller runs at 250 Hz,
    /// the rate of PX4's attitude loop on such a racer.
    pub control_every_steps: usize,
    /// The flight is complete once the vehicle is this close to the goal.
    pub goal_tolerance_m: f64,
    /// Deviation from the nominal path beyond this is a crash: the vehicle is
    /// no longer flying the planned course. 0.5 m is about the clearance the
    /// planner keeps from walls (collision radius 0.2 m + margin 0.15 m, plus
    /// half a corridor voxel): past it, a corridor wall is a matter of luck.
    pub max_deviation_m: f64,
    /// Give up (not completed, not crashed) this long after the nominal end.
    pub timeout_margin_s: f64,
    /// Seeded disturbances; `None` flies the nominal, disturbance-free case.
    pub seed: Option<u64>,
    /// Pins the simulated airframe's true mass to nominal × this, in place of
    /// the seed's draw (the controller still assumes the nominal mass): how
    /// the limit search flies the corners of the disturbance model.
    pub mass_scale: Option<f64>,
    pub disturbance: DisturbanceLevel,
    /// Record one [`TraceRow`] per physics step.
    pub record_trace: bool,
}

impl Default for FlightOptions {
    fn default() -> Self {
        Self {
            physics_dt_s: 1e-3,
            control_every_steps: 4,
            goal_tolerance_m: 0.25,
            max_deviation_m: 0.3,
            timeout_margin_s: 10.0,
            seed: None,
            mass_scale: None,
            disturbance: DisturbanceLevel::default(),
            record_trace: false,
        }
    }
}

/// Fly `mission` with `pilot` as fast as the CPU allows; returns the report
/// and, if asked for, the trace.
pub fn fly(mission: &Mission, pilot: &mut dyn Pilot, options: &FlightOptions) -> (FlightReport, Vec<TraceRow>) {
    let mut flight = Flight::new(mission, options);
    while flight.step(pilot) {}
    flight.finish(pilot)
}

/// One flight in progress: the simulated airframe, its state, and what the
/// report will say. Each [`Flight::step`] is one physics step.
pub struct Flight<'m> {
    mission: &'m Mission,
    options: FlightOptions,
    disturbance: Option<Disturbance>,
    /// The airframe actually flown (the controller assumes the nominal one).
    sim: Quadrotor,
    state: State,
    /// What the pilot was last given: the state with the sensors' noise.
    estimate: State,
    /// The flight time of that control update.
    estimate_time_s: f64,
    step: usize,
    max_steps: usize,
    path_len_m: f64,
    tracker: PathTracker,
    trace: Vec<TraceRow>,
    cmd: Option<Command>,
    dev_sum_m: f64,
    dev_n: usize,
    dev_max_m: f64,
    speed_max_mps: f64,
    progress_m: f64,
    deviation_m: f64,
    entry_times_s: Vec<Option<f64>>,
    exit_times_s: Vec<Option<f64>>,
    entry_authority: Vec<Authority>,
    crash: Option<CrashReason>,
    navigation_time_s: Option<f64>,
    over: bool,
}

impl<'m> Flight<'m> {
    pub fn new(mission: &'m Mission, options: &FlightOptions) -> Self {
        let mut disturbance = options.seed.map(|s| Disturbance::new(s, options.disturbance));
        // The simulated airframe may differ from the one the controller assumes.
        if let (Some(d), Some(k)) = (disturbance.as_mut(), options.mass_scale) {
            d.mass_scale = k;
        }
        let sim = match options.mass_scale.or(disturbance.as_ref().map(|d| d.mass_scale)) {
            Some(k) => {
                let mut v = mission.vehicle.clone();
                v.mass_kg *= k;
                Quadrotor::new(v)
            }
            None => mission.quad.clone(),
        };
        let hover = mission.vehicle.hover_rotor_speed_radps();
        let heading = mission.path.tangent_at_arc(0.05);
        let mut state = State::at_rest(mission.course.start, hover);
        state.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, heading.y.atan2(heading.x));
        if let Some(d) = &disturbance {
            state.position_m += d.initial_offset_m;
        }
        let nominal_time_s = mission.plan.trajectory.duration_s();
        let turns = mission.turns.len();
        Self {
            mission,
            options: options.clone(),
            disturbance,
            sim,
            state,
            estimate: state,
            estimate_time_s: 0.0,
            step: 0,
            max_steps: ((nominal_time_s + options.timeout_margin_s) / options.physics_dt_s).ceil() as usize,
            path_len_m: mission.path.length_m(),
            tracker: PathTracker::new(),
            trace: Vec::new(),
            cmd: None,
            dev_sum_m: 0.0,
            dev_n: 0,
            dev_max_m: 0.0,
            speed_max_mps: 0.0,
            progress_m: 0.0,
            deviation_m: 0.0,
            entry_times_s: vec![None; turns],
            exit_times_s: vec![None; turns],
            entry_authority: vec![Authority::Geometric; turns],
            crash: None,
            navigation_time_s: None,
            over: false,
        }
    }

    /// Flight time of the next step.
    pub fn time_s(&self) -> f64 {
        self.step as f64 * self.options.physics_dt_s
    }

    /// The true state (not the pilot's noisy estimate).
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The pilot's last state estimate (noisy, as the vehicle knows itself).
    pub fn estimate(&self) -> &State {
        &self.estimate
    }

    /// The flight time of the last estimate: the last control update, up to
    /// `control_every_steps` physics steps before [`Self::time_s`]. A
    /// prediction from the estimate starts here.
    pub fn estimate_time_s(&self) -> f64 {
        self.estimate_time_s
    }

    /// Arc length along the nominal path reached at the last control update.
    pub fn progress_m(&self) -> f64 {
        self.progress_m
    }

    /// Completed, crashed or timed out: further steps do nothing.
    pub fn is_over(&self) -> bool {
        self.over
    }

    pub fn crash(&self) -> Option<&CrashReason> {
        self.crash.as_ref()
    }

    /// One physics step (and, every `control_every_steps`, one control
    /// update by `pilot`). `false` once the flight is over.
    pub fn step(&mut self, pilot: &mut dyn Pilot) -> bool {
        if self.over {
            return false;
        }
        if self.step >= self.max_steps {
            self.over = true;
            return false;
        }
        let mission = self.mission;
        let t = self.time_s();
        if self.step % self.options.control_every_steps == 0 {
            self.control(pilot, t);
        }
        let c = self.cmd.expect("a command is issued at step 0");
        let env = Environment {
            external_force_n: self
                .disturbance
                .as_mut()
                .map_or(Vector3::zeros(), |d| d.gust_force_n(t)),
            ..Environment::default()
        };
        if self.crash.is_none() {
            self.crash = check_crash(mission, &self.state.position_m);
        }
        if self.crash.is_some() {
            self.over = true;
            return false;
        }
        if self.options.record_trace {
            self.trace.push(TraceRow {
                t_s: t,
                state: self.state,
                rotor_cmd_radps: c.rotor_radps,
                reference_m: c.reference_m,
                authority: c.authority,
                deviation_m: self.deviation_m,
            });
        }
        if self.progress_m > 0.9 * self.path_len_m
            && (self.state.position_m - mission.course.goal).norm() <= self.options.goal_tolerance_m
        {
            self.navigation_time_s = Some(t);
            self.over = true;
            return false;
        }
        self.state = self
            .sim
            .step(&self.state, &c.rotor_radps, &env, self.options.physics_dt_s);
        self.speed_max_mps = self.speed_max_mps.max(self.state.velocity_mps.norm());
        self.step += 1;
        true
    }

    /// Steps until flight time `t_s` is reached or the flight is over;
    /// `false` once it is over.
    pub fn advance_to(&mut self, t_s: f64, pilot: &mut dyn Pilot) -> bool {
        while self.time_s() < t_s - 1e-9 {
            if !self.step(pilot) {
                return false;
            }
        }
        !self.over
    }

    /// The pilot's command from a noisy estimate, and the path bookkeeping.
    fn control(&mut self, pilot: &mut dyn Pilot, t: f64) {
        let mission = self.mission;
        let mut estimate = self.state;
        if let Some(d) = self.disturbance.as_mut() {
            let (dp, dv) = d.estimate_noise();
            estimate.position_m += dp;
            estimate.velocity_mps += dv;
        }
        self.estimate = estimate;
        self.estimate_time_s = t;
        let c = pilot.command(mission, t, &estimate);
        let (deviation, s) = self.tracker.update(&mission.path, &self.state.position_m);
        self.progress_m = s;
        self.deviation_m = deviation;
        self.dev_sum_m += deviation;
        self.dev_n += 1;
        self.dev_max_m = self.dev_max_m.max(deviation);
        for (k, turn) in mission.turns.iter().enumerate() {
            if self.entry_times_s[k].is_none() && s >= turn.entry_arc_m {
                self.entry_times_s[k] = Some(t);
                self.entry_authority[k] = c.authority;
            }
            if self.exit_times_s[k].is_none() && s >= turn.exit_arc_m {
                self.exit_times_s[k] = Some(t);
            }
        }
        if deviation > self.options.max_deviation_m {
            self.crash = Some(CrashReason::Deviation {
                deviation_m: deviation,
                bound_m: self.options.max_deviation_m,
            });
        }
        self.cmd = Some(c);
    }

    /// The report of the flight so far (complete once it is over) and the trace.
    pub fn finish(self, pilot: &dyn Pilot) -> (FlightReport, Vec<TraceRow>) {
        let mission = self.mission;
        let turns = mission
            .turns
            .iter()
            .enumerate()
            .map(|(k, turn)| TurnReport {
                index: turn.index,
                entry_time_s: self.entry_times_s[k],
                execution_time_s: match (self.entry_times_s[k], self.exit_times_s[k]) {
                    (Some(a), Some(b)) => Some(b - a),
                    _ => None,
                },
                turn_angle_deg: turn.turn_angle_deg,
                altitude_change_m: turn.altitude_change_m,
                nominal_entry_speed_mps: mission.plan.trajectory.sample(turn.entry_ref_time_s).vel.norm(),
                authority: self.entry_authority[k].as_str().to_string(),
                confident: pilot.turn_decision(k).map(|d| d.confident),
                decision: pilot.turn_decision(k),
            })
            .collect();
        let report = FlightReport {
            course: mission.course.name.clone(),
            controller: pilot.controller_name().to_string(),
            completed: self.navigation_time_s.is_some(),
            crashed: self.crash.is_some(),
            crash_reason: self.crash.as_ref().map(|c| c.to_string()),
            crash: self.crash,
            navigation_time_s: self.navigation_time_s,
            nominal_time_s: mission.plan.trajectory.duration_s(),
            max_speed_mps: self.speed_max_mps,
            mean_deviation_m: if self.dev_n > 0 {
                self.dev_sum_m / self.dev_n as f64
            } else {
                0.0
            },
            max_deviation_m: self.dev_max_m,
            speed_scale: mission.speed_scale,
            seed: self.options.seed,
            path_length_m: self.path_len_m,
            turns,
        };
        (report, self.trace)
    }
}
