//! Simplification by language containment: the implication rules of [`super::nnf`] applied with
//! implications decided exactly, by translating `a ∧ ¬b` to a generalized Büchi automaton and testing
//! it for emptiness, where the syntactic test gives up (Spot's "containment checks", Duret-Lutz's
//! `ltl_simplifier` at its high level; Somenzi and Bloem, CAV 2000, for the rules). It finds what no
//! syntactic rule can: `F (b ↔ X F b)` is valid, `G F a ∧ F G b` implies `F (a ∧ X F b)`, and so on.
//!
//! Only small operands are checked, with a bounded automaton size and a memo of decided formulas. Most
//! checks fail (the implication does not hold), and nearly all of those are refuted before any automaton
//! is built, by a fixed set of ultimately periodic sample words ([`Samples`]) on which the
//! implication is seen to fail.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustc_hash::FxHashMap as HashMap;

use super::nnf::{Nnf, redundant_items};

/// Largest subformula (in nodes) whose implications are decided by automata.
const OPERAND_NODES: usize = 24;

/// Largest generalized Büchi automaton built for one containment check; beyond it the check answers
/// "unknown" (no rewriting).
const CHECK_STATES: usize = 48;

/// Largest conjunction or disjunction whose items are compared pairwise.
const JUNCTION_ITEMS: usize = 8;

/// Number of sample words.
const SAMPLES: usize = 64;

/// Longest sample word (prefix and cycle), at most 8 positions so that a truth set is one byte.
const SAMPLE_POSITIONS: usize = 6;

/// Ultimately periodic sample words u·v^ω (random, from a fixed seed), on which formulas are evaluated
/// exactly: an implication that fails on one of them is refuted without an automaton.
struct Samples {
    /// Valuation of the atoms at each position of each word (bit i = atom i).
    letters: [[u64; SAMPLE_POSITIONS]; SAMPLES],
    /// Positions of each word: |u| + |v|.
    len: [u8; SAMPLES],
    /// Where each word's cycle starts: |u|.
    loop_start: [u8; SAMPLES],
}

/// The positions of each sample word at which a formula holds (bit j = position j).
type Truth = [u8; SAMPLES];

impl Samples {
    fn new() -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(0x636f6e74);
        let mut samples = Samples {
            letters: [[0; SAMPLE_POSITIONS]; SAMPLES],
            len: [0; SAMPLES],
            loop_start: [0; SAMPLES],
        };
        for w in 0..SAMPLES {
            let prefix = rng.random_range(0..=2usize);
            let cycle = rng.random_range(1..=SAMPLE_POSITIONS - prefix);
            samples.len[w] = (prefix + cycle) as u8;
            samples.loop_start[w] = prefix as u8;
            for letter in &mut samples.letters[w] {
                *letter = rng.random();
            }
        }
        samples
    }

    /// Where `f` holds on every sample word.
    fn truth(&self, f: &Nnf) -> Truth {
        let mut out = [0u8; SAMPLES];
        match f {
            Nnf::True => {
                for (w, o) in out.iter_mut().enumerate() {
                    *o = self.all(w);
                }
            }
            Nnf::False => {}
            Nnf::Lit { atom, positive } => {
                for (w, o) in out.iter_mut().enumerate() {
                    for (j, letter) in self.letters[w][..usize::from(self.len[w])]
                        .iter()
                        .enumerate()
                    {
                        if (letter >> atom & 1 == 1) == *positive {
                            *o |= 1 << j;
                        }
                    }
                }
            }
            Nnf::And(v) | Nnf::Or(v) => {
                let conj = matches!(f, Nnf::And(_));
                if conj {
                    out = self.truth(&Nnf::True);
                }
                for g in v {
                    let t = self.truth(g);
                    for w in 0..SAMPLES {
                        out[w] = if conj { out[w] & t[w] } else { out[w] | t[w] };
                    }
                }
            }
            Nnf::Next(a) => {
                let t = self.truth(a);
                for w in 0..SAMPLES {
                    out[w] = self.next(w, t[w]);
                }
            }
            Nnf::Until(a, b) | Nnf::Release(a, b) => {
                // a U b = μT. b ∨ (a ∧ X T); a R b = νT. b ∧ (a ∨ X T): at most |u| + |v| rounds.
                let until = matches!(f, Nnf::Until(..));
                let (ta, tb) = (self.truth(a), self.truth(b));
                for w in 0..SAMPLES {
                    let mut t = if until { tb[w] } else { tb[w] & self.all(w) };
                    for _ in 0..self.len[w] {
                        let x = self.next(w, t);
                        t = if until {
                            tb[w] | (ta[w] & x)
                        } else {
                            tb[w] & (ta[w] | x)
                        };
                    }
                    out[w] = t;
                }
            }
        }
        out
    }

    /// Every position of word `w`.
    fn all(&self, w: usize) -> u8 {
        ((1u16 << self.len[w]) - 1) as u8
    }

    /// X applied to the truth set `t` of word `w`: position j takes position j + 1's value, the last
    /// position the cycle start's.
    fn next(&self, w: usize, t: u8) -> u8 {
        let last = self.len[w] - 1;
        (t >> 1) | ((t >> self.loop_start[w]) & 1) << last
    }
}

