//! The messages agents and the coordinator exchange: fixed-size `#[repr(C)]` types with explicit
//! iceoryx2 type names (every process must agree on the layout), kinds as `u32` codes (their meaning is
//! the executive protocol's), text in fixed byte buffers. Trajectories travel as slices of [`TrajectoryPoint`].

use iceoryx2::prelude::ZeroCopySend;

/// Bytes of text a message can carry (longer text is cut at a character boundary).
pub const TEXT_BYTES: usize = 96;

/// Fixed-size UTF-8 text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::Text")]
pub struct Text {
    len: u32,
    bytes: [u8; TEXT_BYTES],
}

impl Text {
    pub fn new(s: &str) -> Self {
        let mut end = s.len().min(TEXT_BYTES);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0; TEXT_BYTES];
        bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
        Self {
            len: end as u32,
            bytes,
        }
    }

    pub fn as_str(&self) -> &str {
        let n = (self.len as usize).min(TEXT_BYTES);
        std::str::from_utf8(&self.bytes[..n]).unwrap_or("")
    }
}

/// Coordinator → agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::Command")]
pub struct Command {
    pub kind: u32,
    pub agent: u32,
    pub tick: u64,
    /// How many trajectories all agents together had published when the command was sent, as the
    /// coordinator counted them: an agent reads the others' trajectories only once it has seen as
    /// many (across hosts they travel on another channel than the command and may come later).
    pub trajectories: u64,
    pub text: Text,
}

/// Agent → coordinator, the lockstep handshake.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::Reply")]
pub struct Reply {
    pub kind: u32,
    pub agent: u32,
    pub tick: u64,
    /// For `Stepped`: 1 when the agent wants a planning turn in this tick.
    pub wants_plan: u32,
    /// For `Stepped`: 1 when the agent has finished its task and hovers.
    pub done: u32,
    /// How many HL messages, vehicle states and trajectories the agent had published when it replied:
    /// the coordinator reads on only once it has received them all, so that what it records of a
    /// tick does not depend on which channel was faster.
    pub sent: [u64; 3],
    pub text: Text,
}

/// Agent → everyone: what the agent is doing.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::HlMessage")]
pub struct HlMessage {
    pub kind: u32,
    pub agent: u32,
    pub tick: u64,
    /// s.
    pub sim_time: f64,
    /// Goal index, or Büchi state for `Progress`.
    pub index: u32,
    /// 0 prefix, 1 cycle (for plan entries and waypoints); cycles completed for `Progress`.
    pub part: u32,
    /// m.
    pub position: [f64; 3],
    /// The agent the message is about (for `Waiting`, the one in the way); `u32::MAX` for none.
    pub other: u32,
    /// 1 for the agent's first HL message, then counting up (stamped by the bus).
    pub sequence: u64,
    pub text: Text,
}

/// The heartbeat's `agent` when the coordinator sends it (agents on other hosts watch it).
pub const COORDINATOR: u32 = u32::MAX;

/// Agent → coordinator, from a separate thread: the process is alive; and coordinator → the hosts
/// that serve agents (`agent` = [`COORDINATOR`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::Heartbeat")]
pub struct Heartbeat {
    pub agent: u32,
    pub sequence: u64,
}

/// Agent → everyone, every tick (the thesis's LL-Comm).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::VehicleState")]
pub struct VehicleState {
    pub agent: u32,
    /// Phase code (see the executive's agent phases).
    pub phase: u32,
    pub tick: u64,
    /// s.
    pub sim_time: f64,
    /// m.
    pub position: [f64; 3],
    /// m/s.
    pub velocity: [f64; 3],
    /// world_from_body as a unit quaternion (x, y, z, w).
    pub attitude: [f64; 4],
    /// rpm.
    pub rotor_speeds: [f64; 4],
    /// Goal being flown to.
    pub goal: u32,
    /// Suffix cycles completed.
    pub cycles: u32,
    /// 1 for the agent's first state, then counting up (stamped by the bus).
    pub sequence: u64,
}

/// User header of a trajectory slice: whose, which segment, and whether it is committed (0) or an
/// intent (1: what the agent would fly but waits for, blocked since `blocked_since`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::TrajectoryHeader")]
pub struct TrajectoryHeader {
    pub agent: u32,
    pub segment: u32,
    pub intent: u32,
    /// 1 for the agent's first trajectory, then counting up (stamped by the bus).
    pub sequence: u64,
    /// For an intent: since when the agent has been blocked on its goal, s of simulated time.
    pub blocked_since: f64,
}

/// One point of a published trajectory (a segment, then the hover at its end).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::TrajectoryPoint")]
pub struct TrajectoryPoint {
    /// s.
    pub time: f64,
    /// m.
    pub position: [f64; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_cut_at_a_character_boundary() {
        let long = "é".repeat(100);
        let t = Text::new(&long);
        assert_eq!(t.as_str().len(), 96);
        assert_eq!(Text::new("grasp").as_str(), "grasp");
    }
}
