//! What each agent's flown trace read, kept by the coordinator from the state stream and the HL
//! messages — the regions its position was in at each tick, the actions it performed, the flights
//! of its suffix cycle — so that a lost agent's progress through its task outlives its process:
//! handed over to the agent that takes it on, or judged by the coordinator itself.

use crate::ltl::{BuchiAutomaton, Formula};
use crate::navigate::monitor::{CycleSpan, TraceMarks, Verdict, replay};

/// One agent's trace: the propositions of its regions whenever they changed, and its actions.
#[derive(Debug, Clone, Default)]
pub(super) struct FlownTrace {
    /// (time s, the region propositions there), from its first state on, one entry per change.
    labels: Vec<(f64, Vec<String>)>,
    /// (action, start s, end s), in order; the end absent while it is performed.
    actions: Vec<(String, f64, Option<f64>)>,
    /// The flights of its suffix cycle, as it announced them.
    cycles: Vec<CycleSpan>,
    /// When it was done (its monitor stopped reading), s.
    done_s: Option<f64>,
}

impl FlownTrace {
    /// Its state at `t`, in regions whose propositions are `props` (sorted).
    pub(super) fn observe(&mut self, t: f64, props: Vec<String>) {
        if self.labels.last().is_none_or(|(_, l)| *l != props) {
            self.labels.push((t, props));
        }
    }

    pub(super) fn action_started(&mut self, action: &str, t: f64) {
        self.actions.push((action.to_string(), t, None));
    }

    pub(super) fn cycle_began(&mut self, t: f64) {
        self.cycles.push(CycleSpan {
            start_s: t,
            end_s: None,
        });
    }

    pub(super) fn cycle_ended(&mut self, t: f64) {
        if let Some(c) = self.cycles.last_mut()
            && c.end_s.is_none()
        {
            c.end_s = Some(t);
        }
    }

    pub(super) fn monitoring_stopped(&mut self, t: f64) {
        self.done_s.get_or_insert(t);
    }

    /// The verdict of its own monitor on its trace, as far as it was flown (for an agent lost
    /// before it could give its own): read by [`replay`] with its actions and cycles, until the way
    /// home began (after `cycles` flights of the cycle) or it was done.
    pub(super) fn verdict(
        &self,
        automaton: BuchiAutomaton,
        formula: &Formula,
        cycles: u32,
    ) -> Verdict {
        let home_s = (cycles > 0)
            .then(|| {
                self.cycles
                    .iter()
                    .filter_map(|c| c.end_s)
                    .nth(cycles as usize - 1)
            })
            .flatten();
        let until = match (home_s, self.done_s) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let marks = TraceMarks {
            actions: self
                .actions
                .iter()
                .map(
                    |(action, start_s, end_s)| crate::navigate::monitor::ActionSpan {
                        action: action.clone(),
                        start_s: *start_s,
                        end_s: *end_s,
                    },
                )
                .collect(),
            cycles: self.cycles.clone(),
            monitored_until_s: until,
        };
        // A sample wherever the letter or a mark may change: the monitor reads nothing new between.
        let mut times: Vec<f64> = self.labels.iter().map(|(t, _)| *t).collect();
        times.extend(
            self.actions
                .iter()
                .flat_map(|(_, s, e)| [Some(*s), *e])
                .flatten(),
        );
        times.extend(
            self.cycles
                .iter()
                .flat_map(|c| [Some(c.start_s), c.end_s])
                .flatten(),
        );
        times.extend(until);
        let first = self.labels.first().map_or(f64::INFINITY, |(t, _)| *t);
        times.retain(|t| *t >= first - 1e-9);
        times.sort_by(f64::total_cmp);
        times.dedup_by(|a, b| (*a - *b).abs() <= 1e-9);
        let samples = times
            .into_iter()
            .filter_map(|t| Some((t, self.regions_at(t)?.to_vec())));
        replay(automaton, formula, &marks, samples)
    }

    /// The region propositions at `t` (s): those of the last change at or before it.
    fn regions_at(&self, t: f64) -> Option<&[String]> {
        let (_, regions) = self.labels.iter().rev().find(|(s, _)| *s <= t + 1e-9)?;
        Some(regions)
    }

    pub(super) fn action_ended(&mut self, t: f64) {
        if let Some((_, _, end)) = self.actions.last_mut()
            && end.is_none()
        {
            *end = Some(t);
        }
    }

