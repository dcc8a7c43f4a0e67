//! The very weak alternating automaton of a formula in NNF (Gastin & Oddoux 2001, §2): one state
//! per temporal subformula, its transitions as (cube, state set) pairs, pruned of dominated ones.

use super::*;

/// A set of alternating states (sorted ids): a conjunction.
pub(super) type StateSet = Vec<usize>;

/// One move of an alternating state: read a letter satisfying `cube`, then be in all of `next`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(super) struct Move {
    pub(super) cube: Cube,
    pub(super) next: StateSet,
    /// For an obligation state: whether this move discharges it.
    pub(super) fulfils: bool,
}

#[derive(Default)]
pub(super) struct Vwaa {
    pub(super) ids: HashMap<Nnf, usize>,
    pub(super) formulas: Vec<Nnf>,
    /// Moves of each state, computed once.
    pub(super) moves: Vec<Option<Vec<Move>>>,
    /// Obligation index of each state (until, or recurrence of a propositional formula).
    pub(super) obligation_of: Vec<Option<usize>>,
    pub(super) obligations: Vec<usize>,
}

pub(super) fn union(a: &StateSet, b: &StateSet) -> StateSet {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        let next = match (a.get(i), b.get(j)) {
            (Some(x), Some(y)) if x == y => {
                i += 1;
                j += 1;
                *x
            }
            (Some(x), Some(y)) if x < y => {
                i += 1;
                *x
            }
            (Some(_), Some(y)) | (None, Some(y)) => {
                j += 1;
                *y
            }
            (Some(x), None) => {
                i += 1;
                *x
            }
            (None, None) => break,
        };
        out.push(next);
    }
    out
}

pub(super) fn is_subset(a: &StateSet, b: &StateSet) -> bool {
    let mut j = 0;
    for x in a {
        while j < b.len() && b[j] < *x {
            j += 1;
        }
        if j == b.len() || b[j] != *x {
            return false;
        }
    }
    true
}

/// Pairwise conjunction of two move lists (DNF product), keeping only non-dominated results.
pub(super) fn product(a: &[(Cube, StateSet)], b: &[(Cube, StateSet)]) -> Vec<(Cube, StateSet)> {
    let mut out = Vec::new();
    for (ca, sa) in a {
        for (cb, sb) in b {
            if let Some(c) = ca.and(*cb) {
                out.push((c, union(sa, sb)));
            }
        }
    }
    prune(out)
}

/// Removes (cube, set) pairs dominated by another: weaker-or-equal condition and a subset of states.
pub(super) fn prune(mut v: Vec<(Cube, StateSet)>) -> Vec<(Cube, StateSet)> {
    v.sort_by_key(|(c, s)| (s.len(), c.literal_count()));
    v.dedup();
    let mut kept: Vec<(Cube, StateSet)> = Vec::with_capacity(v.len());
    for (c, s) in v {
        if !kept
            .iter()
            .any(|(kc, ks)| c.implies(*kc) && is_subset(ks, &s))
        {
            kept.push((c, s));
        }
    }
    kept
}

impl Vwaa {
    pub(super) fn state(&mut self, f: &Nnf) -> usize {
        if let Some(&id) = self.ids.get(f) {
            return id;
        }
        let id = self.formulas.len();
        self.ids.insert(f.clone(), id);
        self.formulas.push(f.clone());
        self.moves.push(None);
        let obligation = match f {
            Nnf::Until(..) => true,
            Nnf::Release(a, b) => {
                **a == Nnf::False
                    && matches!(&**b, Nnf::Until(t, psi) if **t == Nnf::True && psi.is_propositional())
            }
            _ => false,
        };
        self.obligation_of.push(obligation.then(|| {
            self.obligations.push(id);
            self.obligations.len() - 1
        }));
        id
    }

    pub(super) fn intern_temporal(&mut self, f: &Nnf) {
        match f {
            Nnf::True | Nnf::False | Nnf::Lit { .. } => {}
            Nnf::And(v) | Nnf::Or(v) => v.iter().for_each(|g| self.intern_temporal(g)),
            Nnf::Next(a) => self.intern_temporal(a),
            Nnf::Until(a, b) | Nnf::Release(a, b) => {
                self.state(f);
                self.intern_temporal(a);
                self.intern_temporal(b);
            }
        }
    }

