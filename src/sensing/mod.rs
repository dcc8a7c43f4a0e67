//! Simulated onboard sensors of a minimal-information navigator (thesis ch. 4): a 2-D laser range
//! finder, a cue sensor and a noisy 2-D position (UWB). Pure and seeded: the caller gives the true
//! state and the random stream, so the same seed gives the same readings.

pub mod cue;
pub mod laser;

pub use cue::{CueSensorSettings, PositionSettings};
pub use laser::{LaserSettings, Scan, Section};
