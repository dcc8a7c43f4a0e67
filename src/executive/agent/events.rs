//! The navigator's events carried out: announcements and HL messages, logs, recordings, intents,
//! trajectories published and the heartbeat of a plan.

use super::*;

impl Shell<'_> {
    pub(super) fn hl(
        &self,
        kind: HlKind,
        index: u32,
        part: u32,
        position: Vector3<f64>,
        text: &str,
        other: Option<usize>,
    ) {
        self.report(self.bus.announce(HlMessage {
            kind: kind.code(),
            agent: self.index as u32,
            tick: self.tick,
            sim_time: self.vehicle.time(),
            index,
            part,
            position: [position.x, position.y, position.z],
            other: other.map_or(u32::MAX, |o| o as u32),
            sequence: 0,
            text: Text::new(text),
        }));
    }

    /// Carries out the navigator's events, in order, at the current simulated time.
    pub(super) fn handle(&mut self, events: Vec<Event>) -> Result<(), AgentError> {
        let t = self.vehicle.time();
        let agent: &Agent = self.agent;
        let entity = |e: &str| format!("agents/{}/{e}", agent.name);
        let mut notes = Vec::new();
        for event in events {
            match event {
                Event::Announce {
                    kind,
                    index,
                    part,
                    position,
                    text,
                    other,
                } => self.hl(
                    kind,
                    index,
                    part.map_or(0, |p| p.code()),
                    position,
                    &text,
                    other,
                ),
                Event::Warning {
                    index,
                    position,
                    text,
                } => {
                    self.hl(HlKind::Warning, index, 0, position, &text, None);
                    self.rec.log_sim(
                        entity("warnings"),
                        t,
                        &TextLog::new(text.clone()).with_level(TextLogLevel::WARN),
                    )?;
                    if !self.summary.warnings.contains(&text) {
                        self.summary.warnings.push(text);
                    }
                }
                Event::Log {
                    entity: e,
                    level,
                    text,
                } => {
                    let line = match level {
                        None => TextLog::new(text),
                        Some(Level::Info) => TextLog::new(text).with_level(TextLogLevel::INFO),
                        Some(Level::Warn) => TextLog::new(text).with_level(TextLogLevel::WARN),
                        Some(Level::Error) => TextLog::new(text).with_level(TextLogLevel::ERROR),
                    };
                    self.rec.log_sim(entity(&e), t, &line)?;
                }
                Event::Bitrrt { entity: e, path } => log_bitrrt(&mut self.rec, &entity(&e), &path)?,
                Event::Convergence { entity: e, kkt } => {
                    for (i, r) in kkt.iter().enumerate() {
                        let at = [("sqp_iteration", rerun::TimeCell::from_sequence(i as i64))];
                        self.rec.log_at(
                            entity(&e),
                            &at,
                            &rerun::Scalars::single(r.max(1e-16).log10()),
                        )?;
                    }
                }
                Event::Polyline { entity: e, points } => {
                    let strip: Vec<[f32; 3]> = points
                        .iter()
                        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                        .collect();
                    self.rec.log_static(
                        entity(&e),
                        &rerun::LineStrips3D::new([strip])
                            .with_colors([rgba(AGENT_COLORS[self.index % AGENT_COLORS.len()])])
                            .with_radii([0.012]),
                    )?;
                }
                Event::Commit => self.publish(self.navigator.trajectory(), None),
                Event::Intent {
                    trajectory,
                    blocked_since,
                } => self.publish(&trajectory, Some(blocked_since)),
                Event::Search(note) => notes.push(note),
            }
        }
        if let Some(pilot) = self.navigator.pilot() {
            let building = &self.mission.world.building;
            let recorder = match &mut self.bug2_rec {
                Some(r) => r,
                None => self.bug2_rec.insert(Bug2Recorder::new(
                    &mut self.rec,
                    &agent.name,
                    building,
                    &pilot.brain.task,
                    2.0,
                )?),
            };
            recorder.record(&mut self.rec, t, pilot, building, &notes)?;
        }
        Ok(())
    }
}
