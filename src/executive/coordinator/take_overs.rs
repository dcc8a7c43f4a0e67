//! Lost agents' tasks taken over (`--on-agent-loss reassign`, Schillinger, Bürger & Dimarogonas,
//! IJRR 2018): at the end of the tick a loss is detected in, what remains of each task the lost
//! agent held — its letters, from the coordinator's record of the traces of everyone who held it —
//! is offered to every survivor; each bids the cost of the cheapest lasso of its own task and the
//! remainder conjoined, from the product state it is in; the cheapest bid wins (ties to the first
//! agent), and the winner flies both from its next planning turn. Each offer and its bids go into
//! the report and on the timeline.

use super::*;
use crate::executive::report::{Bid, TakeOverReport};
use crate::navigate::Remainder;

/// A task and the agents that held it, in order, each from when (s of simulated time); the cycles
/// its earlier holders flew of it, and the count of cycles its current holder had when it took it.
#[derive(Debug, Clone)]
pub(super) struct Held {
    pub task_of: usize,
    pub holders: Vec<(usize, f64)>,
    pub flown_before: u32,
    pub cycles_base: u32,
}

impl Held {
    pub(super) fn own(agent: usize) -> Self {
        Self {
            task_of: agent,
            holders: vec![(agent, 0.0)],
            flown_before: 0,
            cycles_base: 0,
        }
    }

    pub(super) fn holder(&self) -> usize {
        self.holders.last().map_or(self.task_of, |h| h.0)
    }
}