/// Whether a formula is satisfiable, deciding on automata of at most the given number of states
/// (`None` past them): the translator's own emptiness check, passed in so that simplification and
/// translation, which call each other, stay two modules with arrows one way.
pub type Satisfiable = fn(&Nnf, usize) -> Option<bool>;

/// Decides satisfiability of small formulas, remembering every answer.
struct Oracle {
    /// The decision procedure: whether a formula is satisfiable, within a state limit (`None`:
    /// past it). Passed in by the translator, whose automata decide it.
    decide: Satisfiable,
    satisfiable: HashMap<Nnf, Option<bool>>,
    samples: Samples,
    truth: HashMap<Nnf, Truth>,
}

impl Oracle {
    fn new(decide: Satisfiable) -> Self {
        Oracle {
            decide,
            satisfiable: HashMap::default(),
            samples: Samples::new(),
            truth: HashMap::default(),
        }
    }

    /// Whether `f` holds at the start of each sample word (bit w = word w).
    fn holds(&mut self, f: &Nnf) -> u64 {
        let t = match self.truth.get(f) {
            Some(t) => *t,
            None => {
                let t = self.samples.truth(f);
                self.truth.insert(f.clone(), t);
                t
            }
        };
        t.iter()
            .enumerate()
            .fold(0, |acc, (w, &x)| acc | u64::from(x & 1) << w)
    }

    /// Whether some word satisfies `f`; `None` when its automaton is too large to decide.
    fn satisfiable(&mut self, f: Nnf) -> Option<bool> {
        match f {
            Nnf::True => return Some(true),
            Nnf::False => return Some(false),
            _ => {}
        }
        if let Some(&known) = self.satisfiable.get(&f) {
            return known;
        }
        let answer = (self.decide)(&f, CHECK_STATES);
        self.satisfiable.insert(f, answer);
        answer
    }

    /// True when every word satisfying `a` satisfies `b` (false when unknown).
    fn implies(&mut self, a: &Nnf, b: &Nnf) -> bool {
        if size(a) + size(b) > 2 * OPERAND_NODES || self.holds(a) & !self.holds(b) != 0 {
            return false;
        }
        self.satisfiable(Nnf::and(vec![a.clone(), b.negated()])) == Some(false)
    }

    /// True when every word satisfies `f`.
    fn valid(&mut self, f: &Nnf) -> bool {
        size(f) <= OPERAND_NODES
            && self.holds(f) == u64::MAX
            && self.satisfiable(f.negated()) == Some(false)
    }

    /// True when no word satisfies `f`.
    fn unsatisfiable(&mut self, f: &Nnf) -> bool {
        size(f) <= OPERAND_NODES && self.holds(f) == 0 && self.satisfiable(f.clone()) == Some(false)
    }
}

/// Number of nodes of `f`.
fn size(f: &Nnf) -> usize {
    match f {
        Nnf::True | Nnf::False | Nnf::Lit { .. } => 1,
        Nnf::And(v) | Nnf::Or(v) => 1 + v.iter().map(size).sum::<usize>(),
        Nnf::Next(a) => 1 + size(a),
        Nnf::Until(a, b) | Nnf::Release(a, b) => 1 + size(a) + size(b),
    }
}

