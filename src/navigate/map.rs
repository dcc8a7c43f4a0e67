//! The map-based navigator (thesis ch. 6): the agent's task planned at the high level over the
//! octree's transition system (done when the navigator is made), then goal after goal — a BiTRRT path
//! per goal, made dynamically feasible by DMOC (or timed with minimum-jerk pieces when DMOC fails),
//! deconflicted against the trajectories the other agents published by delaying its start, or a wait
//! when no delay helps — while the monitor reads the executed trace against the task's automaton.

use std::sync::Arc;

use nalgebra::Vector3;

use super::detour::{DetourRequest, LeafGraph, detour};
use super::itinerary::{Goal, Itinerary, Slot, itinerary, label_at, resettle};
use super::monitor::Monitor;
use super::parking::{IDLE_YIELD_SLACK_M, outranks, parking_spot, passes_within};
use super::settings::NavigatorSettings;
use super::vocabulary::{HlKind, Phase, PlanPart};
use super::{Event, Level, Navigator, Others, OwnState, Tally};
use crate::dmoc::segment::{self, SegmentOutcome};
use crate::geometry::shapes::Shape;
use crate::leg::{self, MotionSettings};
use crate::mission::{Agent, AtEnd, Mission};
use crate::path::bitrrt::{self, BitrrtOutcome, Endpoint, Space};
use crate::scenario::AgentPlan;
use crate::seed::derive_seed;
use crate::servo::{CameraWindow, HeadingPlan, camera_windows, splice_corridors};
use crate::trajectory::spacetime::Conflict;
use crate::trajectory::{NodeMotion, Occupancy, TimingLimits, Trajectory, first_conflict};

/// Which part of the lasso a scheduled goal belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    Prefix,
    /// Flight `n` (0-based) of the suffix cycle; `last` marks its final goal.
    Cycle {
        n: u32,
        first: bool,
        last: bool,
    },
    /// Back to the start position once the cycles are flown.
    Home,
}

impl Part {
    fn protocol(self) -> PlanPart {
        match self {
            Part::Prefix => PlanPart::Prefix,
            Part::Cycle { .. } => PlanPart::Cycle,
            Part::Home => PlanPart::Home,
        }
    }

    fn name(self) -> String {
        match self {
            Part::Prefix => "prefix".into(),
            Part::Cycle { n, .. } => format!("cycle {}", n + 1),
            Part::Home => "home".into(),
        }
    }
}

#[derive(Debug, Clone)]
struct Scheduled {
    goal: Goal,
    part: Part,
    /// Index within its part (for messages).
    index: u32,
}

/// Where the navigator is, with what each phase waits for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    /// Hovering; wants a planning turn.
    NeedPlan,
    /// Following the trajectory until `motion_end`.
    Flying {
        motion_end: f64,
    },
    /// Performing the goal's action until `until`.
    Acting {
        until: f64,
    },
    /// No conflict-free segment yet: hover until `until`, then ask again.
    Waiting {
        until: f64,
    },
    Done,
    Failed,
}

/// BiTRRT paths tried per segment before DMOC gives way to the minimum-jerk polyline.
const PATH_ATTEMPTS: u32 = 3;

/// A move aside for another agent: the spot, and whether the agent was done before it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Parking {
    spot: Vector3<f64>,
    was_done: bool,
}

/// Room kept between a goal and where another agent rests, beyond their separation, m (tracking
/// errors at both).
const GOAL_SLACK_M: f64 = 0.05;

/// What a segment's BiTRRT paths and DMOC motions are planned from: the goal (its index and
/// position), the hover point, the segment (its seed) and where the others will rest. Equal
/// inputs plan equal paths, so a waiting agent replans only when one of these changed, not
/// whenever anyone published anything.
#[derive(Debug, Clone, PartialEq)]
struct PathInputs {
    goal: usize,
    position: Vector3<f64>,
    hold: Vector3<f64>,
    segment: u32,
    resting: Vec<(Shape, f64)>,
}

/// The paths planned from `inputs`: the first BiTRRT path, and once DMOC has been tried, the path
/// flown and its DMOC motion.
struct CachedPath {
    inputs: PathInputs,
    first: KeptOutPath,
    resolved: Option<FlownPath>,
}

/// How the search over start delays ended: the first candidate that clears every published motion
/// (with the end of its motion and its delay), or the conflict at the longest delay and the
/// undelayed candidate (the agent's intent while it waits).
enum Deconflicted {
    Clear {
        trajectory: Trajectory,
        motion_end: f64,
        delay: f64,
    },
    Blocked {
        conflict: Conflict,
        undelayed: Trajectory,
    },
}

/// A path to a goal and the shapes it was kept out of.
type KeptOutPath = (Vec<Vector3<f64>>, Vec<(Shape, f64)>);

/// The path flown to a goal and its DMOC motion (`None`: the minimum-jerk fallback).
type FlownPath = (Vec<Vector3<f64>>, Option<Arc<NodeMotion>>);

/// The map-based navigator of agent `index` of a mission.
pub struct MapNavigator<'m> {
    mission: &'m Mission,
    agent: &'m Agent,
    index: usize,
    settings: NavigatorSettings,
    /// The lockstep tick, s: the resolution of conflict checks and camera windows.
    tick_s: f64,
    plan: AgentPlan,
    schedule: Vec<Scheduled>,
    next: usize,
    trajectory: Trajectory,
    /// The heading flown, turning to each corridor before the camera flies it.
    heading: HeadingPlan,
    /// The stretches of `trajectory` flown by the camera.
    windows: Vec<CameraWindow>,
    hold: Vector3<f64>,
    state: State,
    monitor: Monitor,
    monitoring: bool,
    segment: u32,
    path_cache: Option<CachedPath>,
    waiting_since: Option<f64>,
    /// Since when the agent has been blocked on its current goal (across moves aside): its
    /// priority when it asks others to move aside, the longer the higher.
    blocked_since: Option<f64>,
    /// Where the agent moves aside to, while it does.
    parking: Option<Parking>,
    /// The free-leaf graph of the detours, built when first needed.
    leaf_graph: Option<LeafGraph>,
    /// The last search around the others that found nothing: the others' version, the hover
    /// point and the goal.
    no_detour: Option<(u64, Vector3<f64>, Vector3<f64>)>,
    tally: Tally,
    /// Wall-clock seconds since some origin, for the report's planning times only.
    clock: Box<dyn Fn() -> f64 + 'm>,
}

impl<'m> MapNavigator<'m> {
    /// The navigator of agent `index`, whose high-level plan `plan` is solved already.
    pub fn new(
        mission: &'m Mission,
        index: usize,
        plan: AgentPlan,
        settings: NavigatorSettings,
        tick_s: f64,
        clock: Box<dyn Fn() -> f64 + 'm>,
    ) -> Option<Self> {
        let agent = mission.agents.get(index)?;
        Some(Self {
            mission,
            agent,
            index,
            settings,
            tick_s,
            monitor: Monitor::new(plan.automaton.clone()),
            plan,
            schedule: Vec::new(),
            next: 0,
            trajectory: Trajectory::hold(agent.start, 0.0, 0.0),
            heading: HeadingPlan::hold(agent.yaw),
            windows: Vec::new(),
            hold: agent.start,
            state: State::NeedPlan,
            monitoring: true,
            segment: 0,
            path_cache: None,
            waiting_since: None,
            blocked_since: None,
            parking: None,
            leaf_graph: None,
            no_detour: None,
            tally: Tally::default(),
            clock,
        })
    }

    /// The high-level plan the navigator flies.
    pub fn plan(&self) -> &AgentPlan {
        &self.plan
    }

    fn announce(
        &self,
        events: &mut Vec<Event>,
        kind: HlKind,
        s: Option<&Scheduled>,
        position: Vector3<f64>,
        text: String,
    ) {
        events.push(Event::Announce {
            kind,
            index: s.map_or(self.next as u32, |s| s.index),
            part: s.map(|s| s.part.protocol()),
            position,
            text,
            other: None,
        });
    }

