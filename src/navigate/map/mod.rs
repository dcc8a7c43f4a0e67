//! The map-based navigator (thesis ch. 6): the agent's task planned at the high level over the
//! octree's transition system (done when the navigator is made), then goal after goal — a BiTRRT path
//! per goal, made dynamically feasible by DMOC (or timed with minimum-jerk pieces when DMOC fails),
//! deconflicted against the trajectories the other agents published by delaying its start, or a wait
//! when no delay helps — while the monitor reads the executed trace against the task's automaton.

use std::sync::Arc;

use nalgebra::Vector3;

use super::detour::{DetourRequest, LeafGraph, detour};
use super::failure::Failure;
use super::itinerary::{Goal, Itinerary, Slot, itinerary, label_at, resettle};
use super::monitor::{ActionSpan, CycleSpan, Monitor};
use super::parking::{IDLE_YIELD_SLACK_M, outranks, parking_spot, passes_within};
use super::settings::NavigatorSettings;
use super::vocabulary::{HlKind, Phase, PlanPart};
use super::{Event, Level, Navigator, Others, OwnState, Tally};
use crate::dmoc::segment::{self, SegmentOutcome};
use crate::geometry::shapes::Shape;
use crate::leg::{self, MotionSettings};
use crate::mission::{Agent, AtEnd, Mission};
use crate::path::bitrrt::{self, BitrrtOutcome, Endpoint, Space};
use crate::scenario::{AgentPlan, PlanStep};
use crate::seed::derive_seed;
use crate::servo::{CameraWindow, HeadingPlan, camera_windows, splice_corridors};
use crate::trajectory::spacetime::Conflict;
use crate::trajectory::{NodeMotion, Occupancy, TimingLimits, Trajectory, first_conflict};

mod deconfliction;
mod revision;
mod route;
mod take_over;
#[cfg(test)]
mod tests;
mod yielding;

