//! The conjunction of several state-based Büchi automata, each started from a set of states: the
//! synchronous product over the union of their atoms, degeneralized by a counter that climbs past
//! each factor's acceptance in turn — past several at once when they accept together, which keeps
//! cycles that serve several tasks at one place as cheap as they are (the generalized-Büchi
//! construction of Baier & Katoen, *Principles of Model Checking*, Thm 4.56, with the counter
//! skipping as in Gastin & Oddoux's degeneralization); accepting where it has climbed past all. A word is accepted from the product of the start sets
//! iff every factor accepts it from its own set — what an agent that takes over another's task
//! plans and flies (Schillinger, Bürger & Dimarogonas, IJRR 2018): its own task and the lost one's
//! remainder, each from the automaton states their monitors reached.

use rustc_hash::FxHashMap as HashMap;

use super::automaton::{BuchiAutomaton, Edge, State};
use super::cube::{Cube, Label};

/// Most atoms a conjunction can read (valuations are 64-bit sets).
pub const MAX_ATOMS: usize = 64;

/// Most states a conjunction is built to (the product of the factors' reachable states).
pub const MAX_STATES: usize = 200_000;

/// Why factors have no conjunction.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConjunctionError {
    #[error(
        "the tasks together read {atoms} propositions; at most {MAX_ATOMS} can be read at once"
    )]
    TooManyAtoms { atoms: usize },
    #[error("the product of the tasks' automata exceeds {MAX_STATES} states")]
    TooLarge,
    #[error("a conjunction needs at least one automaton")]
    Empty,
}

/// The conjunction automaton, with what each of its states stands for.
#[derive(Debug, Clone)]
pub struct Conjunction {
    /// State 0 is a fresh initial state whose edges are those of every start combination (it is
    /// only ever the first state: no edge leads back to it); the others are reachable products.
    pub automaton: BuchiAutomaton,
    /// Per state, the factors' states and the counter (state 0: the factors' first start states).
    pub parts: Vec<(Vec<usize>, usize)>,
    index: HashMap<(Vec<usize>, usize), usize>,
    /// Per factor, which of its states accept.
    factor_acceptance: Vec<Vec<bool>>,
}

