//! Fleet learning: after a turn flown by a primitive, the vehicle reports
//! what it measured (T, σ, δ and the reward of eqs 10–13) to the server,
//! which folds the reward into that action's Q (eq 7). Each report carries
//! the key (vehicle, flight, turn), so the retry after a lost answer is
//! counted once by the server.

use crate::remote::source::code_name;
use crate::remote::Remote;
use serde::Serialize;
use std::sync::Mutex;
use std::time::Duration;
use swoop_core::agent::TurnOutcome;
use swoop_core::learning::{EpisodeMeasure, RewardSpec};
use swoop_proto::v1 as pb;
use tokio::runtime::Handle;
use tokio::task::JoinHandle;

/// Attempts per report: the first and two retries.
const ATTEMPTS: usize = 3;
const RETRY_AFTER: Duration = Duration::from_millis(200);
const REPORT_TIMEOUT: Duration = Duration::from_secs(2);

/// One outcome, ready to send.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutcomeReport {
    pub vehicle_id: String,
    pub flight_id: String,
    pub turn: u32,
    pub primitive_id: i64,
    pub measure: EpisodeMeasure,
    pub reward: f64,
}

impl OutcomeReport {
    /// The report of a measured turn (None when the primitive has no server id).
    pub fn measured(vehicle_id: &str, flight_id: &str, outcome: TurnOutcome) -> Option<Self> {
        let primitive_id = outcome.primitive_id?;
        let measure = EpisodeMeasure {
            time_s: outcome.time_s,
            mean_deviation_m: outcome.mean_deviation_m,
            goal_deviation_m: outcome.goal_deviation_m,
            crashed: false,
        };
        Some(Self {
            vehicle_id: vehicle_id.to_string(),
            flight_id: flight_id.to_string(),
            turn: outcome.turn as u32,
            primitive_id,
            reward: RewardSpec::default().reward(&measure).total,
            measure,
        })
    }

    /// Mark the turn crashed (the flight crashed before its recovery was
    /// flown): the reward becomes the punishment.
    pub fn crashed_if(mut self, crashed: bool) -> Self {
        if crashed {
            self.measure.crashed = true;
            self.reward = RewardSpec::default().reward(&self.measure).total;
        }
        self
    }

    pub fn request(&self) -> pb::ReportOutcomeRequest {
        pb::ReportOutcomeRequest {
            primitive_id: self.primitive_id,
            reward: self.reward,
            measure: Some(pb::OutcomeMeasure {
                time_s: self.measure.time_s,
                mean_deviation_m: self.measure.mean_deviation_m,
                goal_deviation_m: self.measure.goal_deviation_m,
                crashed: self.measure.crashed,
            }),
            key: Some(pb::OutcomeKey {
                vehicle_id: self.vehicle_id.clone(),
                flight_id: self.flight_id.clone(),
                turn: self.turn,
            }),
        }
    }
}

/// What became of a report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutcomeSent {
    #[serde(flatten)]
    pub report: OutcomeReport,
    /// The server counted it (false: it had counted this key before).
    pub counted: Option<bool>,
    /// Why it failed, after every attempt (kind: a gRPC code or `deadline`).
    pub error: Option<String>,
    pub error_kind: Option<String>,
}

/// Sends reports in the background on the fleet's runtime.
pub struct Reporter {
    remote: Remote,
    handle: Handle,
    sending: Mutex<Vec<JoinHandle<OutcomeSent>>>,
}

impl Reporter {
    pub fn new(remote: Remote, handle: Handle) -> Self {
        Self {
            remote,
            handle,
            sending: Mutex::new(Vec::new()),
        }
    }

    /// Send `report`, retrying with the same key.
    pub fn send(&self, report: OutcomeReport) {
        let mut client = self.remote.library();
        let task = self.handle.spawn(async move {
            let mut last = (String::new(), String::new());
            for attempt in 0..ATTEMPTS {
                if attempt > 0 {
                    tokio::time::sleep(RETRY_AFTER).await;
                }
                match tokio::time::timeout(REPORT_TIMEOUT, client.report_outcome(report.request())).await {
                    Ok(Ok(answer)) => {
                        return OutcomeSent {
                            report,
                            counted: Some(answer.into_inner().counted),
                            error: None,
                            error_kind: None,
                        }
                    }
                    // A refusal of this report will not change on a retry.
                    Ok(Err(status))
                        if matches!(
                            status.code(),
                            tonic::Code::InvalidArgument | tonic::Code::NotFound | tonic::Code::FailedPrecondition
                        ) =>
                    {
                        return OutcomeSent {
                            report,
                            counted: None,
                            error: Some(status.message().to_string()),
                            error_kind: Some(code_name(status.code())),
                        }
                    }
                    Ok(Err(status)) => last = (code_name(status.code()), status.message().to_string()),
                    Err(_) => last = ("deadline".into(), format!("no answer within {REPORT_TIMEOUT:?}")),
                }
            }
            OutcomeSent {
                report,
                counted: None,
                error: Some(last.1),
                error_kind: Some(last.0),
            }
        });
        self.sending.lock().unwrap_or_else(|p| p.into_inner()).push(task);
    }

    /// Wait for every report sent so far; call from outside the runtime.
    pub fn finish(&self) -> Vec<OutcomeSent> {
        let tasks = std::mem::take(&mut *self.sending.lock().unwrap_or_else(|p| p.into_inner()));
        self.handle.block_on(async {
            let mut out = Vec::with_capacity(tasks.len());
            for task in tasks {
                if let Ok(sent) = task.await {
                    out.push(sent);
                }
            }
            out
        })
    }
}
