//! Rerun recordings: a deterministic `.rrd` writer, its repair after a hard kill, the blueprint, and
//! the world scene.

pub mod blueprint;
pub mod bug2;
pub mod corridor;
pub mod dmoc;
pub mod flight;
pub mod flown;
pub mod plan;
pub mod repair;
pub mod rrd;
pub mod scene;

pub use rrd::{RecordError, RrdWriter};

/// Application id of every kestrel recording (the viewer groups recordings by it).
pub const APP_ID: &str = "kestrel";

/// Simulated time, seconds.
pub const SIM_TIME: &str = "sim_time";