    /// The DNF of `f` as sets of alternating states (Gastin–Oddoux's overline operator).
    pub(super) fn initial_sets(&mut self, f: &Nnf) -> Vec<StateSet> {
        match f {
            Nnf::True => vec![vec![]],
            Nnf::False => vec![],
            // A Boolean condition on the next letter is one state (its moves are its cubes), not one
            // alternative per cube.
            Nnf::Or(_) if f.is_propositional() => vec![vec![self.state(f)]],
            Nnf::And(items) => {
                let mut acc: Vec<StateSet> = vec![vec![]];
                for g in items {
                    let sets = self.initial_sets(g);
                    let mut next = Vec::new();
                    for a in &acc {
                        for b in &sets {
                            next.push(union(a, b));
                        }
                    }
                    next.sort();
                    next.dedup();
                    acc = next;
                }
                acc
            }
            Nnf::Or(items) => {
                let mut all: Vec<StateSet> =
                    items.iter().flat_map(|g| self.initial_sets(g)).collect();
                all.sort();
                all.dedup();
                all
            }
            _ => vec![vec![self.state(f)]],
        }
    }

    /// δ of a formula, as (condition, successor set) pairs.
    pub(super) fn delta(&mut self, f: &Nnf) -> Vec<(Cube, StateSet)> {
        match f {
            Nnf::True => vec![(Cube::TRUE, vec![])],
            Nnf::False => vec![],
            Nnf::Lit { atom, positive } => vec![(Cube::literal(*atom, *positive), vec![])],
            Nnf::And(items) => {
                let mut acc = vec![(Cube::TRUE, vec![])];
                for g in items {
                    let d = self.delta(g);
                    acc = product(&acc, &d);
                }
                acc
            }
            Nnf::Or(items) => {
                let all: Vec<(Cube, StateSet)> = items.iter().flat_map(|g| self.delta(g)).collect();
                prune(all)
            }
            Nnf::Next(a) => self
                .initial_sets(a)
                .into_iter()
                .map(|s| (Cube::TRUE, s))
                .collect(),
            Nnf::Until(..) | Nnf::Release(..) => {
                let id = self.state(f);
                self.moves_of(id)
                    .into_iter()
                    .map(|m| (m.cube, m.next))
                    .collect()
            }
        }
    }

    /// The moves of alternating state `id` (memoized).
    pub(super) fn moves_of(&mut self, id: usize) -> Vec<Move> {
        if let Some(m) = &self.moves[id] {
            return m.clone();
        }
        let f = self.formulas[id].clone();
        let moves = match &f {
            Nnf::Until(a, b) => {
                // δ(a U b) = δ(b) ∪ (δ(a) ∧ {a U b}); the δ(b) moves fulfil the obligation.
                let mut m: Vec<Move> = self
                    .delta(b)
                    .into_iter()
                    .map(|(cube, next)| Move {
                        cube,
                        next,
                        fulfils: true,
                    })
                    .collect();
                let stay = self.delta(a);
                m.extend(stay.into_iter().map(|(cube, next)| Move {
                    cube,
                    next: union(&next, &vec![id]),
                    fulfils: false,
                }));
                m
            }
            Nnf::Release(_, b) if self.obligation_of[id].is_some() => {
                // G F ψ, ψ propositional: stay forever; the ψ-moves fulfil the recurrence.
                let psi = match &**b {
                    Nnf::Until(_, psi) => (**psi).clone(),
                    other => other.clone(),
                };
                let mut m: Vec<Move> = self
                    .delta(&psi)
                    .into_iter()
                    .map(|(cube, _)| Move {
                        cube,
                        next: vec![id],
                        fulfils: true,
                    })
                    .collect();
                m.push(Move {
                    cube: Cube::TRUE,
                    next: vec![id],
                    fulfils: false,
                });
                m
            }
            Nnf::Release(a, b) => {
                // δ(a R b) = δ(b) ∧ (δ(a) ∪ {a R b}).
                let db = self.delta(b);
                let mut alt = self.delta(a);
                alt.push((Cube::TRUE, vec![id]));
                product(&db, &prune(alt))
                    .into_iter()
                    .map(|(cube, next)| Move {
                        cube,
                        next,
                        fulfils: false,
                    })
                    .collect()
            }
            other => self
                .delta(other)
                .into_iter()
                .map(|(cube, next)| Move {
                    cube,
                    next,
                    fulfils: false,
                })
                .collect(),
        };
        self.moves[id] = Some(moves.clone());
        moves
    }
}
