//! The parallel rollouts: a candidate's airframes on threads of their own,
//! with the verdict and entries the sequential check would give.

use super::pilot::AgentPilot;
use super::rollout::Handover;
use super::{Abandoned, TurnEntry};
use std::sync::atomic::{AtomicUsize, Ordering};

/// One airframe's rollout: its verdict and the entries it recorded.
type AirframeOutcome = (Result<(), String>, Vec<TurnEntry>);

/// What the sequential check would have given: the airframes in order, each
/// one's entries kept, up to and including the first veto. What came after
/// it is dropped — even a panic, since the sequential check would never have
/// run that airframe.
fn merge_in_order(
    outcomes: Vec<std::thread::Result<AirframeOutcome>>,
    unknown: &mut Vec<TurnEntry>,
) -> Result<(), String> {
    for outcome in outcomes {
        let (verdict, seen) = outcome.unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        unknown.extend(seen);
        verdict?;
    }
    Ok(())
}

impl AgentPilot<'_> {
    /// [`Self::rollout`] for every airframe at once, one thread each, with
    /// the verdict and entries of the sequential check (see [`Self::choose`]).
    pub(super) fn rollout_airframes_in_parallel(
        &self,
        handover: Handover<'_>,
        unknown: &mut Vec<TurnEntry>,
        abandoned: &Abandoned<'_>,
    ) -> Result<(), String> {
        // The first airframe (in order) that vetoed so far: the ones after it
        // no longer matter and give up.
        let first_veto_slot = AtomicUsize::new(usize::MAX);
        let first_veto = &first_veto_slot;
        let outcomes: Vec<std::thread::Result<AirframeOutcome>> = std::thread::scope(|scope| {
            let running: Vec<_> = self
                .rollout_models
                .iter()
                .enumerate()
                .map(|(i, model)| {
                    let run = move || {
                        let mut seen = Vec::new();
                        let moot = move || first_veto.load(Ordering::Relaxed) < i || abandoned();
                        let verdict = self.rollout(handover, model, &mut seen, &moot);
                        if verdict.is_err() {
                            first_veto.fetch_min(i, Ordering::Relaxed);
                        }
                        (verdict, seen)
                    };
                    // Where no thread can be had, this airframe runs here.
                    std::thread::Builder::new().spawn_scoped(scope, run).map_err(|_| run())
                })
                .collect();
            running
                .into_iter()
                .map(|thread| match thread {
                    Ok(handle) => handle.join(),
                    Err(done_here) => Ok(done_here),
                })
                .collect()
        });
        merge_in_order(outcomes, unknown)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::State;
    use nalgebra::Vector3;

    fn entry(turn: usize) -> TurnEntry {
        (turn, State::at_rest(Vector3::new(turn as f64, 0.0, 1.0), 0.0))
    }

    fn outcome(verdict: Result<(), &str>, turns: &[usize]) -> std::thread::Result<AirframeOutcome> {
        Ok((
            verdict.map_err(str::to_string),
            turns.iter().map(|t| entry(*t)).collect(),
        ))
    }

    fn panicked() -> std::thread::Result<AirframeOutcome> {
        Err(Box::new("a rollout panicked"))
    }

    #[test]
    fn the_merge_keeps_the_airframes_up_to_the_first_veto_and_nothing_after() {
        let mut unknown = Vec::new();
        let verdict = merge_in_order(
            vec![
                outcome(Ok(()), &[1]),
                outcome(Err("heavy vetoes"), &[2, 3]),
                outcome(Err("light vetoes"), &[4]),
            ],
            &mut unknown,
        );
        assert_eq!(verdict, Err("heavy vetoes".to_string()));
        assert_eq!(unknown, vec![entry(1), entry(2), entry(3)]);

        let mut unknown = vec![entry(0)];
        let verdict = merge_in_order(
            vec![outcome(Ok(()), &[1]), outcome(Ok(()), &[]), outcome(Ok(()), &[2])],
            &mut unknown,
        );
        assert_eq!(verdict, Ok(()));
        assert_eq!(unknown, vec![entry(0), entry(1), entry(2)]);
    }

    #[test]
    fn a_panic_after_the_first_veto_is_dropped_as_the_sequential_check_never_ran_it() {
        let mut unknown = Vec::new();
        let verdict = merge_in_order(vec![outcome(Err("nominal vetoes"), &[]), panicked()], &mut unknown);
        assert_eq!(verdict, Err("nominal vetoes".to_string()));
    }

    #[test]
    #[should_panic(expected = "a rollout panicked")]
    fn a_panic_before_any_veto_is_raised() {
        let _ = merge_in_order(vec![outcome(Ok(()), &[1]), panicked()], &mut Vec::new());
    }
}
