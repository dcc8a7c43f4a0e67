//! The navigator seam: what an agent decides, apart from how its process talks and records. A
//! navigator is a pure state machine — it is given simulated time, its own vehicle's state and what the
//! other agents published, and returns the motion to fly and the [`Event`]s to announce or record. It
//! never touches iceoryx2, Rerun, files or the clock (wall time, for the report's planning times, comes
//! in as a function); the agent shell (`executive::agent`) turns its events into HL messages and
//! recording entries, steps the simulator along its trajectory and publishes it.
//!
//! - `map`: the map-based navigator of chapter 6 (HL plan → BiTRRT → DMOC → tracking), with its
//!   `itinerary` of goals and the Büchi `monitor` of the executed trace; it hands the stretches of
//!   its trajectory that run through a corridor to the camera-only law of chapter 5 ([`crate::servo`]).
//! - `bug2_navigator`: the minimal-information multi-floor search of chapter 4 ([`crate::mf_bug2`])
//!   behind the seam.
//! - `vocabulary`: what navigators announce and report (phases, plan parts, announcement kinds);
//!   `settings`: how they coordinate ([`NavigatorSettings`]).
//!
//! Above the algorithms and `scenario`, below `executive`: nothing here knows processes or wires.

pub mod bug2_navigator;
pub mod detour;
pub mod failure;
pub mod itinerary;
pub mod map;
pub mod monitor;
pub mod parking;
pub mod settings;
pub mod take_over;
pub mod vocabulary;

use nalgebra::Vector3;

pub use failure::Failure;
pub use settings::NavigatorSettings;
pub use vocabulary::{HlKind, Phase, PlanPart};

use crate::path::bitrrt::BitrrtPath;
use crate::trajectory::{Occupancy, Trajectory};

pub use map::MapNavigator;
pub use monitor::Verdict;
pub use take_over::{Remainder, TakenOver};

/// A navigator's own vehicle after a tick of the simulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OwnState {
    /// Simulated time, s.
    pub time: f64,
    /// Position of the body, world frame, m.
    pub position: Vector3<f64>,
}

/// What the other agents published: their committed motions (by agent index; `None` before an
/// agent's first), a version bumped on every commitment, so a navigator can tell that they moved, and
/// their intents — the motion an agent would fly but waits for, because someone is in its way — with
/// since when it has been blocked (its priority: the longer, the higher).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Others {
    pub occupancy: Vec<Option<Occupancy>>,
    pub intents: Vec<Option<Occupancy>>,
    /// s of simulated time, beside each intent.
    pub blocked_since: Vec<Option<f64>>,
    pub version: u64,
    /// Agents known to be down: their occupancy is where they came down, for ever; nothing they
    /// published before arriving late replaces it.
    pub down: Vec<bool>,
}

impl Others {
    /// No publication yet from any of `agents` agents.
    pub fn new(agents: usize) -> Self {
        Self {
            occupancy: vec![None; agents],
            intents: vec![None; agents],
            blocked_since: vec![None; agents],
            version: 0,
            down: vec![false; agents],
        }
    }

    /// Agent `agent` is down: it occupies `at` (its radius `radius`, m) from `t` (s) on.
    pub fn set_down(&mut self, agent: usize, at: Vector3<f64>, t: f64, radius: f64) {
        let Some(flag) = self.down.get_mut(agent) else {
            return;
        };
        *flag = true;
        if let Some(intent) = self.intents.get_mut(agent) {
            *intent = None;
        }
        if let Some(since) = self.blocked_since.get_mut(agent) {
            *since = None;
        }
        if let Some(slot) = self.occupancy.get_mut(agent) {
            *slot = Some(Occupancy {
                agent,
                radius,
                samples: vec![(t, at)],
            });
            self.version += 1;
        }
    }

    /// Records agent `agent`'s newly committed motion (which ends its intent).
    pub fn publish(&mut self, occupancy: Occupancy) {
        if self.down.get(occupancy.agent).copied().unwrap_or(false) {
            return;
        }
        if let Some(intent) = self.intents.get_mut(occupancy.agent) {
            *intent = None;
        }
        if let Some(since) = self.blocked_since.get_mut(occupancy.agent) {
            *since = None;
        }
        if let Some(slot) = self.occupancy.get_mut(occupancy.agent) {
            *slot = Some(occupancy);
            self.version += 1;
        }
    }

