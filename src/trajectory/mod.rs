//! Timed paths: minimum-jerk pieces along a polyline, DMOC node motions, holds, and the space–time
//! occupancy agents publish so that the others plan around them; and the septic piecewise
//! polynomials a real vehicle flies, fitted to a flight.

pub mod polynomial;
pub mod sipp;
pub mod spacetime;
pub mod timing;

pub use spacetime::{Occupancy, first_conflict};
pub use timing::{NodeMotion, TimingLimits, Trajectory};
