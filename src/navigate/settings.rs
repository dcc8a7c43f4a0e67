//! How navigators coordinate: reaching goals, timing paths, keeping apart, waiting and yielding.
//! Set per run (`kestrel run`'s flags); the agent shell passes them to its navigator.

/// Settings of the navigators' coordination. On the wire they travel inside the run's settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NavigatorSettings {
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
    /// An idle agent, or a waiting one of lower priority, moves aside when another agent's intent
    /// passes its hover point. Default true; false leaves only the coordinator's backstop (breaking
    /// cycles of waits), for comparison and for tests of it.
    #[serde(default = "yes")]
    pub yield_to_intents: bool,
    /// When no start delay clears a segment, plan around the others in space and time
    /// (safe-interval planning over the octree's free leaves) before waiting. Default true; false
    /// only delays and waits, for comparison.
    #[serde(default = "yes")]
    pub space_time_detours: bool,
}

fn yes() -> bool {
    true
}

impl Default for NavigatorSettings {
    fn default() -> Self {
        Self {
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
            yield_to_intents: true,
            space_time_detours: true,
        }
    }
}