    /// Records the motion agent `agent` waits to fly, blocked since `blocked_since` (s).
    pub fn publish_intent(&mut self, intent: Occupancy, blocked_since: f64) {
        if self.down.get(intent.agent).copied().unwrap_or(false) {
            return;
        }
        if let Some(since) = self.blocked_since.get_mut(intent.agent) {
            *since = Some(blocked_since);
        }
        if let Some(slot) = self.intents.get_mut(intent.agent) {
            *slot = Some(intent);
        }
    }

    /// Every motion published so far.
    pub fn published(&self) -> impl Iterator<Item = &Occupancy> {
        self.occupancy.iter().flatten()
    }
}

/// How loud a recorded line is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Warn,
    Error,
}

/// Something the shell announces or records for a navigator, at the simulated time of the call that
/// produced it, in the order produced. Entities are relative to the agent's `agents/<name>/`.
#[derive(Debug, Clone)]
pub enum Event {
    /// An HL message: its kind, the goal index within its part of the plan, the part (none for messages
    /// about the whole agent), where, and a line of text.
    Announce {
        kind: HlKind,
        index: u32,
        part: Option<PlanPart>,
        position: Vector3<f64>,
        text: String,
        /// The agent it is about (for `Waiting`, the one in the way).
        other: Option<usize>,
    },
    /// Something the user should see: an HL warning about goal `index` and a warning in the
    /// recording; the report lists it once.
    Warning {
        index: u32,
        position: Vector3<f64>,
        text: String,
    },
    /// A line in the recording on `entity`, with a level or without one.
    Log {
        entity: String,
        level: Option<Level>,
        text: String,
    },
    /// The trees and paths of a BiTRRT search, recorded under `entity`.
    Bitrrt {
        entity: String,
        path: Box<BitrrtPath>,
    },
    /// The KKT residual of each SQP iteration of a DMOC solve, recorded under `entity` on the
    /// `sqp_iteration` timeline.
    Convergence { entity: String, kkt: Vec<f64> },
    /// A polyline recorded once (not on a timeline) under `entity`.
    Polyline {
        entity: String,
        points: Vec<Vector3<f64>>,
    },
    /// The navigator committed to a new trajectory: publish it for the others.
    Commit,
    /// The navigator waits to fly `trajectory`, blocked since `blocked_since` (s): publish it as its
    /// intent, so that idle agents in its way, and waiting ones blocked for less long, move aside.
    Intent {
        trajectory: Trajectory,
        blocked_since: f64,
    },
    /// Something an MF-BUG2 search did (a hit or leave point, a route, a floor, the cue), for its
    /// recording.
    Search(crate::mf_bug2::Note),
}

/// What a navigator counts for the run report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tally {
    /// The monitor's verdict on the executed trace, once given.
    pub verdict: Option<Verdict>,
    pub cycles: u32,
    pub goals_reached: u32,
    pub segments: u32,
    /// Segments flown on a DMOC trajectory.
    pub dmoc_segments: u32,
    /// DMOC solves, including those of segments that then waited or were planned again.
    pub dmoc_solves: u32,
    /// Wall time of low-level planning, and of the DMOC part of it, s.
    pub ll_planning_s: f64,
    pub dmoc_s: f64,
    /// Planning turns that found no conflict-free segment and waited.
    pub waits: u32,
    /// Times the agent moved aside for another one.
    pub yields: u32,
    /// Simulated time lost to the others: waiting for a conflict-free segment and start delays, s.
    pub lost_s: f64,
    /// Why the navigator failed, if it did.
    pub failure: Option<Failure>,
    /// The actions and cycles the monitor's trace held, on simulated time.
    pub trace: monitor::TraceMarks,
    /// Plans searched again after an event; the wall time of those searches and of the first
    /// segment planned after each (BiTRRT and DMOC), s.
    pub revisions: u32,
    pub revision_s: f64,
    pub revision_ll_s: f64,
    /// Tasks taken over from lost agents, in the order taken.
    pub taken: Vec<TakenOver>,
    /// Wall time of its bids (each a search of the joint plan), s.
    pub bid_s: f64,
}

