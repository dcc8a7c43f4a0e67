//! The MF-BUG2 agent behind the [`Navigator`] seam, so that it runs in `kestrel run` as its own
//! process beside map-based agents. It steers every physics step itself ([`Pilot`]); what it
//! publishes for the others is a short prediction — its motion over the next
//! [`PREDICTION_S`] at its present velocity, then a hover — renewed every [`PUBLISH_PERIOD_S`].
//!
//! Separation: its laser sees the other agents (as discs at the positions they published), so BUG2
//! follows round them like round any obstacle; and because a map-based agent flies a committed
//! trajectory it cannot change mid-segment, the MF-BUG2 agent gives way to committed motions —
//! when one would pass within the separation (plus [`GIVE_WAY_MARGIN_M`]) of where it is within
//! [`LOOKAHEAD_S`], it moves directly away from that motion's closest point until the threat passes,
//! then BUG2 goes on from where it is (BUG2 needs no map, so a detour costs it nothing but length).
//! The report counts each time it gives way among its `yields`.
//!
//! The task is the cue: the monitor reads the letter {cue} once the cue sensor detects it, and the
//! verdict on `F cue` is given on the executed word (the stutter of its last letter).

use nalgebra::{Vector2, Vector3};

use super::failure::{Failure, search_text};
use super::monitor::Monitor;
use super::vocabulary::{HlKind, Phase};
use super::{Event, Level, Navigator, Others, OwnState, Tally};
use crate::dynamics::controller::Reference;
use crate::dynamics::rigid_body::BodyState;
use crate::mf_bug2::{Note, NoteKind, Outcome, Pilot, Stage};
use crate::mission::{Agent, Mission};
use crate::trajectory::Trajectory;
use crate::trajectory::timing::Piece;

/// How far ahead the published prediction runs, s.
pub const PREDICTION_S: f64 = 2.0;
/// How often the prediction is published, s.
pub const PUBLISH_PERIOD_S: f64 = 0.5;
/// How far ahead committed motions of the others are checked, s.
pub const LOOKAHEAD_S: f64 = 3.0;
/// Room kept beyond the separation when giving way, m.
pub const GIVE_WAY_MARGIN_M: f64 = 0.25;

pub struct Bug2Navigator<'m> {
    mission: &'m Mission,
    agent: &'m Agent,
    index: usize,
    pilot: Pilot,
    monitor: Monitor,
    trajectory: Trajectory,
    published_at: f64,
    phase: Phase,
    giving_way: bool,
    tally: Tally,
}

impl<'m> Bug2Navigator<'m> {
    /// The navigator of agent `index` (an MF-BUG2 agent), its sensors seeded by `seed`; `None`
    /// for another kind of agent or when the task's automaton cannot be built.
    pub fn new(mission: &'m Mission, index: usize, seed: u64) -> Option<Self> {
        let agent = mission.agents.get(index)?;
        let task = agent.bug2()?.clone();
        let automaton =
            crate::ltl::translate(&agent.task.formula, crate::ltl::TranslateOptions::default())
                .ok()?;
        let pilot = Pilot::new(
            &mission.world.building,
            task,
            mission.planner.bug2.clone(),
            agent.start,
            agent.yaw,
            seed,
        );
        Some(Self {
            mission,
            agent,
            index,
            pilot,
            monitor: Monitor::new(automaton),
            trajectory: Trajectory::hold(agent.start, 0.0, 0.0),
            published_at: f64::NEG_INFINITY,
            phase: Phase::Flying,
            giving_way: false,
            tally: Tally::default(),
        })
    }

    /// The proposition of the task: the cue's name, or `goal`.
    fn proposition(&self) -> String {
        self.pilot
            .brain
            .task
            .cue
            .and_then(|c| self.mission.world.building.cues.get(c))
            .map_or("goal".to_string(), |c| c.name.clone())
    }