    fn warn(&self, events: &mut Vec<Event>, text: String) {
        events.push(Event::Warning {
            index: self.next as u32,
            position: self.hold,
            text,
        });
    }

    fn fail(&mut self, own: &OwnState, why: String, events: &mut Vec<Event>) {
        if self.state == State::Failed {
            return;
        }
        self.state = State::Failed;
        self.announce(events, HlKind::Failed, None, self.hold, why.clone());
        events.push(Event::Log {
            entity: "warnings".into(),
            level: Some(Level::Error),
            text: why.clone(),
        });
        self.tally.failure = Some(why);
        self.trajectory = Trajectory::hold(own.position, own.time, 0.0);
        self.windows.clear();
    }

    /// The current goal is complete: bookkeeping of cycles, then the next goal or done.
    fn advance(&mut self, t: f64, events: &mut Vec<Event>) {
        if let Some(Scheduled {
            part: Part::Cycle { last: true, .. },
            ..
        }) = self.schedule.get(self.next)
        {
            self.monitor.end_cycle();
            self.tally.cycles += 1;
            let states = format!("{:?}", self.monitor.states());
            events.push(Event::Announce {
                kind: HlKind::Progress,
                index: self.monitor.states().first().copied().unwrap_or(0) as u32,
                part: Some(PlanPart::Cycle),
                position: self.hold,
                text: format!("cycle {} flown; Büchi states {states}", self.tally.cycles),
                other: None,
            });
        }
        self.next += 1;
        match self.schedule.get(self.next) {
            Some(s) => {
                match s.part {
                    Part::Cycle { first: true, .. } => self.monitor.begin_cycle(),
                    Part::Home => self.monitoring = false,
                    _ => {}
                }
                self.state = State::NeedPlan;
            }
            None => {
                self.monitoring = false;
                self.state = State::Done;
                let verdict = self.monitor.verdict(&self.agent.task.formula);
                let text = format!(
                    "done at t = {t:.2} s: task {}",
                    if verdict.satisfied() {
                        "satisfied"
                    } else {
                        "NOT satisfied"
                    }
                );
                self.tally.verdict = Some(verdict);
                self.announce(events, HlKind::Done, None, self.hold, text);
            }
        }
    }

    fn update_state(&mut self, own: &OwnState, events: &mut Vec<Event>) {
        let (t, position) = (own.time, own.position);
        match self.state {
            State::Flying { motion_end } if t >= motion_end - 1e-9 && self.parking.is_some() => {
                let Some(parking) = self.parking else { return };
                let error = (position - parking.spot).norm();
                if error <= self.settings.reach_tolerance_m {
                    self.parking = None;
                    self.state = if parking.was_done {
                        State::Done
                    } else {
                        State::NeedPlan
                    };
                } else if t > motion_end + self.settings.reach_timeout_s {
                    let why = format!(
                        "parking spot not reached: {error:.3} m away {:.1} s after the trajectory ended",
                        self.settings.reach_timeout_s
                    );
                    self.fail(own, why, events);
                }
            }
            State::Flying { motion_end } if t >= motion_end - 1e-9 => {
                let Some(s) = self.schedule.get(self.next).cloned() else {
                    return;
                };
                let error = (position - s.goal.position).norm();
                if error <= self.settings.reach_tolerance_m {
                    self.tally.goals_reached += 1;
                    let label = s.goal.label.join(",");
                    self.announce(events, HlKind::Reached, Some(&s), position, label);
                    match &s.goal.action {
                        Some((a, d)) => {
                            self.announce(
                                events,
                                HlKind::ActionStart,
                                Some(&s),
                                position,
                                a.clone(),
                            );
                            self.state = State::Acting { until: t + d };
                        }
                        None => self.advance(t, events),
                    }
                } else if t > motion_end + self.settings.reach_timeout_s {
                    let why = format!(
                        "goal {} not reached: {error:.3} m away {:.1} s after the trajectory ended",
                        self.next, self.settings.reach_timeout_s
                    );
                    self.fail(own, why, events);
                }
            }
            State::Acting { until } if t >= until - 1e-9 => {
                if let Some(s) = self.schedule.get(self.next).cloned() {
                    let name = s.goal.action.clone().map(|(a, _)| a).unwrap_or_default();
                    self.announce(events, HlKind::ActionEnd, Some(&s), position, name);
                }
                self.advance(t, events);
            }
            State::Waiting { until } if t >= until - 1e-9 => self.state = State::NeedPlan,
            _ => {}
        }
    }

    fn observe(&mut self, own: &OwnState, events: &mut Vec<Event>) {
        if !self.monitoring {
            return;
        }
        let (t, position) = (own.time, own.position);
        let mut props = label_at(&self.mission.world, &position).1;
        if let (State::Acting { .. }, Some(s)) = (self.state, self.schedule.get(self.next))
            && let Some((a, _)) = &s.goal.action
        {
            props.push(a.clone());
        }
        let Some(change) = self.monitor.observe(&props) else {
            return;
        };
        events.push(Event::Log {
            entity: "task/state".into(),
            level: Some(if change.states.is_empty() {
                Level::Error
            } else {
                Level::Info
            }),
            text: format!(
                "read {{{}}} → states {:?}",
                change.letter.join(", "),
                change.states
            ),
        });
        if change.states.is_empty() {
            self.monitoring = false;
            let why = format!(
                "task violated at t = {t:.2} s: no run of the automaton reads {{{}}}",
                change.letter.join(", ")
            );
            self.announce(events, HlKind::Failed, None, position, why.clone());
            self.tally.failure = Some(why);
        } else {
            events.push(Event::Announce {
                kind: HlKind::Progress,
                index: change.states[0] as u32,
                part: None,
                position,
                text: format!("{{{}}} → {:?}", change.letter.join(", "), change.states),
                other: None,
            });
        }
    }

    /// Moves aside when another agent's intent runs through this agent's hover point and this agent
    /// is idle (done), or waits itself and the other has priority (blocked for longer; a lower index
    /// on a tie: priority aging, so that no agent is kept waiting for ever by a fixed order): a
    /// parking spot off every region and clear of every motion the others published or intend, then
    /// a planning turn to fly there. A waiting agent resumes its goal from the spot; a done one
    /// stays. Along a chain of waits the request travels on: the agent asked waits itself, with its
    /// own intent, and so asks the one in its way.
    fn consider_yielding(&mut self, own: &OwnState, others: &Others, events: &mut Vec<Event>) {
        let done = self.state == State::Done;
        if !self.settings.yield_to_intents
            || self.parking.is_some()
            || !(done || matches!(self.state, State::Waiting { .. }))
        {
            return;
        }
        let (radius, margin) = (self.agent.safety_radius, self.settings.separation_margin_m);
        let blocked = others
            .intents
            .iter()
            .flatten()
            .filter(|o| {
                let since = others.blocked_since.get(o.agent).copied().flatten();
                o.agent != self.index
                    && (done || outranks(o.agent, since, self.index, self.blocked_since))
            })
            .find(|o| {
                let slack = if done { IDLE_YIELD_SLACK_M } else { 0.0 };
                passes_within(o, &own.position, radius + o.radius + margin + slack)
            });
        if let Some(requester) = blocked.map(|o| o.agent) {
            let whom = self.mission.agents[requester].name.clone();
            self.move_aside(own, others, &format!("yielding to {whom}"), events);
        }
    }