impl Conjunction {
    /// The conjunction of `factors`, factor i started from the states `starts[i]`. The starts are
    /// states that have read the current letter already (a monitor's), as [`crate::plan::plan_from`]
    /// takes them: [`Conjunction::starts`] gives them in the product.
    pub fn new(
        factors: &[&BuchiAutomaton],
        starts: &[Vec<usize>],
    ) -> Result<Self, ConjunctionError> {
        if factors.is_empty() {
            return Err(ConjunctionError::Empty);
        }
        let mut atoms: Vec<String> = Vec::new();
        for f in factors {
            for a in &f.atoms {
                if !atoms.contains(a) {
                    atoms.push(a.clone());
                }
            }
        }
        if atoms.len() > MAX_ATOMS {
            return Err(ConjunctionError::TooManyAtoms { atoms: atoms.len() });
        }
        // Each factor's labels over the union's atoms.
        let remapped: Vec<Vec<Vec<(Label, usize)>>> = factors
            .iter()
            .map(|f| {
                let bit: Vec<u32> = f
                    .atoms
                    .iter()
                    .map(|a| atoms.iter().position(|b| b == a).unwrap_or(0) as u32)
                    .collect();
                let map = |m: u64| {
                    (0..64)
                        .filter(|i| m >> i & 1 == 1)
                        .fold(0u64, |acc, i| acc | 1 << bit[i])
                };
                f.states
                    .iter()
                    .map(|s| {
                        s.edges
                            .iter()
                            .map(|e| {
                                let cubes = e
                                    .label
                                    .0
                                    .iter()
                                    .map(|c| Cube {
                                        pos: map(c.pos),
                                        neg: map(c.neg),
                                    })
                                    .collect();
                                (Label(cubes), e.target)
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let n = factors.len();
        let mut out = Self {
            automaton: BuchiAutomaton {
                atoms,
                states: vec![State::default()],
                initial: 0,
            },
            parts: vec![(
                starts
                    .iter()
                    .map(|s| s.first().copied().unwrap_or(0))
                    .collect(),
                0,
            )],
            index: HashMap::default(),
            factor_acceptance: factors
                .iter()
                .map(|f| f.states.iter().map(|s| s.accepting).collect())
                .collect(),
        };
        let mut queue: Vec<usize> = Vec::new();
        for combo in combinations(starts) {
            let counter = climb(factors, &combo, 0);
            let (id, new) = out.intern((combo, counter), factors)?;
            if new {
                queue.push(id);
            }
        }
        let mut head = 0;
        while head < queue.len() {
            let id = queue[head];
            head += 1;
            let (qs, counter) = out.parts[id].clone();
            // Counting on from here, or afresh past a state that saw every factor accept.
            let from = if counter == n { 0 } else { counter };
            // Every choice of one edge per factor, its labels conjoined.
            let mut choices: Vec<(Label, Vec<usize>)> = vec![(Label(vec![Cube::TRUE]), Vec::new())];
            for (i, &q) in qs.iter().enumerate() {
                let mut next = Vec::new();
                for (label, targets) in &choices {
                    for (l, t) in &remapped[i][q] {
                        let mut cubes: Vec<Cube> = label
                            .0
                            .iter()
                            .flat_map(|a| l.0.iter().filter_map(move |b| a.and(*b)))
                            .collect();
                        if cubes.is_empty() {
                            continue;
                        }
                        cubes.sort_unstable();
                        cubes.dedup();
                        let mut label = Label(cubes);
                        label.absorb();
                        let mut targets = targets.clone();
                        targets.push(*t);
                        next.push((label, targets));
                    }
                }
                choices = next;
            }
            let mut edges: Vec<Edge> = Vec::with_capacity(choices.len());
            for (label, targets) in choices {
                let next_counter = climb(factors, &targets, from);
                let (target, new) = out.intern((targets, next_counter), factors)?;
                if new {
                    queue.push(target);
                }
                match edges.iter_mut().find(|e| e.target == target) {
                    Some(e) => {
                        e.label.0.extend(label.0);
                        e.label.absorb();
                    }
                    None => edges.push(Edge { label, target }),
                }
            }
            out.automaton.states[id].edges = edges;
        }
        // The initial state moves as every start combination does.
        let mut initial: Vec<Edge> = Vec::new();
        for combo in combinations(starts) {
            let counter = climb(factors, &combo, 0);
            let Some(&s) = out.index.get(&(combo, counter)) else {
                continue;
            };
            for e in out.automaton.states[s].edges.clone() {
                match initial.iter_mut().find(|x| x.target == e.target) {
                    Some(x) => {
                        x.label.0.extend(e.label.0);
                        x.label.absorb();
                    }
                    None => initial.push(e),
                }
            }
        }
        out.automaton.states[0].edges = initial;
        Ok(out)
    }

    /// The state standing for the factors' states `qs` with the counter `counter`, made if new.
    fn intern(
        &mut self,
        key: (Vec<usize>, usize),
        factors: &[&BuchiAutomaton],
    ) -> Result<(usize, bool), ConjunctionError> {
        if let Some(&id) = self.index.get(&key) {
            return Ok((id, false));
        }
        if self.parts.len() >= MAX_STATES {
            return Err(ConjunctionError::TooLarge);
        }
        let id = self.parts.len();
        let accepting = key.1 == factors.len();
        self.automaton.states.push(State {
            accepting,
            edges: Vec::new(),
        });
        self.index.insert(key.clone(), id);
        self.parts.push(key);
        Ok((id, true))
    }

    /// The conjunction of `factors` from `starts` as one automaton, reduced ([`BuchiAutomaton::reduce`],
    /// language-preserving): its initial state stands for the starts before their next letter, so
    /// reading the current letter from it again — a stutter, which changes nothing for the
    /// stutter-invariant tasks missions use — gives where a plan of the conjunction begins.
    /// Products of patrols are many times larger than their reductions.
    pub fn reduced(
        factors: &[&BuchiAutomaton],
        starts: &[Vec<usize>],
    ) -> Result<BuchiAutomaton, ConjunctionError> {
        let mut automaton = Self::new(factors, starts)?.automaton;
        automaton.reduce();
        Ok(automaton)
    }

    /// The product states of the factors' state sets `sets` (each factor's states having read the
    /// current letter), with the counter at its start: where a plan of the conjunction begins.
    pub fn starts(&self, sets: &[Vec<usize>]) -> Vec<usize> {
        combinations(sets)
            .into_iter()
            .filter_map(|c| {
                let counter = climb(&self.factor_acceptance, &c, 0);
                self.index.get(&(c, counter)).copied()
            })
            .collect()
    }
}

/// Something that says whether factor `i`'s state `q` is accepting.
trait Acceptance {
    fn accepting(&self, i: usize, q: usize) -> bool;
    fn count(&self) -> usize;
}

impl Acceptance for [&BuchiAutomaton] {
    fn accepting(&self, i: usize, q: usize) -> bool {
        self[i].states[q].accepting
    }
    fn count(&self) -> usize {
        self.len()
    }
}

impl Acceptance for Vec<Vec<bool>> {
    fn accepting(&self, i: usize, q: usize) -> bool {
        self[i][q]
    }
    fn count(&self) -> usize {
        self.len()
    }
}

/// The counter after the factors' states `qs`, counting on from `from`: past every factor, in
/// order, whose state accepts (several at once when they do together); the number of factors
/// when all did (an accepting state of the conjunction).
fn climb<A: Acceptance + ?Sized>(factors: &A, qs: &[usize], from: usize) -> usize {
    let mut c = from;
    while c < factors.count() && factors.accepting(c, qs[c]) {
        c += 1;
    }
    c
}

/// Every choice of one element from each of `sets`, in lexicographic order.
fn combinations(sets: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = vec![Vec::new()];
    for set in sets {
        let mut sorted = set.clone();
        sorted.sort_unstable();
        sorted.dedup();
        out = out
            .into_iter()
            .flat_map(|prefix| {
                sorted.iter().map(move |&q| {
                    let mut c = prefix.clone();
                    c.push(q);
                    c
                })
            })
            .collect();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::lasso::Lasso;
    use crate::ltl::{TranslateOptions, parse, translate};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The states `a` can be in after reading `word` from its initial state (a monitor's).
    fn after(a: &BuchiAutomaton, word: &[Vec<&str>]) -> Vec<usize> {
        let mut states = vec![a.initial];
        for letter in word {
            let v = a.valuation(letter.iter().copied());
            let mut next: Vec<usize> = states
                .iter()
                .flat_map(|&q| {
                    a.states[q]
                        .edges
                        .iter()
                        .filter(move |e| e.label.holds(v))
                        .map(|e| e.target)
                })
                .collect();
            next.sort_unstable();
            next.dedup();
            states = next;
        }
        states
    }

    /// Whether `a`, from the states `from` that read the letter before, accepts `prefix · cycle^ω`.
    fn accepts_from(a: &BuchiAutomaton, from: &[usize], prefix: &[u64], cycle: &[u64]) -> bool {
        from.iter().any(|&q| {
            let mut b = a.clone();
            b.initial = q;
            b.accepts_lasso(prefix, cycle)
        })
    }

    /// On random pairs of formulas, random histories and random lasso words: the conjunction from
    /// the two histories' states accepts a continuation iff each history followed by it satisfies
    /// its formula (the LTL evaluator on lassos the oracle).
    #[test]
    fn the_conjunction_accepts_what_both_remainders_accept() {
        let formulas = [
            "G F a & F b",
            "G (a -> F c)",
            "F (b & X F a)",
            "a U b",
            "G F c",
            "G !b",
            "F G a | G F b",
            "(G F a) & (G F b)",
            "!a U (b & G F c)",
        ];
        let atoms = ["a", "b", "c"];
        let mut rng = ChaCha8Rng::seed_from_u64(38);
        let letter = |rng: &mut ChaCha8Rng| -> Vec<&str> {
            atoms
                .iter()
                .copied()
                .filter(|_| rng.random_bool(0.4))
                .collect()
        };
        let mut checked = 0;
        let mut accepted = 0;
        let mut smaller = 0;
        for case in 0..300 {
            let f = parse(formulas[case % formulas.len()])
                .expect("parses")
                .formula;
            let g = parse(formulas[(case * 7 + 3) % formulas.len()])
                .expect("parses")
                .formula;
            let (af, ag) = (
                translate(&f, TranslateOptions::default()).expect("translates"),
                translate(&g, TranslateOptions::default()).expect("translates"),
            );
            let hf: Vec<Vec<&str>> = (0..rng.random_range(0..4))
                .map(|_| letter(&mut rng))
                .collect();
            let hg: Vec<Vec<&str>> = (0..rng.random_range(0..4))
                .map(|_| letter(&mut rng))
                .collect();
            let (sf, sg) = (after(&af, &hf), after(&ag, &hg));
            if sf.is_empty() || sg.is_empty() {
                continue;
            }
            let c = Conjunction::new(&[&af, &ag], &[sf.clone(), sg.clone()]).expect("builds");
            let starts = c.starts(&[sf.clone(), sg.clone()]);
            let reduced =
                Conjunction::reduced(&[&af, &ag], &[sf.clone(), sg.clone()]).expect("builds");
            assert_eq!(starts.len(), sf.len() * sg.len());
            for _ in 0..6 {
                let u: Vec<Vec<&str>> = (0..rng.random_range(0..3))
                    .map(|_| letter(&mut rng))
                    .collect();
                let v: Vec<Vec<&str>> = (0..rng.random_range(1..4))
                    .map(|_| letter(&mut rng))
                    .collect();
                let val = |a: &BuchiAutomaton, w: &[Vec<&str>]| -> Vec<u64> {
                    w.iter().map(|l| a.valuation(l.iter().copied())).collect()
                };
                let holds = |h: &[Vec<&str>], formula| {
                    let mut prefix = h.to_vec();
                    prefix.extend(u.iter().cloned());
                    Lasso {
                        prefix,
                        cycle: v.clone(),
                    }
                    .satisfies(formula)
                };
                let expected = holds(&hf, &f) && holds(&hg, &g);
                // The factors from their states agree with the evaluator (the monitors' premise).
                assert_eq!(
                    accepts_from(&af, &sf, &val(&af, &u), &val(&af, &v))
                        && accepts_from(&ag, &sg, &val(&ag, &u), &val(&ag, &v)),
                    expected
                );
                let got = accepts_from(
                    &c.automaton,
                    &starts,
                    &val(&c.automaton, &u),
                    &val(&c.automaton, &v),
                );
                // Reduced, from its initial state, one letter `x` later: as both histories
                // followed by `x`.
                let x = letter(&mut rng);
                let xu: Vec<Vec<&str>> = std::iter::once(x.clone())
                    .chain(u.iter().cloned())
                    .collect();
                let later = |h: &[Vec<&str>], formula| {
                    let mut prefix = h.to_vec();
                    prefix.extend(xu.iter().cloned());
                    Lasso {
                        prefix,
                        cycle: v.clone(),
                    }
                    .satisfies(formula)
                };
                assert_eq!(
                    reduced.accepts_lasso(&val(&reduced, &xu), &val(&reduced, &v)),
                    later(&hf, &f) && later(&hg, &g),
                    "reduced: {f} from {hf:?} ∧ {g} from {hg:?} on {xu:?}·{v:?}^ω"
                );
                smaller += usize::from(reduced.states.len() < c.automaton.states.len());
                assert_eq!(
                    got, expected,
                    "{f} from {hf:?} ∧ {g} from {hg:?} on {u:?}·{v:?}^ω"
                );
                checked += 1;
                accepted += usize::from(expected);
            }
        }
        assert!(
            smaller * 2 > checked,
            "the reduction shrinks most: {smaller} of {checked}"
        );
        assert!(
            checked > 1000 && accepted > 100 && accepted < checked,
            "{checked} {accepted}"
        );
    }

    #[test]
    fn one_factor_is_itself_and_too_many_atoms_are_refused() {
        let f = parse("G F a & F b").expect("parses").formula;
        let a = translate(&f, TranslateOptions::default()).expect("translates");
        let c = Conjunction::new(&[&a], &[vec![a.initial]]).expect("builds");
        let v = |w: &[&[&str]]| -> Vec<u64> {
            w.iter()
                .map(|l| c.automaton.valuation(l.iter().copied()))
                .collect()
        };
        assert!(c.automaton.accepts_lasso(&v(&[&[], &["b"]]), &v(&[&["a"]])));
        assert!(!c.automaton.accepts_lasso(&v(&[&[]]), &v(&[&["a"]])));
        assert!(!c.automaton.is_empty());
        let many: Vec<String> = (0..40).map(|i| format!("p{i}")).collect();
        let g = parse(&many.join(" & ")).expect("parses").formula;
        let h = parse(
            &(0..40)
                .map(|i| format!("q{i}"))
                .collect::<Vec<_>>()
                .join(" | "),
        )
        .expect("parses")
        .formula;
        let (ag, ah) = (
            translate(&g, TranslateOptions::default()).expect("translates"),
            translate(&h, TranslateOptions::default()).expect("translates"),
        );
        assert_eq!(
            Conjunction::new(&[&ag, &ah], &[vec![ag.initial], vec![ah.initial]]).err(),
            Some(ConjunctionError::TooManyAtoms { atoms: 80 })
        );
    }
}
