//! The MF-BUG2 search and its pilot: the floor-by-floor decisions ([`MfBug2`]) and the reference
//! they make for the tracking controller ([`Pilot`]); [`fly_building`] flies a whole search.

use nalgebra::{Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::bug2::{Bug2, Bug2Settings, Mode, Step, Transition};
use super::passages::{PassageGraph, Route};
use crate::dynamics::controller::Reference;
use crate::dynamics::rigid_body::BodyState;
use crate::sensing::{CueSensorSettings, LaserSettings, PositionSettings, Scan, Section};
use crate::world::World;
use crate::world::building::Building;

/// Which way the search goes through the floors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Up,
    Down,
}

/// An MF-BUG2 agent's task and sensors, as the mission gives them (`navigation = "mf_bug2"`).
#[derive(Debug, Clone, PartialEq)]
pub struct Bug2Task {
    /// The 2-D goal estimate of each floor (by floor index), m.
    pub goals: Vec<Vector2<f64>>,
    pub direction: Direction,
    /// The cue searched for (index into the building's cues); without one, the task is to reach the
    /// last floor's goal estimate.
    pub cue: Option<usize>,
    /// Flight height above each floor's level, m.
    pub altitude: f64,
    pub laser: LaserSettings,
    pub cue_sensor: CueSensorSettings,
    pub position: PositionSettings,
}

impl Bug2Task {
    /// The flight height on `floor`, m.
    pub fn height(&self, building: &Building, floor: usize) -> f64 {
        building.floors[floor].level + self.altitude
    }
}

/// How an MF-BUG2 search ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// The cue sensor detected the cue at `at` (the true position then), m.
    CueFound { at: [f64; 3] },
    /// No cue to search for, and the last floor's goal estimate was reached.
    GoalReached,
    /// Every floor in the search direction was searched without detecting the cue.
    Exhausted,
    /// No known passage leads on from floor `floor` (each one tried was unreachable).
    Trapped { floor: usize },
}

impl Outcome {
    /// Whether the task was met: the cue found, or (without a cue) the goal reached.
    pub fn success(&self) -> bool {
        matches!(self, Outcome::CueFound { .. } | Outcome::GoalReached)
    }

    /// Its name in the reports: cue_found, goal_reached, exhausted or trapped.
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::CueFound { .. } => "cue_found",
            Outcome::GoalReached => "goal_reached",
            Outcome::Exhausted => "exhausted",
            Outcome::Trapped { .. } => "trapped",
        }
    }
}

/// Where BUG2 flies on the current floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// The floor's goal estimate (the search).
    Goal,
    /// Passage `passage`, on the way to floor `to`.
    Passage { passage: usize, to: usize },
}

/// What MF-BUG2 is doing.
#[derive(Debug, Clone, PartialEq)]
pub enum Stage {
    Floor {
        floor: usize,
        bug: Bug2,
        target: Target,
    },
    /// Centring over passage `passage`, then climbing or descending to floor `to`.
    Transit {
        passage: usize,
        from: usize,
        to: usize,
        centred: bool,
    },
    Done(Outcome),
}

impl Stage {
    /// A short name for the recording's mode plot and the messages: motion_to_goal,
    /// boundary_following, transit, done.
    pub fn mode_name(&self) -> &'static str {
        match self {
            Stage::Floor { bug, .. } => match bug.mode {
                Mode::MotionToGoal => "motion_to_goal",
                Mode::Following { .. } => "boundary_following",
            },
            Stage::Transit { .. } => "transit",
            Stage::Done(_) => "done",
        }
    }

    /// The mode as a number for a plot: 0 motion to goal, 1 boundary following, 2 transit, 3 done.
    pub fn mode_code(&self) -> u8 {
        match self {
            Stage::Floor { bug, .. } => match bug.mode {
                Mode::MotionToGoal => 0,
                Mode::Following { .. } => 1,
            },
            Stage::Transit { .. } => 2,
            Stage::Done(_) => 3,
        }
    }
}

