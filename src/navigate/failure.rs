//! Why a navigator failed: one value per way an agent's flight can end short of its task. The
//! report's text is its `Display`.

use crate::mf_bug2::pilot::Outcome;
use crate::path::bitrrt::{Endpoint, NoPathReason};

/// Why a navigator failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Failure {
    /// The product of the world and the task has no accepting lasso.
    #[error("no plan: {reason}")]
    NoPlan { reason: String },
    /// The trajectory to goal `goal` ended and the agent did not get there in time.
    #[error(
        "goal {goal} not reached: {distance_m:.3} m away {timeout_s:.1} s after the trajectory ended"
    )]
    GoalNotReached {
        goal: usize,
        distance_m: f64,
        timeout_s: f64,
    },
    /// Likewise for a parking spot the agent moved aside to.
    #[error(
        "parking spot not reached: {distance_m:.3} m away {timeout_s:.1} s after the trajectory ended"
    )]
    ParkingNotReached { distance_m: f64, timeout_s: f64 },
    /// The run-time monitor: no run of the task's automaton reads what was flown.
    #[error("task violated at t = {t:.2} s: no run of the automaton reads {{{}}}", letter.join(", "))]
    TaskViolated { t: f64, letter: Vec<String> },
    /// The monitor of a task taken over from `owner`: no run of its automaton reads what was
    /// flown (the lost holders' trace, then this agent's).
    #[error(
        "{owner}'s task, taken over, violated at t = {t:.2} s: no run of its automaton reads {{{}}}",
        letter.join(", ")
    )]
    TakenTaskViolated {
        owner: String,
        t: f64,
        letter: Vec<String>,
    },
    /// No start delay, detour or yield cleared the segment for longer than `max_wait_s`.
    #[error("no conflict-free segment to goal {goal} for {waited_s:.0} s: blocked by {blocker}")]
    Blocked {
        goal: usize,
        waited_s: f64,
        blocker: String,
    },
    #[error("no path found to goal {goal} within {iterations} BiTRRT iterations: {reason}")]
    NoPath {
        goal: usize,
        iterations: u64,
        reason: NoPathReason,
    },
    #[error("BiTRRT: the {which} of the segment to goal {goal} is not in free space")]
    InvalidEndpoint { goal: usize, which: Endpoint },
    /// An MF-BUG2 search that ended without meeting its task, at simulated time `t`.
    #[error("{}", search_text(*t, outcome))]
    SearchEnded { t: f64, outcome: Outcome },
    /// After an event (a region closed), no plan satisfies what remains of the task.
    #[error("after {event} no plan satisfies the rest of the task: {reason}")]
    Revision { event: String, reason: String },
    /// Stopped from outside the navigator: the agent's shell says why (the simulator failed, the
    /// run was interrupted, …).
    #[error("{why}")]
    Stopped { why: String },
}

/// How an MF-BUG2 search ended at simulated time `t`, in words.
pub fn search_text(t: f64, outcome: &Outcome) -> String {
    match outcome {
        Outcome::CueFound { at } => format!(
            "done at t = {t:.2} s: cue found at ({:.2}, {:.2}, {:.2})",
            at[0], at[1], at[2]
        ),
        Outcome::GoalReached => format!("done at t = {t:.2} s: goal reached"),
        Outcome::Exhausted => {
            format!("done at t = {t:.2} s: every floor searched, the cue NOT found")
        }
        Outcome::Trapped { floor } => {
            format!("stopped at t = {t:.2} s: no reachable passage leads on from floor {floor}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The report's texts, as they read before failures were values.
    #[test]
    fn each_failure_reads_as_the_report_says_it() {
        let cases = [
            (
                Failure::Blocked {
                    goal: 4,
                    waited_s: 120.4,
                    blocker: "uav34".into(),
                },
                "no conflict-free segment to goal 4 for 120 s: blocked by uav34",
            ),
            (
                Failure::GoalNotReached {
                    goal: 0,
                    distance_m: 0.31234,
                    timeout_s: 5.0,
                },
                "goal 0 not reached: 0.312 m away 5.0 s after the trajectory ended",
            ),
            (
                Failure::TaskViolated {
                    t: 1.5,
                    letter: vec!["a".into(), "b".into()],
                },
                "task violated at t = 1.50 s: no run of the automaton reads {a, b}",
            ),
            (
                Failure::NoPath {
                    goal: 2,
                    iterations: 900,
                    reason: NoPathReason::IterationLimit {
                        max_iterations: 900,
                    },
                },
                "no path found to goal 2 within 900 BiTRRT iterations: no path found within 900 \
                 iterations",
            ),
            (
                Failure::InvalidEndpoint {
                    goal: 1,
                    which: Endpoint::Goal,
                },
                "BiTRRT: the goal of the segment to goal 1 is not in free space",
            ),
            (
                Failure::SearchEnded {
                    t: 12.0,
                    outcome: Outcome::Trapped { floor: 2 },
                },
                "stopped at t = 12.00 s: no reachable passage leads on from floor 2",
            ),
        ];
        for (failure, text) in cases {
            assert_eq!(failure.to_string(), text);
        }
    }
}
