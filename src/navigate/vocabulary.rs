//! What navigators announce and report, in the domain's words: the kinds of HL message (the
//! thesis's HL-Comm), an agent's phase, and the part of its plan a goal belongs to. The wire codes
//! they travel as are the executive protocol's.

/// High-level messages (the thesis's HL-Comm).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HlKind {
    /// One entry of the plan announcement: goal `index` of the prefix (`part` 0) or cycle (1).
    PlanEntry,
    /// Flying to goal `index`.
    Waypoint,
    /// Goal `index` reached.
    Reached,
    ActionStart,
    ActionEnd,
    /// Büchi state(s) and cycles completed.
    Progress,
    /// Task complete: hovering.
    Done,
    Failed,
    /// Something the user should know (e.g. a fallback was taken).
    Warning,
    /// Waiting for a conflict-free segment.
    Waiting,
    /// Moving aside for another agent whose way it blocks.
    Yielding,
    /// A flight of the suffix cycle begins: the monitor's next letter is its first (`part`:
    /// cycle; `index`: cycles flown so far).
    CycleBegin,
}

/// What an agent is doing, published with its vehicle state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Hovering; wants a planning turn.
    NeedPlan,
    /// Following its trajectory.
    Flying,
    /// Performing a goal's action.
    Acting,
    /// No conflict-free segment yet: hovering until it asks again.
    Waiting,
    Done,
    Failed,
}

impl Phase {
    /// The word the progress display shows.
    pub fn name(self) -> &'static str {
        match self {
            Phase::NeedPlan => "planning",
            Phase::Flying => "flying",
            Phase::Acting => "acting",
            Phase::Waiting => "waiting",
            Phase::Done => "done",
            Phase::Failed => "failed",
        }
    }
}

/// Which part of an agent's plan an HL message's goal belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanPart {
    Prefix,
    /// The suffix cycle.
    Cycle,
    /// Back to the start once the cycles are flown.
    Home,
}

impl PlanPart {
    /// The word the message log shows.
    pub fn name(self) -> &'static str {
        match self {
            PlanPart::Prefix => "prefix",
            PlanPart::Cycle => "cycle",
            PlanPart::Home => "home",
        }
    }
}