/// Something MF-BUG2 did, for the recording and the messages, at the true position `at`.
#[derive(Debug, Clone, PartialEq)]
pub struct Note {
    pub kind: NoteKind,
    pub at: Vector3<f64>,
    pub text: String,
}

#[derive(Debug, Clone, PartialEq)]
pub enum NoteKind {
    Hit,
    Leave,
    /// A goal estimate or a passage found enclosed.
    Unreachable,
    /// A route through the passage graph (its nodes, at flight height).
    Route(Vec<Vector3<f64>>),
    /// A new floor reached, or a floor's goal estimate reached.
    Floor,
    Cue,
    Done,
}

/// What to fly until the next decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Horizontal velocity, m/s.
    pub velocity: Vector2<f64>,
    /// Height to hold or reach, m.
    pub height: f64,
}

/// The MF-BUG2 decisions: the stage, the floors searched, the passages found unreachable.
#[derive(Debug, Clone, PartialEq)]
pub struct MfBug2 {
    pub task: Bug2Task,
    pub settings: Bug2Settings,
    pub stage: Stage,
    /// Floors whose goal estimate was reached (or found enclosed), in order.
    pub searched: Vec<usize>,
    /// (passage, floor) pairs found unreachable.
    pub blocked: Vec<(usize, usize)>,
    /// Floors visited, in order (the start floor first).
    pub visited: Vec<usize>,
}

impl MfBug2 {
    /// Starts on `floor` at `fix`, searching it first.
    pub fn new(task: Bug2Task, settings: Bug2Settings, floor: usize, fix: Vector2<f64>) -> Self {
        let goal = task.goals[floor];
        Self {
            stage: Stage::Floor {
                floor,
                bug: Bug2::new(fix, goal),
                target: Target::Goal,
            },
            task,
            settings,
            searched: Vec::new(),
            blocked: Vec::new(),
            visited: vec![floor],
        }
    }

    /// The flight height on `floor`, m.
    pub fn height(&self, building: &Building, floor: usize) -> f64 {
        self.task.height(building, floor)
    }

    /// The floor after `floor` in the search direction, if any.
    fn next_floor(&self, building: &Building, floor: usize) -> Option<usize> {
        match self.task.direction {
            Direction::Up => (floor + 1 < building.floors.len()).then_some(floor + 1),
            Direction::Down => floor.checked_sub(1),
        }
    }

