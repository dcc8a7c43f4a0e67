//! `kestrel fly` (feature `crazyflie`): a finished run flown on real Crazyflies over Bitcraze's
//! Rust library. The trajectories are the ones `kestrel export --format crazyswarm2` fits and checks;
//! each vehicle is connected, checked (battery, positioning, placed under its start), loaded (its
//! pieces written into its trajectory memory and defined), taken off, sent to its start, and the
//! fleet's trajectories are started together. The flight is watched on the vehicles' own position
//! estimates, logged over the link: every vehicle is landed on Ctrl-C, on a lost link, on a vehicle
//! leaving the geofence around the world's bounds, or on one further than `max_deviation_m` from its
//! trajectory. What the vehicles reported is recorded like a simulated run (`flight.rrd`: the
//! measured poses beside the planned ones) and judged by the same runtime monitor
//! (`flight.json`: the task verdict of the real flight).
//!
//! An I/O edge like `executive`: it talks to radios and keeps the wall clock (tokio's, which the
//! tests pause and advance).

mod settings;
pub use settings::FlySettings;

#[cfg(feature = "crazyflie")]
pub mod fake;
#[cfg(feature = "crazyflie")]
pub mod fleet;
#[cfg(feature = "crazyflie")]
mod flight;
#[cfg(feature = "crazyflie")]
pub mod report;
#[cfg(feature = "crazyflie")]
pub mod vehicle;
#[cfg(feature = "crazyflie")]
pub use flight::{Abort, Flight, FlightLog, FlyError, Measured, fly_fleet, radio_context};

#[cfg(all(test, feature = "crazyflie"))]
mod tests;
