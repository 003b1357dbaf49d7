//! One simulated vehicle on a clock: its physics advance with the wall
//! clock, its planning cycle runs at the paper's 50 Hz (the control loop
//! inside it at 250 Hz, the physics at 1 kHz), and the switch's decision
//! for a turn is prepared ahead of the entry on the fleet's workers, from
//! the predicted entry state, so that no cycle ever waits for it. A decision
//! that is not back by the entry leaves the turn to the baseline.

use super::clock::Clock;
use super::outcomes::{OutcomeReport, Reporter};
use super::pool::{Job, Pool};
use super::progress::Progress;
use std::sync::atomic::Ordering;
use std::sync::mpsc;
use swoop_core::agent::{AgentPilot, EntryError, PreparedTurn};
use swoop_core::library::{Closure, PrimitiveSource};
use swoop_core::mission::{Flight, FlightOptions, FlightReport, Mission};

/// The planning cycle: the paper's 50 Hz.
pub const CYCLE_S: f64 = 0.02;
/// How long (simulated s) a vehicle waits before asking again for a turn
/// whose preparation gave nothing back: five cycles.
const RETRY_PREPARATION_S: f64 = 0.1;
/// How long after a primitive's hand-back a crash still counts against it:
/// the recovery the rollout checks (about a turn's worth of flight).
pub const OUTCOME_SETTLE_S: f64 = 1.0;

/// What one vehicle flies and how.
pub struct VehicleSpec<'a> {
    pub id: String,
    pub mission: &'a Mission,
    pub source: &'a dyn PrimitiveSource,
    pub closure: Closure,
    pub agent: swoop_core::agent::AgentConfig,
    /// Disturbance seed of each flight.
    pub seeds: Vec<u64>,
    pub time_scale: f64,
    /// How far ahead of a turn's entry (simulated s) its decision is started.
    pub lead_s: f64,
    /// Unique to the fleet run, so outcome keys never repeat across runs.
    pub run_id: String,
}

/// One flight as the vehicle lived it.
#[derive(Debug, Clone)]
pub struct FlightResult {
    pub flight_id: String,
    pub seed: u64,
    pub report: FlightReport,
    pub cycles: u64,
    /// Cycles whose work ended after the next cycle was due.
    pub cycle_overruns: u64,
    /// Turns entered with no decision back (late, or the entry could not be
    /// predicted): the baseline flew them.
    pub late_decisions: u64,
    /// Turns flown by a primitive.
    pub primitive_turns: u64,
    /// For each turn whose prepared primitive passed its rollout: how far
    /// the real entry was from the predicted one.
    pub entry_errors: Vec<EntryError>,
    /// Of those, the ones refused for being beyond the agent's tolerance.
    pub off_prediction: u64,
    /// Each turn prepared: what it cost its worker.
    pub decision_costs: Vec<DecisionCost>,
}

/// A turn decision on its way back from a worker, with what it cost.
struct Pending {
    turn: usize,
    answer: mpsc::Receiver<(PreparedTurn, DecisionCost)>,
}

/// What preparing one turn took on its worker: CPU time of the thread, and
/// wall time (the lookup's round trip and any preemption included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionCost {
    pub cpu_ms: f64,
    pub wall_ms: f64,
}

/// Fly every flight of `spec`, one after the other.
pub fn fly_vehicle<'a>(
    spec: &'a VehicleSpec<'a>,
    pool: &Pool<'a>,
    reporter: Option<&Reporter>,
    progress: &Progress,
) -> Vec<FlightResult> {
    spec.seeds
        .iter()
        .enumerate()
        .map(|(j, seed)| {
            let flight_id = format!("{}.{j}", spec.run_id);
            let result = fly_one(spec, pool, reporter, progress, &flight_id, *seed);
            progress.flight_done(&result);
            result
        })
        .collect()
}