    /// One decision from the position fix, the height, the scan and the cue reading; `at` is the
    /// true position, for the notes.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        building: &Building,
        fix: &Vector2<f64>,
        z: f64,
        scan: &Scan,
        cue_seen: bool,
        at: &Vector3<f64>,
        notes: &mut Vec<Note>,
    ) -> Command {
        let hover = Command {
            velocity: Vector2::zeros(),
            height: z,
        };
        if cue_seen && !matches!(self.stage, Stage::Done(_)) {
            notes.push(note(
                NoteKind::Cue,
                at,
                "the cue sensor detects the cue".into(),
            ));
            self.finish(
                Outcome::CueFound {
                    at: [at.x, at.y, at.z],
                },
                at,
                notes,
            );
            return hover;
        }
        match self.stage.clone() {
            Stage::Done(_) => hover,
            Stage::Floor {
                floor,
                mut bug,
                target,
            } => {
                let height = self.height(building, floor);
                let (step, transition) = bug.update(&self.settings, &self.task.laser, fix, scan);
                match transition {
                    Some(Transition::Hit(p)) => notes.push(note(
                        NoteKind::Hit,
                        at,
                        format!("hit point ({:.2}, {:.2}): following the boundary", p.x, p.y),
                    )),
                    Some(Transition::Leave(p)) => notes.push(note(
                        NoteKind::Leave,
                        at,
                        format!("leave point ({:.2}, {:.2}): motion to goal", p.x, p.y),
                    )),
                    None => {}
                }
                match step {
                    Step::Move(v) => {
                        self.stage = Stage::Floor { floor, bug, target };
                        Command {
                            velocity: v,
                            height,
                        }
                    }
                    Step::Reached | Step::Unreachable { .. } => {
                        let reached = step == Step::Reached;
                        match target {
                            Target::Goal => {
                                let text = if reached {
                                    format!("floor {floor}: goal estimate reached, no cue")
                                } else {
                                    format!("floor {floor}: goal estimate unreachable (enclosed)")
                                };
                                let kind = if reached {
                                    NoteKind::Floor
                                } else {
                                    NoteKind::Unreachable
                                };
                                notes.push(note(kind, at, text));
                                self.searched.push(floor);
                                match self.next_floor(building, floor) {
                                    None => {
                                        let outcome = if self.task.cue.is_none() && reached {
                                            Outcome::GoalReached
                                        } else {
                                            Outcome::Exhausted
                                        };
                                        self.finish(outcome, at, notes);
                                    }
                                    Some(next) => {
                                        self.head_for(building, floor, fix, next, at, notes)
                                    }
                                }
                            }
                            Target::Passage { passage, to } => {
                                if reached {
                                    self.stage = Stage::Transit {
                                        passage,
                                        from: floor,
                                        to,
                                        centred: false,
                                    };
                                } else {
                                    notes.push(note(
                                        NoteKind::Unreachable,
                                        at,
                                        format!(
                                            "passage {} unreachable on floor {floor}: planning again",
                                            building.passages[passage].name
                                        ),
                                    ));
                                    self.blocked.push((passage, floor));
                                    let target_floor = self.target_floor(building, floor);
                                    self.head_for(building, floor, fix, target_floor, at, notes);
                                }
                            }
                        }
                        hover
                    }
                }
            }
            Stage::Transit {
                passage,
                from,
                to,
                centred,
            } => {
                let center = building.passages[passage].center;
                let error = center - fix;
                let velocity = error * 1.0;
                let velocity = if velocity.norm() > 0.3 {
                    velocity * (0.3 / velocity.norm())
                } else {
                    velocity
                };
                let centred = centred || error.norm() < 0.12;
                let height = self.height(building, if centred { to } else { from });
                if centred && (z - height).abs() < 0.05 {
                    self.visited.push(to);
                    notes.push(note(
                        NoteKind::Floor,
                        at,
                        format!(
                            "floor {to} reached through passage {}",
                            building.passages[passage].name
                        ),
                    ));
                    let target_floor = self.target_floor(building, to);
                    if target_floor == to {
                        self.stage = Stage::Floor {
                            floor: to,
                            bug: Bug2::new(*fix, self.task.goals[to]),
                            target: Target::Goal,
                        };
                    } else {
                        self.head_for(building, to, fix, target_floor, at, notes);
                    }
                } else {
                    self.stage = Stage::Transit {
                        passage,
                        from,
                        to,
                        centred,
                    };
                }
                Command { velocity, height }
            }
        }
    }

    /// The floor whose goal estimate the search heads for from `floor`: the first in the search
    /// direction not yet searched.
    fn target_floor(&self, building: &Building, floor: usize) -> usize {
        let mut f = floor;
        while self.searched.contains(&f) {
            match self.next_floor(building, f) {
                Some(n) => f = n,
                None => break,
            }
        }
        f
    }

    /// Plans the route from `fix` on `floor` to floor `target`'s goal estimate and flies BUG2 to
    /// its first passage (or to the goal, on that floor); trapped when there is none.
    fn head_for(
        &mut self,
        building: &Building,
        floor: usize,
        fix: &Vector2<f64>,
        target: usize,
        at: &Vector3<f64>,
        notes: &mut Vec<Note>,
    ) {
        let graph = PassageGraph::new(
            building,
            floor,
            *fix,
            target,
            self.task.goals[target],
            &self.blocked,
        );
        let route: Option<Route> = graph.route();
        match route
            .as_ref()
            .and_then(|r| r.next_passage().map(|n| (r, n)))
        {
            Some((r, (passage, to))) => {
                let points = r
                    .nodes
                    .iter()
                    .map(|(_, p, f)| Vector3::new(p.x, p.y, self.height(building, *f)))
                    .collect();
                notes.push(note(
                    NoteKind::Route(points),
                    at,
                    format!(
                        "route to floor {target}: passage {} to floor {to}, {:.1} m by the graph",
                        building.passages[passage].name, r.cost
                    ),
                ));
                self.stage = Stage::Floor {
                    floor,
                    bug: Bug2::new(*fix, building.passages[passage].center),
                    target: Target::Passage { passage, to },
                };
            }
            None if target == floor => {
                self.stage = Stage::Floor {
                    floor,
                    bug: Bug2::new(*fix, self.task.goals[floor]),
                    target: Target::Goal,
                };
            }
            None => self.finish(Outcome::Trapped { floor }, at, notes),
        }
    }

    fn finish(&mut self, outcome: Outcome, at: &Vector3<f64>, notes: &mut Vec<Note>) {
        let text = match &outcome {
            Outcome::CueFound { .. } => "done: cue found".to_string(),
            Outcome::GoalReached => "done: goal reached".to_string(),
            Outcome::Exhausted => "done: every floor searched, no cue".to_string(),
            Outcome::Trapped { floor } => {
                format!("done: no reachable passage leads on from floor {floor}")
            }
        };
        notes.push(note(NoteKind::Done, at, text));
        self.stage = Stage::Done(outcome);
    }
}