    /// The letters its monitor read from `from` to `until` (s, both included): at each tick the
    /// regions' propositions and the action in progress (from the tick it starts at to the tick
    /// before it ends, as the agent's monitor reads them), repeated letters once.
    pub(super) fn letters(&self, from: f64, until: f64) -> Vec<Vec<String>> {
        const EPS: f64 = 1e-9;
        let mut times: Vec<f64> = self
            .labels
            .iter()
            .map(|(t, _)| *t)
            .chain(
                self.actions
                    .iter()
                    .flat_map(|(_, s, e)| [Some(*s), *e])
                    .flatten(),
            )
            .filter(|t| *t > from + EPS && *t <= until + EPS)
            .collect();
        // The letter it was in at `from` (when it took the task over, or its first).
        let first = self.labels.first().map(|(t, _)| *t);
        if let Some(first) = first {
            times.push(from.max(first));
        }
        times.sort_by(f64::total_cmp);
        times.dedup_by(|a, b| (*a - *b).abs() <= EPS);
        let mut out: Vec<Vec<String>> = Vec::new();
        for t in times {
            if t > until + EPS {
                continue;
            }
            let Some(regions) = self.regions_at(t) else {
                continue;
            };
            let mut letter = regions.to_vec();
            letter.extend(
                self.actions
                    .iter()
                    .filter(|(_, s, e)| *s <= t + EPS && e.is_none_or(|e| t < e - EPS))
                    .map(|(a, _, _)| a.clone()),
            );
            letter.sort();
            letter.dedup();
            if out.last() != Some(&letter) {
                out.push(letter);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l(props: &[&str]) -> Vec<String> {
        props.iter().map(|p| p.to_string()).collect()
    }

    /// The letters are those a monitor reading every tick reads: region changes, an action from
    /// its start's tick to the tick before its end, repeated letters once, cut at both ends.
    #[test]
    fn the_letters_are_what_the_agents_monitor_read() {
        let mut trace = FlownTrace::default();
        for k in 1..=20 {
            let t = f64::from(k) * 0.5;
            let regions = match k {
                4..=9 => l(&["r1"]),
                10..=15 => l(&["r2"]),
                _ => l(&[]),
            };
            if k == 6 {
                trace.action_started("grasp", t);
            }
            if k == 8 {
                trace.action_ended(t);
            }
            trace.observe(t, regions);
        }
        assert_eq!(
            trace.letters(0.0, 10.0),
            vec![
                l(&[]),
                l(&["r1"]),
                l(&["grasp", "r1"]),
                l(&["r1"]),
                l(&["r2"]),
                l(&[])
            ]
        );
        // Until 3.5 s: the action has started (at 3 s) and not ended.
        assert_eq!(
            trace.letters(0.0, 3.5),
            vec![l(&[]), l(&["r1"]), l(&["grasp", "r1"])]
        );
        // From 6 s (taken over there): the letter there first.
        assert_eq!(trace.letters(6.0, 10.0), vec![l(&["r2"]), l(&[])]);
    }

    /// On random flights — regions entered and left, actions, cycles begun, broken off, ended, the
    /// way home — the coordinator's verdict on the trace it kept is the agent's own monitor's,
    /// fed tick by tick as the navigator feeds it.
    #[test]
    fn the_kept_trace_is_judged_as_the_agents_monitor_judged_it() {
        use crate::ltl::{TranslateOptions, parse, translate};
        use crate::navigate::monitor::Monitor;
        use rand::{RngExt, SeedableRng};
        let formulas = [
            "G F r1 & F r2",
            "G F grasp & G F r1",
            "G (r1 -> F r2)",
            "F r2 & G !r3",
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(38);
        let mut satisfied = 0;
        for case in 0..200 {
            let f = parse(formulas[case % formulas.len()])
                .expect("parses")
                .formula;
            let a = translate(&f, TranslateOptions::default()).expect("translates");
            let cycles = rng.random_range(1..3u32);
            let mut monitor = Monitor::new(a.clone());
            let mut trace = FlownTrace::default();
            let (mut region, mut acting, mut in_cycle, mut flown, mut home) =
                (0usize, false, false, 0u32, false);
            for k in 1..=rng.random_range(20..80) {
                let t = f64::from(k) * 0.02;
                // What the navigator's update_state does before the monitor reads: actions end or
                // begin, a cycle ends and the next begins, or the way home begins.
                if acting && rng.random_bool(0.3) {
                    acting = false;
                    trace.action_ended(t);
                } else if !acting && region == 1 && rng.random_bool(0.2) {
                    acting = true;
                    trace.action_started("grasp", t);
                }
                if !home && rng.random_bool(0.1) {
                    if in_cycle && rng.random_bool(0.7) {
                        monitor.end_cycle();
                        trace.cycle_ended(t);
                        flown += 1;
                        if flown == cycles {
                            home = true;
                        }
                    } else if in_cycle {
                        monitor.abandon_cycle();
                    }
                    if !home {
                        monitor.begin_cycle();
                        trace.cycle_began(t);
                        in_cycle = true;
                    }
                }
                if rng.random_bool(0.15) {
                    region = rng.random_range(0..4);
                }
                let regions: Vec<String> = match region {
                    0 => Vec::new(),
                    r => vec![format!("r{r}")],
                };
                trace.observe(t, regions.clone());
                if !home {
                    let mut letter = regions;
                    if acting {
                        letter.push("grasp".into());
                    }
                    monitor.observe(&letter);
                }
            }
            let own = monitor.verdict(&f);
            let kept = trace.verdict(a, &f, cycles);
            assert_eq!(kept, own, "case {case}: {f}");
            satisfied += usize::from(own.satisfied());
        }
        assert!(satisfied > 5 && satisfied < 195, "{satisfied}");
    }
}
