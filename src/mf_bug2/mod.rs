//! MF-BUG2 (thesis ch. 4): reaching a goal in an unknown multi-floor building while searching for a
//! cue, knowing only the agent's own 2-D position, the floors' 2-D goal estimates and where the
//! passages between floors are. On each floor [`Bug2`] flies to the goal estimate; reached (or found
//! enclosed) without the cue, the passage graph ([`PassageGraph`]) gives the way to the next floor
//! in the search direction; BUG2 flies to that passage, the agent centres over it, changes floor
//! vertically, and the search goes on — until the cue is detected or the last floor is searched.
//!
//! [`Pilot`] turns the decisions into a reference for the tracking controller at every physics
//! step: it takes the readings (laser, position fix, cue sensor) at their rates from the true state,
//! and moves a carrot with the commanded velocity under an acceleration limit.

//!
//! - `bug2`: BUG2 on one floor, from the laser's returns;
//! - `passages`: the graph of the passages between floors and the search's route over it;
//! - `pilot`: the search across floors and the pilot that flies its decisions.
//!
//! Pure: readings come from the simulated sensors, randomness from a seed.

pub mod bug2;
pub mod passages;
pub mod pilot;

pub use pilot::{
    Bug2Flight, Bug2Task, Command, Direction, MfBug2, Note, NoteKind, OnStep, Outcome, Pilot,
    Reading, Stage, Target, fly_building,
};