fn note(kind: NoteKind, at: &Vector3<f64>, text: String) -> Note {
    Note {
        kind,
        at: *at,
        text,
    }
}

/// One reading of the sensors and the decision it led to, for the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    pub time: f64,
    /// True position, m.
    pub position: Vector3<f64>,
    pub fix: Vector2<f64>,
    pub scan: Scan,
    pub command: Command,
    pub mode: u8,
}

/// MF-BUG2 at the rate of the physics: the sensors, the decisions and the carrot the controller
/// tracks.
#[derive(Debug, Clone)]
pub struct Pilot {
    pub brain: MfBug2,
    rng: ChaCha8Rng,
    section: Option<Section>,
    next_reading: f64,
    command: Command,
    carrot: Vector3<f64>,
    carrot_velocity: Vector3<f64>,
    yaw: f64,
    /// The last reading taken.
    pub last: Option<Reading>,
}

impl Pilot {
    /// An agent hovering at `start` with heading `yaw`, its sensors seeded by `seed`.
    pub fn new(
        building: &Building,
        task: Bug2Task,
        settings: Bug2Settings,
        start: Vector3<f64>,
        yaw: f64,
        seed: u64,
    ) -> Self {
        let floor = building.floor_at(start.z).unwrap_or(0);
        let brain = MfBug2::new(task, settings, floor, start.xy());
        Self {
            brain,
            rng: ChaCha8Rng::seed_from_u64(seed),
            section: None,
            next_reading: 0.0,
            command: Command {
                velocity: Vector2::zeros(),
                height: start.z,
            },
            carrot: start,
            carrot_velocity: Vector3::zeros(),
            yaw,
            last: None,
        }
    }

    /// Whether the step from `t` takes a reading (and so a decision): only then are the other
    /// agents and `give_way` looked at.
    pub fn reading_due(&self, t: f64) -> bool {
        t + 1e-9 >= self.next_reading
    }

    /// The reference position the controller tracks, m.
    pub fn carrot(&self) -> Vector3<f64> {
        self.carrot
    }

    /// The reference velocity, m/s.
    pub fn carrot_velocity(&self) -> Vector3<f64> {
        self.carrot_velocity
    }

    /// The heading flown, rad.
    pub fn yaw(&self) -> f64 {
        self.yaw
    }

    pub fn outcome(&self) -> Option<&Outcome> {
        match &self.brain.stage {
            Stage::Done(o) => Some(o),
            _ => None,
        }
    }

