//! The protocol agents and the coordinator speak, defined once: command and reply kinds, each as an
//! enum with the `u32` code it travels as in [`crate::comm::messages`], and the wire codes of the
//! navigators' vocabulary (HL message kinds, an agent's phase, the part of its plan a goal belongs
//! to), which [`crate::navigate::vocabulary`] defines.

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
        /// Bid for what remains of a lost agent's task: the order numbered `tick`, which the
        /// order service carries (every agent that can fly answers).
        Bid = 8,
        /// Agent `agent` takes over the task of the order numbered `tick`.
        TakeOver = 9,
        /// Agent `agent`'s process is gone: its vehicle is down where it was last seen (`text`:
        /// x y z, m), at the time of tick `tick`'s end; everyone answers `Noted`.
        Down = 10,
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
        /// The agent's bid for order `tick`: `text` is `cost <f64>`, or `cannot: <why>`.
        Bid = 10,
        /// The agent took over the task of order `tick` (`text` empty), or could not (`cannot:
        /// <why>`).
        TookOver = 11,
        /// The agent took note of a `Down` (and published its trajectory if it changed it).
        Noted = 12,
    }
}

/// A kind that travels as a `u32` code in [`crate::comm::messages`]: the navigators' vocabulary
/// ([`crate::navigate::vocabulary`]) is theirs, its wire codes are the protocol's.
pub trait WireCode: Sized + Copy {
    fn code(self) -> u32;
    fn from_code(code: u32) -> Option<Self>;
}

/// Implements [`WireCode`] for an enum defined elsewhere, one code per variant.
macro_rules! wire_codes {
    ($name:ident { $($variant:ident = $code:expr),* $(,)? }) => {
        impl WireCode for $name {
            fn code(self) -> u32 {
                match self { $($name::$variant => $code,)* }
            }
            fn from_code(code: u32) -> Option<Self> {
                match code { $($code => Some($name::$variant),)* _ => None }
            }
        }
    };
}

wire_codes! {
    HlKind {
        PlanEntry = 1,
        Waypoint = 2,
        Reached = 3,
        ActionStart = 4,
        ActionEnd = 5,
        Progress = 6,
        Done = 7,
        Failed = 8,
        Warning = 9,
        Waiting = 10,
        Yielding = 11,
        CycleBegin = 12,
    }
}

wire_codes! {
    Phase {
        NeedPlan = 0,
        Flying = 1,
        Acting = 2,
        Waiting = 3,
        Done = 4,
        Failed = 5,
    }
}

wire_codes! {
    PlanPart {
        Prefix = 0,
        Cycle = 1,
        Home = 2,
    }
}

pub use crate::navigate::vocabulary::{HlKind, Phase, PlanPart};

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
