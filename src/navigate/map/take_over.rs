//! Taking over a lost agent's task (Schillinger, Bürger & Dimarogonas, IJRR 2018): the remainder —
//! the lost task's automaton in the states its holders' trace reached — conjoined with the agent's
//! own task from the states its monitor is in ([`crate::ltl::conjunction`]), planned from the
//! product state the agent is in, bid to the coordinator as the joint lasso's cost, and once
//! assigned flown and monitored beside its own task. Its own task stays in the conjunction even
//! when its cycles were flown: a task is a property of the whole infinite word, so an agent told
//! `G !a` is not sent into `a` for another's task, and one that patrols keeps patrolling.

use super::{MapNavigator, State};
use crate::ltl::conjunction::Conjunction;
use crate::ltl::{BuchiAutomaton, TranslateOptions, translate};
use crate::navigate::itinerary::label_at;
use crate::navigate::monitor::Monitor;
use crate::navigate::{Event, HlKind, Level, OwnState, Remainder, TakenOver};
use crate::plan::PlanOutcome;

/// A task taken over: its automaton and the monitor that read the lost holders' trace, then this
/// agent's.
pub(super) struct TakenTask {
    pub record: TakenOver,
    pub automaton: BuchiAutomaton,
    pub monitor: Monitor,
    /// Cycles its earlier holders flew, and this agent's count of cycles when it took it over.
    pub flown_before: u32,
    pub base: u32,
}

