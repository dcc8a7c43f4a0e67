//! LTL → Büchi automaton by the method of Gastin and Oddoux ("Fast LTL to Büchi automata translation",
//! CAV 2001), the algorithm behind LTL2BA and LTL3BA:
//!
//! 1. the formula in negation normal form ([`Nnf`], simplified by rewriting, then by implications
//!    decided on automata of its small subformulas, [`super::containment`]) becomes a very weak
//!    alternating automaton whose states are its temporal subformulas;
//! 2. the alternating automaton becomes a transition-based generalized Büchi automaton (TGBA) whose
//!    states are conjunctions (sets) of alternating states, built on the fly from the initial formula,
//!    with one acceptance set per "until" obligation and dominated transitions removed;
//! 3. the TGBA is reduced where it is smallest ([`Tgba::reduce`]: states that reach no accepting
//!    component removed, the quotient by letter-wise direct simulation, little brothers dropped, states
//!    on no cycle replaced by equivalent ones, [`simulation::replace_transient`]),
//!    its acceptance marks simplified per component, then degeneralized with a level counter into a
//!    state-based Büchi automaton and reduced again ([`BuchiAutomaton::reduce`]: forward and backward
//!    simulation); with at most four acceptance sets every order of the sets is tried and the smallest
//!    result kept (the size depends on the order); the result is read back as a one-mark TGBA (the
//!    mark on the edges leaving accepting states and, where a component mixes accepting and rejecting
//!    states, also the other reading, on the edges entering them, the smaller result kept), reduced
//!    with backward simulation on the marked edges and made state-based again (its states kept where
//!    each one's marks are uniform, [`Tgba::by_source_marks`]), while that makes it smaller;
//! 4. for obligation properties, the result is replaced by a minimized weak deterministic automaton
//!    when that is smaller ([`super::wdba`]; equivalence is checked, not assumed).
//!
//! Why this method: it is the fastest known explicit construction for the formulas robot tasks are made
//! of (conjunctions of reachability, recurrence and safety), its intermediate automata are small because
//! very weak alternation shares work between conjuncts, and its correctness argument is short. As in
//! LTL3BA, a recurrence `G F ψ` with ψ propositional is one alternating state whose ψ-moves fulfil its
//! obligation, so `G F p1 ∧ … ∧ G F pn` gives a one-state TGBA and n + 1 Büchi states.
//! Acceptance is tracked on the moves chosen in each product transition: a transition fulfils the
//! obligation u when u is not in its target (nothing is pending), or u is in its source and the move
//! taken for u is a fulfilling one. A transition that only spawns u is not marked, which keeps the
//! degeneralized automaton from making a separate copy of the states it enters.

use rustc_hash::FxHashMap as HashMap;

use super::automaton::{BuchiAutomaton, Cube, Edge, Label, State};
use super::components::component_index;
use super::letters;
use super::nnf::Nnf;
use super::simulation::{self, LetterEdge};
use super::syntax::Formula;

mod tgba;
mod vwaa;

use tgba::*;
use vwaa::*;

/// Why a formula could not be translated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TranslateError {
    #[error("the formula has {0} propositions; at most 64 are supported")]
    TooManyAtoms(usize),
    #[error("the formula has {0} until-obligations; at most 64 are supported")]
    TooManyObligations(usize),
}

/// Options of the translation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TranslateOptions {
    /// Apply the post-translation reductions (useless-state removal, merging of equivalent states).
    pub reduce: bool,
    /// With `reduce`: replace the automaton by a minimized weak deterministic one when the property
    /// is an obligation (checked against the negation's automaton; see [`super::wdba`]).
    pub obligations: bool,
    /// With `reduce`: first simplify the formula with implications decided by automata
    /// ([`super::containment`]).
    pub containment: bool,
}

impl Default for TranslateOptions {
    fn default() -> Self {
        Self {
            reduce: true,
            obligations: true,
            containment: true,
        }
    }
}