    /// Away from the committed motion of another agent that would come too close within
    /// [`LOOKAHEAD_S`] of `t`, if any.
    fn give_way(&self, p: &Vector3<f64>, t: f64, others: &Others) -> Option<Vector2<f64>> {
        let mut worst: Option<(f64, Vector2<f64>)> = None;
        for o in others.published().filter(|o| o.agent != self.index) {
            let separation = o.radius + self.agent.safety_radius + GIVE_WAY_MARGIN_M;
            for k in 0..=30 {
                let tau = t + LOOKAHEAD_S * f64::from(k) / 30.0;
                let q = o.position_at(tau);
                if (q.z - p.z).abs() > 1.0 {
                    continue;
                }
                let gap = (p.xy() - q.xy()).norm();
                if gap < separation && worst.is_none_or(|(g, _)| gap < g) {
                    let away = p.xy() - q.xy();
                    let away = if away.norm() > 1e-6 {
                        away.normalize()
                    } else {
                        Vector2::new(1.0, 0.0)
                    };
                    worst = Some((gap, away));
                }
            }
        }
        worst.map(|(_, away)| away * self.pilot.brain.settings.speed)
    }

    /// Turns the pilot's notes into messages and log lines.
    fn announce(&mut self, notes: &[Note], events: &mut Vec<Event>) {
        for n in notes {
            events.push(Event::Log {
                entity: "bug2/log".into(),
                level: Some(if n.kind == NoteKind::Unreachable {
                    Level::Warn
                } else {
                    Level::Info
                }),
                text: n.text.clone(),
            });
            let kind = match n.kind {
                NoteKind::Floor | NoteKind::Route(_) => Some(HlKind::Waypoint),
                NoteKind::Cue => Some(HlKind::Reached),
                NoteKind::Unreachable => Some(HlKind::Warning),
                NoteKind::Done | NoteKind::Hit | NoteKind::Leave => None,
            };
            if let Some(kind) = kind {
                events.push(Event::Announce {
                    kind,
                    index: self.pilot.brain.visited.len() as u32,
                    part: None,
                    position: n.at,
                    text: n.text.clone(),
                    other: None,
                });
            }
            if n.kind == NoteKind::Cue {
                self.monitor.observe(&[self.proposition()]);
            }
        }
    }

    /// The search is over: the verdict on the executed word, and done (or failed, trapped).
    fn conclude(&mut self, t: f64, outcome: &Outcome, events: &mut Vec<Event>) {
        if outcome == &Outcome::GoalReached {
            self.monitor.observe(&[self.proposition()]);
        }
        self.monitor.begin_cycle();
        self.monitor.end_cycle();
        let verdict = self.monitor.verdict(&self.agent.task.formula);
        let satisfied = verdict.satisfied();
        self.tally.verdict = Some(verdict);
        self.tally.goals_reached = self.pilot.brain.searched.len() as u32;
        let text = search_text(t, outcome);
        if satisfied {
            self.phase = Phase::Done;
            events.push(Event::Announce {
                kind: HlKind::Done,
                index: 0,
                part: None,
                position: self.pilot.carrot(),
                text,
                other: None,
            });
        } else {
            self.phase = Phase::Failed;
            self.tally.failure = Some(Failure::SearchEnded {
                t,
                outcome: outcome.clone(),
            });
            events.push(Event::Announce {
                kind: HlKind::Failed,
                index: 0,
                part: None,
                position: self.pilot.carrot(),
                text,
                other: None,
            });
        }
    }

    /// The prediction published for the others: from the carrot at its velocity for
    /// [`PREDICTION_S`], then a hover.
    fn predict(&mut self, t: f64) {
        let (p, v) = (self.pilot.carrot(), self.pilot.carrot_velocity());
        let to = if matches!(self.phase, Phase::Flying) {
            p + v * PREDICTION_S
        } else {
            p
        };
        self.trajectory = Trajectory {
            pieces: vec![Piece {
                from: p,
                to,
                start: t,
                duration: PREDICTION_S,
                nodes: None,
            }],
        }
        .then_hold(1.0);
    }
}

