//! The flight loop: physics at a fixed step, the pilot at the control rate,
//! crash and completion checks every physics step.

use super::disturbance::{Disturbance, DisturbanceLevel};
use super::path::PathTracker;
use super::pilot::{Authority, Pilot};
use super::report::{CrashReason, FlightReport, TurnReport};
use super::setup::Mission;
use crate::dynamics::{Environment, Quadrotor, State};
use nalgebra::{UnitQuaternion, Vector3, Vector4};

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

/// One physics step of the trace (`swoop fly --trace`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub t_s: f64,
    pub state: State,
    pub rotor_cmd_radps: Vector4<f64>,
    pub reference_m: Vector3<f64>,
    pub authority: Authority,
    /// Distance to the nominal path at the last control update.
    pub deviation_m: f64,
}

impl TraceRow {
    pub const CSV_HEADER: &'static str = "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,wx_radps,wy_radps,wz_radps,\
w1_cmd_radps,w2_cmd_radps,w3_cmd_radps,w4_cmd_radps,w1_radps,w2_radps,w3_radps,w4_radps,x_ref_m,y_ref_m,z_ref_m,authority,deviation_m";

    pub fn csv_line(&self) -> String {
        let s = &self.state;
        let q = s.attitude.quaternion();
        let mut out = format!("{:.4}", self.t_s);
        let values = [
            s.position_m.x,
            s.position_m.y,
            s.position_m.z,
            s.velocity_mps.x,
            s.velocity_mps.y,
            s.velocity_mps.z,
            q.w,
            q.i,
            q.j,
            q.k,
            s.body_rate_radps.x,
            s.body_rate_radps.y,
            s.body_rate_radps.z,
        ];
        for v in values
            .iter()
            .chain(self.rotor_cmd_radps.iter())
            .chain(s.rotor_radps.iter())
            .chain(self.reference_m.iter())
        {
            out.push_str(&format!(",{v:.6}"));
        }
        out.push(',');
        out.push_str(self.authority.as_str());
        out.push_str(&format!(",{:.6}", self.deviation_m));
        out
    }
}

/// A crash at `p`: out of the bounds, into an obstacle, or a diverged state.
pub fn check_crash(mission: &Mission, p: &Vector3<f64>) -> Option<CrashReason> {
    check_crash_with_margin(mission, p, 0.0)
}

/// [`check_crash`] with the collision sphere grown by `margin_m`.
pub fn check_crash_with_margin(mission: &Mission, p: &Vector3<f64>, margin_m: f64) -> Option<CrashReason> {
    if !p.iter().all(|c| c.is_finite()) {
        return Some(CrashReason::Diverged);
    }
    let r = mission.vehicle.collision_radius_m + margin_m;
    let b = &mission.course.bounds;
    if (0..3).any(|i| p[i] < b.min[i] + r || p[i] > b.max[i] - r) {
        return Some(CrashReason::OutOfBounds {
            position_m: [p.x, p.y, p.z],
        });
    }
    mission
        .solids
        .iter()
        .position(|o| o.distance_to(p) < r)
        .map(|obstacle| CrashReason::Collision {
            obstacle,
            position_m: [p.x, p.y, p.z],
        })
}

/// Fly `mission` with `pilot`; returns the report and, if asked for, the trace.
pub fn fly(mission: &Mission, pilot: &mut dyn Pilot, options: &FlightOptions) -> (FlightReport, Vec<TraceRow>) {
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

    let dt = options.physics_dt_s;
    let nominal_time_s = mission.plan.trajectory.duration_s();
    let max_steps = ((nominal_time_s + options.timeout_margin_s) / dt).ceil() as usize;
    let path_len = mission.path.length_m();
    let mut tracker = PathTracker::new();
    let mut trace = Vec::new();
    let mut cmd = None;
    let (mut dev_sum, mut dev_n, mut dev_max, mut speed_max) = (0.0, 0usize, 0.0f64, 0.0f64);
    let mut progress_m = 0.0;
    let mut deviation_m = 0.0;
    let mut entry_times = vec![None; mission.turns.len()];
    let mut exit_times = vec![None; mission.turns.len()];
    let mut entry_authority = vec![Authority::Geometric; mission.turns.len()];
    let mut crash = None;
    let mut navigation_time_s = None;

    for step in 0..max_steps {
        let t = step as f64 * dt;
        if step % options.control_every_steps == 0 {
            let mut estimate = state;
            if let Some(d) = disturbance.as_mut() {
                let (dp, dv) = d.estimate_noise();
                estimate.position_m += dp;
                estimate.velocity_mps += dv;
            }
            let c = pilot.command(mission, t, &estimate);
            let (deviation, s) = tracker.update(&mission.path, &state.position_m);
            progress_m = s;
            deviation_m = deviation;
            dev_sum += deviation;
            dev_n += 1;
            dev_max = dev_max.max(deviation);
            for (k, turn) in mission.turns.iter().enumerate() {
                if entry_times[k].is_none() && s >= turn.entry_arc_m {
                    entry_times[k] = Some(t);
                    entry_authority[k] = c.authority;
                }
                if exit_times[k].is_none() && s >= turn.exit_arc_m {
                    exit_times[k] = Some(t);
                }
            }
            if deviation > options.max_deviation_m {
                crash = Some(CrashReason::Deviation {
                    deviation_m: deviation,
                    bound_m: options.max_deviation_m,
                });
            }
            cmd = Some(c);
        }
        let c = cmd.expect("a command is issued at step 0");
        let env = Environment {
            external_force_n: disturbance.as_mut().map_or(Vector3::zeros(), |d| d.gust_force_n(t)),
            ..Environment::default()
        };
        if crash.is_none() {
            crash = check_crash(mission, &state.position_m);
        }
        if crash.is_some() {
            break;
        }
        if options.record_trace {
            trace.push(TraceRow {
                t_s: t,
                state,
                rotor_cmd_radps: c.rotor_radps,
                reference_m: c.reference_m,
                authority: c.authority,
                deviation_m,
            });
        }
        if progress_m > 0.9 * path_len && (state.position_m - mission.course.goal).norm() <= options.goal_tolerance_m {
            navigation_time_s = Some(t);
            break;
        }
        state = sim.step(&state, &c.rotor_radps, &env, dt);
        speed_max = speed_max.max(state.velocity_mps.norm());
    }

    let turns = mission
        .turns
        .iter()
        .enumerate()
        .map(|(k, turn)| TurnReport {
            index: turn.index,
            entry_time_s: entry_times[k],
            execution_time_s: match (entry_times[k], exit_times[k]) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            },
            turn_angle_deg: turn.turn_angle_deg,
            altitude_change_m: turn.altitude_change_m,
            nominal_entry_speed_mps: mission.plan.trajectory.sample(turn.entry_ref_time_s).vel.norm(),
            authority: entry_authority[k].as_str().to_string(),
            confident: pilot.turn_decision(k).map(|d| d.confident),
            decision: pilot.turn_decision(k),
        })
        .collect();
    let report = FlightReport {
        course: mission.course.name.clone(),
        controller: pilot.controller_name().to_string(),
        completed: navigation_time_s.is_some(),
        crashed: crash.is_some(),
        crash_reason: crash.as_ref().map(|c| c.to_string()),
        crash,
        navigation_time_s,
        nominal_time_s,
        max_speed_mps: speed_max,
        mean_deviation_m: if dev_n > 0 { dev_sum / dev_n as f64 } else { 0.0 },
        max_deviation_m: dev_max,
        speed_scale: mission.speed_scale,
        seed: options.seed,
        path_length_m: path_len,
        turns,
    };
    (report, trace)
}