    /// Starts a move to the nearest parking spot, if there is one; returns whether it did.
    fn move_aside(
        &mut self,
        own: &OwnState,
        others: &Others,
        why: &str,
        events: &mut Vec<Event>,
    ) -> bool {
        let spot = parking_spot(
            &self.mission.world,
            &self.plan.tree,
            self.agent.safety_radius,
            self.settings.separation_margin_m,
            self.settings.keep_out_margin_m,
            self.index,
            own.position,
            own.time,
            others,
        );
        let Some(spot) = spot else {
            return false;
        };
        self.parking = Some(Parking {
            spot,
            was_done: self.state == State::Done,
        });
        self.state = State::NeedPlan;
        self.tally.yields += 1;
        let text = format!(
            "{why}: moving aside to ({:.2}, {:.2}, {:.2})",
            spot.x, spot.y, spot.z
        );
        self.announce(events, HlKind::Yielding, None, own.position, text);
        true
    }

    /// Where a goal in a region moves when another agent rests at it (the end of what it published)
    /// or it is not free ([`resettle`]): so that agents sharing a region do not queue for one point.
    fn resettled(&self, goal: &Goal, others: &Others) -> Option<Vector3<f64>> {
        let resting: Vec<(&Occupancy, Vector3<f64>)> = self.others_resting(others).collect();
        let clear = |q: &Vector3<f64>| {
            resting.iter().all(|(o, p)| {
                (p - q).norm()
                    >= self.agent.safety_radius
                        + o.radius
                        + self.settings.separation_margin_m
                        + GOAL_SLACK_M
            })
        };
        resettle(&self.mission.world, &self.plan.tree, goal, &clear)
    }

    /// The first BiTRRT path to `s`'s goal, planned once per [`PathInputs`].
    fn first_path(
        &mut self,
        s: &Scheduled,
        others: &Others,
        events: &mut Vec<Event>,
    ) -> Result<KeptOutPath, String> {
        let inputs = PathInputs {
            goal: self.next,
            position: s.goal.position,
            hold: self.hold,
            segment: self.segment,
            resting: self.resting_kept_out(others),
        };
        if let Some(c) = &self.path_cache
            && c.inputs == inputs
        {
            return Ok(c.first.clone());
        }
        let first = self.path_to(&s.goal, &inputs.resting, 0, events)?;
        self.path_cache = Some(CachedPath {
            inputs,
            first: first.clone(),
            resolved: None,
        });
        Ok(first)
    }

