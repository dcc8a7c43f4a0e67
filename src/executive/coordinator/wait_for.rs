//! The wait-for graph: whom each waiting agent waits for, its cycles, and the one agent told to
//! move aside to break one (the backstop behind the agents' own yields).

use super::*;

/// A cycle of the wait-for graph (`waits_for[i]`: whom agent i waits for), starting at its agent of
/// lowest index; the first such cycle by that index.
pub fn wait_cycle(waits_for: &[Option<usize>]) -> Option<Vec<usize>> {
    let mut best: Option<Vec<usize>> = None;
    for start in 0..waits_for.len() {
        // Follow the edges until one leads back into the walk (a cycle) or out of the graph.
        let mut path = vec![start];
        let mut at = start;
        while let Some(next) = waits_for.get(at).copied().flatten() {
            if let Some(k) = path.iter().position(|&p| p == next) {
                let mut cycle = path[k..].to_vec();
                let lowest = cycle
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, a)| **a)
                    .map_or(0, |(i, _)| i);
                cycle.rotate_left(lowest);
                if best.as_ref().is_none_or(|b| cycle[0] < b[0]) {
                    best = Some(cycle);
                }
                break;
            }
            if next >= waits_for.len() {
                break;
            }
            path.push(next);
            at = next;
        }
    }
    best
}

impl Coordinator<'_> {
    /// The backstop of coordination: a cycle in the wait-for graph is broken by telling its agent of
    /// lowest priority (the latest in the mission) to move aside, logged where the user sees it.
    pub(super) fn break_wait_cycle(&mut self) -> Result<(), Fault> {
        let Some(cycle) = wait_cycle(&self.waits_for) else {
            return Ok(());
        };
        let Some(&last) = cycle.iter().max() else {
            return Ok(());
        };
        let names: Vec<String> = cycle
            .iter()
            .chain(cycle.first())
            .map(|&i| self.agent_name(i))
            .collect();
        let t = self.sim_time();
        let text = format!(
            "cycle of waits {} at t = {t:.2} s: {} moves aside",
            names.join(" → "),
            self.agent_name(last)
        );
        let logged = self.rec.log_sim(
            "messages/coordination",
            t,
            &TextLog::new(text.clone()).with_level("WARN"),
        );
        if let Err(e) = logged {
            eprintln!("warning: cannot record the cycle of waits: {e}");
        }
        self.deadlocks.push(text.clone());
        // It is no longer waiting for anyone until it says so again.
        self.waits_for[last] = None;
        self.send(CommandKind::Yield, last, &text);
        // Everyone plans around where it went only once it is there (and its trajectory is out).
        let tick = self.tick;
        let moved = Cell::new(false);
        let collected = self.collect(
            Duration::from_secs(60),
            &format!("move aside in tick {tick}"),
            |_, r| {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Yielded)
                    && r.agent as usize == last
                    && r.tick == tick
                {
                    moved.set(true);
                }
                Ok(())
            },
            |c| (!moved.get() && !c.agents[last].lost).then_some(last),
        );
        self.drain_messages();
        collected
    }
}
