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

/// A set of alternating states (sorted ids): a conjunction.
type StateSet = Vec<usize>;

/// One move of an alternating state: read a letter satisfying `cube`, then be in all of `next`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Move {
    cube: Cube,
    next: StateSet,
    /// For an obligation state: whether this move discharges it.
    fulfils: bool,
}

#[derive(Default)]
struct Vwaa {
    ids: HashMap<Nnf, usize>,
    formulas: Vec<Nnf>,
    /// Moves of each state, computed once.
    moves: Vec<Option<Vec<Move>>>,
    /// Obligation index of each state (until, or recurrence of a propositional formula).
    obligation_of: Vec<Option<usize>>,
    obligations: Vec<usize>,
}

fn union(a: &StateSet, b: &StateSet) -> StateSet {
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

fn is_subset(a: &StateSet, b: &StateSet) -> bool {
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
fn product(a: &[(Cube, StateSet)], b: &[(Cube, StateSet)]) -> Vec<(Cube, StateSet)> {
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
fn prune(mut v: Vec<(Cube, StateSet)>) -> Vec<(Cube, StateSet)> {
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
    fn state(&mut self, f: &Nnf) -> usize {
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

    fn intern_temporal(&mut self, f: &Nnf) {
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
    fn initial_sets(&mut self, f: &Nnf) -> Vec<StateSet> {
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
    fn delta(&mut self, f: &Nnf) -> Vec<(Cube, StateSet)> {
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
    fn moves_of(&mut self, id: usize) -> Vec<Move> {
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

/// A TGBA transition: condition, target set, and the obligations it fulfils (bit i = obligation i).
#[derive(Debug, Clone, PartialEq, Eq)]
struct TEdge {
    cube: Cube,
    target: usize,
    marks: u64,
}

struct Tgba {
    /// Transitions per state; index 0 is a virtual initial state used when there are several initial sets.
    edges: Vec<Vec<TEdge>>,
    initial: usize,
    obligations: usize,
}

impl Tgba {
    /// The automaton of the sets reachable from `initial`; `None` when it would have more than
    /// `limit` states.
    fn build(vwaa: &mut Vwaa, initial: Vec<StateSet>, limit: usize) -> Option<Tgba> {
        let mut ids: HashMap<StateSet, usize> = HashMap::default();
        let mut sets: Vec<StateSet> = Vec::new();
        let mut edges: Vec<Vec<TEdge>> = vec![Vec::new()];
        let mut queue: Vec<usize> = Vec::new();
        let mut intern = |s: StateSet,
                          sets: &mut Vec<StateSet>,
                          edges: &mut Vec<Vec<TEdge>>,
                          queue: &mut Vec<usize>| {
            *ids.entry(s.clone()).or_insert_with(|| {
                sets.push(s);
                edges.push(Vec::new());
                queue.push(sets.len());
                sets.len()
            })
        };
        let initial_ids: Vec<usize> = initial
            .into_iter()
            .map(|s| intern(s, &mut sets, &mut edges, &mut queue))
            .collect();
        let all = vwaa.obligations.len();
        let full: u64 = if all == 64 {
            u64::MAX
        } else {
            (1u64 << all) - 1
        };
        while let Some(q) = queue.pop() {
            if sets.len() > limit {
                return None;
            }
            let set = sets[q - 1].clone();
            // Marks collect the obligations whose chosen move fulfils them; the obligations absent from
            // the target are added when the transition is complete.
            let mut partial: Vec<(Cube, StateSet, u64)> = vec![(Cube::TRUE, vec![], 0)];
            for s in &set {
                let moves = vwaa.moves_of(*s);
                let own = vwaa.obligation_of[*s];
                let mut next = Vec::with_capacity(partial.len() * moves.len());
                for (c, n, m) in &partial {
                    for mv in &moves {
                        if let Some(cube) = c.and(mv.cube) {
                            let marks = match own {
                                Some(o) if mv.fulfils => m | (1 << o),
                                _ => *m,
                            };
                            next.push((cube, union(n, &mv.next), marks));
                        }
                    }
                }
                partial = prune_marked(next);
            }
            let out: Vec<TEdge> = partial
                .into_iter()
                .map(|(cube, target, marks)| {
                    let pending = target
                        .iter()
                        .filter_map(|s| vwaa.obligation_of[*s])
                        .fold(0u64, |acc, o| acc | 1 << o);
                    TEdge {
                        cube,
                        target: intern(target, &mut sets, &mut edges, &mut queue),
                        marks: marks | (full & !pending),
                    }
                })
                .collect();
            edges[q] = out;
        }
        // With one initial set it is the initial state; otherwise a virtual state 0 (never re-entered)
        // copies the transitions of every initial set.
        let initial = match initial_ids.as_slice() {
            [only] => *only,
            _ => {
                let mut init_edges = Vec::new();
                for q in &initial_ids {
                    init_edges.extend(edges[*q].iter().cloned());
                }
                edges[0] = init_edges;
                0
            }
        };
        Some(Tgba {
            edges,
            obligations: all,
            initial,
        })
    }

    /// Whether some run visits every acceptance mark infinitely often: a reachable strongly connected
    /// component whose internal edges carry all marks (every state is reachable by construction).
    fn nonempty(&self) -> bool {
        let scc = self.scc_index();
        let count = scc.iter().max().map_or(0, |m| m + 1);
        let mut internal = vec![None::<u64>; count];
        for (q, out) in self.edges.iter().enumerate() {
            for e in out.iter().filter(|e| scc[e.target] == scc[q]) {
                *internal[scc[q]].get_or_insert(0) |= e.marks;
            }
        }
        let full = self.full_marks();
        internal.iter().any(|m| m.is_some_and(|m| m & full == full))
    }

    /// Language-preserving reductions before degeneralization, where they are cheapest and matter
    /// most (every TGBA state becomes up to k + 1 Büchi states): removal of the states that reach no
    /// accepting component and the quotient by letter-wise direct simulation with little brothers
    /// dropped, repeated while the automaton shrinks; then the marks simplified per component
    /// ([`simplify_marks`]). Exact with at most [`letters::MAX_ATOMS`] propositions; skipped otherwise.
    fn reduce(&mut self, atoms: usize, backward: bool) {
        if atoms > letters::MAX_ATOMS || self.edges.len() > TGBA_SIMULATION_LIMIT {
            return;
        }
        let full = self.full_marks();
        let mut edges: Vec<Vec<LetterEdge>> = self
            .edges
            .iter()
            .map(|out| {
                simulation::merged(
                    out.iter()
                        .map(|e| LetterEdge {
                            target: e.target,
                            letters: letters::of_cube(e.cube, atoms),
                            marks: e.marks,
                        })
                        .collect(),
                )
            })
            .collect();
        let mut live = edges.iter().filter(|o| !o.is_empty()).count() + 1;
        loop {
            let scc = scc_of(&edges);
            let useful = useful_states(&edges, &scc, full);
            for (q, out) in edges.iter_mut().enumerate() {
                if !useful[q] {
                    out.clear();
                    continue;
                }
                out.retain(|e| useful[e.target]);
            }
            let (class, sim) = simulation::simulation_quotient(&mut edges);
            self.initial = class[self.initial];
            simulation::replace_transient(&mut edges, &sim, &mut self.initial);
            if backward {
                let class = simulation::backward_quotient(&mut edges, self.initial);
                self.initial = class[self.initial];
            }
            let now = edges.iter().filter(|o| !o.is_empty()).count();
            if now >= live {
                break;
            }
            live = now;
        }
        let scc = scc_of(&edges);
        simplify_marks(&mut edges, &scc, full);
        let mut labels: HashMap<letters::Letters, Label> = HashMap::default();
        for (out, letter_edges) in self.edges.iter_mut().zip(edges) {
            out.clear();
            for e in letter_edges {
                let label = labels
                    .entry(e.letters)
                    .or_insert_with(|| letters::to_label(e.letters, atoms));
                out.extend(label.0.iter().map(|&cube| TEdge {
                    cube,
                    target: e.target,
                    marks: e.marks,
                }));
            }
        }
    }

    /// One round of the re-reduction in [`translate`]: `ba` read as a one-mark TGBA ([`Tgba::of_buchi`]),
    /// reduced with backward simulation too and made state-based again.
    fn one_mark_round(ba: &BuchiAutomaton, atoms: &[String], entering: bool) -> BuchiAutomaton {
        let mut t = Tgba::of_buchi(ba, entering);
        t.reduce(atoms.len(), true);
        let mut other = t
            .by_source_marks(atoms.to_vec())
            .unwrap_or_else(|| t.degeneralize(atoms.to_vec(), &[0]));
        // A second reduction of `by_source_marks`' (already reduced) result is not idle: the final
        // merges of one reduction can let simulation merge more in the next.
        other.reduce();
        other
    }

    /// `ba` as a one-mark TGBA: the edges leaving an accepting state carry the mark, or with
    /// `entering` the edges into one (a run crosses infinitely many of either kind exactly when it
    /// visits accepting states infinitely often).
    fn of_buchi(ba: &BuchiAutomaton, entering: bool) -> Tgba {
        let mut edges: Vec<Vec<TEdge>> = vec![Vec::new()];
        for st in &ba.states {
            edges.push(
                st.edges
                    .iter()
                    .flat_map(|e| {
                        let marks = u64::from(if entering {
                            ba.states[e.target].accepting
                        } else {
                            st.accepting
                        });
                        e.label.0.iter().map(move |&cube| TEdge {
                            cube,
                            target: e.target + 1,
                            marks,
                        })
                    })
                    .collect(),
            );
        }
        Tgba {
            edges,
            initial: ba.initial + 1,
            obligations: 1,
        }
    }

    /// A one-mark TGBA whose every state has its edges inside its component all marked or all
    /// unmarked, as the state-based automaton with the same states, accepting where they are marked: a
    /// run ends in one component, where it crosses marked edges exactly when it visits accepting
    /// states. Reduced ([`BuchiAutomaton::reduce`]). `None` when some state has both kinds (then
    /// [`Self::degeneralize`] splits it).
    fn by_source_marks(&self, atoms: Vec<String>) -> Option<BuchiAutomaton> {
        if self.obligations != 1 {
            return None;
        }
        let scc = self.scc_index();
        let mut accepting = vec![false; self.edges.len()];
        for (q, out) in self.edges.iter().enumerate() {
            let mut inside = out
                .iter()
                .filter(|e| scc[e.target] == scc[q])
                .map(|e| e.marks & 1);
            if let Some(first) = inside.next() {
                if inside.any(|m| m != first) {
                    return None;
                }
                accepting[q] = first == 1;
            }
        }
        let states = self
            .edges
            .iter()
            .zip(&accepting)
            .map(|(out, &accepting)| State {
                accepting,
                edges: edges_by_target(out.iter().map(|e| (e.target, e.cube))),
            })
            .collect();
        let mut ba = BuchiAutomaton {
            atoms,
            states,
            initial: self.initial,
        };
        ba.reduce();
        Some(ba)
    }

    fn full_marks(&self) -> u64 {
        if self.obligations == 64 {
            u64::MAX
        } else {
            (1u64 << self.obligations) - 1
        }
    }

    /// Strongly connected component of every TGBA state (Tarjan, via petgraph).
    fn scc_index(&self) -> Vec<usize> {
        component_index(
            self.edges.len(),
            self.edges
                .iter()
                .enumerate()
                .flat_map(|(q, out)| out.iter().map(move |e| (q, e.target))),
        )
    }

    /// Level-counter degeneralization into a state-based Büchi automaton: state (q, i) waits for
    /// obligation i; level k (all met) is accepting and restarts the count.
    /// Degeneralizes with the level counter visiting the acceptance marks in the order `order` (a
    /// permutation of 0…k−1; the size of the result depends on it).
    fn degeneralize(&self, atoms: Vec<String>, order: &[usize]) -> BuchiAutomaton {
        let k = self.obligations;
        let levels = k + 1;
        // Dense index of (TGBA state, level) → Büchi state.
        let mut ids: Vec<usize> = vec![usize::MAX; self.edges.len() * levels];
        let mut states: Vec<State> = Vec::new();
        let mut queue = Vec::new();
        let mut intern = |key: (usize, usize),
                          states: &mut Vec<State>,
                          queue: &mut Vec<((usize, usize), usize)>| {
            let slot = &mut ids[key.0 * levels + key.1];
            if *slot == usize::MAX {
                states.push(State {
                    accepting: key.1 == k,
                    edges: Vec::new(),
                });
                *slot = states.len() - 1;
                queue.push((key, *slot));
            }
            *slot
        };
        // Levels only matter within a strongly connected component of the TGBA (an accepting run ends
        // in one): an edge into another component may enter at any level. The first one sets it, counting
        // from level 0 the marks it carries (Spot's degen-reset), and later ones reuse it instead of
        // making a new copy.
        let scc = self.scc_index();
        let mut first_level: Vec<Option<usize>> = vec![None; self.edges.len()];
        first_level[self.initial] = Some(0);
        let initial = intern((self.initial, 0), &mut states, &mut queue);
        if self.initial == 0 && k > 0 {
            // The virtual initial state is on no cycle: its acceptance is irrelevant.
            states[initial].accepting = false;
        }
        while let Some(((q, level), from)) = queue.pop() {
            let start = if level == k { 0 } else { level };
            let mut moves: Vec<(usize, Cube)> = Vec::with_capacity(self.edges[q].len());
            for e in &self.edges[q] {
                let mut j = start;
                while j < k && e.marks >> order[j] & 1 == 1 {
                    j += 1;
                }
                if scc[e.target] != scc[q] {
                    let mut reset = 0;
                    while reset < k && e.marks >> order[reset] & 1 == 1 {
                        reset += 1;
                    }
                    j = *first_level[e.target].get_or_insert(reset);
                }
                let t = intern((e.target, j), &mut states, &mut queue);
                moves.push((t, e.cube));
            }
            states[from].edges = edges_by_target(moves);
        }
        BuchiAutomaton {
            atoms,
            states,
            initial,
        }
    }
}

/// One edge per target (in increasing order), labelled by the disjunction of the cubes of `moves`
/// into it, absorbed.
fn edges_by_target(moves: impl IntoIterator<Item = (usize, Cube)>) -> Vec<Edge> {
    let mut by_target: std::collections::BTreeMap<usize, Vec<Cube>> =
        std::collections::BTreeMap::new();
    for (target, cube) in moves {
        by_target.entry(target).or_default().push(cube);
    }
    by_target
        .into_iter()
        .map(|(target, cubes)| {
            let mut label = Label(cubes);
            label.absorb();
            Edge { label, target }
        })
        .collect()
}

/// Largest TGBA the quadratic simulation reduction is applied to.
const TGBA_SIMULATION_LIMIT: usize = 200;

/// Strongly connected component of every state of a letter-edge automaton.
fn scc_of(edges: &[Vec<LetterEdge>]) -> Vec<usize> {
    component_index(
        edges.len(),
        edges
            .iter()
            .enumerate()
            .flat_map(|(q, out)| out.iter().map(move |e| (q, e.target))),
    )
}

/// The states from which a run can reach a component whose internal edges carry every mark in `full`
/// (an accepting cycle). Tarjan numbers components successors first, so one pass in that order.
fn useful_states(edges: &[Vec<LetterEdge>], scc: &[usize], full: u64) -> Vec<bool> {
    let count = scc.iter().max().map_or(0, |m| m + 1);
    let mut internal_marks = vec![0u64; count];
    let mut cyclic = vec![false; count];
    for (q, out) in edges.iter().enumerate() {
        for e in out {
            if scc[e.target] == scc[q] {
                cyclic[scc[q]] = true;
                internal_marks[scc[q]] |= e.marks;
            }
        }
    }
    let mut useful_scc: Vec<bool> = (0..count)
        .map(|c| cyclic[c] && internal_marks[c] & full == full)
        .collect();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); count];
    for (q, &c) in scc.iter().enumerate() {
        members[c].push(q);
    }
    for c in 0..count {
        if !useful_scc[c] {
            useful_scc[c] = members[c].iter().any(|&q| {
                edges[q]
                    .iter()
                    .any(|e| scc[e.target] != c && useful_scc[scc[e.target]])
            });
        }
    }
    scc.iter().map(|&c| useful_scc[c]).collect()
}

/// Acceptance marks simplified inside each strongly connected component: in a component that lacks a
/// mark (no accepting run stays in it) every internal edge loses its marks; in the others a mark that
/// every internal edge carrying another mark also carries is implied by it (visited infinitely often
/// whenever the other one is), so it is put on every internal edge and costs the degeneralization no
/// level there. Edges between components keep their marks.
fn simplify_marks(edges: &mut [Vec<LetterEdge>], scc: &[usize], full: u64) {
    let count = scc.iter().max().map_or(0, |m| m + 1);
    let mut internal: Vec<Vec<(usize, usize)>> = vec![Vec::new(); count];
    for (q, out) in edges.iter().enumerate() {
        for (i, e) in out.iter().enumerate() {
            if scc[e.target] == scc[q] {
                internal[scc[q]].push((q, i));
            }
        }
    }
    for members in internal.iter().filter(|m| !m.is_empty()) {
        let present = members
            .iter()
            .fold(0u64, |acc, &(q, i)| acc | edges[q][i].marks);
        if present & full != full {
            for &(q, i) in members {
                edges[q][i].marks = 0;
            }
            continue;
        }
        let mut implied = 0u64;
        for j in (0..64).filter(|j| full >> j & 1 == 1) {
            let by_another = (0..64).any(|i| {
                i != j
                    && full >> i & 1 == 1
                    && implied >> i & 1 == 0
                    && members.iter().all(|&(q, e)| {
                        let m = edges[q][e].marks;
                        m >> i & 1 == 0 || m >> j & 1 == 1
                    })
            });
            if by_another {
                implied |= 1 << j;
            }
        }
        if implied != 0 {
            for &(q, i) in members {
                edges[q][i].marks |= implied;
            }
        }
    }
}

/// Above this many partial transitions, dominance is checked by absorption among transitions with the
/// same target set and marks, and between such groups only for a repeated cube (pruning is an
/// optimization; the quadratic full check would dominate the time on products like
/// G F p1 ∧ … ∧ G F p12, where nothing is dominated).
const FULL_PRUNE_LIMIT: usize = 512;

/// [`prune_marked`] past [`FULL_PRUNE_LIMIT`] transitions: absorption inside each group of one target
/// set and marks, and between groups only for a repeated cube.
fn prune_grouped(v: Vec<(Cube, StateSet, u64)>) -> Vec<(Cube, StateSet, u64)> {
    let given = v.len();
    let mut groups: HashMap<(StateSet, u64), Vec<Cube>> = HashMap::default();
    for (c, s, m) in v {
        groups.entry((s, m)).or_default().push(c);
    }
    let mut grouped: Vec<((StateSet, u64), Vec<Cube>)> = groups
        .into_iter()
        .map(|(key, cubes)| {
            let mut label = Label(cubes);
            label.absorb();
            (key, label.0)
        })
        .collect();
    grouped.sort_by(|a, b| (a.0.0.len(), &a.0.0, a.0.1).cmp(&(b.0.0.len(), &b.0.0, b.0.1)));
    let mut out: Vec<(Cube, StateSet, u64)> = Vec::with_capacity(given);
    // Dominance between groups, found by cube: a cube is dropped when a group with a subset of its
    // set and at least its marks holds the same cube. Where the full check would also find weaker
    // cubes, this one costs a sort instead of a comparison per pair of groups; in products the
    // dominated transitions repeat the dominating one's cube (G(p → F q) conjuncts: the move that
    // fulfils F q while G re-opens it, beside the one that leaves F q out).
    let mut by_cube: Vec<(Cube, usize)> = grouped
        .iter()
        .enumerate()
        .flat_map(|(j, (_, cubes))| cubes.iter().map(move |c| (*c, j)))
        .collect();
    by_cube.sort_unstable();
    for (i, ((s, m), cubes)) in grouped.iter().enumerate() {
        for c in cubes {
            let first = by_cube.partition_point(|(d, _)| d < c);
            let dominated = by_cube[first..]
                .iter()
                .take_while(|(d, _)| d == c)
                .any(|&(_, j)| {
                    let (ks, km) = &grouped[j].0;
                    j != i && m & !km == 0 && is_subset(ks, s)
                });
            if !dominated {
                out.push((*c, s.clone(), *m));
            }
        }
    }
    // In order of (set size, set, marks, cube): the groups are sorted, and so are absorbed cubes.
    out
}

/// Dominance pruning of partial product transitions: drop one whose condition implies another's, whose
/// target set contains the other's, and whose fulfilled obligations are among the other's.
fn prune_marked(mut v: Vec<(Cube, StateSet, u64)>) -> Vec<(Cube, StateSet, u64)> {
    if v.len() > FULL_PRUNE_LIMIT {
        return prune_grouped(v);
    }
    v.sort_by_key(|(c, s, m)| {
        (
            s.len(),
            c.literal_count(),
            std::cmp::Reverse(m.count_ones()),
        )
    });
    v.dedup();
    let mut kept: Vec<(Cube, StateSet, u64)> = Vec::with_capacity(v.len());
    for (c, s, m) in v {
        if !kept
            .iter()
            .any(|(kc, ks, km)| c.implies(*kc) && m & !km == 0 && is_subset(ks, &s))
        {
            kept.push((c, s, m));
        }
    }
    kept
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
