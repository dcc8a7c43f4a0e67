//! The mission executive, where the processes and their I/O live: the coordinator (`kestrel run`),
//! the agent shell (`kestrel agent`) that runs a navigator, the protocol both sides speak, and the
//! run report.

pub mod agent;
pub mod coordinator;
pub mod deployment;
pub mod protocol;
pub mod report;
pub mod serve;

/// Settings of a run (command-line flags of `kestrel run`; passed on to every agent).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunSettings {
    /// Lockstep tick: simulated time per step of every agent, s. Default 0.02 (states at 50 Hz).
    pub tick_s: f64,
    /// Pace the run at wall-clock speed. Default false (as fast as possible).
    pub realtime: bool,
    /// An agent that sends no heartbeat for this long (wall time) is declared dead, s. Default 1.
    pub heartbeat_timeout_s: f64,
    /// A goal counts as reached within this distance, m. Default 0.1.
    pub reach_tolerance_m: f64,
    /// Time allowed after a trajectory ends to come within the tolerance, s. Default 5.
    pub reach_timeout_s: f64,
    /// Peak acceleration of the timed paths, m/s². Default 2.
    pub max_acceleration: f64,
    /// Margin added to the sum of two agents' safety radii when planning, m. Default 0.08.
    pub separation_margin_m: f64,
    /// Margin kept from regions a segment must not cross, m. Default 0.05.
    pub keep_out_margin_m: f64,
    /// Start delays tried to avoid a conflict: 0, step, 2·step, … up to `max_delay_steps` steps.
    /// Defaults 0.5 s and 10.
    pub delay_step_s: f64,
    pub max_delay_steps: u32,
    /// After all delays conflict, ask again after this long, s. Default 1.
    pub retry_s: f64,
    /// Give up on a goal after waiting this long for a conflict-free segment, s. Default 120.
    pub max_wait_s: f64,
    /// Spacing of published trajectory points, s. Default 0.1.
    pub occupancy_dt_s: f64,
    /// The run fails when simulated time passes this, s. Default 900.
    pub max_sim_time_s: f64,
    /// Before blocking on an event, spin (yielding) this long for the answer, µs; 0 blocks at once.
    /// Default 50.
    pub spin_us: u64,
    /// HL round trips (coordinator → agent → coordinator) timed before the start, per agent;
    /// 0 (the default) times none. `kestrel bench run` uses 1000.
    pub ping_rounds: u32,
    /// An idle agent, or a waiting one of lower priority, moves aside when another agent's intent
    /// passes its hover point. Default true; false leaves only the coordinator's backstop (breaking
    /// cycles of waits), for comparison and for tests of it.
    #[serde(default = "yes")]
    pub yield_to_intents: bool,
    /// Agents on other hosts must send their first heartbeat within this long of the start (their
    /// host's `kestrel serve` hears of the run, starts them, and they open the services), s.
    /// Default 15.
    #[serde(default = "host_join_timeout")]
    pub host_join_timeout_s: f64,
}

fn host_join_timeout() -> f64 {
    15.0
}

fn yes() -> bool {
    true
}

impl Default for RunSettings {
    fn default() -> Self {
        Self {
            tick_s: 0.02,
            realtime: false,
            heartbeat_timeout_s: 1.0,
            reach_tolerance_m: 0.1,
            reach_timeout_s: 5.0,
            max_acceleration: 2.0,
            separation_margin_m: 0.08,
            keep_out_margin_m: 0.05,
            delay_step_s: 0.5,
            max_delay_steps: 10,
            retry_s: 1.0,
            max_wait_s: 120.0,
            occupancy_dt_s: 0.1,
            max_sim_time_s: 900.0,
            spin_us: 50,
            ping_rounds: 0,
            yield_to_intents: true,
            host_join_timeout_s: host_join_timeout(),
        }
    }
}

/// 64-bit FNV-1a over the bytes fed to it: stable across platforms and compiler versions, unlike
/// the standard library's hasher. For derived seeds and digests, not for security.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn feed(&mut self, bytes: &[u8]) -> &mut Self {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        self
    }

    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// A seed derived from the mission's seed, an agent's name and a purpose ([`Fnv1a`]).
pub fn derive_seed(seed: u64, agent: &str, purpose: &str) -> u64 {
    Fnv1a::default()
        .feed(&seed.to_le_bytes())
        .feed(agent.as_bytes())
        .feed(&[0])
        .feed(purpose.as_bytes())
        .finish()
}

#[cfg(test)]
mod tests {
    #[test]
    fn derived_seeds_are_fnv1a_of_seed_agent_and_purpose() {
        // FNV-1a of 7u64 (little endian), "uav1", 0, "sim", computed independently.
        assert_eq!(super::derive_seed(7, "uav1", "sim"), 0x8010_ac68_3af9_34c6);
        assert_ne!(
            super::derive_seed(7, "uav1", "sim"),
            super::derive_seed(7, "uav1", "sensors")
        );
    }
}