impl Navigator for Bug2Navigator<'_> {
    fn start(&mut self, events: &mut Vec<Event>) -> Result<(), Failure> {
        self.monitor.observe(&[]);
        let task = &self.pilot.brain.task;
        events.push(Event::Announce {
            kind: HlKind::PlanEntry,
            index: 0,
            part: None,
            position: self.agent.start,
            text: format!(
                "MF-BUG2: search {:?} through {} floor(s) for {}",
                task.direction,
                self.mission.world.building.floors.len(),
                self.proposition()
            ),
            other: None,
        });
        self.predict(0.0);
        Ok(())
    }

    fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    fn heading(&self, _t: f64) -> f64 {
        self.pilot.yaw()
    }

    fn camera_window(&self, _t: f64) -> Option<&crate::servo::CameraWindow> {
        None
    }

    fn steer(
        &mut self,
        state: &BodyState,
        t: f64,
        dt: f64,
        others: &Others,
        events: &mut Vec<Event>,
    ) -> Option<Reference> {
        // The others are looked at only when the pilot takes a reading (it decides then alone).
        let due = self.pilot.reading_due(t);
        let discs: Vec<(Vector2<f64>, f64)> = if due {
            others
                .published()
                .filter(|o| o.agent != self.index)
                .map(|o| (o.position_at(t), o.radius))
                .filter(|(q, _)| (q.z - state.position.z).abs() < 0.5)
                .map(|(q, r)| (q.xy(), r))
                .collect()
        } else {
            Vec::new()
        };
        let give_way = if due {
            self.give_way(&state.position, t, others)
        } else {
            None
        };
        if due && give_way.is_some() != self.giving_way {
            self.giving_way = give_way.is_some();
            self.tally.yields += u32::from(self.giving_way);
            events.push(Event::Log {
                entity: "bug2/log".into(),
                level: Some(Level::Info),
                text: if self.giving_way {
                    "giving way to a committed motion".into()
                } else {
                    "way clear: BUG2 goes on".into()
                },
            });
        }
        let mut notes = Vec::new();
        let reference = self.pilot.reference(
            &self.mission.world,
            state,
            t,
            dt,
            &discs,
            give_way,
            &mut notes,
        );
        self.announce(&notes, events);
        events.extend(notes.into_iter().map(Event::Search));
        Some(reference)
    }

    fn pilot(&self) -> Option<&Pilot> {
        Some(&self.pilot)
    }

    fn tick(&mut self, own: &OwnState, _others: &Others, events: &mut Vec<Event>) {
        if self.phase == Phase::Flying
            && let Some(outcome) = self.pilot.outcome().cloned()
        {
            self.conclude(own.time, &outcome, events);
            self.predict(own.time);
            events.push(Event::Commit);
            return;
        }
        if own.time - self.published_at >= PUBLISH_PERIOD_S - 1e-9 {
            self.published_at = own.time;
            self.predict(own.time);
            events.push(Event::Commit);
        }
    }

    fn plan_turn(&mut self, _own: &OwnState, _others: &Others, _events: &mut Vec<Event>) {}

    fn yield_now(&mut self, _own: &OwnState, _others: &Others, _events: &mut Vec<Event>) -> bool {
        // It never waits for a plan: it keeps flying, and gives way to committed motions itself.
        false
    }

    fn abort(&mut self, own: &OwnState, why: String, events: &mut Vec<Event>) {
        if matches!(self.phase, Phase::Failed) {
            return;
        }
        self.phase = Phase::Failed;
        self.tally.failure = Some(Failure::Stopped { why: why.clone() });
        events.push(Event::Announce {
            kind: HlKind::Failed,
            index: 0,
            part: None,
            position: own.position,
            text: why,
            other: None,
        });
    }

    fn finish(&mut self, why: Option<&str>) {
        if self.tally.verdict.is_none() {
            let verdict = self.monitor.verdict(&self.agent.task.formula);
            self.tally.verdict = Some(verdict);
            if self.tally.failure.is_none() {
                self.tally.failure = why.map(|why| Failure::Stopped {
                    why: why.to_string(),
                });
            }
        }
        self.tally.goals_reached = self.pilot.brain.searched.len() as u32;
    }

    fn phase(&self) -> Phase {
        self.phase
    }

    fn goal(&self) -> u32 {
        match &self.pilot.brain.stage {
            Stage::Floor { floor, .. } => *floor as u32,
            Stage::Transit { to, .. } => *to as u32,
            Stage::Done(_) => self.pilot.brain.visited.last().copied().unwrap_or(0) as u32,
        }
    }

    fn tally(&self) -> &Tally {
        &self.tally
    }
}
