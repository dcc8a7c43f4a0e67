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
    /// Whether the flown lasso can still be flown on: false when an event left no plan that
    /// satisfies the rest of the task (the cycle cannot be repeated in the world as it is now).
    pub realizable: bool,
}

impl Verdict {
    /// Satisfied: the trace is a prefix of an accepting run, the flown lasso satisfies the task,
    /// and the world still lets it be flown on.
    pub fn satisfied(&self) -> bool {
        self.prefix_ok && self.automaton_accepts && self.formula_holds && self.realizable
    }
}

/// What the monitor's trace held besides the regions flown through, on simulated time: the actions
/// performed and the flights of the suffix cycle. With them a measured flight of the same plan is
/// read by the same monitor ([`replay`]), as the simulated one was.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TraceMarks {
    /// Actions performed, in order.
    pub actions: Vec<ActionSpan>,
    /// Flights of the suffix cycle, in order.
    pub cycles: Vec<CycleSpan>,
    /// When the monitor stopped reading (the way home began, or the task was done), s.
    pub monitored_until_s: Option<f64>,
}

/// An action performed: its proposition holds from `start_s` until `end_s`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActionSpan {
    pub action: String,
    /// s.
    pub start_s: f64,
    /// s; absent when the run ended during it.
    pub end_s: Option<f64>,
}

/// One flight of the suffix cycle: the letters read from `start_s` until `end_s`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CycleSpan {
    /// s.
    pub start_s: f64,
    /// s; absent when the cycle was not completed.
    pub end_s: Option<f64>,
}

/// Reads a trace of positions (time s, the propositions true there) through `automaton` with the
/// actions and cycles of `marks` at their times, as the agent's monitor read its simulated flight:
/// at each sample the marks up to its time apply first (a cycle ends, the next begins), then the
/// letter is read, with the actions in progress. Samples after `monitored_until_s` are not read.
pub fn replay(
    automaton: BuchiAutomaton,
    formula: &Formula,
    marks: &TraceMarks,
    trace: impl IntoIterator<Item = (f64, Vec<String>)>,
) -> Verdict {
    #[derive(Clone, Copy)]
    enum Mark {
        Begin,
        End,
    }
    let mut edges: Vec<(f64, u8, Mark)> = Vec::new();
    for c in &marks.cycles {
        edges.push((c.start_s, 1, Mark::Begin));
        if let Some(end) = c.end_s {
            edges.push((end, 0, Mark::End));
        }
    }
    // At one time a cycle ends before the next begins.
    edges.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut monitor = Monitor::new(automaton);
    let mut next = 0;
    let until = marks.monitored_until_s.unwrap_or(f64::INFINITY);
    for (t, mut props) in trace {
        while let Some(&(at, _, mark)) = edges.get(next) {
            if at > t + 1e-9 {
                break;
            }
            match mark {
                Mark::Begin => monitor.begin_cycle(),
                Mark::End => monitor.end_cycle(),
            }
            next += 1;
        }
        if t >= until - 1e-9 {
            break;
        }
        props.extend(
            marks
                .actions
                .iter()
                .filter(|a| a.start_s <= t + 1e-9 && a.end_s.is_none_or(|e| t < e - 1e-9))
                .map(|a| a.action.clone()),
        );
        monitor.observe(&props);
    }
    // A trace that ends before a cycle's end (an aborted flight) has not flown that cycle.
    monitor.verdict(formula)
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

    /// The cycle begun by [`Monitor::begin_cycle`] was broken off (the plan was revised): it is not
    /// a cycle flown.
    pub fn abandon_cycle(&mut self) {
        self.cycle_start = None;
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
            realizable: true,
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

    /// A sampled trace read with its marks gives the monitor's verdict on the same letters read by
    /// hand; a trace that ends inside the cycle has flown no cycle, and one without its actions
    /// does not satisfy a task that needs them.
    #[test]
    fn a_replayed_trace_is_read_with_its_actions_and_cycles_at_their_times() {
        let f = parse("G F grasp & F r0").expect("parses").formula;
        let a = translate(&f, TranslateOptions::default()).expect("translates");
        // r0 from 1 s to 2 s, then r1 from 3 s on; grasping 4–5 s and 7–8 s; cycles 3.5–6.5 and
        // 6.5–9.5, the monitor reading until 9.5 s.
        let at = |t: f64| -> Vec<String> {
            let r = if (1.0..2.0).contains(&t) {
                Some("r0")
            } else if t >= 3.0 {
                Some("r1")
            } else {
                None
            };
            r.into_iter().map(String::from).collect()
        };
        let trace = |until: f64| {
            (0..)
                .map(|k| k as f64 * 0.02)
                .take_while(move |t| *t <= until)
                .map(move |t| (t, at(t)))
        };
        let span = |action: &str, start_s, end_s| ActionSpan {
            action: action.into(),
            start_s,
            end_s: Some(end_s),
        };
        let marks = TraceMarks {
            actions: vec![span("grasp", 4.0, 5.0), span("grasp", 7.0, 8.0)],
            cycles: vec![
                CycleSpan {
                    start_s: 3.5,
                    end_s: Some(6.5),
                },
                CycleSpan {
                    start_s: 6.5,
                    end_s: Some(9.5),
                },
            ],
            monitored_until_s: Some(9.5),
        };
        let v = replay(a.clone(), &f, &marks, trace(12.0));
        assert!(v.satisfied(), "{v:?}");
        assert_eq!(v.cycles, 2);
        // The letters by hand: {}, {r0}, {}, {r1}, {r1, grasp}, {r1}, {r1, grasp}, {r1}.
        assert_eq!(v.letters, 8);
        // Ended at 8 s: inside the second cycle, which is not flown.
        let short = replay(a.clone(), &f, &marks, trace(8.0));
        assert_eq!(short.cycles, 1);
        // Without the actions, G F grasp fails on the same positions.
        let bare = TraceMarks {
            actions: Vec::new(),
            ..marks.clone()
        };
        assert!(!replay(a.clone(), &f, &bare, trace(12.0)).satisfied());
        // Without r0, F r0 fails.
        let no_r0 = trace(12.0).map(|(t, l)| (t, l.into_iter().filter(|p| p != "r0").collect()));
        assert!(!replay(a, &f, &marks, no_r0).satisfied());
    }
}
