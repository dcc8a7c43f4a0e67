//! A segment against the others' motions: the screen on DMOC's starting motion, the search over
//! start delays, a way around the others in space and time, or a wait that publishes the intent.

use super::*;

/// How the search over start delays ended: the first candidate that clears every published motion
/// (with the end of its motion and its delay), or the conflict at the longest delay and the
/// undelayed candidate (the agent's intent while it waits).
pub(super) enum Deconflicted {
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

impl MapNavigator<'_> {
    /// The segment to `s`'s goal and the search over its start delays. The first path is screened
    /// first, timed as DMOC's starting guess ([`segment::centre_motion`]): DMOC's solution stays in a
    /// corridor around that motion, and in practice close to it, so when no delay clears the screen
    /// the agent waits without paying for the solve. A segment is committed only on the delay search
    /// of the motion it will fly.
    pub(super) fn plan_segment(
        &mut self,
        s: &Scheduled,
        others: &Others,
        published: &[Occupancy],
        now: f64,
        events: &mut Vec<Event>,
    ) -> Result<(Option<Arc<NodeMotion>>, Deconflicted), Failure> {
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
    pub(super) fn deconflict(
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
    pub(super) fn wait(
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
            let why = Failure::Blocked {
                goal: self.next,
                waited_s: waited,
                blocker,
            };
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

    /// When no start delay clears the segment: a way around the others' motions in space and time
    /// ([`detour`]), waiting part-way where needed. `None` when there is none; the agent then
    /// waits.
    pub(super) fn around_others(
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
}