impl Coordinator<'_> {
    /// Tells every agent that the agents whose processes died since the last call are down
    /// where they were last seen, and waits until each took note (and published what it changed).
    pub(super) fn report_downs(&mut self) -> Result<(), Fault> {
        for agent in std::mem::take(&mut self.pending_downs) {
            let Some(p) = self.metrics.positions.get(agent).copied().flatten() else {
                continue;
            };
            let tick = self.tick;
            let text = format!("{:?} {:?} {:?}", p.x, p.y, p.z);
            let sent = self.bus.command(Command {
                kind: CommandKind::Down.code(),
                agent: agent as u32,
                tick,
                trajectories: self.bus.trajectories_received(),
                text: Text::new(&text),
            });
            if let Err(e) = sent {
                eprintln!("warning: {e}");
            }
            let n = self.agents.len();
            let noted: Vec<Cell<bool>> = vec![Cell::new(false); n];
            self.collect(
                Duration::from_secs(60),
                "take note of a lost agent",
                |_, r| {
                    if ReplyKind::from_code(r.kind) == Some(ReplyKind::Noted)
                        && r.tick == tick
                        && let Some(slot) = noted.get(r.agent as usize)
                    {
                        slot.set(true);
                    }
                    Ok(())
                },
                |c| (0..n).find(|&i| !noted[i].get() && !c.agents[i].lost && c.agents[i].started),
            )?;
            self.drain_messages();
            let line = format!(
                "{} is down at ({:.2}, {:.2}, {:.2}), where it was last seen: the others fly \
                 around it",
                self.agents[agent].name, p.x, p.y, p.z
            );
            if self.args.progress {
                eprintln!("{line}");
            }
            let t = (tick + 1) as f64 * self.args.settings.tick_s;
            let _ = self
                .rec
                .log_sim("messages/hl", t, &TextLog::new(line).with_level("WARN"));
        }
        Ok(())
    }

    /// Offers every task the agents lost since the last call held, one after the other.
    pub(super) fn reassign(&mut self) -> Result<(), Fault> {
        while !self.pending_losses.is_empty() {
            let lost = self.pending_losses.remove(0);
            let at_s = (self.tick + 1) as f64 * self.args.settings.tick_s;
            for k in 0..self.held.len() {
                if self.held[k].holder() == lost {
                    self.offer(k, lost, at_s)?;
                }
            }
        }
        Ok(())
    }

    /// Flights of task `k`'s cycle its holders completed.
    fn flown(&self, k: usize) -> u32 {
        let held = &self.held[k];
        held.flown_before + self.metrics.cycles[held.holder()].saturating_sub(held.cycles_base)
    }

    /// Whether task `k`'s holder had flown it to the end (its cycles, or done).
    fn task_done(&self, k: usize) -> bool {
        let h = self.held[k].holder();
        let cycles = self.args.mission.planner.cycles;
        self.metrics.phase[h] == Phase::Done.code() || (cycles > 0 && self.flown(k) >= cycles)
    }

    /// What remains of task `k`: the letters its holders read, each from when it took it over.
    fn remainder(&self, k: usize, lost: usize, at_s: f64) -> Remainder {
        let held = &self.held[k];
        let mut letters: Vec<Vec<String>> = Vec::new();
        for (n, &(agent, from)) in held.holders.iter().enumerate() {
            let until = held.holders.get(n + 1).map_or(at_s, |h| h.1);
            for l in self.traces[agent].letters(from, until) {
                if letters.last() != Some(&l) {
                    letters.push(l);
                }
            }
        }
        Remainder {
            order: 0,
            task_of: held.task_of,
            lost,
            at_s,
            letters,
            cycles_flown: self.flown(k),
        }
    }

    /// Offers task `k`, held by `lost`, to the survivors, and hands it to the cheapest bid.
    fn offer(&mut self, k: usize, lost: usize, at_s: f64) -> Result<(), Fault> {
        let mission = &self.args.mission;
        let task_of = self.held[k].task_of;
        let owner = mission.agents[task_of].name.clone();
        let from = mission.agents[lost].name.clone();
        let mut report = TakeOverReport {
            task_of: owner.clone(),
            task: mission.agents[task_of].task.display(),
            from: from.clone(),
            at_s,
            letters: 0,
            by: None,
            bids: Vec::new(),
            outcome: String::new(),
            satisfied: None,
        };
        if self.task_done(k) {
            report.outcome =
                format!("{from} had flown {owner}'s task to the end: nothing to take over");
            self.record_take_over(report);
            return Ok(());
        }
        self.orders += 1;
        let order = self.orders;
        let remainder = Remainder {
            order,
            ..self.remainder(k, lost, at_s)
        };
        report.letters = remainder.letters.len();
        let document = serde_json::to_vec(&remainder).unwrap_or_default();
        if let Err(e) = self.bus.send_order(&document) {
            report.outcome = format!("nobody takes it over: {e}");
            self.record_take_over(report);
            return Ok(());
        }
        self.command_order(CommandKind::Bid, 0, order);
        let n = self.agents.len();
        let bids: Vec<std::cell::RefCell<Option<String>>> = vec![Default::default(); n];
        let bidders = |c: &Self| -> Vec<usize> {
            (0..n)
                .filter(|&i| i != lost && !c.agents[i].lost && c.agents[i].started)
                .collect()
        };
        self.collect(
            Duration::from_secs(60),
            &format!("bid for {owner}'s task"),
            |_, r| {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Bid)
                    && r.tick == order
                    && let Some(slot) = bids.get(r.agent as usize)
                {
                    *slot.borrow_mut() = Some(r.text.as_str().to_string());
                }
                Ok(())
            },
            |c| bidders(c).into_iter().find(|&i| bids[i].borrow().is_none()),
        )?;
        let mut offers: Vec<(f64, usize)> = Vec::new();
        for i in bidders(self) {
            let text = bids[i].borrow().clone().unwrap_or_default();
            let cost = text
                .strip_prefix("cost ")
                .and_then(|c| c.parse::<f64>().ok())
                .filter(|c| c.is_finite());
            if let Some(c) = cost {
                offers.push((c, i));
            }
            report.bids.push(Bid {
                agent: self.agents[i].name.clone(),
                cost,
                cannot: cost
                    .is_none()
                    .then(|| text.strip_prefix("cannot: ").unwrap_or(&text).to_string()),
            });
        }
        // Cheapest first, ties to the agent listed first; a winner that refuses after all, or is
        // lost before it answers, passes the task to the next.
        offers.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut passed: Vec<String> = Vec::new();
        for (cost, winner) in offers {
            if self.agents[winner].lost {
                continue;
            }
            self.command_order(CommandKind::TakeOver, winner, order);
            let answer: std::cell::RefCell<Option<String>> = Default::default();
            self.collect(
                Duration::from_secs(60),
                &format!("take over {owner}'s task"),
                |_, r| {
                    if ReplyKind::from_code(r.kind) == Some(ReplyKind::TookOver)
                        && r.tick == order
                        && r.agent as usize == winner
                    {
                        *answer.borrow_mut() = Some(r.text.as_str().to_string());
                    }
                    Ok(())
                },
                |c| (answer.borrow().is_none() && !c.agents[winner].lost).then_some(winner),
            )?;
            self.drain_messages();
            let name = self.agents[winner].name.clone();
            match answer.into_inner() {
                Some(text) if text.is_empty() => {
                    self.held[k].flown_before = self.flown(k);
                    self.held[k].holders.push((winner, at_s));
                    self.held[k].cycles_base = self.metrics.cycles[winner];
                    self.agents[winner].done = false;
                    report.by = Some(name.clone());
                    passed.push(format!("{name} takes it over (bid {cost:.2})"));
                    break;
                }
                Some(text) => passed.push(format!("{name} won, then refused: {text}")),
                None => passed.push(format!("{name} won, then was lost")),
            }
        }
        report.outcome = if passed.is_empty() {
            "nobody can take it over".into()
        } else {
            passed.join("; ")
        };
        if report.by.is_none() && !passed.is_empty() {
            report.outcome.push_str("; nobody took it over");
        }
        self.record_take_over(report);
        Ok(())
    }

    /// Sends `kind` about order `order` (its number in the command's tick).
    fn command_order(&self, kind: CommandKind, agent: usize, order: u64) {
        let sent = self.bus.command(Command {
            kind: kind.code(),
            agent: agent as u32,
            tick: order,
            trajectories: self.bus.trajectories_received(),
            text: Text::new(""),
        });
        if let Err(e) = sent {
            eprintln!("warning: {e}");
        }
    }

    /// Puts an offer on the timeline (`messages/hl`), on stderr with the progress display, and in
    /// the report.
    fn record_take_over(&mut self, report: TakeOverReport) {
        let mut line = format!(
            "{}'s task, held by {} at t = {:.2} s: {}",
            report.task_of, report.from, report.at_s, report.outcome
        );
        for b in &report.bids {
            match (&b.cost, &b.cannot) {
                (Some(c), _) => line.push_str(&format!("; {} bids {c:.2}", b.agent)),
                (None, Some(why)) => line.push_str(&format!("; {} cannot: {why}", b.agent)),
                _ => {}
            }
        }
        if self.args.progress {
            eprintln!("{line}");
        }
        let level = if report.by.is_some() { "WARN" } else { "ERROR" };
        let _ = self.rec.log_sim(
            "messages/hl",
            report.at_s,
            &TextLog::new(line).with_level(level),
        );
        self.take_overs.push(report);
    }
}