    /// The reference for the physics step from `t` to `t + dt`: a reading and a decision first when
    /// one is due. `others` are the other agents as discs (centre, radius) the laser sees;
    /// `give_way`, a velocity to fly instead of deciding (out of another agent's way; BUG2 is not
    /// updated meanwhile, and walls still push the vehicle off).
    #[allow(clippy::too_many_arguments)]
    pub fn reference(
        &mut self,
        world: &World,
        state: &BodyState,
        t: f64,
        dt: f64,
        others: &[(Vector2<f64>, f64)],
        give_way: Option<Vector2<f64>>,
        notes: &mut Vec<Note>,
    ) -> Reference {
        if self.reading_due(t) {
            self.next_reading = t + 1.0 / self.brain.task.laser.rate;
            let z = state.position.z;
            if self.section.as_ref().is_none_or(|s| (s.z - z).abs() > 0.05) {
                self.section = Some(Section::at(
                    &world.obstacles.iter().map(|o| o.shape).collect::<Vec<_>>(),
                    z,
                ));
            }
            let heading = crate::dynamics::controller::heading(&state.world_from_body);
            let section = self.section.as_ref().expect("just set");
            let scan = self.brain.task.laser.scan(
                &mut self.rng,
                section,
                &state.position.xy(),
                heading,
                others,
            );
            let fix = self.brain.task.position.fix(&mut self.rng, &state.position);
            let cue_seen = match self.brain.task.cue.and_then(|c| world.building.cues.get(c)) {
                Some(cue) => {
                    self.brain
                        .task
                        .cue_sensor
                        .detects(&mut self.rng, &state.position, cue)
                }
                None => false,
            };
            self.command = match give_way {
                Some(v) if !cue_seen && !matches!(self.brain.stage, Stage::Done(_)) => {
                    let returns: Vec<(Vector2<f64>, f64)> =
                        scan.returns(&self.brain.task.laser).collect();
                    let s = &self.brain.settings;
                    Command {
                        velocity: super::bug2::slide(v, &returns, s.wall_distance)
                            + super::bug2::keep_out(&returns, s),
                        height: self.command.height,
                    }
                }
                _ => self.brain.update(
                    &world.building,
                    &fix,
                    z,
                    &scan,
                    cue_seen,
                    &state.position,
                    notes,
                ),
            };
            self.last = Some(Reading {
                time: t,
                position: state.position,
                fix,
                scan,
                command: self.command,
                mode: self.brain.stage.mode_code(),
            });
        }
        let s = &self.brain.settings;
        let climb =
            ((self.command.height - self.carrot.z) * 1.5).clamp(-s.climb_speed, s.climb_speed);
        let wanted = Vector3::new(self.command.velocity.x, self.command.velocity.y, climb);
        let change = wanted - self.carrot_velocity;
        let limit = s.max_accel * dt;
        let change = if change.norm() > limit {
            change * (limit / change.norm())
        } else {
            change
        };
        self.carrot_velocity += change;
        self.carrot += self.carrot_velocity * dt;
        // A laser narrower than a full turn looks where the vehicle goes.
        let horizontal = self.carrot_velocity.xy();
        if self.brain.task.laser.fov_deg < 359.0 && horizontal.norm() > 0.1 {
            let want = horizontal.y.atan2(horizontal.x);
            let turn = crate::dynamics::controller::wrap_angle(want - self.yaw);
            self.yaw += turn.clamp(-dt, dt);
        }
        Reference {
            position: self.carrot,
            velocity: self.carrot_velocity,
            acceleration: change / dt.max(1e-9),
            yaw: self.yaw,
        }
    }
}

