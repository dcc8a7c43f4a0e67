//! What a take-over hands from a lost agent to a survivor (Schillinger, Bürger & Dimarogonas,
//! IJRR 2018, for the allocation; Guo & Dimarogonas for the product-state hand-over): the
//! remainder of a task — whose it is, and the letters the traces of the agents that held it read —
//! and, once taken, how its new holder reports it.

use super::monitor::Verdict;

/// What remains of a task whose holder was lost: read by the task's automaton, its letters give
/// the automaton states the team's progress has reached, and the evaluator the word's beginning.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Remainder {
    /// The coordinator's number of this offer.
    pub order: u64,
    /// Whose task it is (an agent index of the mission).
    pub task_of: usize,
    /// The agent that held it when it was lost.
    pub lost: usize,
    /// When it was lost, s of simulated time.
    pub at_s: f64,
    /// The letters its holders' flown traces read, in order (the true propositions, sorted).
    pub letters: Vec<Vec<String>>,
    /// Flights of the suffix cycle its holders completed (they count toward the mission's
    /// `cycles`, as its own would have).
    #[serde(default)]
    pub cycles_flown: u32,
}

/// A task an agent took over, as it reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct TakenOver {
    /// Whose task it is (an agent index of the mission).
    pub task_of: usize,
    /// The agent it was taken from.
    pub lost: usize,
    /// When, s of simulated time.
    pub at_s: f64,
    /// The monitor's verdict on the whole word (the lost holders' letters, then this agent's), once
    /// given.
    pub verdict: Option<Verdict>,
}
