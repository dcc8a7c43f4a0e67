//! Watching the agents: process exits, heartbeats and reply deadlines (the watchdog), and every way
//! out — stopping the agents, collecting their summaries, releasing the other hosts.

use super::*;

impl Coordinator<'_> {
    /// Liveness of every agent process: exit status, heartbeats, termination requests. Where agents
    /// run on other hosts, also the coordinator's own heartbeat and the run announcement they wait
    /// for.
    pub(super) fn supervise(&mut self) -> Result<(), Fault> {
        if self.bus.interrupted() {
            return Err(Fault::Interrupted);
        }
        if self.linked
            && self
                .last_beat
                .is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
        {
            if let Err(e) = self.bus.beat() {
                eprintln!("warning: {e}");
            }
            if self.agents.iter().any(|a| a.child.is_none() && !a.ready)
                && let Err(e) = self.bus.announce_run(&self.announcement)
            {
                eprintln!("warning: {e}");
            }
            self.last_beat = Some(Instant::now());
        }
        let now = Instant::now();
        for h in Self::received(self.bus.heartbeats()) {
            if let Some(a) = self.agents.get_mut(h.agent as usize) {
                a.watchdog.beat(now);
            }
        }
        let settings = &self.args.settings;
        let timeout = Duration::from_secs_f64(settings.heartbeat_timeout_s);
        let grace = Duration::from_secs_f64(settings.link_grace_s);
        let mut outages = Vec::new();
        let mut faults = Vec::new();
        for (i, a) in self.agents.iter_mut().enumerate() {
            if a.lost {
                continue;
            }
            if a.exit.is_none()
                && let Some(child) = a.child.as_mut()
                && let Ok(Some(status)) = child.try_wait()
            {
                a.exit = Some(exit_text(&status));
                faults.push(Fault::Died {
                    agent: i,
                    status: exit_text(&status),
                });
                continue;
            }
            let local = a.child.is_some();
            let start_timeout = Duration::from_secs_f64(if local {
                settings.start_timeout_s
            } else {
                settings.host_join_timeout_s
            });
            // An agent across a link: silent past the timeout, its host is waited for.
            if !local && a.watchdog.started() {
                let silent = a.watchdog.silence(now, timeout, Duration::MAX).is_some();
                match (silent, a.outage) {
                    (true, None) => {
                        a.outage = Some(now);
                        outages.push((i, None));
                    }
                    (false, Some(since)) => {
                        a.outage = None;
                        outages.push((i, Some(now.saturating_duration_since(since))));
                    }
                    _ => {}
                }
            }
            let limit = if local { timeout } else { timeout + grace };
            match a.watchdog.silence(now, limit, start_timeout) {
                Some(Silence::Stopped { seconds }) => {
                    faults.push(Fault::Silent { agent: i, seconds });
                }
                Some(Silence::NeverStarted { seconds }) if local => {
                    return Err(Fault::NotStarted { agent: i, seconds });
                }
                Some(Silence::NeverStarted { seconds }) => {
                    return Err(Fault::Absent { agent: i, seconds });
                }
                None => {}
            }
        }
        for (i, back_after) in outages {
            self.record_outage(i, back_after);
        }
        for fault in faults {
            self.lose(fault)?;
        }
        Ok(())
    }

    /// A flying agent is gone (`fault`: it died or fell silent). With `--on-agent-loss continue`
    /// or `reassign` the others fly on — the lockstep no longer waits for it, its last published trajectory
    /// stays in their tables — and the loss is recorded and reported; otherwise the run fails.
    pub(super) fn lose(&mut self, fault: Fault) -> Result<(), Fault> {
        let t = self.sim_time();
        self.lose_at(fault, t)
    }

    /// [`Self::lose`], the loss taken at simulated time `t` (s).
    pub(super) fn lose_at(&mut self, fault: Fault, t: f64) -> Result<(), Fault> {
        let agent = match &fault {
            Fault::Died { agent, .. } | Fault::Silent { agent, .. } => *agent,
            _ => return Err(fault),
        };
        let flying = self.first_tick.is_some();
        let policy = self.args.settings.on_agent_loss;
        if policy == AgentLoss::Fail || !flying {
            return Err(fault);
        }
        let Some(a) = self.agents.get_mut(agent) else {
            return Err(fault);
        };
        if a.lost {
            return Ok(());
        }
        a.lost = true;
        // It waits for no one any more: no cycle of waits can go through it.
        if let Some(w) = self.waits_for.get_mut(agent) {
            *w = None;
        }
        if a.exit.is_none() {
            a.exit = Some(match &fault {
                Fault::Died { status, .. } => status.clone(),
                _ => "lost: no heartbeat".into(),
            });
        }
        let line = match policy {
            AgentLoss::Reassign => format!(
                "{} at t = {t:.2} s; the others fly on around its last trajectory, and its task \
                 is offered to them (--on-agent-loss reassign)",
                self.describe(&fault)
            ),
            _ => format!(
                "{} at t = {t:.2} s; the others fly on (--on-agent-loss continue) around its last \
                 trajectory",
                self.describe(&fault)
            ),
        };
        if self.args.progress {
            eprintln!("{line}");
        }
        let _ = self.rec.log_sim(
            "messages/hl",
            t,
            &TextLog::new(line.clone()).with_level("ERROR"),
        );
        // A process that ended is a vehicle that is down; a silent one may fly on along its
        // last trajectory, which the others keep.
        if matches!(fault, Fault::Died { .. }) {
            self.pending_downs.push(agent);
        }
        if policy == AgentLoss::Reassign {
            self.pending_losses.push(agent);
            self.losses.push(line);
        } else {
            self.failures.push(line);
        }
        Ok(())
    }

    /// Says in the recording (`messages/hl`, at the current tick) that the link to agent `i`'s
    /// host went silent, or came back after `back_after` of silence (wall time).
    fn record_outage(&mut self, i: usize, back_after: Option<Duration>) {
        let settings = &self.args.settings;
        let name = &self.agents[i].name;
        let (line, level) = match back_after {
            None => (
                format!(
                    "link to {name}'s host silent for {:.1} s: the lockstep waits for it up to \
                     {:.1} s more (--link-grace)",
                    settings.heartbeat_timeout_s, settings.link_grace_s
                ),
                "WARN",
            ),
            Some(d) => (
                format!(
                    "link to {name}'s host back after {:.1} s of silence: the lockstep goes on",
                    d.as_secs_f64()
                ),
                "INFO",
            ),
        };
        eprintln!("{line}");
        let t = self.sim_time();
        let _ = self
            .rec
            .log_sim("messages/hl", t, &TextLog::new(line).with_level(level));
    }

    /// Stops every agent (politely, then by force) and removes what dead ones left in shared memory.
    /// Agents on other hosts are stopped by the same command; their hosts report how they ended.
    pub(super) fn shutdown(&mut self) {
        self.send(CommandKind::Stop, 0, "run over");
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            for a in &mut self.agents {
                if a.exit.is_none()
                    && let Some(child) = a.child.as_mut()
                    && let Ok(Some(status)) = child.try_wait()
                {
                    a.exit = Some(exit_text(&status));
                }
            }
            let now = Instant::now();
            for h in Self::received(self.bus.heartbeats()) {
                if let Some(a) = self.agents.get_mut(h.agent as usize) {
                    a.watchdog.beat(now);
                }
            }
            let timeout = Duration::from_secs_f64(self.args.settings.heartbeat_timeout_s);
            for a in &mut self.agents {
                let lost = !a.watchdog.started()
                    || a.watchdog.silence(now, timeout, Duration::MAX).is_some();
                if a.child.is_none() && a.exit.is_none() && lost {
                    a.exit = Some("lost: no heartbeat from its host".into());
                }
            }
            for r in Self::received(self.bus.replies()) {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Exited)
                    && let Some(a) = self.agents.get_mut(r.agent as usize)
                    && a.child.is_none()
                {
                    a.exit = Some(r.text.as_str().to_string());
                }
            }
            self.collect_summaries();
            if self.agents.iter().all(|a| a.exit.is_some()) || Instant::now() > deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        for a in &mut self.agents {
            if a.exit.is_some() {
                continue;
            }
            let Some(child) = a.child.as_mut() else {
                a.exit = Some("no exit reported by its host within 5 s".into());
                continue;
            };
            let _ = child.kill();
            a.exit = match child.wait() {
                Ok(s) => Some(format!(
                    "{} (killed after no response to stop)",
                    exit_text(&s)
                )),
                Err(e) => Some(format!("unknown ({e})")),
            };
        }
        // Drain the last messages (the agents' Done/Failed), then clean up after dead processes.
        self.drain_messages_settling(false);
        self.collect_summaries();
        self.release_hosts();
        self.bus.clean_dead_nodes();
        for b in &self.bars {
            b.finish_and_clear();
        }
    }

    /// Reads the agents' summaries from the bus (agents on other hosts leave their files there).
    pub(super) fn collect_summaries(&mut self) {
        for document in Self::received(self.bus.summaries()) {
            let Ok(summary) = serde_json::from_slice::<AgentSummary>(&document) else {
                eprintln!("warning: an agent's summary cannot be read");
                continue;
            };
            if let Some(a) = self.agents.iter_mut().find(|a| a.name == summary.name) {
                a.summary = Some(summary);
            }
        }
    }

    /// Tells the hosts that serve agents that the run is over, then closes the link.
    pub(super) fn release_hosts(&mut self) {
        if !self.linked {
            return;
        }
        self.linked = false;
        self.send(CommandKind::Release, 0, "run over");
        #[cfg(feature = "multi-host")]
        if let Some(link) = self.link.take() {
            // The link carries the release (its hot phase polls every few microseconds).
            std::thread::sleep(Duration::from_millis(200));
            link.stop();
        }
    }
}