    /// Every other agent with where it will rest: the end of what it published.
    fn others_resting<'o>(
        &self,
        others: &'o Others,
    ) -> impl Iterator<Item = (&'o Occupancy, Vector3<f64>)> {
        let me = self.index;
        others
            .published()
            .filter(move |o| o.agent != me)
            .filter_map(|o| o.samples.last().map(|(_, p)| (o, *p)))
    }

    /// Where the other agents will rest (the end of what they published), kept clear by a path so
    /// that it goes around a hovering agent instead of waiting for it forever; one already nearer
    /// than that to the hover point (agents side by side) only as near as it is.
    fn resting_kept_out(&self, others: &Others) -> Vec<(Shape, f64)> {
        let from = self.hold;
        let margin = self.settings.separation_margin_m;
        self.others_resting(others)
            .map(|(o, center)| {
                let given = (center - from).norm() - margin - 1e-6;
                let radius = (o.radius + self.agent.safety_radius).min(given).max(0.0);
                (Shape::Sphere { center, radius }, margin)
            })
            .collect()
    }

    /// The path flown to `s`'s goal and its DMOC motion (`None`: the minimum-jerk fallback): from
    /// the cache while its [`PathInputs`] hold, otherwise planned (up to [`PATH_ATTEMPTS`] BiTRRT
    /// paths, the first one first, until DMOC makes one feasible).
    fn path_and_motion(
        &mut self,
        s: &Scheduled,
        others: &Others,
        events: &mut Vec<Event>,
    ) -> Result<FlownPath, String> {
        let first = self.first_path(s, others, events)?;
        if let Some((path, dmoc)) = self.path_cache.as_ref().and_then(|c| c.resolved.clone()) {
            return Ok((path, dmoc));
        }
        // When DMOC cannot make a path feasible (it grazes the edge of free space, where the corridor
        // has no room), another BiTRRT path, from another seed, usually can be.
        let mut attempt = 0;
        let mut next = Some(first);
        let (path, dmoc) = loop {
            let (p, keep_out) = match next.take() {
                Some(first) => first,
                None => {
                    let resting = self.resting_kept_out(others);
                    self.path_to(&s.goal, &resting, attempt, events)?
                }
            };
            // A hover in place (an action at the goal just reached) needs no trajectory.
            let length: f64 = p.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            let last = attempt + 1 == PATH_ATTEMPTS;
            let dmoc = if length > 1e-3 {
                self.dmoc(&p, keep_out, last, events)
            } else {
                None
            };
            if dmoc.is_some() || length <= 1e-3 || last {
                break (p, dmoc);
            }
            attempt += 1;
        };
        if let Some(c) = &mut self.path_cache {
            c.resolved = Some((path.clone(), dmoc.clone()));
        }
        Ok((path, dmoc))
    }

    /// The segment to `s`'s goal and the search over its start delays. The first path is screened
    /// first, timed as DMOC's starting guess ([`segment::centre_motion`]): DMOC's solution stays in a
    /// corridor around that motion, and in practice close to it, so when no delay clears the screen
    /// the agent waits without paying for the solve. A segment is committed only on the delay search
    /// of the motion it will fly.
    fn plan_segment(
        &mut self,
        s: &Scheduled,
        others: &Others,
        published: &[Occupancy],
        now: f64,
        events: &mut Vec<Event>,
    ) -> Result<(Option<Arc<NodeMotion>>, Deconflicted), String> {
        let limits = self.timing_limits();
        let action = s.goal.action.as_ref().map_or(0.0, |(_, d)| *d);
        let (first, _) = self.first_path(s, others, events)?;
        if let Some(centres) = segment::centre_motion(&first, &limits, &self.segment_settings()) {
            let centres = Arc::new(centres);
            let screened = self.deconflict(
                &|t0| Trajectory::along(centres.clone(), t0),
                published,
                now,
                action,
            );
            if let Deconflicted::Blocked { .. } = screened {
                let around =
                    self.around_others(&s.goal, others.version, published, now, action, events);
                return Ok((None, around.unwrap_or(screened)));
            }
        }
        let (path, dmoc) = self.path_and_motion(s, others, events)?;
        let motion = |t0| match &dmoc {
            Some(m) => Trajectory::along(m.clone(), t0),
            None => Trajectory::rest_to_rest(&path, t0, &limits),
        };
        let deconflicted = self.deconflict(&motion, published, now, action);
        if let Deconflicted::Blocked { .. } = deconflicted
            && let Some(around) =
                self.around_others(&s.goal, others.version, published, now, action, events)
        {
            return Ok((None, around));
        }
        Ok((dmoc, deconflicted))
    }

    /// The smallest start delay (0, step, 2·step, … `max_delay_steps` steps) at which hovering, then
    /// `motion` started at the delay, then the goal's `action` (s) clears every `published` motion.
    fn deconflict(
        &self,
        motion: &dyn Fn(f64) -> Trajectory,
        published: &[Occupancy],
        now: f64,
        action: f64,
    ) -> Deconflicted {
        let mut undelayed = None;
        let mut k = 0;
        loop {
            let delay = k as f64 * self.settings.delay_step_s;
            let mut candidate = Trajectory::hold(self.hold, now, delay);
            let motion = motion(now + delay);
            let motion_end = motion.end_time().max(now + delay);
            candidate.pieces.extend(motion.pieces);
            let candidate = candidate.then_hold(action);
            let conflict = first_conflict(
                &candidate,
                self.agent.safety_radius,
                published,
                self.settings.separation_margin_m,
                self.tick_s,
            );
            match conflict {
                None => {
                    return Deconflicted::Clear {
                        trajectory: candidate,
                        motion_end,
                        delay,
                    };
                }
                Some(conflict) if k >= self.settings.max_delay_steps => {
                    return Deconflicted::Blocked {
                        conflict,
                        undelayed: undelayed.unwrap_or(candidate),
                    };
                }
                Some(_) => {
                    if k == 0 {
                        undelayed = Some(candidate);
                    }
                }
            }
            k += 1;
        }
    }

    /// No delay clears the segment: hover and ask again after `retry_s`, publishing the undelayed
    /// segment as an intent (so that an agent in its way can move aside); after `max_wait_s` of
    /// waiting, fail naming the agent in the way.
    fn wait(
        &mut self,
        own: &OwnState,
        s: &Scheduled,
        conflict: Conflict,
        undelayed: Trajectory,
        events: &mut Vec<Event>,
    ) {
        let now = own.time;
        let blocker = self.mission.agents[conflict.agent].name.clone();
        let waited = now - *self.waiting_since.get_or_insert(now);
        if waited > self.settings.max_wait_s {
            self.tally.lost_s += waited;
            let why = format!(
                "no conflict-free segment to goal {} for {waited:.0} s: blocked by {blocker}",
                self.next
            );
            self.fail(own, why, events);
            return;
        }
        self.tally.waits += 1;
        let text = format!(
            "waiting for {blocker}: {:.2} m apart at t = {:.2} s",
            conflict.distance, conflict.time
        );
        events.push(Event::Announce {
            kind: HlKind::Waiting,
            index: s.index,
            part: Some(s.part.protocol()),
            position: self.hold,
            text,
            other: Some(conflict.agent),
        });
        let blocked_since = *self.blocked_since.get_or_insert(now);
        events.push(Event::Intent {
            trajectory: undelayed,
            blocked_since,
        });
        self.state = State::Waiting {
            until: now + self.settings.retry_s,
        };
    }

    fn timing_limits(&self) -> TimingLimits {
        TimingLimits {
            max_speed: self.mission.planner.dmoc.cruise_speed,
            max_acceleration: self.settings.max_acceleration,
        }
    }

    /// The executive's DMOC settings for one segment.
    fn segment_settings(&self) -> segment::SegmentSettings {
        let d = &self.mission.planner.dmoc;
        d.segment_settings(
            d.objective,
            d.group_transcription(d.transcription),
            d.segment_kkt_tolerance,
        )
    }

    /// DMOC for the segment along `path` in the free space of the BiTRRT search that found it (keeping
    /// out of `keep_out`); the solve is recorded. `None` when it fails: a warning on the `last` path
    /// tried, before it an info line in the recording (and another path is planned).
    fn dmoc(
        &mut self,
        path: &[Vector3<f64>],
        keep_out: Vec<(Shape, f64)>,
        last: bool,
        events: &mut Vec<Event>,
    ) -> Option<Arc<NodeMotion>> {
        let settings = self.segment_settings();
        let limits = self.timing_limits();
        let space = Space::new(
            &self.mission.world,
            &self.plan.tree,
            self.agent.safety_radius,
        )
        .with_keep_out(keep_out);
        let started = (self.clock)();
        let outcome = leg::motion(
            path,
            &space,
            &MotionSettings {
                vehicle: &self.agent.vehicle,
                limits: &limits,
                segment: &settings,
                corridors: &self.mission.world.corridors,
            },
        );
        // Part of the low-level planning time, which the planning turn measures as a whole.
        self.tally.dmoc_s += (self.clock)() - started;
        self.tally.dmoc_solves += 1;
        let entity = format!("dmoc/{:03}", self.segment + 1);
        let iterations = match &outcome {
            SegmentOutcome::Solved(s) => &s.sqp.iterations,
            SegmentOutcome::Failed { iterations, .. } => iterations,
        };
        events.push(Event::Convergence {
            entity: format!("{entity}/kkt"),
            kkt: iterations.iter().map(|it| it.kkt_residual).collect(),
        });
        let result = format!("{entity}/result");
        match outcome {
            SegmentOutcome::Solved(s) => {
                events.push(Event::Log {
                    entity: result,
                    level: None,
                    text: format!(
                        "segment {}: DMOC solved in {} SQP iterations: {} nodes over {:.2} s, \
                         energy {:.3}, violation {:.1e}, KKT {:.1e}, free space ≥ {:.3} m",
                        self.segment + 1,
                        s.sqp.iterations.len(),
                        s.motion.positions.len(),
                        s.motion.duration(),
                        s.sqp.objective,
                        s.sqp.constraint_violation,
                        s.sqp.kkt_residual,
                        s.min_free_radius_m
                    ),
                });
                Some(Arc::new(s.motion.clone()))
            }
            SegmentOutcome::Failed { failure, .. } if !last => {
                events.push(Event::Log {
                    entity: result,
                    level: Some(Level::Info),
                    text: format!(
                        "segment {}: DMOC failed ({failure}); planning another path",
                        self.segment + 1
                    ),
                });
                None
            }
            SegmentOutcome::Failed { failure, .. } => {
                let text = format!(
                    "segment {}: DMOC failed ({failure}) on {PATH_ATTEMPTS} paths; flying the \
                     minimum-jerk path instead",
                    self.segment + 1
                );
                events.push(Event::Log {
                    entity: result,
                    level: Some(Level::Warn),
                    text: text.clone(),
                });
                self.warn(events, text);
                None
            }
        }
    }

    /// The regions a segment to `goal` keeps out of: all but those at its ends (crossing one would
    /// add letters the plan does not have).
    fn regions_kept_out(&self, goal: &Goal) -> Vec<(Shape, f64)> {
        let world = &self.mission.world;
        let (here, _) = label_at(world, &self.hold);
        world
            .regions
            .iter()
            .enumerate()
            .filter(|(i, _)| !here.contains(i) && !goal.regions.contains(i))
            .map(|(_, r)| (r.shape, self.settings.keep_out_margin_m))
            .collect()
    }

    /// When no start delay clears the segment: a way around the others' motions in space and time
    /// ([`detour`]), waiting part-way where needed. `None` when there is none; the agent then
    /// waits.
    fn around_others(
        &mut self,
        goal: &Goal,
        version: u64,
        published: &[Occupancy],
        now: f64,
        action: f64,
        events: &mut Vec<Event>,
    ) -> Option<Deconflicted> {
        // Nothing changed since the last search found nothing: it would find nothing again.
        let asked = (version, self.hold, goal.position);
        if !self.settings.space_time_detours || self.no_detour == Some(asked) {
            return None;
        }
        let request = DetourRequest {
            world: &self.mission.world,
            tree: &self.plan.tree,
            fts: &self.plan.fts,
            radius: self.agent.safety_radius,
            margin: self.settings.separation_margin_m,
            limits: self.timing_limits(),
            keep_out: self.regions_kept_out(goal),
            hold: self.hold,
            goal: goal.position,
            now,
            action,
            tick_s: self.tick_s,
        };
        let graph = self
            .leaf_graph
            .get_or_insert_with(|| LeafGraph::new(&self.plan.fts));
        let Some(found) = detour(graph, &request, published) else {
            self.no_detour = Some(asked);
            return None;
        };
        self.no_detour = None;
        events.push(Event::Log {
            entity: format!("dmoc/{:03}/sipp", self.segment + 1),
            level: None,
            text: format!(
                "segment {}: no start delay clears it; around the others through {} waypoints \
                 (safe-interval planning), {:.1} s of waits part-way",
                self.segment + 1,
                found.waypoints,
                found.waited_s
            ),
        });
        Some(Deconflicted::Clear {
            trajectory: found.trajectory,
            motion_end: found.motion_end,
            delay: 0.0,
        })
    }

    /// The geometric path from the hover point to `goal`: BiTRRT, keeping out of every region that is
    /// at neither end (crossing one would add letters the plan does not have).
    /// Also returns the shapes the path was kept out of. `attempt` > 0 plans from another seed.
    fn path_to(
        &mut self,
        goal: &Goal,
        resting: &[(Shape, f64)],
        attempt: u32,
        events: &mut Vec<Event>,
    ) -> Result<KeptOutPath, String> {
        let from = self.hold;
        if (goal.position - from).norm() < 1e-3 {
            return Ok((vec![from, goal.position], Vec::new()));
        }
        let world = &self.mission.world;
        let regions = self.regions_kept_out(goal);
        let seed = derive_seed(
            self.mission.planner.seed,
            &self.agent.name,
            &if attempt == 0 {
                format!("bitrrt-{}-{}", self.next, self.segment)
            } else {
                format!("bitrrt-{}-{}-{attempt}", self.next, self.segment)
            },
        );
        let settings = &self.mission.planner.bitrrt;
        let attempts = [
            [&regions[..], resting].concat(),
            regions.clone(),
            Vec::new(),
        ];
        let mut outcome = BitrrtOutcome::InvalidEndpoint {
            which: Endpoint::Start,
        };
        let mut used = Vec::new();
        for (k, keep_out) in attempts.into_iter().enumerate() {
            let space = Space::new(world, &self.plan.tree, self.agent.safety_radius)
                .with_keep_out(keep_out.clone());
            outcome = bitrrt::plan(&space, from, goal.position, settings, seed, &|| false);
            if let BitrrtOutcome::Found(_) = outcome {
                used = keep_out;
                if k == 2 && !regions.is_empty() {
                    self.warn(
                        events,
                        format!(
                            "segment {}: no path outside the other regions; flying through them",
                            self.segment + 1
                        ),
                    );
                }
                break;
            }
        }
        match outcome {
            BitrrtOutcome::Found(path) => {
                // Through a corridor, the path runs along its axis: the camera flies that stretch.
                let space = Space::new(world, &self.plan.tree, self.agent.safety_radius)
                    .with_keep_out(used.clone());
                let smoothed =
                    splice_corridors(&path.smoothed, &world.corridor_chains(), &|a, b| {
                        space.valid_edge(a, b)
                    });
                events.push(Event::Bitrrt {
                    entity: format!("bitrrt/{:03}", self.segment + 1),
                    path,
                });
                Ok((smoothed, used))
            }
            BitrrtOutcome::NoPath { iterations, reason } => Err(format!(
                "no path found to goal {} within {iterations} BiTRRT iterations: {reason}",
                self.next
            )),
            BitrrtOutcome::InvalidEndpoint { which } => Err(format!(
                "BiTRRT: the {which} of the segment to goal {} is not in free space",
                self.next
            )),
        }
    }
}

