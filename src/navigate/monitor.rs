//! Runtime verification of an agent's executed behaviour against its task. The trace of propositions
//! (regions the simulated vehicle is in, plus the action being performed) is read letter by letter — a
//! new letter whenever the set of true propositions changes, which is exact for stutter-invariant tasks
//! (LTL without X, the tasks missions use) — by the subset construction of the Büchi automaton: the set
//! of states some run can be in. An empty set is a violation: no continuation can satisfy the task.
//! When the suffix cycle has been flown, the executed word u·v^ω (v the last cycle) is checked twice:
//! by the automaton and by the independent LTL evaluator on lassos.

use crate::ltl::lasso::Lasso;
use crate::ltl::{BuchiAutomaton, Formula};

/// A change of the monitor's state set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MonitorChange {
    /// The letter just read (true propositions, sorted).
    pub letter: Vec<String>,
    /// Automaton states some run can be in after it, ascending.
    pub states: Vec<usize>,
}

/// What the executed trace says about the task.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Verdict {
    /// Some run of the automaton reads the whole executed trace.
    pub prefix_ok: bool,
    /// Suffix cycles flown to the end.
    pub cycles: usize,
    /// The automaton accepts u·v^ω (v: the last completed cycle); false without a completed cycle.
    pub automaton_accepts: bool,
    /// The LTL evaluator says u·v^ω satisfies the task.
    pub formula_holds: bool,
    /// Letters read.
    pub letters: usize,
}

impl Verdict {
    /// Satisfied: the trace is a prefix of an accepting run and the flown lasso satisfies the task.
    pub fn satisfied(&self) -> bool {
        self.prefix_ok && self.automaton_accepts && self.formula_holds
    }
}

/// The monitor of one agent.
pub struct Monitor {
    automaton: BuchiAutomaton,
    states: Vec<usize>,
    letters: Vec<Vec<String>>,
    valuations: Vec<u64>,
    cycle_start: Option<usize>,
    cycles: Vec<(usize, usize)>,
}

impl Monitor {
    pub fn new(automaton: BuchiAutomaton) -> Self {
        Self {
            states: vec![automaton.initial],
            automaton,
            letters: Vec::new(),
            valuations: Vec::new(),
            cycle_start: None,
            cycles: Vec::new(),
        }
    }

    /// Current state set.
    pub fn states(&self) -> &[usize] {
        &self.states
    }

    pub fn violated(&self) -> bool {
        self.states.is_empty()
    }

    /// Reads the propositions true now; returns the change when they differ from the last letter.
    pub fn observe(&mut self, props: &[String]) -> Option<MonitorChange> {
        let mut letter: Vec<String> = props.to_vec();
        letter.sort();
        letter.dedup();
        if self.letters.last() == Some(&letter) {
            return None;
        }
        let v = self.automaton.valuation(letter.iter().map(String::as_str));
        let mut next: Vec<usize> = self
            .states
            .iter()
            .flat_map(|&q| {
                self.automaton.states[q]
                    .edges
                    .iter()
                    .filter(move |e| e.label.holds(v))
                    .map(|e| e.target)
            })
            .collect();
        next.sort_unstable();
        next.dedup();
        self.states = next;
        self.letters.push(letter.clone());
        self.valuations.push(v);
        Some(MonitorChange {
            letter,
            states: self.states.clone(),
        })
    }

    /// The next letter read begins a flight of the suffix cycle.
    pub fn begin_cycle(&mut self) {
        self.cycle_start = Some(self.letters.len());
    }

    /// The cycle begun by [`Monitor::begin_cycle`] is complete.
    pub fn end_cycle(&mut self) {
        if let Some(s) = self.cycle_start.take() {
            self.cycles.push((s, self.letters.len()));
        }
    }

    /// The verdict on the trace so far.
    pub fn verdict(&self, formula: &Formula) -> Verdict {
        let mut verdict = Verdict {
            prefix_ok: !self.states.is_empty(),
            cycles: self.cycles.len(),
            automaton_accepts: false,
            formula_holds: false,
            letters: self.letters.len(),
        };
        let Some(&(start, end)) = self.cycles.last() else {
            return verdict;
        };
        // A cycle that read no new letter stutters on the letter it started in.
        let (u, v) = if end > start {
            (0..start, start..end)
        } else if start > 0 {
            (0..start, start - 1..start)
        } else {
            return verdict;
        };
        verdict.automaton_accepts = self
            .automaton
            .accepts_lasso(&self.valuations[u.clone()], &self.valuations[v.clone()]);
        let word = |r: std::ops::Range<usize>| -> Vec<Vec<&str>> {
            self.letters[r]
                .iter()
                .map(|l| l.iter().map(String::as_str).collect())
                .collect()
        };
        verdict.formula_holds = Lasso {
            prefix: word(u),
            cycle: word(v),
        }
        .satisfies(formula);
        verdict
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::{TranslateOptions, parse, translate};

    fn letters(s: &[&[&str]]) -> Vec<Vec<String>> {
        s.iter()
            .map(|l| l.iter().map(|x| x.to_string()).collect())
            .collect()
    }

    #[test]
    fn accepts_the_thesis_trace_and_catches_violations() {
        let f = parse("F r4 & G F grasp & F r0").expect("parses").formula;
        let a = translate(&f, TranslateOptions::default()).expect("translates");
        let mut m = Monitor::new(a.clone());
        for l in letters(&[
            &[],
            &[],
            &["r4"],
            &[],
            &["r0"],
            &[],
            &["r1"],
            &["r1", "grasp"],
        ]) {
            m.observe(&l);
        }
        assert!(!m.violated());
        assert_eq!(m.verdict(&f).cycles, 0);
        assert!(!m.verdict(&f).satisfied(), "no cycle flown yet");
        for _ in 0..2 {
            m.begin_cycle();
            for l in letters(&[&["r1"], &["r1", "grasp"]]) {
                m.observe(&l);
            }
            m.end_cycle();
        }
        let v = m.verdict(&f);
        assert!(v.satisfied(), "{v:?}");
        assert_eq!(v.cycles, 2);
        assert_eq!(v.letters, 11, "repeated letters are one letter");

        // Without r0 the cycle does not satisfy the task (F r0 is never met).
        let mut m = Monitor::new(a.clone());
        for l in letters(&[&["r4"], &["r1", "grasp"]]) {
            m.observe(&l);
        }
        m.begin_cycle();
        m.observe(&letters(&[&["r1"]])[0]);
        m.observe(&letters(&[&["r1", "grasp"]])[0]);
        m.end_cycle();
        let v = m.verdict(&f);
        assert!(v.prefix_ok && !v.automaton_accepts && !v.formula_holds);

        // A safety task is violated as soon as the bad letter is read.
        let g = parse("G !restricted").expect("parses").formula;
        let b = translate(&g, TranslateOptions::default()).expect("translates");
        let mut m = Monitor::new(b.clone());
        m.observe(&[]);
        assert!(!m.violated());
        let change = m.observe(&["restricted".to_string()]).expect("new letter");
        assert!(change.states.is_empty() && m.violated());
    }
}