/// Translates `f` into a state-based Büchi automaton accepting exactly the words satisfying `f`.
pub fn translate(f: &Formula, options: TranslateOptions) -> Result<BuchiAutomaton, TranslateError> {
    let atoms: Vec<String> = f.atoms().into_iter().map(str::to_string).collect();
    if atoms.len() > 64 {
        return Err(TranslateError::TooManyAtoms(atoms.len()));
    }
    let index = |a: &str| atoms.iter().position(|x| x == a).unwrap_or(0);
    let nnf = Nnf::from_formula(f, false, &index);
    let nnf = if options.reduce && options.containment {
        super::containment::simplify(&nnf, satisfiable)
    } else {
        nnf
    };
    let mut vwaa = Vwaa::default();
    // Every obligation must be known before the TGBA is built, so intern all temporal subformulas now.
    vwaa.intern_temporal(&nnf);
    let init = vwaa.initial_sets(&nnf);
    if vwaa.obligations.len() > 64 {
        return Err(TranslateError::TooManyObligations(vwaa.obligations.len()));
    }
    let Some(mut tgba) = Tgba::build(&mut vwaa, init, usize::MAX) else {
        unreachable!("a construction without a state limit always completes")
    };
    if options.reduce {
        tgba.reduce(atoms.len(), false);
    }
    let k = tgba.obligations;
    let identity: Vec<usize> = (0..k).collect();
    let mut ba = tgba.degeneralize(atoms.clone(), &identity);
    if options.reduce {
        ba.reduce();
        // With few acceptance marks, a small result and few propositions (where the reduction is
        // letter-exact and cheap), every order of the marks is tried and the smallest reduced
        // automaton kept (at most 4! = 24 degeneralizations).
        if (2..=4).contains(&k) && ba.states.len() <= 64 && atoms.len() <= letters::MAX_ATOMS {
            for order in permutations(k).into_iter().skip(1) {
                let mut other = tgba.degeneralize(atoms.clone(), &order);
                other.reduce();
                if other.states.len() < ba.states.len() {
                    ba = other;
                }
            }
        }
        // The result read as a one-mark TGBA (the mark on the edges leaving accepting states), reduced
        // with backward simulation too, and made state-based again: with the mark on edges, states of
        // different acceptance can be backward-equivalent, and the edges between components lose it.
        // Where every state's edges inside its component are all marked or all unmarked, the states
        // stay as they are; otherwise the level counter splits them. Where a component mixes accepting
        // and rejecting states, the mark on the edges entering accepting states is the other reading
        // (elsewhere the two agree inside components): both are tried, the smaller result kept.
        while atoms.len() <= letters::MAX_ATOMS && ba.states.len() <= TGBA_SIMULATION_LIMIT {
            let mut other = Tgba::one_mark_round(&ba, &atoms, false);
            if ba.has_mixed_component() {
                let entering = Tgba::one_mark_round(&ba, &atoms, true);
                if entering.states.len() < other.states.len() {
                    other = entering;
                }
            }
            if other.states.len() >= ba.states.len() {
                break;
            }
            ba = other;
        }
        // Worth trying only on small automata over few atoms (the subset construction enumerates
        // letters); large ones (F p1 ∧ … ∧ F pn) are left as they are.
        let work = ba.states.len() << ba.atoms.len();
        if options.obligations && ba.states.len() > 1 && ba.atoms.len() <= 8 && work <= 4096 {
            // The negation has as many atoms and obligations as `f`, so it translates too. It serves
            // only the two emptiness checks, which are exact on any automaton of it: unreduced, it is
            // cheaper to build than to reduce (12 % of the random family's time).
            let negation = || {
                translate(
                    &Formula::Not(Box::new(f.clone())),
                    TranslateOptions {
                        reduce: false,
                        obligations: false,
                        containment: false,
                    },
                )
                .ok()
            };
            if let Some(w) = super::wdba::minimize_obligation(&ba, negation) {
                ba = w;
            }
        }
    }
    Ok(ba)
}