fn fly_one<'a>(
    spec: &'a VehicleSpec<'a>,
    pool: &Pool<'a>,
    reporter: Option<&Reporter>,
    progress: &Progress,
    flight_id: &str,
    seed: u64,
) -> FlightResult {
    let mission = spec.mission;
    let options = FlightOptions {
        seed: Some(seed),
        ..FlightOptions::default()
    };
    let mut flight = Flight::new(mission, &options);
    let mut pilot = AgentPilot::with_config(mission, spec.source, &spec.closure, spec.agent).deciding_ahead();
    let clock = Clock::start(spec.time_scale);
    let (mut cycles, mut overruns) = (0u64, 0u64);
    let mut pending: Option<Pending> = None;
    // The next turn whose decision has not been asked for yet.
    let mut next_to_prepare = 0usize;
    let mut retry_at_s = 0.0;
    let mut decision_costs = Vec::new();
    // Outcomes measured, held until their recovery has been flown.
    let mut settling: Vec<(f64, OutcomeReport)> = Vec::new();
    loop {
        let t_s = flight.time_s();
        // A decision that came back is given to the pilot before the cycle.
        if let Some(p) = &pending {
            match p.answer.try_recv() {
                Ok((prepared, cost)) => {
                    decision_costs.push(cost);
                    pilot.offer(prepared);
                    pending = None;
                }
                // No prediction (the entry out of reach for now) or the job
                // expired in the queue: ask again a little later.
                Err(mpsc::TryRecvError::Disconnected) => {
                    next_to_prepare = next_to_prepare.min(p.turn);
                    retry_at_s = t_s + RETRY_PREPARATION_S;
                    pending = None;
                }
                Err(mpsc::TryRecvError::Empty) => {}
            }
        }
        // The pilot passed the turn while its decision was still out: it
        // went to the baseline (the pilot counts it), the answer is moot.
        let entered = pilot.next_turn().unwrap_or(mission.turns.len());
        if pending.as_ref().is_some_and(|p| p.turn < entered) {
            pending = None;
        }
        next_to_prepare = next_to_prepare.max(entered);
        if pending.is_none() && next_to_prepare < mission.turns.len() && t_s >= retry_at_s {
            let turn = &mission.turns[next_to_prepare];
            let speed_mps = flight.estimate().velocity_mps.norm().max(0.1);
            let remaining_m = turn.entry_arc_m - flight.progress_m();
            let entry_in_s = remaining_m / speed_mps;
            if entry_in_s <= spec.lead_s {
                pending = Some(start_preparation(
                    &pilot,
                    mission,
                    flight.estimate_time_s(),
                    flight.estimate(),
                    next_to_prepare,
                    entry_in_s,
                    clock,
                    pool,
                ));
                next_to_prepare += 1;
            }
        }
        let flying = flight.advance_to(t_s + CYCLE_S, &mut pilot);
        cycles += 1;
        for outcome in pilot.take_outcomes() {
            if let Some(report) = OutcomeReport::measured(&spec.id, flight_id, outcome) {
                settling.push((flight.time_s(), report));
            }
        }
        let now_s = flight.time_s();
        let crashed = flight.crash().is_some();
        settling.retain(|(at_s, report)| {
            let settled = !flying || now_s - at_s >= OUTCOME_SETTLE_S;
            if settled {
                if let Some(reporter) = reporter {
                    reporter.send(report.clone().crashed_if(crashed));
                }
            }
            !settled
        });
        if !flying {
            break;
        }
        if !clock.wait_for(now_s) {
            overruns += 1;
            progress.overruns.fetch_add(1, Ordering::Relaxed);
        }
    }
    let late = pilot.unprepared_entries() as u64;
    let entry_errors = pilot.entry_errors().to_vec();
    let off_prediction = entry_errors.iter().filter(|e| e.refused).count() as u64;
    let (report, _) = flight.finish(&pilot);
    let primitive_turns = report.turns.iter().filter(|t| t.authority == "primitive").count() as u64;
    FlightResult {
        flight_id: flight_id.to_string(),
        seed,
        report,
        cycles,
        cycle_overruns: overruns,
        late_decisions: late,
        primitive_turns,
        entry_errors,
        off_prediction,
        decision_costs,
    }
}

/// Ask a worker for turn `k`'s decision: predict the entry from `estimate`,
/// then run the switch and its rollout from there. The work is worthless
/// once the vehicle is at the entry, `entry_in_s` from now.
#[allow(clippy::too_many_arguments)]
fn start_preparation<'a>(
    pilot: &AgentPilot<'a>,
    mission: &'a Mission,
    t_s: f64,
    estimate: &swoop_core::dynamics::State,
    k: usize,
    entry_in_s: f64,
    clock: Clock,
    pool: &Pool<'a>,
) -> Pending {
    let (tx, rx) = mpsc::channel();
    let snapshot = pilot.clone();
    let estimate = *estimate;
    pool.submit(Job {
        deadline: clock.due(t_s + entry_in_s),
        run: Box::new(move || {
            let (cpu_before_s, wall) = (thread_cpu_s(), std::time::Instant::now());
            if let Some(prediction) = snapshot.predict_entry(mission, t_s, &estimate, k) {
                let prepared = snapshot.prepare(mission, &prediction);
                let cost = DecisionCost {
                    cpu_ms: (thread_cpu_s() - cpu_before_s) * 1e3,
                    wall_ms: wall.elapsed().as_secs_f64() * 1e3,
                };
                let _ = tx.send((prepared, cost));
            }
        }),
    });
    Pending { turn: k, answer: rx }
}

/// CPU time of the calling thread (s); 0 where the clock is not available.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec, which `ts` is.
    let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
    if ok {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        0.0
    }
}
