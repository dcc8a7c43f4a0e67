//! Geometric path planning in an agent's configuration space: BiTRRT between the high-level plan's
//! waypoints.

pub mod bitrrt;