impl Navigator for MapNavigator<'_> {
    fn start(&mut self, events: &mut Vec<Event>) -> Result<(), String> {
        if self.mission.planner.dmoc.free_final_time {
            self.warn(
                events,
                "free_final_time applies to `kestrel dmoc`; executive segments keep the duration \
                 of their minimum-jerk timing"
                    .into(),
            );
        }
        let Some((prefix, suffix)) = self.plan.lasso() else {
            let why = format!(
                "no plan: {}",
                self.plan
                    .outcome
                    .failure(&self.agent.name)
                    .unwrap_or_default()
            );
            self.state = State::Failed;
            self.announce(events, HlKind::Failed, None, self.hold, why.clone());
            return Err(why);
        };
        let agents = &self.mission.agents;
        let it = itinerary(
            &self.mission.world,
            &self.plan.tree,
            &self.agent.start,
            &prefix,
            &suffix,
            &self.agent.actions,
            Slot {
                index: self.index,
                count: agents.len(),
                separation: 2.0 * agents.iter().map(|a| a.safety_radius).fold(0.0, f64::max)
                    + self.settings.separation_margin_m
                    + 0.02,
            },
        );
        self.schedule = schedule(&it, self.mission.planner.cycles, self.agent);
        if let Some(home) = self.schedule.last_mut()
            && matches!(home.part, Part::Home)
        {
            (home.goal.regions, home.goal.label) = label_at(&self.mission.world, &self.agent.start);
        }
        if let Some(Scheduled {
            part: Part::Cycle { first: true, .. },
            ..
        }) = self.schedule.first()
        {
            self.monitor.begin_cycle();
        }
        announce_plan(&it, events);
        Ok(())
    }

    fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    fn heading(&self, t: f64) -> f64 {
        self.heading.at(t)
    }

    fn camera_window(&self, t: f64) -> Option<&CameraWindow> {
        self.windows.iter().find(|w| w.start <= t && t < w.end)
    }

    fn tick(&mut self, own: &OwnState, others: &Others, events: &mut Vec<Event>) {
        self.update_state(own, events);
        self.observe(own, events);
        self.consider_yielding(own, others, events);
    }

    /// The next segment, deconflicted by the smallest start delay that clears every published
    /// motion, or a wait (and after `max_wait_s` of waiting, a failure naming the blocker).
    fn plan_turn(&mut self, own: &OwnState, others: &Others, events: &mut Vec<Event>) {
        if self.state != State::NeedPlan {
            return;
        }
        // A done agent that moves aside has no goal left: its errand counts as part of going home
        // (the schedule's last entry).
        let Some(mut s) = self
            .schedule
            .get(self.next)
            .or_else(|| self.parking.and(self.schedule.last()))
            .cloned()
        else {
            return;
        };
        if let Some(parking) = self.parking {
            let (regions, label) = label_at(&self.mission.world, &parking.spot);
            s.goal = Goal {
                position: parking.spot,
                regions,
                label,
                action: None,
                buchi: s.goal.buchi,
            };
        }
        if self.parking.is_none()
            && let Some(p) = self.resettled(&s.goal, others)
        {
            events.push(Event::Log {
                entity: "goals".into(),
                level: Some(Level::Info),
                text: format!(
                    "goal {} ({}) taken or not free at ({:.2}, {:.2}, {:.2}): settled again at \
                     ({:.2}, {:.2}, {:.2})",
                    self.next,
                    s.goal.label.join(","),
                    s.goal.position.x,
                    s.goal.position.y,
                    s.goal.position.z,
                    p.x,
                    p.y,
                    p.z
                ),
            });
            s.goal.position = p;
            if let Some(entry) = self.schedule.get_mut(self.next) {
                entry.goal.position = p;
            }
        }
        let now = own.time;
        let published: Vec<Occupancy> = others
            .published()
            .filter(|o| o.agent != self.index)
            .cloned()
            .collect();
        let started = (self.clock)();
        let planned = self.plan_segment(&s, others, &published, now, events);
        self.tally.ll_planning_s += (self.clock)() - started;
        let (dmoc, deconflicted) = match planned {
            Ok(found) => found,
            Err(why) => {
                self.fail(own, why, events);
                return;
            }
        };
        let (trajectory, motion_end, delay) = match deconflicted {
            Deconflicted::Clear {
                trajectory,
                motion_end,
                delay,
            } => (trajectory, motion_end, delay),
            Deconflicted::Blocked {
                conflict,
                undelayed,
            } => {
                self.wait(own, &s, conflict, undelayed, events);
                return;
            }
        };
        self.tally.lost_s += delay + self.waiting_since.map_or(0.0, |since| now - since);
        self.waiting_since = None;
        if self.parking.is_none() {
            self.blocked_since = None;
        }
        self.segment += 1;
        self.tally.segments += 1;
        self.trajectory = trajectory;
        let windows = camera_windows(&self.trajectory, &self.mission.world.corridors, self.tick_s);
        (self.heading, self.windows) =
            self.heading
                .for_windows(now, windows, &self.mission.planner.servo);
        self.hold = s.goal.position;
        self.state = State::Flying { motion_end };
        events.push(Event::Commit);
        let text = match self.parking {
            Some(_) => format!("a parking spot ({})", s.part.name()),
            None => format!("{} ({})", s.goal.label.join(","), s.part.name()),
        };
        self.announce(events, HlKind::Waypoint, Some(&s), s.goal.position, text);
        let entity = format!("dmoc/{:03}", self.segment);
        events.push(Event::Polyline {
            entity: format!("{entity}/trajectory"),
            points: self
                .trajectory
                .sample(0.1)
                .iter()
                .map(|(_, p)| *p)
                .collect(),
        });
        if dmoc.is_some() {
            self.tally.dmoc_segments += 1;
        }
        for w in &self.windows {
            events.push(Event::Log {
                entity: format!("{entity}/camera"),
                level: None,
                text: format!(
                    "segment {}: corridor {} flown by the camera from t = {:.2} s to {:.2} s",
                    self.segment, w.corridor.name, w.start, w.end
                ),
            });
        }
        events.push(Event::Log {
            entity: format!("{entity}/flown"),
            level: None,
            text: format!(
                "segment {}: {} ({:.2} m, {:.2} s including waits and actions)",
                self.segment,
                if dmoc.is_some() {
                    "DMOC trajectory"
                } else {
                    "minimum-jerk fallback along the BiTRRT path"
                },
                self.trajectory.length(),
                self.trajectory.end_time() - now
            ),
        });
    }

    fn yield_now(&mut self, own: &OwnState, others: &Others, events: &mut Vec<Event>) -> bool {
        let idle = matches!(self.state, State::Done | State::Waiting { .. });
        idle && self.parking.is_none()
            && self.move_aside(own, others, "breaking a cycle of waits", events)
    }

    fn abort(&mut self, own: &OwnState, why: String, events: &mut Vec<Event>) {
        self.fail(own, why, events);
    }

    fn finish(&mut self, why: Option<&str>) {
        if let Some(why) = why
            && self.tally.failure.is_none()
            && self.state != State::Done
        {
            self.tally.failure = Some(why.to_string());
        }
        if self.tally.verdict.is_none() {
            self.tally.verdict = Some(self.monitor.verdict(&self.agent.task.formula));
        }
    }

    fn phase(&self) -> Phase {
        match self.state {
            State::NeedPlan => Phase::NeedPlan,
            State::Flying { .. } => Phase::Flying,
            State::Acting { .. } => Phase::Acting,
            State::Waiting { .. } => Phase::Waiting,
            State::Done => Phase::Done,
            State::Failed => Phase::Failed,
        }
    }

    fn goal(&self) -> u32 {
        self.next as u32
    }

    fn tally(&self) -> &Tally {
        &self.tally
    }
}

