//! Timed paths: minimum-jerk pieces along a polyline, DMOC node motions, holds, and the space–time
//! occupancy agents publish so that the others plan around them.

pub mod sipp;
pub mod spacetime;
pub mod timing;

pub use spacetime::{Occupancy, first_conflict};
pub use timing::{NodeMotion, TimingLimits, Trajectory};