/// `f` rebuilt bottom-up with the containment rules applied at every node; an equivalent formula.
pub fn simplify(f: &Nnf, satisfiable: Satisfiable) -> Nnf {
    simplify_with(f, &mut Oracle::new(satisfiable))
}

fn simplify_with(f: &Nnf, oracle: &mut Oracle) -> Nnf {
    if f.is_propositional() {
        // The syntactic rules decide Boolean implications exactly already.
        return f.clone();
    }
    let g = match f {
        Nnf::True | Nnf::False | Nnf::Lit { .. } => return f.clone(),
        Nnf::And(v) | Nnf::Or(v) => {
            let conj = matches!(f, Nnf::And(_));
            let items: Vec<Nnf> = v.iter().map(|g| simplify_with(g, oracle)).collect();
            junction(items, conj, oracle)
        }
        Nnf::Next(a) => Nnf::next(simplify_with(a, oracle)),
        Nnf::Until(a, b) => {
            let (a, b) = (simplify_with(a, oracle), simplify_with(b, oracle));
            if oracle.implies(&a, &b) {
                // a U b ⇒ a ∨ b ⇒ b.
                b
            } else if a != Nnf::True && oracle.implies(&b.negated(), &a) {
                // a holds wherever b does not: a U b ≡ F b.
                Nnf::finally(b)
            } else {
                let u = Nnf::until(a.clone(), b.clone());
                if oracle.implies(&u, &b) {
                    // b ⇒ a U b always, so the converse makes them equal.
                    b
                } else if oracle.implies(&a, &u) {
                    // a U b ⇒ a ∨ b always, and a ∨ b ⇒ a U b here.
                    Nnf::or(vec![a, b])
                } else {
                    u
                }
            }
        }
        Nnf::Release(a, b) => {
            let (a, b) = (simplify_with(a, oracle), simplify_with(b, oracle));
            if oracle.implies(&b, &a) {
                // b releases itself at the first position.
                b
            } else if a != Nnf::False && oracle.implies(&b, &a.negated()) {
                // a can never hold together with b: a R b ≡ G b.
                Nnf::globally(b)
            } else {
                let r = Nnf::release(a.clone(), b.clone());
                if oracle.implies(&b, &r) {
                    // a R b ⇒ b always, so the converse makes them equal.
                    b
                } else if oracle.implies(&r, &a) {
                    // a ∧ b ⇒ a R b always, and a R b ⇒ a ∧ b here.
                    Nnf::and(vec![a, b])
                } else {
                    r
                }
            }
        }
    };
    if matches!(g, Nnf::True | Nnf::False) || g.is_propositional() {
        g
    } else if oracle.valid(&g) {
        Nnf::True
    } else if oracle.unsatisfiable(&g) {
        Nnf::False
    } else {
        g
    }
}

