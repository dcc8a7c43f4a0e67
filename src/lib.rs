//! kestrel: a multi-agent mission executive for quadrotors. A mission file describes a 3-D world and
//! agents with tasks in Linear Temporal Logic; kestrel validates it, plans, flies it in simulation and
//! records every step for the Rerun viewer.
//!
//! The algorithm modules (`ltl`, `world`, `plan`, `motion`, `dynamics`, `geometry`) are pure: no I/O, clock or global
//! randomness. `mission` reads files at its edge; `record` writes recordings.

pub mod bench;
pub mod comm;
pub mod dynamics;
pub mod executive;
pub mod geometry;
pub mod ltl;
pub mod mission;
pub mod motion;
pub mod plan;
pub mod record;
pub mod world;