impl MapNavigator<'_> {
    /// The propositions true where the agent is now (its regions, and the action it performs).
    pub(super) fn letter_here(&self, own: &OwnState) -> Vec<String> {
        let mut props = label_at(&self.mission.world, &own.position).1;
        if let (State::Acting { .. }, Some(s)) = (self.state, self.schedule.get(self.next))
            && let Some((a, _)) = &s.goal.action
        {
            props.push(a.clone());
        }
        props
    }

    /// `remainder`'s task, its monitor having read the lost holders' letters and then the letter
    /// here; `Err` says why this agent cannot fly it.
    fn remainder_task(&self, own: &OwnState, remainder: &Remainder) -> Result<TakenTask, String> {
        let owner = self
            .mission
            .agents
            .get(remainder.task_of)
            .ok_or_else(|| format!("the mission has no agent number {}", remainder.task_of))?;
        let world = &self.mission.world;
        for atom in owner.task.formula.atoms() {
            let a: &str = atom;
            let in_world = world
                .regions
                .iter()
                .any(|r| r.name == a || r.props.iter().any(|p| p == a));
            let acted = self
                .mission
                .agents
                .iter()
                .any(|g| g.actions.iter().any(|x| x.name == a));
            if in_world && !self.plan.fts.props.iter().any(|p| p == a) {
                return Err(format!(
                    "its map does not hold {a} (in a world of more than {} regions an agent's map \
                     holds only those its own task reads)",
                    crate::world::octree::MAX_REGIONS
                ));
            }
            if !in_world && acted && !self.agent.actions.iter().any(|x| x.name == a) {
                return Err(format!("it cannot perform {a}"));
            }
        }
        let automaton = translate(&owner.task.formula, TranslateOptions::default())
            .map_err(|e| e.to_string())?;
        let mut monitor = Monitor::new(automaton.clone());
        for letter in &remainder.letters {
            monitor.observe(letter);
        }
        if monitor.violated() {
            return Err(format!("{}'s trace violates the task already", owner.name));
        }
        monitor.observe(&self.letter_here(own));
        if monitor.violated() {
            return Err("where it is violates the task".into());
        }
        Ok(TakenTask {
            record: TakenOver {
                task_of: remainder.task_of,
                lost: remainder.lost,
                at_s: remainder.at_s,
                verdict: None,
            },
            automaton,
            monitor,
            flown_before: remainder.cycles_flown,
            base: self.tally.cycles,
        })
    }

    /// Flights of the cycle still to fly: the mission's `cycles` less the fewest any task it flies
    /// has had (its own counts every cycle it flew; a taken one, its holders' and those since).
    pub(super) fn cycles_to_fly(&self) -> u32 {
        let cycles = self.mission.planner.cycles;
        if cycles == 0 {
            return 0;
        }
        let taken = self
            .taken
            .iter()
            .map(|t| t.flown_before + (self.tally.cycles - t.base));
        let fewest = taken
            .min()
            .unwrap_or(self.tally.cycles)
            .min(self.tally.cycles);
        cycles.saturating_sub(fewest).max(1)
    }

    /// The conjunction of the tasks the agent flies — its own, the ones taken over, and `extra` —
    /// from the states their monitors are in, reduced, with the states a plan of it begins in
    /// (the letter here read again: a stutter; see [`Conjunction::reduced`]).
    pub(super) fn joint(
        &self,
        own: &OwnState,
        extra: Option<&TakenTask>,
    ) -> Result<(BuchiAutomaton, Vec<usize>), String> {
        let mut factors: Vec<&BuchiAutomaton> = vec![&self.plan.automaton];
        let mut sets: Vec<Vec<usize>> = vec![self.monitor.states().to_vec()];
        for t in self.taken.iter().chain(extra) {
            factors.push(&t.automaton);
            sets.push(t.monitor.states().to_vec());
        }
        let joint = Conjunction::reduced(&factors, &sets).map_err(|e| e.to_string())?;
        let letter = self.letter_here(own);
        let v = joint.valuation(letter.iter().map(String::as_str));
        let mut starts: Vec<usize> = joint.states[joint.initial]
            .edges
            .iter()
            .filter(|e| e.label.holds(v))
            .map(|e| e.target)
            .collect();
        starts.sort_unstable();
        starts.dedup();
        Ok((joint, starts))
    }

    /// The joint lasso's cost from here with `remainder` taken over.
    pub(super) fn bid_for(&mut self, own: &OwnState, remainder: &Remainder) -> Result<f64, String> {
        if self.state == State::Failed || self.tally.failure.is_some() {
            return Err("it has failed".into());
        }
        let started = (self.clock)();
        let candidate = self.remainder_task(own, remainder)?;
        let (joint, starts) = self.joint(own, Some(&candidate))?;
        let closed = self.closed_shapes();
        let outcome = self.plan.revise_with(
            &joint,
            &own.position,
            &starts,
            &closed,
            self.mission.planner.suffix_weight,
        );
        self.tally.bid_s += (self.clock)() - started;
        match outcome {
            PlanOutcome::Found(p) => Ok(p.total_cost),
            PlanOutcome::Unsatisfiable => Err(
                "no word satisfies what remains of its own task and of this one together".into(),
            ),
            other => Err(why_not(&other)),
        }
    }

    /// Takes `remainder` over: its monitor joins the agent's, and the next planning turn plans the
    /// conjunction from where the agent is then.
    pub(super) fn take_over_now(
        &mut self,
        own: &OwnState,
        remainder: &Remainder,
        events: &mut Vec<Event>,
    ) -> Result<(), String> {
        if self.state == State::Failed || self.tally.failure.is_some() {
            return Err("it has failed".into());
        }
        let candidate = self.remainder_task(own, remainder)?;
        let owner = self.mission.agents[remainder.task_of].name.clone();
        let lost = self
            .mission
            .agents
            .get(remainder.lost)
            .map_or("?", |a| a.name.as_str())
            .to_string();
        self.taken.push(candidate);
        self.monitoring = true;
        self.take_over_pending = true;
        if self.state == State::Done {
            self.state = State::NeedPlan;
        }
        let text = format!(
            "takes over {owner}'s task from {lost} (lost at t = {:.2} s), after {} of its \
             letters, beside its own",
            remainder.at_s,
            remainder.letters.len(),
        );
        self.announce(events, HlKind::Progress, None, own.position, text.clone());
        events.push(Event::Log {
            entity: "events".into(),
            level: Some(Level::Warn),
            text,
        });
        Ok(())
    }

    /// Every monitor that reads the flight: its own, and the taken ones'.
    pub(super) fn monitors_mut(&mut self) -> impl Iterator<Item = &mut Monitor> {
        std::iter::once(&mut self.monitor).chain(self.taken.iter_mut().map(|t| &mut t.monitor))
    }

    /// The verdicts of the tasks taken over, once the run ends for them.
    pub(super) fn judge_taken(&mut self, realizable: bool) {
        let agents = &self.mission.agents;
        for t in &mut self.taken {
            if t.record.verdict.is_none() {
                let formula = &agents[t.record.task_of].task.formula;
                let mut verdict = t.monitor.verdict(formula);
                verdict.realizable = realizable;
                t.record.verdict = Some(verdict);
            }
        }
        self.tally.taken = self.taken.iter().map(|t| t.record.clone()).collect();
    }
}

/// Why no plan was found, in words.
pub(super) fn why_not(outcome: &PlanOutcome) -> String {
    match outcome {
        PlanOutcome::Unreachable { region } => format!("region {region} can no longer be reached"),
        PlanOutcome::StartBlocked => "its position is not in free space".into(),
        PlanOutcome::Unsatisfiable => "no automaton state reads the trace flown".into(),
        _ => "no run of the world as it is now satisfies what remains of it".into(),
    }
}