/// What an MF-BUG2 flight measured (against the simulator's true state).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bug2Flight {
    /// How the search ended; `None` when the time limit came first or the simulator failed.
    pub outcome: Option<Outcome>,
    /// The cue found (or the goal reached, without a cue) within the time limit, without contact.
    pub success: bool,
    /// Length of the flown path, m.
    pub path_m: f64,
    /// Simulated time to the end of the search, s.
    pub duration_s: f64,
    /// Floors visited, the start floor included.
    pub floors_visited: usize,
    /// Hit points met.
    pub hits: u32,
    /// Smallest distance from the body's centre to an obstacle, m.
    pub min_clearance_m: f64,
    /// Whether a rotor touched something (clearance below the arm length).
    pub contact: bool,
    /// What the lower layer keeps between decisions, bytes.
    pub memory_bytes: usize,
    /// Why the simulator stopped, if it failed.
    pub failure: Option<String>,
}

/// What [`fly_building`] calls after every physics step: the vehicle, the pilot (its last reading)
/// and the notes of that step.
pub type OnStep<'f> = dyn FnMut(&crate::dynamics::sim::Vehicle, &Pilot, &[Note]) + 'f;

/// Flies an MF-BUG2 search from the vehicle's current state until it ends (then one more second of
/// hover) or `time_limit` s pass. `others` gives the other agents as discs at a time.
#[allow(clippy::too_many_arguments)]
pub fn fly_building(
    vehicle: &mut crate::dynamics::sim::Vehicle,
    world: &World,
    task: &Bug2Task,
    settings: &Bug2Settings,
    seed: u64,
    time_limit: f64,
    others: &dyn Fn(f64) -> Vec<(Vector2<f64>, f64)>,
    on_step: &mut OnStep,
) -> Bug2Flight {
    let start = vehicle.state().position;
    let yaw = crate::dynamics::controller::heading(&vehicle.state().world_from_body);
    let mut pilot = Pilot::new(
        &world.building,
        task.clone(),
        settings.clone(),
        start,
        yaw,
        seed,
    );
    let dt = vehicle.settings.step;
    let arm = vehicle.params.arm_length;
    let t0 = vehicle.time();
    let mut out = Bug2Flight {
        outcome: None,
        success: false,
        path_m: 0.0,
        duration_s: 0.0,
        floors_visited: 1,
        hits: 0,
        min_clearance_m: f64::INFINITY,
        contact: false,
        memory_bytes: super::bug2::Bug2::MEMORY_BYTES,
        failure: None,
    };
    let mut done_at: Option<f64> = None;
    let mut notes = Vec::new();
    let mut steps = 0u64;
    let mut last = start;
    while vehicle.time() - t0 < time_limit {
        let t = vehicle.time();
        if done_at.is_some_and(|d| t - d > 1.0) {
            break;
        }
        notes.clear();
        let discs = others(t);
        let r = pilot.reference(world, vehicle.state(), t, dt, &discs, None, &mut notes);
        if let Err(e) = vehicle.step(&r) {
            out.failure = Some(e.to_string());
            break;
        }
        steps += 1;
        let p = vehicle.state().position;
        out.path_m += (p - last).norm();
        last = p;
        if steps.is_multiple_of(5) {
            let clearance = world.clearance(&p);
            out.min_clearance_m = out.min_clearance_m.min(clearance);
            out.contact |= clearance < arm;
        }
        out.hits += notes.iter().filter(|n| n.kind == NoteKind::Hit).count() as u32;
        if done_at.is_none() && pilot.outcome().is_some() {
            done_at = Some(vehicle.time());
            out.duration_s = vehicle.time() - t0;
        }
        on_step(vehicle, &pilot, &notes);
    }
    if done_at.is_none() {
        out.duration_s = vehicle.time() - t0;
    }
    out.outcome = pilot.outcome().cloned();
    out.floors_visited = pilot.brain.visited.len();
    out.success =
        out.failure.is_none() && !out.contact && out.outcome.as_ref().is_some_and(Outcome::success);
    out
}

#[cfg(test)]
mod tests {
    use nalgebra::Matrix3;

    use super::*;
    use crate::geometry::{Aabb, Shape};
    use crate::world::Obstacle;
    use crate::world::building::{Floor, Passage};