/// The conjunction (`conj`) or disjunction of `items`, with items implied by another dropped from a
/// conjunction (implying another, from a disjunction) and contradictory (complementary) pairs
/// collapsing it.
fn junction(items: Vec<Nnf>, conj: bool, oracle: &mut Oracle) -> Nnf {
    let joined = if conj {
        Nnf::and(items)
    } else {
        Nnf::or(items)
    };
    let mut flat = match &joined {
        Nnf::And(v) if conj => v.clone(),
        Nnf::Or(v) if !conj => v.clone(),
        _ => return joined,
    };
    if flat.len() > JUNCTION_ITEMS {
        return joined;
    }
    let zero = if conj { Nnf::False } else { Nnf::True };
    let Some(dropped) = redundant_items(&flat, conj, |a, b| oracle.implies(a, b)) else {
        return zero;
    };
    if !dropped.contains(&true) {
        return joined;
    }
    let mut keep = dropped.iter().map(|d| !d);
    flat.retain(|_| keep.next().unwrap_or(true));
    if conj { Nnf::and(flat) } else { Nnf::or(flat) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::lasso::Lasso;
    use crate::ltl::parse;
    use crate::ltl::translate::satisfiable;

    const ATOMS: [&str; 5] = ["p0", "p1", "p2", "p3", "p4"];

    fn nnf(text: &str) -> Nnf {
        let f = parse(text).expect("parses").formula;
        let index = |a: &str| ATOMS.iter().position(|x| *x == a).unwrap_or(ATOMS.len());
        Nnf::from_formula(&f, false, &index)
    }

    #[test]
    fn sample_words_are_evaluated_as_the_lasso_semantics_does() {
        let samples = Samples::new();
        let words: Vec<Lasso> = (0..SAMPLES)
            .map(|w| {
                let letter = |j: usize| -> Vec<&str> {
                    (0..ATOMS.len())
                        .filter(|&i| samples.letters[w][j] >> i & 1 == 1)
                        .map(|i| ATOMS[i])
                        .collect()
                };
                let (start, len) = (
                    usize::from(samples.loop_start[w]),
                    usize::from(samples.len[w]),
                );
                Lasso {
                    prefix: (0..start).map(letter).collect(),
                    cycle: (start..len).map(letter).collect(),
                }
            })
            .collect();
        let (mut held, mut failed) = (0, 0);
        for text in crate::ltl::random::random_formulas(300) {
            let f = parse(&text).expect("parses").formula;
            let truth = samples.truth(&nnf(&text));
            for (w, word) in words.iter().enumerate() {
                let expected = word.satisfies(&f);
                assert_eq!(truth[w] & 1 == 1, expected, "{text} on word {w}: {word:?}");
                if expected {
                    held += 1;
                } else {
                    failed += 1;
                }
            }
        }
        assert!(held > 2000 && failed > 2000, "{held} / {failed}");
    }

    #[test]
    fn implications_no_syntactic_rule_sees_are_found() {
        for (text, simpler) in [
            // Valid: b holds now or it does not, and X F b says whether it holds again.
            ("p2 U (F (p1 <-> X F p1) & p3)", "p2 U p3"),
            // Induction: G (a → X a) ∧ a ⇒ G a.
            ("G (p0 -> X p0) & p0 & F !p0", "false"),
            // G F a ∧ F G b ⇒ F (a ∧ X F b): the disjunction is its weaker item.
            ("(G F p0 & F G p1) | F (p0 & X F p1)", "F (p0 & X F p1)"),
            // G F a ⇒ F (a ∧ X F a): the conjunction is its stronger item.
            ("G F p0 & F (p0 & X F p0)", "G F p0"),
            // p0 ∨ X F p0 ≡ F p0 is an eventuality: a U e ≡ e.
            ("p1 U (p0 | X F p0)", "p0 | X F p0"),
            // p0 ∧ X G p0 ≡ G p0 is universal: a R u ≡ u.
            ("p1 R (p0 & X G p0)", "p0 & X G p0"),
            // p0 ∧ X G (p0 ∧ F p1) ≡ G (p0 ∧ F p1) holds wherever it holds once, and implies F p1.
            ("(p0 & X G (p0 & F p1)) U p1", "p1 | (p0 & X G (p0 & F p1))"),
            // The dual: F (p1 ∧ X G p1) R p1 implies its left operand.
            ("F (p1 & X G p1) R p1", "p1 & F (p1 & X G p1)"),
            // G X (p0 xor X X G p0) is unsatisfiable, so x W e ≡ e ∨ G x is the eventuality e.
            (
                "(X (p0 xor X X G p0) W (F p0 R F p1)) U p1",
                "(F p0 R F p1) U p1",
            ),
        ] {
            let (f, g) = (nnf(text), nnf(simpler));
            assert_ne!(f, g, "{text}: already simplified by the syntactic rules");
            assert_eq!(simplify(&f, satisfiable), g, "{text}");
        }
    }

    #[test]
    fn formulas_that_nothing_implies_are_left_alone() {
        for text in [
            "p0 U p1",
            "G F p0 & F G p1",
            "(p0 R X p1) | F G p2",
            "X (p0 U G p1)",
        ] {
            let f = nnf(text);
            assert_eq!(simplify(&f, satisfiable), f, "{text}");
        }
    }
}