/// An agent's decisions, run by the agent shell: `start` once, then per lockstep tick `tick` after
/// the simulator stepped, and `plan_turn` whenever the coordinator grants this agent its turn.
pub trait Navigator {
    /// Before the first tick: announces the plan; `Err` says why there is none (the agent fails
    /// before it starts).
    fn start(&mut self, events: &mut Vec<Event>) -> Result<(), Failure>;

    /// The motion to fly: the simulator tracks it, the others plan around it.
    fn trajectory(&self) -> &Trajectory;

    /// The heading to fly at simulated time `t`, rad.
    fn heading(&self, t: f64) -> f64;

    /// The corridor the camera flies at `t`, if any: the shell then flies by the camera alone
    /// ([`corridor::CameraLeg`], at the trajectory's speed along the axis) instead of tracking the
    /// trajectory, and hands back to it at the window's end.
    fn camera_window(&self, t: f64) -> Option<&crate::servo::CameraWindow>;

    /// A navigator that flies by its own sensors gives each physics step's reference itself, from
    /// the vehicle's true `state` at `t` (which its simulated sensors read) and what the others
    /// published; the default, `None`, tracks [`Navigator::trajectory`].
    fn steer(
        &mut self,
        _state: &crate::dynamics::rigid_body::BodyState,
        _t: f64,
        _dt: f64,
        _others: &Others,
        _events: &mut Vec<Event>,
    ) -> Option<crate::dynamics::controller::Reference> {
        None
    }

    /// The MF-BUG2 pilot, for the recording of its scans and modes, if the navigator has one.
    fn pilot(&self) -> Option<&crate::mf_bug2::Pilot> {
        None
    }

    /// After the simulator reached `own.time`: phase changes (a goal reached, an action over),
    /// monitoring of the executed trace, and moving aside for another agent whose intent is blocked.
    fn tick(&mut self, own: &OwnState, others: &Others, events: &mut Vec<Event>);

    /// This agent's planning turn, with what the other agents published.
    fn plan_turn(&mut self, own: &OwnState, others: &Others, events: &mut Vec<Event>);

    /// Moves aside now, if it is waiting or done: the coordinator found it in a cycle of waits.
    /// Returns whether it does.
    fn yield_now(&mut self, own: &OwnState, others: &Others, events: &mut Vec<Event>) -> bool;

    /// What flying `remainder` besides what remains of its own task would cost this agent, from
    /// where it is: the cost of the cheapest lasso of the two automata conjoined. `Err` says why
    /// it cannot take it over.
    fn bid(&mut self, _own: &OwnState, _remainder: &Remainder) -> Result<f64, String> {
        Err("it navigates without a map and plans no task".into())
    }

    /// Takes `remainder` over: from its next planning turn it flies its own task and this one
    /// together, and monitors both. `Err` says why it cannot.
    fn take_over(
        &mut self,
        _own: &OwnState,
        _remainder: &Remainder,
        _events: &mut Vec<Event>,
    ) -> Result<(), String> {
        Err("it navigates without a map and plans no task".into())
    }

    /// Agent `agent` is down where `others` now holds it: a flight that would run into it stops
    /// short, and plans around it at its next turn.
    fn other_down(
        &mut self,
        _own: &OwnState,
        _others: &Others,
        _agent: usize,
        _events: &mut Vec<Event>,
    ) {
    }

    /// Stops the navigator for a reason outside it (the simulator failed): it fails and hovers.
    fn abort(&mut self, own: &OwnState, why: String, events: &mut Vec<Event>);

    /// The run is over (`why`: an interruption, the coordinator gone): the verdict, if not given yet.
    fn finish(&mut self, why: Option<&str>);

    fn phase(&self) -> Phase;

    /// The index of the goal being flown, for the state messages.
    fn goal(&self) -> u32;

    fn tally(&self) -> &Tally;
}