/// The plan's announcement: one entry per goal of the prefix and of the cycle.
fn announce_plan(it: &Itinerary, events: &mut Vec<Event>) {
    for (part, goals) in [(PlanPart::Prefix, &it.prefix), (PlanPart::Cycle, &it.cycle)] {
        for (i, g) in goals.iter().enumerate() {
            let text = match &g.action {
                Some((a, d)) => format!("{} {a} {d} s", g.label.join(",")),
                None => g.label.join(","),
            };
            events.push(Event::Announce {
                kind: HlKind::PlanEntry,
                index: i as u32,
                part: Some(part),
                position: g.position,
                text,
                other: None,
            });
        }
    }
}

/// The goals in flight order: the prefix, the cycle `cycles` times, then home (unless the agent
/// stays at its last goal: `at_end = "stay"`).
fn schedule(it: &Itinerary, cycles: u32, agent: &Agent) -> Vec<Scheduled> {
    let mut out: Vec<Scheduled> = it
        .prefix
        .iter()
        .enumerate()
        .map(|(i, g)| Scheduled {
            goal: g.clone(),
            part: Part::Prefix,
            index: i as u32,
        })
        .collect();
    let n = it.cycle.len();
    for c in 0..cycles {
        for (i, g) in it.cycle.iter().enumerate() {
            out.push(Scheduled {
                goal: g.clone(),
                part: Part::Cycle {
                    n: c,
                    first: i == 0,
                    last: i + 1 == n,
                },
                index: i as u32,
            });
        }
    }
    if agent.at_end == AtEnd::Stay && !out.is_empty() {
        return out;
    }
    out.push(Scheduled {
        goal: Goal {
            position: agent.start,
            regions: Vec::new(),
            label: Vec::new(),
            action: None,
            buchi: 0,
        },
        part: Part::Home,
        index: 0,
    });
    out
}

#[cfg(test)]
mod tests {
    //! The navigator's rules with a fake world of other agents: no processes, no simulator (the vehicle
    //! follows its trajectory exactly), other agents as published occupancies.
    use super::*;
    use crate::navigate::parking::PARKING_SLACK_M;
    use crate::scenario::plan_agent;

    const ROOM: &str = r#"
schema_version = 1
name = "corridor"

[world]
bounds = { min = [0.0, 0.0, 0.0], max = [5.0, 2.0, 2.0] }
resolution = 0.25

[[world.regions]]
name = "a"
shape = "sphere"
center = [4.0, 1.0, 1.0]
radius = 0.3

[planner]
cycles = 1

[[agents]]
name = "uav1"
start = [0.5, 1.0, 1.0]
vehicle = "crazyflie"
task = 'F a'
safety_radius = 0.1

[[agents]]
name = "uav2"
start = [4.5, 0.3, 0.3]
vehicle = "crazyflie"
task = 'F a'
safety_radius = 0.1
"#;

    fn mission() -> Mission {
        Mission::from_text("corridor", ROOM, std::path::Path::new(".")).expect("valid mission")
    }

    /// The lockstep tick of a run with the default settings, s.
    const TICK_S: f64 = 0.02;