    fn wall(name: &str, min: [f64; 3], max: [f64; 3]) -> Obstacle {
        Obstacle {
            name: name.into(),
            shape: Shape::Box {
                min: Vector3::from(min),
                max: Vector3::from(max),
            },
        }
    }

    /// Two floors; on the ground floor the passage `boxed` is walled in, `open` is not.
    fn world() -> World {
        let bounds = Aabb::new(Vector3::zeros(), Vector3::new(10.0, 8.0, 6.0));
        let building = Building {
            floors: vec![
                Floor {
                    name: "ground".into(),
                    level: 0.0,
                    thickness: 0.2,
                },
                Floor {
                    name: "first".into(),
                    level: 3.0,
                    thickness: 0.2,
                },
            ],
            passages: vec![
                Passage {
                    name: "boxed".into(),
                    center: Vector2::new(2.0, 2.0),
                    radius: 0.6,
                    floors: vec![0, 1],
                },
                Passage {
                    name: "open".into(),
                    center: Vector2::new(8.0, 6.0),
                    radius: 0.6,
                    floors: vec![0, 1],
                },
            ],
            cues: Vec::new(),
        };
        let mut obstacles = vec![
            wall("box_s", [0.5, 0.5, 0.0], [3.5, 0.7, 2.8]),
            wall("box_n", [0.5, 3.3, 0.0], [3.5, 3.5, 2.8]),
            wall("box_w", [0.5, 0.5, 0.0], [0.7, 3.5, 2.8]),
            wall("box_e", [3.3, 0.5, 0.0], [3.5, 3.5, 2.8]),
        ];
        for (i, (_, shape)) in building.slabs(&bounds).into_iter().enumerate() {
            obstacles.push(Obstacle {
                name: format!("slab_{i}"),
                shape,
            });
        }
        World {
            bounds,
            resolution: 0.2,
            obstacles,
            regions: Vec::new(),
            corridors: Vec::new(),
            building,
        }
    }

    #[test]
    fn an_enclosed_passage_is_given_up_and_the_route_planned_again() {
        let world = world();
        let task = Bug2Task {
            goals: vec![Vector2::new(5.0, 4.0), Vector2::new(2.0, 5.0)],
            direction: Direction::Up,
            cue: None,
            altitude: 1.0,
            laser: LaserSettings::default(),
            cue_sensor: CueSensorSettings::default(),
            position: PositionSettings::default(),
        };
        let start = Vector3::new(5.0, 6.5, 1.0);
        let mut pilot = Pilot::new(
            &world.building,
            task,
            Bug2Settings::default(),
            start,
            0.0,
            3,
        );
        let mut state = BodyState {
            world_from_body: Matrix3::identity(),
            angular_velocity: Vector3::zeros(),
            position: start,
            velocity: Vector3::zeros(),
        };
        let mut notes = Vec::new();
        let dt = 0.01;
        for k in 0..100_000 {
            let r = pilot.reference(&world, &state, k as f64 * dt, dt, &[], None, &mut notes);
            state.position = r.position;
            assert!(
                world.clearance(&state.position) > 0.2,
                "at {:?}",
                state.position
            );
            if pilot.outcome().is_some() {
                break;
            }
        }
        assert_eq!(pilot.outcome(), Some(&Outcome::GoalReached), "{notes:#?}");
        assert_eq!(pilot.brain.blocked, vec![(0, 0)]);
        assert_eq!(pilot.brain.visited, vec![0, 1]);
        let texts: Vec<&str> = notes.iter().map(|n| n.text.as_str()).collect();
        let boxed = texts
            .iter()
            .position(|t| t.contains("passage boxed to floor 1"));
        let given_up = texts
            .iter()
            .position(|t| t.contains("passage boxed unreachable"));
        let open = texts
            .iter()
            .position(|t| t.contains("passage open to floor 1"));
        assert!(
            boxed < given_up && given_up < open && open.is_some(),
            "{texts:#?}"
        );
        assert!(
            texts
                .iter()
                .any(|t| t.contains("floor 1 reached through passage open"))
        );
    }
}
