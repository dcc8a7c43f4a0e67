//! Low-level motion planning: BiTRRT paths between high-level waypoints.

pub mod bitrrt;