/// Whether some word satisfies `f`, decided on its generalized Büchi automaton; `None` when that
/// automaton has more than `limit` states or too many obligations (see [`super::containment`]).
pub(crate) fn satisfiable(f: &Nnf, limit: usize) -> Option<bool> {
    let mut vwaa = Vwaa::default();
    vwaa.intern_temporal(f);
    if vwaa.obligations.len() > 64 {
        return None;
    }
    let init = vwaa.initial_sets(f);
    Tgba::build(&mut vwaa, init, limit).map(|tgba| tgba.nonempty())
}

/// Every permutation of 0…k−1, the identity first (Heap's algorithm).
fn permutations(k: usize) -> Vec<Vec<usize>> {
    let mut a: Vec<usize> = (0..k).collect();
    let mut out = vec![a.clone()];
    let mut c = vec![0; k];
    let mut i = 1;
    while i < k {
        if c[i] < i {
            if i % 2 == 0 {
                a.swap(0, i);
            } else {
                a.swap(c[i], i);
            }
            out.push(a.clone());
            c[i] += 1;
            i = 1;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
    out
}

#[cfg(test)]
mod order_tests {
    use super::{BuchiAutomaton, Cube, TEdge, Tgba, permutations};
    use crate::ltl::automaton::{Edge, Label, State};

    #[test]
    fn a_tgba_with_uniform_marks_per_state_keeps_its_states() {
        let (a, b) = (Cube::literal(0, true), Cube::literal(1, true));
        let edge = |cube, target, marks| TEdge {
            cube,
            target,
            marks,
        };
        // 1 loops on a (with the mark or not) and leaves on b without it (between components, so it
        // does not count); 2 loops on anything with the mark. State 0 is the unused virtual start.
        let tgba = |loop_marks| Tgba {
            edges: vec![
                vec![],
                vec![edge(a, 1, loop_marks), edge(b, 2, 0)],
                vec![edge(Cube::TRUE, 2, 1)],
            ],
            initial: 1,
            obligations: 1,
        };
        let atoms = vec!["a".to_string(), "b".to_string()];
        for loop_marks in [0, 1] {
            let ba = tgba(loop_marks)
                .by_source_marks(atoms.clone())
                .expect("uniform");
            assert_eq!(ba.states.len(), 2);
            assert_eq!(ba.accepts_lasso(&[], &[0b01]), loop_marks == 1, "a^ω");
            assert!(
                ba.accepts_lasso(&[0b01, 0b10], &[0b00]),
                "a b then anything"
            );
            assert!(!ba.accepts_lasso(&[0b01], &[0b00]), "a then neither");
        }
        // A state looping both with and without the mark must be split: no state-based reading.
        let mixed = Tgba {
            edges: vec![vec![], vec![edge(a, 1, 1), edge(b, 1, 0)]],
            initial: 1,
            obligations: 1,
        };
        assert!(mixed.by_source_marks(atoms).is_none());
    }

    #[test]
    fn every_order_of_the_marks_once_identity_first() {
        for k in 0..=4usize {
            let p = permutations(k);
            assert_eq!(p.len(), (1..=k).product::<usize>().max(1));
            assert_eq!(p[0], (0..k).collect::<Vec<_>>());
            let mut sorted = p.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), p.len(), "distinct");
            assert!(p.iter().all(|q| {
                let mut s = q.clone();
                s.sort();
                s == (0..k).collect::<Vec<_>>()
            }));
        }
    }

    /// Both one-mark readings of a Büchi automaton whose component mixes accepting and rejecting
    /// states (marks on the edges leaving accepting states, or entering them) degeneralize to
    /// automata accepting exactly its lassos.
    #[test]
    fn both_readings_of_a_buchi_automaton_keep_its_language() {
        let (a, not_a) = (Cube::literal(0, true), Cube::literal(0, false));
        let edge = |cube, target| Edge {
            label: Label(vec![cube]),
            target,
        };
        // G F a: 0 (accepting) is entered on a, 1 (rejecting) on ¬a, one component. Marking every
        // edge of it would accept ¬a^ω; marking the edges into 1 would also lose a^ω.
        let ba = BuchiAutomaton {
            atoms: vec!["a".into()],
            states: vec![
                State {
                    accepting: true,
                    edges: vec![edge(a, 0), edge(not_a, 1)],
                },
                State {
                    accepting: false,
                    edges: vec![edge(a, 0), edge(not_a, 1)],
                },
            ],
            initial: 1,
        };
        assert!(ba.has_mixed_component());
        let words: Vec<Vec<u64>> = (0..2)
            .map(|x| vec![x])
            .chain((0..4).map(|w| vec![w / 2, w % 2]))
            .chain((0..8).map(|w| vec![w / 4, w / 2 % 2, w % 2]))
            .collect();
        for entering in [false, true] {
            let t = Tgba::of_buchi(&ba, entering);
            let back = t.degeneralize(ba.atoms.clone(), &[0]);
            for prefix in std::iter::once(&vec![]).chain(&words) {
                for cycle in &words {
                    assert_eq!(
                        ba.accepts_lasso(prefix, cycle),
                        back.accepts_lasso(prefix, cycle),
                        "entering {entering}: {prefix:?}·{cycle:?}ω"
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod prune_tests {
    use super::{Cube, FULL_PRUNE_LIMIT, StateSet, is_subset, prune_marked};
    use rand::{RngExt, SeedableRng};

    /// Whether `(c, s, m)` is dominated by some transition of `by`: a weaker-or-equal cube, a subset
    /// of the states and at least the marks.
    fn dominated(by: &[(Cube, StateSet, u64)], (c, s, m): &(Cube, StateSet, u64)) -> bool {
        by.iter()
            .any(|(kc, ks, km)| c.implies(*kc) && is_subset(ks, s) && m & !km == 0)
    }

    /// Both ways of pruning (pairwise below [`FULL_PRUNE_LIMIT`] transitions, by groups above it)
    /// against the definition, on random transitions whose cubes, sets and marks repeat (so that
    /// many are dominated): everything kept was given, everything dropped is dominated by something
    /// kept, and the large way drops the transitions that repeat a dominating one's cube.
    #[test]
    fn pruning_drops_only_dominated_transitions() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x7072756e);
        let cubes: Vec<Cube> = (0..40)
            .map(|_| {
                let pos = rng.random_range(0..64u64);
                Cube {
                    pos,
                    neg: rng.random_range(0..64u64) & !pos,
                }
            })
            .collect();
        let (mut dropped_large, mut dropped_small) = (0, 0);
        for round in 0..40 {
            let n = if round % 2 == 0 {
                rng.random_range(FULL_PRUNE_LIMIT + 1..3 * FULL_PRUNE_LIMIT)
            } else {
                rng.random_range(50..FULL_PRUNE_LIMIT)
            };
            let given: Vec<(Cube, StateSet, u64)> = (0..n)
                .map(|_| {
                    let set: StateSet = (0..5).filter(|_| rng.random_bool(0.5)).collect();
                    (
                        cubes[rng.random_range(0..cubes.len())],
                        set,
                        rng.random_range(0..4u64),
                    )
                })
                .collect();
            let kept = prune_marked(given.clone());
            for t in &kept {
                assert!(given.contains(t), "{t:?} was not given");
            }
            let mut dropped = 0;
            for t in given.iter().filter(|t| !kept.contains(t)) {
                assert!(dominated(&kept, t), "{t:?} dropped but not dominated");
                dropped += 1;
            }
            // A repeated cube of a dominating group is always found, whichever way.
            for t in &kept {
                let repeated = kept.iter().any(|(kc, ks, km)| {
                    kc == &t.0 && (ks, km) != (&t.1, &t.2) && is_subset(ks, &t.1) && t.2 & !km == 0
                });
                assert!(!repeated, "{t:?} kept beside a dominating copy of its cube");
            }
            if n > FULL_PRUNE_LIMIT {
                dropped_large += dropped;
            } else {
                dropped_small += dropped;
            }
        }
        assert!(
            dropped_large > 1000 && dropped_small > 1000,
            "{dropped_large} {dropped_small}"
        );
    }
}
