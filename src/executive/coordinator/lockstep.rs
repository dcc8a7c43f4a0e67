//! Simulated time in lockstep: every agent steps, then those that need a new segment plan one at a
//! time in priority order; the replies each tick collects, and the HL round trips timed before it.

use super::*;

impl Coordinator<'_> {
    /// Waits for replies until `done(replies so far)` holds, supervising meanwhile.
    pub(super) fn collect(
        &mut self,
        deadline: Duration,
        what: &str,
        mut accept: impl FnMut(&mut Self, &Reply) -> Result<(), Fault>,
        mut finished: impl FnMut(&Self) -> Option<usize>,
    ) -> Result<(), Fault> {
        let started = Instant::now();
        let mut supervised: Option<Instant> = None;
        loop {
            let Some(waiting_for) = finished(self) else {
                return Ok(());
            };
            // Liveness is checked every 20 ms, not on every reply (replies come every few µs).
            if supervised.is_none_or(|t| t.elapsed() >= Duration::from_millis(20)) {
                self.supervise()?;
                supervised = Some(Instant::now());
            }
            if started.elapsed() > deadline {
                return Err(Fault::NoReply {
                    agent: waiting_for,
                    what: format!("{what} within {:.0} s", deadline.as_secs_f64()),
                });
            }
            self.bus.wait_for_replies(
                Duration::from_micros(self.args.settings.spin_us),
                Duration::from_millis(20),
            );
            for r in Self::received(self.bus.replies()) {
                if let Some(a) = self.agents.get_mut(r.agent as usize) {
                    for (sent, &now) in a.sent.iter_mut().zip(&r.sent) {
                        *sent = (*sent).max(now);
                    }
                }
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Exited)
                    && let Some(a) = self.agents.get_mut(r.agent as usize)
                    && a.child.is_none()
                {
                    // Its host saw the process end before the run did.
                    if !a.lost {
                        a.exit = Some(r.text.as_str().to_string());
                        self.lose(Fault::Died {
                            agent: r.agent as usize,
                            status: r.text.as_str().to_string(),
                        })?;
                    }
                    continue;
                }
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Failed) {
                    return Err(Fault::AgentFailed {
                        agent: r.agent as usize,
                        why: r.text.as_str().to_string(),
                    });
                }
                accept(self, &r)?;
            }
        }
    }

    pub(super) fn lockstep(&mut self) -> Result<(), Fault> {
        let n = self.agents.len();
        // Planning may take a while; liveness is watched through the heartbeats meanwhile.
        self.collect(
            Duration::from_secs(600),
            "finish planning",
            |c, r| {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Ready)
                    && let Some(a) = c.agents.get_mut(r.agent as usize)
                {
                    a.ready = true;
                }
                Ok(())
            },
            |c| c.agents.iter().position(|a| !a.ready),
        )?;
        self.drain_messages();
        self.time_round_trips()?;
        self.send(CommandKind::Start, 0, "");
        // Every agent's first trajectory is out before anyone steps (and plans around it).
        self.collect(
            Duration::from_secs(60),
            "start",
            |c, r| {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Started)
                    && let Some(a) = c.agents.get_mut(r.agent as usize)
                {
                    a.started = true;
                }
                Ok(())
            },
            |c| c.agents.iter().position(|a| !a.started),
        )?;
        self.drain_messages();
        let dt = self.args.settings.tick_s;
        let paced = Instant::now();
        self.first_tick = Some(paced);
        let reply_deadline = Duration::from_secs(60);
        loop {
            let sim_time = (self.tick + 1) as f64 * dt;
            if sim_time > self.args.settings.max_sim_time_s {
                return Err(Fault::TimeLimit(self.args.settings.max_sim_time_s));
            }
            self.send(CommandKind::Step, 0, "");
            let tick = self.tick;
            let stepped: Vec<Cell<bool>> = vec![Cell::new(false); n];
            let wants: Vec<Cell<bool>> = vec![Cell::new(false); n];
            self.collect(
                reply_deadline,
                &format!("finish tick {tick}"),
                |c, r| {
                    if ReplyKind::from_code(r.kind) == Some(ReplyKind::Stepped) && r.tick == tick {
                        let i = r.agent as usize;
                        if i < n {
                            stepped[i].set(true);
                            wants[i].set(r.wants_plan == 1);
                            c.agents[i].done = r.done == 1;
                        }
                    }
                    Ok(())
                },
                |c| {
                    stepped
                        .iter()
                        .zip(&c.agents)
                        .position(|(s, a)| !s.get() && !a.lost)
                },
            )?;
            self.drain_messages();
            self.break_wait_cycle()?;
            for i in (0..n).filter(|&i| wants[i].get()) {
                if self.agents[i].lost {
                    continue;
                }
                self.send(CommandKind::Plan, i, "");
                let planned = Cell::new(false);
                self.collect(
                    reply_deadline,
                    &format!("finish its planning turn in tick {tick}"),
                    |_, r| {
                        if ReplyKind::from_code(r.kind) == Some(ReplyKind::Planned)
                            && r.agent as usize == i
                            && r.tick == tick
                        {
                            planned.set(true);
                        }
                        Ok(())
                    },
                    |c| (!planned.get() && !c.agents[i].lost).then_some(i),
                )?;
                self.drain_messages();
            }
            self.record_events(sim_time - dt, sim_time)?;
            self.report_downs()?;
            self.reassign()?;
            self.update_progress(sim_time);
            self.tick += 1;
            if self.agents.iter().all(|a| a.done || a.lost) {
                return Ok(());
            }
            if self.args.settings.realtime {
                let target = Duration::from_secs_f64(sim_time / self.args.settings.realtime_speed);
                if let Some(rest) = target.checked_sub(paced.elapsed()) {
                    std::thread::sleep(rest);
                }
            }
        }
    }

    /// Times `ping_rounds` HL round trips with each agent: command out, the agent wakes on the event,
    /// replies, the coordinator wakes on the reply event.
    pub(super) fn time_round_trips(&mut self) -> Result<(), Fault> {
        let rounds = self.args.settings.ping_rounds;
        let mut samples = Vec::new();
        let quantiles = |samples: &mut Vec<f64>| {
            samples.sort_by(f64::total_cmp);
            let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
            [at(0.5), at(0.95)]
        };
        for agent in 0..self.agents.len() {
            // Across hosts only the remote agents are timed: every command crosses the links, and
            // a local agent's microsecond round trips would flood them with thousands of pings.
            if self.linked && self.agents[agent].child.is_some() {
                continue;
            }
            let mut own = Vec::new();
            for k in 0..rounds {
                self.tick = u64::from(k);
                let sent = Instant::now();
                self.send(CommandKind::Ping, agent, "");
                let got = Cell::new(false);
                self.collect(
                    Duration::from_secs(5),
                    "answer a ping",
                    |_, r| {
                        if ReplyKind::from_code(r.kind) == Some(ReplyKind::Pong)
                            && r.agent as usize == agent
                            && r.tick == u64::from(k)
                        {
                            got.set(true);
                        }
                        Ok(())
                    },
                    |_| (!got.get()).then_some(agent),
                )?;
                own.push(sent.elapsed().as_secs_f64() * 1e6);
            }
            samples.extend_from_slice(&own);
            if !own.is_empty() {
                self.agents[agent].round_trip_us = Some(quantiles(&mut own));
            }
        }
        self.tick = 0;
        if !samples.is_empty() {
            self.round_trip_us = Some(quantiles(&mut samples));
        }
        Ok(())
    }
}