    fn navigator(mission: &Mission, settings: NavigatorSettings) -> MapNavigator<'_> {
        let plan = plan_agent(mission, &mission.agents[0]).expect("plans");
        let mut nav = MapNavigator::new(mission, 0, plan, settings, TICK_S, Box::new(|| 0.0))
            .expect("agent 0");
        let mut events = Vec::new();
        nav.start(&mut events).expect("a plan");
        assert!(
            events.iter().any(|e| matches!(
                e,
                Event::Announce {
                    kind: HlKind::PlanEntry,
                    ..
                }
            )),
            "the plan is announced"
        );
        nav
    }

    /// uav2 holding `at` from t = 0 until `until`, then resting in the far corner.
    fn blocker(at: Vector3<f64>, until: f64) -> Occupancy {
        blocker_resting(at, until, Vector3::new(4.6, 0.25, 0.25))
    }

    /// uav2 at `at` until `until` (s), then resting at `rest`.
    fn blocker_resting(at: Vector3<f64>, until: f64, rest: Vector3<f64>) -> Occupancy {
        Occupancy {
            agent: 1,
            radius: 0.1,
            samples: vec![(0.0, at), (until, at), (until + 0.2, rest)],
        }
    }

    /// Flies the navigator as the shell would, tick by tick, on its own trajectory exactly, with a
    /// planning turn whenever it wants one; every event is returned.
    fn fly(nav: &mut MapNavigator, others: &Others, from: f64, until: f64) -> Vec<Event> {
        let tick = nav.tick_s;
        let mut events = Vec::new();
        let mut k = (from / tick).round() as u64;
        while (k as f64) * tick < until {
            k += 1;
            let t = k as f64 * tick;
            let own = OwnState {
                time: t,
                position: nav.trajectory().at(t).position,
            };
            nav.tick(&own, others, &mut events);
            if nav.phase() == Phase::NeedPlan {
                nav.plan_turn(&own, others, &mut events);
            }
            if matches!(nav.phase(), Phase::Done | Phase::Failed) {
                break;
            }
        }
        events
    }

    fn at_start(nav: &MapNavigator) -> OwnState {
        OwnState {
            time: 0.0,
            position: nav.agent.start,
        }
    }

    /// The smallest distance between a trajectory and an occupancy, sampled every millisecond.
    fn closest(trajectory: &Trajectory, other: &Occupancy) -> f64 {
        let end = trajectory.end_time().max(other.end_time());
        (0..=(end * 1000.0) as usize)
            .map(|i| i as f64 * 1e-3)
            .map(|t| (trajectory.at(t).position - other.position_at(t)).norm())
            .fold(f64::INFINITY, f64::min)
    }

    fn announced(events: &[Event], kind: HlKind) -> Vec<String> {
        events
            .iter()
            .filter_map(|e| match e {
                Event::Announce { kind: k, text, .. } if *k == kind => Some(text.clone()),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_free_way_is_flown_at_once_to_the_end_of_the_task() {
        let mission = mission();
        let mut nav = navigator(&mission, NavigatorSettings::default());
        let others = Others::new(2);
        let mut events = Vec::new();
        nav.plan_turn(&at_start(&nav), &others, &mut events);
        assert_eq!(nav.phase(), Phase::Flying);
        assert!(events.iter().any(|e| matches!(e, Event::Commit)));
        assert_eq!(announced(&events, HlKind::Waypoint).len(), 1);
        // No delay: the vehicle is already on its way a quarter of a second in.
        assert!((nav.trajectory().at(0.25).position - nav.agent.start).norm() > 1e-3);
        let events = fly(&mut nav, &others, 0.0, 120.0);
        assert_eq!(
            nav.phase(),
            Phase::Done,
            "{:?}",
            announced(&events, HlKind::Failed)
        );
        assert!(nav.tally().verdict.as_ref().is_some_and(|v| v.satisfied()));
        assert_eq!(nav.tally().waits, 0);
        assert!(nav.tally().goals_reached >= 2, "the region, then home");
    }

    #[test]
    fn an_agent_that_stays_ends_at_its_last_goal_and_one_that_goes_home_at_its_start() {
        let mut ends = Vec::new();
        for at_end in [AtEnd::Home, AtEnd::Stay] {
            let mut mission = mission();
            mission.agents[0].at_end = at_end;
            let mut nav = navigator(&mission, NavigatorSettings::default());
            let last = nav.schedule.last().map(|s| s.goal.position).expect("goals");
            let events = fly(&mut nav, &Others::new(2), 0.0, 120.0);
            assert_eq!(
                nav.phase(),
                Phase::Done,
                "{:?}",
                announced(&events, HlKind::Failed)
            );
            assert!(nav.tally().verdict.as_ref().is_some_and(|v| v.satisfied()));
            let end = nav.trajectory().at(1e6).position;
            assert!(
                (end - last).norm() < 1e-6,
                "{at_end:?} ends at its last goal"
            );
            ends.push((end, nav.tally().goals_reached));
        }
        let start = mission().agents[0].start;
        assert!((ends[0].0 - start).norm() < 1e-6, "home is the start");
        assert!((ends[1].0 - start).norm() > 0.5, "staying is away from it");
        assert_eq!(
            ends[1].1 + 1,
            ends[0].1,
            "the flight home is the one goal less"
        );
    }

    #[test]
    fn a_crossing_agent_delays_the_start_by_the_least_step_that_clears_it() {
        let mission = mission();
        let settings = NavigatorSettings::default();
        let (step, margin) = (settings.delay_step_s, settings.separation_margin_m);
        let mut nav = navigator(&mission, settings);
        let mut others = Others::new(2);
        let other = blocker(Vector3::new(2.0, 1.0, 1.0), 3.0);
        others.publish(other.clone());
        let mut events = Vec::new();
        nav.plan_turn(&at_start(&nav), &others, &mut events);
        assert_eq!(nav.phase(), Phase::Flying, "a delay clears the crossing");
        assert!(announced(&events, HlKind::Waiting).is_empty());
        let needed = 0.2 + margin;
        let flown = nav.trajectory().clone();
        assert!(
            closest(&flown, &other) >= needed - 1e-3,
            "separation {} < {needed}",
            closest(&flown, &other)
        );
        // The start is delayed by whole steps (the first piece is the hover before it), and one
        // step less would not have been safe.
        let delay = flown.pieces[0].duration;
        assert_eq!(flown.pieces[0].from, flown.pieces[0].to);
        assert!(delay >= step, "delay {delay} s");
        assert!(((delay / step).round() * step - delay).abs() < 1e-9);
        let mut earlier = flown.clone();
        earlier.pieces[0].duration -= step;
        for piece in &mut earlier.pieces[1..] {
            piece.start -= step;
        }
        assert!(
            closest(&earlier, &other) < needed,
            "a delay of {} s would have done",
            delay - step
        );
    }

    #[test]
    fn a_blocker_that_never_leaves_makes_it_wait_then_fail_naming_it() {
        let mission = mission();
        let settings = NavigatorSettings {
            max_wait_s: 2.0,
            retry_s: 1.0,
            ..NavigatorSettings::default()
        };
        let mut nav = navigator(&mission, settings);
        let mut others = Others::new(2);
        // uav2 hovers for good in the middle of the goal's region: no point of it is clear.
        let centre = mission.world.regions[0].shape.center();
        others.publish(Occupancy {
            agent: 1,
            radius: 0.1,
            samples: vec![(0.0, centre)],
        });
        let mut events = Vec::new();
        nav.plan_turn(&at_start(&nav), &others, &mut events);
        assert_eq!(nav.phase(), Phase::Waiting);
        let waiting = announced(&events, HlKind::Waiting);
        assert_eq!(waiting.len(), 1);
        assert!(waiting[0].starts_with("waiting for uav2"), "{waiting:?}");
        let events = fly(&mut nav, &others, 0.0, 10.0);
        assert_eq!(nav.phase(), Phase::Failed);
        // Turns at t = 0, 1, 2 wait (waited 0, 1, 2 s ≤ 2 s); at t = 3 it has waited too long.
        assert_eq!(nav.tally().waits, 3);
        let failure = nav.tally().failure.clone().expect("a failure");
        assert!(
            failure.contains("blocked by uav2") && failure.contains("for 3 s"),
            "{failure}"
        );
        assert_eq!(announced(&events, HlKind::Failed), vec![failure]);
        // It hovers where it was, never having moved towards the blocker.
        assert!((nav.trajectory().at(100.0).position - nav.agent.start).norm() < 1e-9);
    }

    #[test]
    fn the_path_is_replanned_when_where_the_others_rest_changes_and_reused_when_it_does_not() {
        let mission = mission();
        let settings = NavigatorSettings {
            max_wait_s: 100.0,
            retry_s: 1.0,
            ..NavigatorSettings::default()
        };
        let mut nav = navigator(&mission, settings);
        let mut others = Others::new(2);
        let goal = nav.schedule[0].goal.position;
        others.publish(blocker(goal, 1000.0));
        let searches = |events: &[Event]| {
            events
                .iter()
                .filter(|e| matches!(e, Event::Bitrrt { .. }))
                .count()
        };
        let mut first = Vec::new();
        nav.plan_turn(&at_start(&nav), &others, &mut first);
        assert_eq!(nav.phase(), Phase::Waiting);
        assert_eq!(searches(&first), 1, "planned once");
        // Nothing new published: the next turn reuses the path (no new search, no new DMOC solve).
        let again = fly(&mut nav, &others, 0.0, 1.01);
        assert_eq!(nav.tally().waits, 2);
        assert_eq!(searches(&again), 0, "the cached path is reused");
        assert!(!again.iter().any(|e| matches!(e, Event::Convergence { .. })));
        // uav2 will rest somewhere else: the path is planned anew (the agent still waits).
        let elsewhere = Vector3::new(4.6, 1.75, 1.75);
        others.publish(blocker_resting(goal, 1000.0, elsewhere));
        let moved = fly(&mut nav, &others, 1.02, 2.1);
        assert_eq!(searches(&moved), 1, "replanned for the new resting place");
        assert_eq!(nav.phase(), Phase::Waiting);
        // uav2 publishes that it leaves the goal at once, to rest at the same place: the path
        // planned for that place is flown as it is, with no new search.
        others.publish(blocker_resting(goal, 0.5, elsewhere));
        let after = fly(&mut nav, &others, 2.12, 3.2);
        assert_eq!(
            searches(&after),
            0,
            "the same resting places plan the same path"
        );
        assert_eq!(nav.phase(), Phase::Flying);
    }

    #[test]
    fn a_waiting_agent_told_to_yield_parks_clear_of_the_others_then_resumes_its_goal() {
        let mission = mission();
        let settings = NavigatorSettings {
            max_wait_s: 100.0,
            ..NavigatorSettings::default()
        };
        let needed = 0.2 + settings.separation_margin_m + PARKING_SLACK_M;
        let mut nav = navigator(&mission, settings);
        let mut others = Others::new(2);
        let blocker = Occupancy {
            agent: 1,
            radius: 0.1,
            samples: vec![(0.0, mission.world.regions[0].shape.center())],
        };
        others.publish(blocker.clone());
        let mut events = Vec::new();
        let own = at_start(&nav);
        // Only a waiting (or done) agent moves aside.
        assert!(!nav.yield_now(&own, &others, &mut events));
        nav.plan_turn(&own, &others, &mut events);
        assert_eq!(nav.phase(), Phase::Waiting);
        let mut events = Vec::new();
        assert!(nav.yield_now(&own, &others, &mut events));
        assert_eq!(nav.phase(), Phase::NeedPlan);
        assert_eq!(nav.tally().yields, 1);
        let yielding = announced(&events, HlKind::Yielding);
        assert_eq!(yielding.len(), 1, "{events:?}");
        assert!(
            yielding[0].starts_with("breaking a cycle of waits"),
            "{yielding:?}"
        );
        let spot = nav.parking.expect("a parking spot").spot;
        assert!((spot - blocker.samples[0].1).norm() >= needed);
        assert!(
            label_at(&mission.world, &spot).0.is_empty(),
            "off every region"
        );
        // It flies there, then asks to plan its goal again (still blocked: it waits once more).
        let events = fly(&mut nav, &others, 0.0, 30.0);
        assert!(!announced(&events, HlKind::Waypoint).is_empty());
        assert!(nav.parking.is_none(), "parked");
        assert!(matches!(nav.phase(), Phase::Waiting | Phase::NeedPlan));
        assert!((nav.hold - spot).norm() < 1e-9);
        assert_eq!(nav.tally().goals_reached, 0, "the spot is not a goal");
    }

    #[test]
    fn a_goal_another_agent_rests_on_is_settled_again_and_reached_in_its_region() {
        let mission = mission();
        let mut nav = navigator(&mission, NavigatorSettings::default());
        let mut others = Others::new(2);
        let taken = nav.schedule[0].goal.position;
        let resting = Occupancy {
            agent: 1,
            radius: 0.1,
            samples: vec![(0.0, taken)],
        };
        others.publish(resting.clone());
        let events = fly(&mut nav, &others, 0.0, 30.0);
        assert!(nav.tally().goals_reached >= 1, "{events:?}");
        assert_eq!(nav.tally().waits, 0);
        let goal = nav.schedule[0].goal.position;
        let needed = 0.2 + nav.settings.separation_margin_m + GOAL_SLACK_M;
        assert!((goal - taken).norm() >= needed, "{goal} moved clear");
        assert_eq!(
            label_at(&mission.world, &goal).0,
            vec![0],
            "still in region a"
        );
        assert!(closest(nav.trajectory(), &resting) >= 0.2 + nav.settings.separation_margin_m);
    }

    #[test]
    fn an_agent_hovering_on_the_way_longer_than_any_delay_is_flown_around_at_once() {
        let mission = mission();
        let settings = NavigatorSettings::default();
        let longest_delay = settings.delay_step_s * f64::from(settings.max_delay_steps);
        let mut nav = navigator(&mission, settings);
        let mut others = Others::new(2);
        // uav2 hovers half-way for longer than any start delay, then leaves for its corner.
        let start = nav.agent.start;
        let goal = nav.schedule[0].goal.position;
        let hover = blocker((start + goal) / 2.0, longest_delay + 10.0);
        others.publish(hover.clone());
        let mut events = Vec::new();
        nav.plan_turn(&at_start(&nav), &others, &mut events);
        assert_eq!(nav.phase(), Phase::Flying, "{events:?}");
        assert_eq!(nav.tally().waits, 0);
        let detoured = events.iter().any(
            |e| matches!(e, Event::Log { text, .. } if text.contains("safe-interval planning")),
        );
        assert!(detoured, "{events:?}");
        assert!(closest(nav.trajectory(), &hover) >= 0.2 + nav.settings.separation_margin_m);
        let events = fly(&mut nav, &others, 0.0, 60.0);
        assert!(nav.tally().goals_reached >= 1, "{events:?}");
        // Without detours it waits for the hover to end instead.
        let mut nav = navigator(
            &mission,
            NavigatorSettings {
                space_time_detours: false,
                ..NavigatorSettings::default()
            },
        );
        nav.plan_turn(&at_start(&nav), &others, &mut Vec::new());
        assert_eq!(nav.phase(), Phase::Waiting);
    }

    #[test]
    fn a_waiting_agent_moves_aside_for_one_blocked_longer_whatever_their_order() {
        let mission = mission();
        let mut nav = navigator(&mission, NavigatorSettings::default());
        // uav1 (first in the mission) waits: uav2 rests on its goal region's centre for good.
        let mut others = Others::new(2);
        others.publish(Occupancy {
            agent: 1,
            radius: 0.1,
            samples: vec![(0.0, mission.world.regions[0].shape.center())],
        });
        let own = at_start(&nav);
        nav.plan_turn(&own, &others, &mut Vec::new());
        assert_eq!(nav.phase(), Phase::Waiting);
        // uav2's intent runs through uav1's hover point; uav2 has waited since before uav1 did.
        let through = Occupancy {
            agent: 1,
            radius: 0.1,
            samples: vec![(0.0, own.position), (1.0, own.position + Vector3::x())],
        };
        others.publish_intent(through.clone(), -5.0);
        let mut events = Vec::new();
        nav.tick(&own, &others, &mut events);
        assert_eq!(nav.tally().yields, 1, "{events:?}");
        assert!(announced(&events, HlKind::Yielding)[0].starts_with("yielding to uav2"));
        // Blocked for less long than uav1, uav2 would have waited (uav1 comes first on a tie).
        let mut nav = navigator(&mission, NavigatorSettings::default());
        nav.plan_turn(&own, &others, &mut Vec::new());
        others.publish_intent(through, 1.0);
        nav.tick(&own, &others, &mut Vec::new());
        assert_eq!(nav.tally().yields, 0);
    }

    #[test]
    fn a_goal_not_reached_in_time_fails_the_navigator() {
        let mission = mission();
        let settings = NavigatorSettings::default();
        let timeout = settings.reach_timeout_s;
        let mut nav = navigator(&mission, settings);
        let others = Others::new(2);
        let mut events = Vec::new();
        nav.plan_turn(&at_start(&nav), &others, &mut events);
        let end = nav.trajectory().end_time();
        // The vehicle never leaves its start (a stuck motor, say).
        let mut events = Vec::new();
        let mut t = 0.0;
        while nav.phase() == Phase::Flying && t < end + timeout + 1.0 {
            t += 0.02;
            let own = OwnState {
                time: t,
                position: nav.agent.start,
            };
            nav.tick(&own, &others, &mut events);
        }
        assert_eq!(nav.phase(), Phase::Failed);
        assert!(t > end + timeout, "not before the timeout: {t} s");
        let failure = nav.tally().failure.clone().expect("a failure");
        assert!(failure.starts_with("goal 0 not reached"), "{failure}");
        assert!(events.iter().any(|e| matches!(
            e,
            Event::Log {
                level: Some(Level::Error),
                ..
            }
        )));
    }
}
