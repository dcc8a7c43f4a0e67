//! The mission executive, where the processes and their I/O live: the coordinator (`kestrel run`),
//! the agent shell (`kestrel agent`) that runs a navigator, the protocol both sides speak, and the
//! run report.

pub mod agent;
pub mod coordinator;
pub mod deployment;
pub mod protocol;
pub mod report;
pub mod serve;
mod watchdog;

use crate::navigate::NavigatorSettings;

/// Settings of a run (command-line flags of `kestrel run`; passed on to every agent).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunSettings {
    /// Lockstep tick: simulated time per step of every agent, s. Default 0.02 (states at 50 Hz).
    pub tick_s: f64,
    /// Pace the run at wall-clock speed. Default false (as fast as possible).
    pub realtime: bool,
    /// Paced, simulated seconds per wall-clock second. Default 1.
    #[serde(default = "realtime_speed")]
    pub realtime_speed: f64,
    /// An agent that sends no heartbeat for this long (wall time) is declared dead, s. Default 1.
    pub heartbeat_timeout_s: f64,
    /// The run fails when simulated time passes this, s. Default 900.
    pub max_sim_time_s: f64,
    /// Before blocking on an event, spin (yielding) this long for the answer, µs; 0 blocks at once.
    /// Default 50.
    pub spin_us: u64,
    /// HL round trips (coordinator → agent → coordinator) timed before the start, per agent;
    /// 0 (the default) times none. `kestrel bench run` uses 1000.
    pub ping_rounds: u32,
    /// Agents on other hosts must send their first heartbeat within this long of the start (their
    /// host's `kestrel serve` hears of the run, starts them, and they open the services), s.
    /// Default 15.
    #[serde(default = "host_join_timeout")]
    pub host_join_timeout_s: f64,
    /// An agent process of this host must send its first heartbeat within this long of its launch
    /// (wall time), s; until then it is starting, and the heartbeat timeout does not apply. Its
    /// heartbeat starts before it loads the mission, so this only catches a process that hangs
    /// at its very start. Default 60.
    #[serde(default = "start_timeout")]
    pub start_timeout_s: f64,
    /// How much longer than the heartbeat timeout the other side of a link between hosts is waited
    /// for when it goes silent (agents of another host, or the coordinator for `kestrel serve`),
    /// s: a link that comes back within it loses only wall time — the lockstep waits for the
    /// silent agents' states and resumes where it stopped — and the coordinator's recording says
    /// when and for how long. Agents of the coordinator's own host are not concerned. Default 5.
    #[serde(default = "link_grace")]
    pub link_grace_s: f64,
    /// What the run does when a flying agent is lost (its process dies, or falls silent past the
    /// heartbeat timeout). Default [`AgentLoss::Reassign`].
    #[serde(default)]
    pub on_agent_loss: AgentLoss,
    /// How the agents' navigators coordinate (on the wire, its fields stand beside these).
    #[serde(flatten)]
    pub navigation: NavigatorSettings,
}

/// What a run does when one of its flying agents is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentLoss {
    /// The run fails at once, naming the agent.
    Fail,
    /// The others fly on: the lost agent's last published trajectory stays occupied space for
    /// them, its task counts as not satisfied, and the report says when and how it was lost.
    Continue,
    /// As `continue`, and what remains of its task — the lost agent's automaton in the states
    /// its flown trace reached — goes to the survivor whose bid (the cost of its own task and
    /// the remainder conjoined) is least, or the report says why nobody could take it. The
    /// default.
    #[default]
    Reassign,
}

fn realtime_speed() -> f64 {
    1.0
}

fn start_timeout() -> f64 {
    60.0
}

fn host_join_timeout() -> f64 {
    15.0
}

fn link_grace() -> f64 {
    5.0
}

impl Default for RunSettings {
    fn default() -> Self {
        Self {
            tick_s: 0.02,
            realtime: false,
            realtime_speed: realtime_speed(),
            heartbeat_timeout_s: 1.0,
            max_sim_time_s: 900.0,
            spin_us: 50,
            ping_rounds: 0,
            host_join_timeout_s: host_join_timeout(),
            start_timeout_s: start_timeout(),
            link_grace_s: link_grace(),
            on_agent_loss: AgentLoss::Reassign,
            navigation: NavigatorSettings::default(),
        }
    }
}
