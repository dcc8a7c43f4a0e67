//! Revision (Guo, Johansson & Dimarogonas, ICRA 2013): the mission's events applied as the run
//! reaches them — a closed region kept out of from then on — and the plan searched again, where an
//! event touches it, from the product state the agent is in: its position's leaf and the Büchi
//! states its monitor reached, so progress already made is kept.

use super::{MapNavigator, Part, State};
use crate::geometry::shapes::Shape;
use crate::mission::WorldChange;
use crate::navigate::failure::Failure;
use crate::navigate::{Event, HlKind, Level, Others, OwnState};
use crate::plan::PlanOutcome;
use crate::trajectory::{Occupancy, Trajectory, first_conflict};

/// Spacing of the samples of the current trajectory checked against a region closed, s.
const TOUCH_SAMPLE_S: f64 = 0.05;

impl MapNavigator<'_> {
    /// The closed regions, each with the agent's safety radius: no part of its body enters them.
    pub(super) fn closed_shapes(&self) -> Vec<(Shape, f64)> {
        let regions = &self.mission.world.regions;
        self.closed
            .iter()
            .filter_map(|&r| regions.get(r))
            .map(|r| (r.shape, self.agent.safety_radius))
            .collect()
    }

    /// The closed regions a segment from the hover point keeps out of: all but one the agent is
    /// in (or at) already, which it may leave.
    pub(super) fn closed_kept_out(&self) -> Vec<(Shape, f64)> {
        self.closed_shapes()
            .into_iter()
            .filter(|(shape, margin)| shape.signed_distance(&self.hold) > *margin)
            .collect()
    }

    /// Applies the events due by `own.time`, in order.
    pub(super) fn apply_events(
        &mut self,
        own: &OwnState,
        others: &Others,
        events: &mut Vec<Event>,
    ) {
        while let Some(e) = self.mission.events.get(self.next_event) {
            if e.at_s > own.time + 1e-9 {
                break;
            }
            self.next_event += 1;
            let what = e.describe(&self.mission.world, &self.mission.agents);
            let effect = match e.change {
                WorldChange::Close { region } => {
                    if !self.closed.contains(&region) {
                        self.closed.push(region);
                    }
                    self.region_closed(region, own, others, events)
                }
                WorldChange::Lost { agent } if agent == self.index => "this agent is lost",
                // Its last trajectory stays in the others' tables as occupied space.
                WorldChange::Lost { .. } => "the plan is untouched",
                WorldChange::Open { region } => {
                    self.closed.retain(|&r| r != region);
                    // A plan that went around it may now go through.
                    if self.tally.revisions > 0 && self.revisable() {
                        self.revise_pending = true;
                        "the plan is searched again"
                    } else {
                        "the plan is untouched"
                    }
                }
            };
            events.push(Event::Log {
                entity: "events".into(),
                level: Some(Level::Info),
                text: format!("{what}: {effect}"),
            });
        }
    }

    /// Whether the task is still being flown (not home-bound, done or failed).
    fn revisable(&self) -> bool {
        self.monitoring
            && matches!(
                self.state,
                State::NeedPlan
                    | State::Flying { .. }
                    | State::Acting { .. }
                    | State::Waiting { .. }
            )
            && self
                .schedule
                .get(self.next)
                .is_some_and(|s| !matches!(s.part, Part::Home))
    }

    /// Region `region` has just closed: a flight through it stops where it is, and a plan with a
    /// goal in it is revised at the next planning turn.
    fn region_closed(
        &mut self,
        region: usize,
        own: &OwnState,
        others: &Others,
        events: &mut Vec<Event>,
    ) -> &'static str {
        let Some(shape) = self.mission.world.regions.get(region).map(|r| r.shape) else {
            return "no such region";
        };
        let margin = self.agent.safety_radius;
        let inside = |p: &nalgebra::Vector3<f64>| shape.signed_distance(p) < margin;
        let already_in = inside(&own.position);
        let flies_through = matches!(self.state, State::Flying { .. })
            && !already_in
            && self
                .trajectory
                .sample(TOUCH_SAMPLE_S)
                .iter()
                .any(|(t, p)| *t >= own.time && inside(p));
        let goal_in = self
            .schedule
            .get(self.next..)
            .unwrap_or_default()
            .iter()
            .any(|s| !matches!(s.part, Part::Home) && inside(&s.goal.position));
        if flies_through {
            // Stop where hovering from then on is clear of every motion the others committed to
            // (they planned around this flight, not around a stop): the first such point of the
            // flight before it enters the region, or here if none is.
            // Another agent whose flight also runs into the region stops too, this tick, on its
            // way there: its flight beyond is void; it is taken as hovering where it is now.
            let published: Vec<Occupancy> = others
                .published()
                .filter(|o| o.agent != self.index)
                .map(|o| {
                    let enters = o
                        .samples
                        .iter()
                        .any(|(t, p)| *t >= own.time && shape.signed_distance(p) < o.radius);
                    if enters {
                        Occupancy {
                            agent: o.agent,
                            radius: o.radius,
                            samples: vec![(own.time, o.position_at(own.time))],
                        }
                    } else {
                        o.clone()
                    }
                })
                .collect();
            self.stop_short(
                own,
                &published,
                |p| inside(p),
                "no point before the closed region where hovering is clear of the others: the \
                 flight stops inside it, then leaves it",
                events,
            );
        }
        if (flies_through || goal_in) && self.revisable() {
            self.revise_pending = true;
            if flies_through {
                "the agent stops and plans again from where it is"
            } else {
                "the plan is searched again at the next goal"
            }
        } else if flies_through {
            "the agent stops and flies around it"
        } else {
            "the plan is untouched (kept out of it)"
        }
    }

    /// Stops the current flight short of where `enters` holds: at its first point before that
    /// where hovering is clear of every motion in `published` (they planned around this flight,
    /// not around a stop), or — separation first, warning `late` — at the first clear point
    /// after, or here.
    fn stop_short(
        &mut self,
        own: &OwnState,
        published: &[Occupancy],
        enters: impl Fn(&nalgebra::Vector3<f64>) -> bool,
        late: &str,
        events: &mut Vec<Event>,
    ) {
        let samples = self.trajectory.sample(self.tick_s);
        let clear = |t: f64, p: &nalgebra::Vector3<f64>| {
            first_conflict(
                &Trajectory::hold(*p, t, 0.0),
                self.agent.safety_radius,
                published,
                self.settings.separation_margin_m,
                self.tick_s,
            )
            .is_none()
        };
        let ahead = || samples.iter().filter(|(t, _)| *t >= own.time - 1e-9);
        let before = ahead()
            .take_while(|(_, p)| !enters(p))
            .find(|(t, p)| clear(*t, p));
        let stop = before.or_else(|| {
            let after = ahead().find(|(t, p)| clear(*t, p));
            if after.is_some() {
                self.warn(events, late.to_string());
            }
            after
        });
        match stop.map(|(t, _)| *t) {
            Some(t) if t > own.time + 1e-9 => self.stop_at = Some(t),
            _ => self.stop_here(own, events),
        }
    }

    /// Agent `agent` is down where `others` holds it: a flight that would come within the
    /// separation of it stops short, and the next turn plans around it.
    pub(super) fn agent_down(
        &mut self,
        own: &OwnState,
        others: &Others,
        agent: usize,
        events: &mut Vec<Event>,
    ) {
        let Some(Some(down)) = others.occupancy.get(agent) else {
            return;
        };
        let Some(&(_, at)) = down.samples.first() else {
            return;
        };
        let reach = self.agent.safety_radius + down.radius + self.settings.separation_margin_m;
        let enters = |p: &nalgebra::Vector3<f64>| (p - at).norm() < reach;
        let name = self
            .mission
            .agents
            .get(agent)
            .map_or("?", |a| a.name.as_str());
        let runs_into = matches!(self.state, State::Flying { .. })
            && self
                .trajectory
                .sample(TOUCH_SAMPLE_S)
                .iter()
                .any(|(t, p)| *t >= own.time && enters(p));
        let effect = if runs_into {
            let published: Vec<Occupancy> = others
                .published()
                .filter(|o| o.agent != self.index)
                .cloned()
                .collect();
            let late = format!(
                "no point before {name}, which is down, where hovering is clear of the others: \
                 the flight stops where it is clear"
            );
            self.stop_short(own, &published, enters, &late, events);
            "the flight stops short of it and goes around"
        } else {
            "the plan is untouched (flown around it)"
        };
        events.push(Event::Log {
            entity: "events".into(),
            level: Some(Level::Info),
            text: format!(
                "{name} is down at ({:.2}, {:.2}, {:.2}): {effect}",
                at.x, at.y, at.z
            ),
        });
    }

    /// Stops the flight where the vehicle is and hovers there; the next turn plans around the
    /// closed region.
    pub(super) fn stop_here(&mut self, own: &OwnState, events: &mut Vec<Event>) {
        self.stop_at = None;
        self.trajectory = Trajectory::hold(own.position, own.time, 0.0);
        self.windows.clear();
        self.hold = own.position;
        self.parking = None;
        self.state = State::NeedPlan;
        events.push(Event::Commit);
    }

    /// Plans again from the product state the agent is in, in the world as it now is; fails, saying
    /// why, when nothing satisfies the rest of the task any more.
    pub(super) fn revise(&mut self, own: &OwnState, events: &mut Vec<Event>) {
        self.revise_pending = false;
        let taking_over = std::mem::take(&mut self.take_over_pending);
        if !self.revisable() && !taking_over {
            return;
        }
        // Its monitors read on, whatever it was doing (its own task's too: see `take_over`).
        self.monitoring |= taking_over;
        let closed = self.closed_shapes();
        let started = (self.clock)();
        // With tasks taken over, the conjunction of all it flies, built from its monitors' states.
        let joint = if self.taken.is_empty() {
            None
        } else {
            match self.joint(own, None) {
                Ok(j) => Some(j),
                Err(reason) => {
                    let event = "taking a task over".to_string();
                    self.fail(own, Failure::Revision { event, reason }, events);
                    return;
                }
            }
        };
        let (automaton, states) = match &joint {
            Some((a, s)) => (a, s.clone()),
            None => (&self.plan.automaton, self.monitor.states().to_vec()),
        };
        let outcome = self.plan.revise_with(
            automaton,
            &own.position,
            &states,
            &closed,
            self.mission.planner.suffix_weight,
        );
        self.tally.revision_s += (self.clock)() - started;
        let event = match (taking_over, self.taken.last()) {
            (true, Some(t)) => format!(
                "taking over {}'s task",
                self.mission.agents[t.record.task_of].name
            ),
            _ => self
                .mission
                .events
                .get(self.next_event.saturating_sub(1))
                .map(|e| e.describe(&self.mission.world, &self.mission.agents))
                .unwrap_or_else(|| "the world changed".into()),
        };
        if !matches!(outcome, PlanOutcome::Found(_)) {
            let reason = super::take_over::why_not(&outcome);
            self.fail(own, Failure::Revision { event, reason }, events);
            return;
        }
        self.plan.outcome = outcome;
        let Some((prefix, suffix)) = self.plan.lasso() else {
            return;
        };
        // A cycle broken off is not a cycle flown: what remains is the cycles not flown yet.
        if matches!(
            self.schedule.get(self.next).map(|s| s.part),
            Some(Part::Cycle { .. })
        ) {
            self.monitors_mut().for_each(|m| m.abandon_cycle());
            if self
                .tally
                .trace
                .cycles
                .last()
                .is_some_and(|c| c.end_s.is_none())
            {
                self.tally.trace.cycles.pop();
            }
        }
        let remaining = self.cycles_to_fly();
        let it = self.lay_out(&own.position, &prefix, &suffix, remaining, own.time, events);
        self.path_cache = None;
        self.no_detour = None;
        self.tally.revisions += 1;
        let text = format!(
            "after {event}: planned again from Büchi states {states:?}: {} goals, then a cycle of {}",
            it.prefix.len(),
            it.cycle.len()
        );
        self.announce(events, HlKind::Progress, None, own.position, text.clone());
        events.push(Event::Log {
            entity: "events".into(),
            level: Some(Level::Info),
            text,
        });
        super::announce_plan(&it, events);
    }
}