use deconfliction::Deconflicted;
use route::CachedPath;
use take_over::TakenTask;
use yielding::Parking;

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
    /// Regions closed by the mission's events so far (indices into the world's regions).
    closed: Vec<usize>,
    /// The first of the mission's events not applied yet.
    next_event: usize,
    /// An event touched the plan: search it again at the next planning turn.
    revise_pending: bool,
    /// A flight through a region just closed stops at this time (where hovering is clear of the
    /// others' motions).
    stop_at: Option<f64>,
    /// Tasks taken over from lost agents, each with its monitor.
    taken: Vec<TakenTask>,
    /// A task was taken over: the next planning turn plans the conjunction.
    take_over_pending: bool,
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
            closed: Vec::new(),
            next_event: 0,
            revise_pending: false,
            stop_at: None,
            taken: Vec::new(),
            take_over_pending: false,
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

    fn fail(&mut self, own: &OwnState, why: Failure, events: &mut Vec<Event>) {
        if self.state == State::Failed {
            return;
        }
        self.state = State::Failed;
        self.stop_at = None;
        let text = why.to_string();
        self.announce(events, HlKind::Failed, None, self.hold, text.clone());
        events.push(Event::Log {
            entity: "warnings".into(),
            level: Some(Level::Error),
            text,
        });
        self.tally.failure = Some(why);
        self.trajectory = Trajectory::hold(own.position, own.time, 0.0);
        self.windows.clear();
        // The others plan around where it hovers now, not around the flight it gave up.
        events.push(Event::Commit);
    }

    /// The current goal is complete: bookkeeping of cycles, then the next goal or done.
    fn advance(&mut self, t: f64, events: &mut Vec<Event>) {
        if let Some(Scheduled {
            part: Part::Cycle { last: true, .. },
            ..
        }) = self.schedule.get(self.next)
        {
            self.monitors_mut().for_each(Monitor::end_cycle);
            if let Some(c) = self.tally.trace.cycles.last_mut() {
                c.end_s = Some(t);
            }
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
                    Part::Cycle { first: true, .. } => self.begin_cycle(t, events),
                    // A task taken over is planned at the next turn, not flown home from.
                    Part::Home if !self.take_over_pending => self.stop_monitoring(t),
                    _ => {}
                }
                self.state = State::NeedPlan;
            }
            // A task taken over on the way home is planned once home.
            None if self.take_over_pending => self.state = State::NeedPlan,
            None => {
                self.stop_monitoring(t);
                self.state = State::Done;
                self.tally.verdict = Some(self.monitor.verdict(&self.agent.task.formula));
                self.judge_taken(true);
                let word = |ok: bool| if ok { "satisfied" } else { "NOT satisfied" };
                let mut text = format!(
                    "done at t = {t:.2} s: task {}",
                    word(self.tally.verdict.as_ref().is_some_and(|v| v.satisfied()))
                );
                for t in &self.tally.taken {
                    text.push_str(&format!(
                        "; {}'s task {}",
                        self.mission.agents[t.task_of].name,
                        word(t.verdict.as_ref().is_some_and(|v| v.satisfied()))
                    ));
                }
                self.announce(events, HlKind::Done, None, self.hold, text);
            }
        }
    }

    /// The monitor reads no more letters from `t` on (the way home, or done).
    fn stop_monitoring(&mut self, t: f64) {
        if self.monitoring {
            self.tally.trace.monitored_until_s = Some(t);
        }
        self.monitoring = false;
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
                    let why = Failure::ParkingNotReached {
                        distance_m: error,
                        timeout_s: self.settings.reach_timeout_s,
                    };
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
                            self.tally.trace.actions.push(ActionSpan {
                                action: a.clone(),
                                start_s: t,
                                end_s: None,
                            });
                            self.state = State::Acting { until: t + d };
                        }
                        None => self.advance(t, events),
                    }
                } else if t > motion_end + self.settings.reach_timeout_s {
                    let why = Failure::GoalNotReached {
                        goal: self.next,
                        distance_m: error,
                        timeout_s: self.settings.reach_timeout_s,
                    };
                    self.fail(own, why, events);
                }
            }
            State::Acting { until } if t >= until - 1e-9 => {
                if let Some(s) = self.schedule.get(self.next).cloned() {
                    let name = s.goal.action.clone().map(|(a, _)| a).unwrap_or_default();
                    self.announce(events, HlKind::ActionEnd, Some(&s), position, name);
                }
                if let Some(a) = self.tally.trace.actions.last_mut() {
                    a.end_s = Some(own.time);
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
        let props = self.letter_here(own);
        let agents = &self.mission.agents;
        let mut violated = None;
        for task in &mut self.taken {
            if let Some(change) = task.monitor.observe(&props)
                && change.states.is_empty()
                && violated.is_none()
            {
                violated = Some(Failure::TakenTaskViolated {
                    owner: agents[task.record.task_of].name.clone(),
                    t,
                    letter: change.letter,
                });
            }
        }
        if let Some(why) = violated {
            self.monitoring = false;
            self.announce(events, HlKind::Failed, None, position, why.to_string());
            self.tally.failure = Some(why);
            return;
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
            let why = Failure::TaskViolated {
                t,
                letter: change.letter.clone(),
            };
            self.announce(events, HlKind::Failed, None, position, why.to_string());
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
}

impl MapNavigator<'_> {
    /// The goals of the lasso (`prefix`, `suffix`) flown from `from`: its itinerary, returned, and
    /// as the schedule its prefix, `cycles` flights of its cycle and home (labelled as the start
    /// is), from the first entry on; a schedule that begins with the cycle begins one of the
    /// monitor's at `t`.
    fn lay_out(
        &mut self,
        from: &Vector3<f64>,
        prefix: &[PlanStep],
        suffix: &[PlanStep],
        cycles: u32,
        t: f64,
        events: &mut Vec<Event>,
    ) -> Itinerary {
        let agents = &self.mission.agents;
        let it = itinerary(
            &self.mission.world,
            &self.plan.tree,
            from,
            prefix,
            suffix,
            &self.agent.actions,
            Slot {
                index: self.index,
                count: agents.len(),
                separation: 2.0 * agents.iter().map(|a| a.safety_radius).fold(0.0, f64::max)
                    + self.settings.separation_margin_m
                    + 0.02,
            },
        );
        self.schedule = schedule(&it, cycles, self.agent);
        if let Some(home) = self.schedule.last_mut()
            && matches!(home.part, Part::Home)
        {
            (home.goal.regions, home.goal.label) = label_at(&self.mission.world, &self.agent.start);
        }
        self.next = 0;
        if let Some(Scheduled {
            part: Part::Cycle { first: true, .. },
            ..
        }) = self.schedule.first()
        {
            self.begin_cycle(t, events);
        }
        it
    }

    /// A flight of the suffix cycle begins at `t`: the monitors' next letter is its first, and
    /// the coordinator hears of it (it keeps each agent's trace, to judge it should it be lost).
    fn begin_cycle(&mut self, t: f64, events: &mut Vec<Event>) {
        self.monitors_mut().for_each(Monitor::begin_cycle);
        self.tally.trace.cycles.push(CycleSpan {
            start_s: t,
            end_s: None,
        });
        events.push(Event::Announce {
            kind: HlKind::CycleBegin,
            index: self.tally.cycles,
            part: Some(PlanPart::Cycle),
            position: self.hold,
            text: format!("suffix cycle begins ({} flown so far)", self.tally.cycles),
            other: None,
        });
    }
}

impl Navigator for MapNavigator<'_> {
    fn start(&mut self, events: &mut Vec<Event>) -> Result<(), Failure> {
        if self.mission.planner.dmoc.free_final_time {
            self.warn(
                events,
                "free_final_time applies to `kestrel dmoc`; executive segments keep the duration \
                 of their minimum-jerk timing"
                    .into(),
            );
        }
        let Some((prefix, suffix)) = self.plan.lasso() else {
            let why = Failure::NoPlan {
                reason: self
                    .plan
                    .outcome
                    .failure(&self.agent.name)
                    .unwrap_or_default(),
            };
            self.state = State::Failed;
            self.announce(events, HlKind::Failed, None, self.hold, why.to_string());
            return Err(why);
        };
        let start = self.agent.start;
        let it = self.lay_out(
            &start,
            &prefix,
            &suffix,
            self.mission.planner.cycles,
            0.0,
            events,
        );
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
        self.apply_events(own, others, events);
        if self.stop_at.is_some_and(|t| own.time >= t - 1e-9)
            && matches!(self.state, State::Flying { .. })
        {
            self.stop_here(own, events);
        }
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
        let revised = self.revise_pending || self.take_over_pending;
        if revised {
            self.revise(own, events);
            if self.state != State::NeedPlan {
                return;
            }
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
        if revised {
            // The revision's latency includes its first segment (BiTRRT and DMOC).
            self.tally.revision_ll_s += (self.clock)() - started;
        }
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

    fn bid(
        &mut self,
        own: &OwnState,
        remainder: &crate::navigate::Remainder,
    ) -> Result<f64, String> {
        self.bid_for(own, remainder)
    }

    fn take_over(
        &mut self,
        own: &OwnState,
        remainder: &crate::navigate::Remainder,
        events: &mut Vec<Event>,
    ) -> Result<(), String> {
        self.take_over_now(own, remainder, events)
    }

    fn other_down(
        &mut self,
        own: &OwnState,
        others: &Others,
        agent: usize,
        events: &mut Vec<Event>,
    ) {
        self.agent_down(own, others, agent, events);
    }

    fn abort(&mut self, own: &OwnState, why: String, events: &mut Vec<Event>) {
        self.fail(own, Failure::Stopped { why }, events);
    }

    fn finish(&mut self, why: Option<&str>) {
        if let Some(why) = why
            && self.tally.failure.is_none()
            && self.state != State::Done
        {
            self.tally.failure = Some(Failure::Stopped {
                why: why.to_string(),
            });
        }
        // Cycles flown before an event made the rest impossible cannot be flown on.
        let realizable = !matches!(self.tally.failure, Some(Failure::Revision { .. }));
        if self.tally.verdict.is_none() {
            let mut verdict = self.monitor.verdict(&self.agent.task.formula);
            verdict.realizable = realizable;
            self.tally.verdict = Some(verdict);
        }
        self.judge_taken(realizable);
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
