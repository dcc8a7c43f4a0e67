//! Low-level motion planning: BiTRRT paths between high-level waypoints, and the pieces of trajectory
//! optimization (QP interface, collocation).

pub mod bitrrt;
pub mod collocation;
pub mod dmoc;
pub mod dmoc_group;
pub mod free_time;
pub mod qp;
pub mod riccati;
pub mod segment;
pub mod spacetime;
pub mod sqp;
pub mod timing;
