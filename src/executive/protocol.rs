//! The vocabulary agents and the coordinator share, defined once: command, reply and HL message
//! kinds, an agent's phase and the part of its plan a goal belongs to, each as an enum with the `u32`
//! code it travels as in [`crate::comm::messages`] and, where the coordinator shows it, its name.

macro_rules! codes {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $code:expr),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $name { $($(#[$vmeta])* $variant = $code),* }
        impl $name {
            pub fn from_code(code: u32) -> Option<Self> {
                match code { $($code => Some(Self::$variant),)* _ => None }
            }
            pub fn code(self) -> u32 { self as u32 }
        }
    };
}

codes! {
    /// What the coordinator asks of the agents.
    CommandKind {
        /// All agents are ready: start the clock.
        Start = 1,
        /// Advance the simulation to the end of tick `tick`.
        Step = 2,
        /// Agent `agent` may plan its next segment now (agents plan one at a time, in priority order).
        Plan = 3,
        /// Stop: finalize and exit (`text` says why).
        Stop = 4,
        /// Answer with a pong carrying `tick` (latency measurement).
        Ping = 5,
        /// Agent `agent` moves aside now: it is part of a cycle of waits (`text` names it).
        Yield = 6,
        /// The run is over and its report written: hosts serving agents may end.
        Release = 7,
    }
}

codes! {
    /// How an agent answers the coordinator.
    ReplyKind {
        /// Planning done, ready to fly.
        Ready = 1,
        /// Tick `tick` simulated.
        Stepped = 2,
        /// The planning turn of tick `tick` is over.
        Planned = 3,
        /// Answer to a ping.
        Pong = 4,
        /// The agent cannot go on (`text` says why) and is exiting.
        Failed = 5,
        /// The agent stopped on request.
        Stopped = 6,
        /// The start trajectory is published.
        Started = 7,
        /// From the host that serves agent `agent`: its process ended (`text`: how).
        Exited = 8,
        /// The agent has moved aside (its new trajectory, if any, is published).
        Yielded = 9,
    }
}

codes! {
    /// High-level messages (the thesis's HL-Comm).
    HlKind {
        /// One entry of the plan announcement: goal `index` of the prefix (`part` 0) or cycle (1).
        PlanEntry = 1,
        /// Flying to goal `index`.
        Waypoint = 2,
        /// Goal `index` reached.
        Reached = 3,
        ActionStart = 4,
        ActionEnd = 5,
        /// Büchi state(s) and cycles completed.
        Progress = 6,
        /// Task complete: hovering.
        Done = 7,
        Failed = 8,
        /// Something the user should know (e.g. a fallback was taken).
        Warning = 9,
        /// Waiting for a conflict-free segment.
        Waiting = 10,
        /// Moving aside for another agent whose way it blocks.
        Yielding = 11,
    }
}

codes! {
    /// What an agent is doing, published with its vehicle state.
    Phase {
        /// Hovering; wants a planning turn.
        NeedPlan = 0,
        /// Following its trajectory.
        Flying = 1,
        /// Performing a goal's action.
        Acting = 2,
        /// No conflict-free segment yet: hovering until it asks again.
        Waiting = 3,
        Done = 4,
        Failed = 5,
    }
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

codes! {
    /// Which part of an agent's plan an HL message's goal belongs to.
    PlanPart {
        Prefix = 0,
        /// The suffix cycle.
        Cycle = 1,
        /// Back to the start once the cycles are flown.
        Home = 2,
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_decodes_to_its_kind_and_unknown_codes_to_none() {
        for k in [HlKind::PlanEntry, HlKind::Waiting, HlKind::Failed] {
            assert_eq!(HlKind::from_code(k.code()), Some(k));
        }
        for p in [
            Phase::NeedPlan,
            Phase::Flying,
            Phase::Acting,
            Phase::Waiting,
            Phase::Done,
            Phase::Failed,
        ] {
            assert_eq!(Phase::from_code(p.code()), Some(p));
        }
        for p in [PlanPart::Prefix, PlanPart::Cycle, PlanPart::Home] {
            assert_eq!(PlanPart::from_code(p.code()), Some(p));
        }
        assert_eq!(HlKind::from_code(0), None);
        assert_eq!(Phase::from_code(6), None);
        assert_eq!(CommandKind::from_code(99), None);
        assert_eq!(ReplyKind::from_code(0), None);
        assert_eq!(CommandKind::from_code(3), Some(CommandKind::Plan));
        assert_eq!(HlKind::from_code(99), None);
    }
}
