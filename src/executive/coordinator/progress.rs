//! What the agents say while they fly: the HL message log, the state stream's separations and
//! clearances, and the progress bars.

use super::*;

impl Coordinator<'_> {
    /// Reads HL messages, states and trajectories — all that the agents' replies say they sent, which
    /// from another host may come after the reply — and logs them in a deterministic order.
    pub(super) fn drain_messages(&mut self) {
        self.drain_messages_settling(true);
    }

    /// [`Self::drain_messages`]; without `settle`, only what is there (when stopping).
    pub(super) fn drain_messages_settling(&mut self, settle: bool) {
        let mut hl: Vec<HlMessage> = Vec::new();
        let mut states: Vec<VehicleState> = Vec::new();
        let mut trajectories = Vec::new();
        let deadline = Instant::now() + SETTLE;
        loop {
            hl.extend(Self::received(self.bus.hl_messages()));
            states.extend(Self::received(self.bus.states()));
            trajectories.extend(Self::received(self.bus.trajectories()));
            let received = self.bus.received();
            let missing = self
                .agents
                .iter()
                .zip(&received)
                .position(|(a, got)| a.sent.iter().zip(got).any(|(sent, got)| got < sent));
            let Some(agent) = missing.filter(|_| settle) else {
                break;
            };
            if Instant::now() > deadline {
                let text = format!(
                    "{}: of the messages it sent (HL, states, trajectories: {:?}), only {:?} \
                     arrived within {:.0} s",
                    self.agents[agent].name,
                    self.agents[agent].sent,
                    received[agent],
                    SETTLE.as_secs_f64()
                );
                eprintln!("warning: {text}");
                self.failures.push(text);
                break;
            }
            std::thread::yield_now();
        }
        // Messages of different agents arrive interleaved arbitrarily; each agent's are in order.
        hl.sort_by_key(|m| m.agent);
        for m in &hl {
            self.log_hl(m);
        }
        states.sort_by_key(|s| (s.tick, s.agent));
        for s in &states {
            self.observe_state(s);
        }
        let mut published: Vec<(u32, u32, u32, usize, f64)> = trajectories
            .into_iter()
            .map(|(h, points, end)| (h.agent, h.segment, h.intent, points, end))
            .collect();
        published.sort_by_key(|p| (p.0, p.1, p.2));
        let t = self.sim_time();
        for (agent, segment, intent, points, end) in published {
            let name = self.agent_name(agent as usize);
            let what = if intent == 1 {
                "intent after trajectory"
            } else {
                "trajectory"
            };
            let _ = self.rec.log_sim(
                "messages/ll",
                t,
                &TextLog::new(format!(
                    "{name}: {what} {segment} published ({points} points, until t = {end:.2} s)"
                ))
                .with_level("DEBUG"),
            );
        }
    }

    /// The mission's events the agents applied in the tick (`after`, `until`] of simulated time
    /// (from the first tick, those at 0 too), on the timeline (`messages/hl`) and, with the progress
    /// display, on stderr.
    pub(super) fn record_events(&mut self, after: f64, until: f64) -> Result<(), Fault> {
        let mission = &self.args.mission;
        for e in &mission.events {
            let due = e.at_s <= until + 1e-9 && (self.tick == 0 || e.at_s > after + 1e-9);
            if !due {
                continue;
            }
            let mut line = format!("event: {}", e.describe(&mission.world, &mission.agents));
            let mut died = None;
            if let WorldChange::Lost { agent } = e.change {
                let (text, status) = self.end_agent(agent);
                line.push_str(&text);
                died = status.map(|status| Fault::Died { agent, status });
            }
            if self.args.progress {
                eprintln!("{line}");
            }
            let _ = self
                .rec
                .log_sim("messages/hl", until, &TextLog::new(line).with_level("WARN"));
            // The loss is taken in this tick, not whenever the watchdog would notice it.
            if let Some(fault) = died {
                self.lose_at(fault, until)?;
            }
        }
        Ok(())
    }

    /// Kills agent `agent`'s process for a `lost` event, as a crash would end it, and waits for
    /// its end; what happened, for the event's line, and how it ended.
    fn end_agent(&mut self, agent: usize) -> (String, Option<String>) {
        let Some(a) = self.agents.get_mut(agent) else {
            return (String::new(), None);
        };
        if a.lost || a.exit.is_some() {
            return (": it had ended already".into(), None);
        }
        let pid = a.pid();
        match a.child.as_mut() {
            Some(child) => match child.kill().and_then(|()| child.wait()) {
                Ok(status) => {
                    let status = exit_text(&status);
                    a.exit = Some(status.clone());
                    (format!(": its process ({pid}) killed"), Some(status))
                }
                Err(e) => (
                    format!(": its process ({pid}) could not be killed: {e}"),
                    None,
                ),
            },
            None => (
                ": it runs on another host, which this coordinator cannot end; it flies on".into(),
                None,
            ),
        }
    }

    pub(super) fn log_hl(&mut self, m: &HlMessage) {
        let name = self.agent_name(m.agent as usize);
        if let Some(trace) = self.traces.get_mut(m.agent as usize) {
            match HlKind::from_code(m.kind) {
                Some(HlKind::ActionStart) => trace.action_started(m.text.as_str(), m.sim_time),
                Some(HlKind::ActionEnd) => trace.action_ended(m.sim_time),
                Some(HlKind::CycleBegin) => trace.cycle_began(m.sim_time),
                Some(HlKind::Progress) if PlanPart::from_code(m.part) == Some(PlanPart::Cycle) => {
                    trace.cycle_ended(m.sim_time)
                }
                Some(HlKind::Done) => trace.monitoring_stopped(m.sim_time),
                _ => {}
            }
        }
        if let Some(slot) = self.waits_for.get_mut(m.agent as usize) {
            match HlKind::from_code(m.kind) {
                Some(HlKind::Waiting) => {
                    *slot = (m.other != u32::MAX).then_some(m.other as usize);
                }
                Some(HlKind::Waypoint | HlKind::Yielding | HlKind::Done | HlKind::Failed) => {
                    *slot = None
                }
                _ => {}
            }
        }
        let p = m.position;
        let text = m.text.as_str();
        let (level, line) = match HlKind::from_code(m.kind) {
            Some(HlKind::PlanEntry) => (
                "INFO",
                format!(
                    "{name}: plan {} goal {}: {text} at ({:.2}, {:.2}, {:.2})",
                    PlanPart::from_code(m.part).map_or("?", PlanPart::name),
                    m.index,
                    p[0],
                    p[1],
                    p[2]
                ),
            ),
            Some(HlKind::Waypoint) => (
                "INFO",
                format!(
                    "{name}: flying to {text} at ({:.2}, {:.2}, {:.2})",
                    p[0], p[1], p[2]
                ),
            ),
            Some(HlKind::Reached) => ("INFO", format!("{name}: position reached ({text})")),
            Some(HlKind::ActionStart) => ("INFO", format!("{name}: action {text} started")),
            Some(HlKind::ActionEnd) => ("INFO", format!("{name}: action {text} ended")),
            Some(HlKind::Progress) => ("DEBUG", format!("{name}: monitor {text}")),
            Some(HlKind::Done) => ("INFO", format!("{name}: {text}")),
            Some(HlKind::Failed) => {
                let why = format!("{name}: {text}");
                if !self.failures.contains(&why) {
                    self.failures.push(why.clone());
                }
                ("ERROR", why)
            }
            Some(HlKind::Warning) => ("WARN", format!("{name}: {text}")),
            Some(HlKind::Waiting) => ("WARN", format!("{name}: {text}")),
            Some(HlKind::Yielding) => ("INFO", format!("{name}: {text}")),
            Some(HlKind::CycleBegin) => ("DEBUG", format!("{name}: {text}")),
            None => (
                "DEBUG",
                format!("{name}: message of unknown kind {}", m.kind),
            ),
        };
        let _ = self.rec.log_sim(
            "messages/hl",
            m.sim_time,
            &TextLog::new(line).with_level(level),
        );
    }

    pub(super) fn observe_state(&mut self, s: &VehicleState) {
        let i = s.agent as usize;
        let mission = &self.args.mission;
        if i >= mission.agents.len() {
            return;
        }
        let p = Vector3::from(s.position);
        let regions = crate::navigate::itinerary::label_at(&mission.world, &p).1;
        self.traces[i].observe(s.sim_time, regions);
        self.metrics.positions[i] = Some(p);
        self.metrics.phase[i] = s.phase;
        self.metrics.goal[i] = s.goal;
        self.metrics.cycles[i] = s.cycles;
        let clearance = mission.world.clearance(&p);
        self.metrics.min_clearance[i] = self.metrics.min_clearance[i].min(clearance);
        self.table.state(&mut self.rec, s, clearance);
        for j in 0..mission.agents.len() {
            if j == i {
                continue;
            }
            if let Some(q) = self.metrics.positions[j] {
                let d = (p - q).norm();
                self.table.distance(i, j, d);
                if d < self.metrics.min_separation[i] {
                    self.metrics.min_separation[i] = d;
                    self.metrics.required_separation[i] =
                        mission.agents[i].safety_radius + mission.agents[j].safety_radius;
                }
                if d < self.metrics.min_separation[j] {
                    self.metrics.min_separation[j] = d;
                    self.metrics.required_separation[j] =
                        mission.agents[i].safety_radius + mission.agents[j].safety_radius;
                }
            }
        }
    }

    pub(super) fn update_progress(&mut self, sim_time: f64) {
        if self.bars.is_empty() || self.last_bar_update.elapsed() < Duration::from_millis(100) {
            return;
        }
        self.last_bar_update = Instant::now();
        for (i, bar) in self.bars.iter().enumerate() {
            let phase = Phase::from_code(self.metrics.phase[i]).map_or("failed", Phase::name);
            bar.set_message(format!(
                "{phase:<8} goal {:>3}  cycles {}  t = {sim_time:6.1} s",
                self.metrics.goal[i], self.metrics.cycles[i]
            ));
            bar.tick();
        }
    }
}
