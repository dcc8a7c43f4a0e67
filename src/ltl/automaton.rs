//! State-based Büchi automata with edges labelled by Boolean conditions (disjunctions of cubes) over the
//! propositions; acceptance of ultimately periodic words, emptiness, and the reductions applied after
//! translation.

use rustc_hash::FxHashMap as HashMap;

use super::classes::{ClassSet, LetterClasses};
pub use super::cube::{Cube, Label};
use super::letters;
use super::simulation::{
    ClassTable, LetterEdge, backward_quotient, class_fixpoint, simulation_quotient,
};

/// Largest automaton the quadratic simulation reduction is applied to.
const SIMULATION_LIMIT: usize = 300;

/// Largest automaton (past six propositions) whose simulation is computed over letter classes, or
/// refined cube by cube when no two states are candidates for merging.
const CUBE_SIMULATION_LIMIT: usize = 150;

/// Most rounds of forward and backward simulation reduction.
const SIMULATION_ROUNDS: usize = 4;

/// Most sample letters [`sample_letters`] draws.
const SAMPLE_LETTERS: usize = 32;

/// Letters for over-approximating a simulation: for up to [`SAMPLE_LETTERS`] of the distinct cubes of
/// the labels (evenly spaced in their order), a letter satisfying the cube, its free atoms drawn from a
/// fixed pseudo-random sequence. Every letter is read by some edge.
fn sample_letters(states: &[State]) -> Vec<u64> {
    let mut cubes: Vec<Cube> = states
        .iter()
        .flat_map(|s| s.edges.iter().flat_map(|e| e.label.0.iter().copied()))
        .collect();
    cubes.sort_unstable();
    cubes.dedup();
    let step = cubes.len().div_ceil(SAMPLE_LETTERS).max(1);
    let mut bits = 0x9E37_79B9_7F4A_7C15u64;
    cubes
        .iter()
        .step_by(step)
        .map(|c| {
            bits ^= bits << 13;
            bits ^= bits >> 7;
            bits ^= bits << 17;
            c.pos | (bits & !c.neg)
        })
        .collect()
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Edge {
    pub label: Label,
    pub target: usize,
}

#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct State {
    pub accepting: bool,
    pub edges: Vec<Edge>,
}

/// A state-based Büchi automaton over the atoms `atoms`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BuchiAutomaton {
    pub atoms: Vec<String>,
    pub states: Vec<State>,
    pub initial: usize,
}

impl BuchiAutomaton {
    pub fn edge_count(&self) -> usize {
        self.states.iter().map(|s| s.edges.len()).sum()
    }

    pub fn accepting_count(&self) -> usize {
        self.states.iter().filter(|s| s.accepting).count()
    }

    /// The valuation of a set of true atoms given by name (unknown names ignored).
    pub fn valuation<'a>(&self, true_atoms: impl IntoIterator<Item = &'a str>) -> u64 {
        let mut v = 0;
        for a in true_atoms {
            if let Some(i) = self.atoms.iter().position(|x| x == a) {
                v |= 1 << i;
            }
        }
        v
    }

    /// Whether the automaton accepts the lasso word `prefix · cycle^ω` (letters are valuations).
    pub fn accepts_lasso(&self, prefix: &[u64], cycle: &[u64]) -> bool {
        assert!(!cycle.is_empty(), "a lasso needs a non-empty cycle");
        let n = prefix.len() + cycle.len();
        let letter = |i: usize| {
            if i < prefix.len() {
                prefix[i]
            } else {
                cycle[i - prefix.len()]
            }
        };
        let succ = |i: usize| if i + 1 < n { i + 1 } else { prefix.len() };
        // Product nodes (state, position), explored from (initial, 0).
        let index = |q: usize, i: usize| q * n + i;
        let mut reached = vec![false; self.states.len() * n];
        let mut stack = vec![(self.initial, 0usize)];
        let mut nodes = Vec::new();
        while let Some((q, i)) = stack.pop() {
            if std::mem::replace(&mut reached[index(q, i)], true) {
                continue;
            }
            nodes.push((q, i));
            for e in &self.states[q].edges {
                if e.label.holds(letter(i)) {
                    stack.push((e.target, succ(i)));
                }
            }
        }
        // Accepting iff some reachable accepting node lies on a cycle of the product.
        nodes.iter().any(|&(q, i)| {
            self.states[q].accepting && i >= prefix.len() && {
                let mut seen = vec![false; self.states.len() * n];
                let mut stack: Vec<(usize, usize)> = self.states[q]
                    .edges
                    .iter()
                    .filter(|e| e.label.holds(letter(i)))
                    .map(|e| (e.target, succ(i)))
                    .collect();
                let mut found = false;
                while let Some((r, j)) = stack.pop() {
                    if (r, j) == (q, i) {
                        found = true;
                        break;
                    }
                    if std::mem::replace(&mut seen[index(r, j)], true) {
                        continue;
                    }
                    for e in &self.states[r].edges {
                        if e.label.holds(letter(j)) {
                            stack.push((e.target, succ(j)));
                        }
                    }
                }
                found
            }
        })
    }

    /// True when the automaton accepts no word at all.
    pub fn is_empty(&self) -> bool {
        !self.useful_states()[self.initial]
    }

    /// States from which some accepting cycle is reachable (Tarjan's SCCs, via petgraph).
    fn useful_states(&self) -> Vec<bool> {
        let mut g =
            petgraph::graph::DiGraph::<(), ()>::with_capacity(self.states.len(), self.edge_count());
        let nodes: Vec<_> = (0..self.states.len()).map(|_| g.add_node(())).collect();
        for (q, s) in self.states.iter().enumerate() {
            for e in &s.edges {
                if !e.label.0.is_empty() {
                    g.add_edge(nodes[q], nodes[e.target], ());
                }
            }
        }
        let mut useful = vec![false; self.states.len()];
        // Tarjan returns SCCs in reverse topological order: successors before predecessors.
        for scc in petgraph::algo::tarjan_scc(&g) {
            let members: Vec<usize> = scc.iter().map(|n| n.index()).collect();
            let cyclic = members.len() > 1
                || self.states[members[0]]
                    .edges
                    .iter()
                    .any(|e| e.target == members[0] && !e.label.0.is_empty());
            let accepting_cycle = cyclic && members.iter().any(|&q| self.states[q].accepting);
            let reaches_useful = members.iter().any(|&q| {
                self.states[q]
                    .edges
                    .iter()
                    .any(|e| !e.label.0.is_empty() && useful[e.target])
            });
            if accepting_cycle || reaches_useful {
                for &q in &members {
                    useful[q] = true;
                }
            }
        }
        useful
    }

    /// Removes states that cannot reach an accepting cycle (and the edges into them), reduces by
    /// forward and backward simulation (letter-wise up to six propositions, over letter classes up to
    /// twelve, cube by cube past them), then merges states with the same acceptance and the same
    /// outgoing edges until nothing changes. Language-preserving.
    pub fn reduce(&mut self) {
        self.prune_useless();
        self.normalize_transient_acceptance();
        // Each reduction can enable the other: repeat while the automaton shrinks.
        for _ in 0..SIMULATION_ROUNDS {
            let before = self.states.len();
            if before > SIMULATION_LIMIT {
                break;
            }
            let settled = self.simulation_reduce();
            self.prune_useless();
            if self.states.len() >= before || settled && self.states.len() > CUBE_SIMULATION_LIMIT {
                break;
            }
        }
        // States with the same acceptance and the same edges are merged; a state on no cycle merges
        // with any state with its edges (a run visits it at most once, so its acceptance is irrelevant,
        // and it reaches no state that reaches it, so the merge closes no new cycle).
        loop {
            let transient = self.transient_states();
            let mut signature: HashMap<(bool, Vec<(usize, Label)>), usize> = HashMap::default();
            let mut rename: Vec<usize> = (0..self.states.len()).collect();
            let mut merged = false;
            let order = (0..self.states.len())
                .filter(|&q| !transient[q])
                .chain((0..self.states.len()).filter(|&q| transient[q]));
            for q in order {
                let s = &self.states[q];
                let mut edges: Vec<(usize, Label)> = s
                    .edges
                    .iter()
                    .map(|e| (e.target, e.label.clone()))
                    .collect();
                edges.sort();
                let key = (s.accepting, edges);
                let found = signature.get(&key).copied().or_else(|| {
                    transient[q]
                        .then(|| signature.get(&(!key.0, key.1.clone())).copied())
                        .flatten()
                });
                match found {
                    Some(r) => {
                        rename[q] = r;
                        merged = true;
                    }
                    None => {
                        signature.insert(key, q);
                    }
                }
            }
            if !merged {
                break;
            }
            self.rename(&rename);
        }
    }

    /// Whether some strongly connected component holds both accepting and rejecting states (only then
    /// do the marks on the edges leaving accepting states and on those entering them differ inside
    /// components).
    pub fn has_mixed_component(&self) -> bool {
        let index = super::components::component_index(self.states.len(), self.arcs());
        // Per component: (holds an accepting state, holds a rejecting one).
        let mut seen = vec![(false, false); self.states.len()];
        for (q, s) in self.states.iter().enumerate() {
            let c = &mut seen[index[q]];
            if s.accepting {
                c.0 = true;
            } else {
                c.1 = true;
            }
        }
        seen.iter()
            .any(|&(accepting, rejecting)| accepting && rejecting)
    }

    /// The states on no cycle (not in a strongly connected component with an internal edge).
    fn transient_states(&self) -> Vec<bool> {
        super::components::on_cycle(self.states.len(), self.arcs())
            .into_iter()
            .map(|cyclic| !cyclic)
            .collect()
    }

    /// Every edge as (source, target).
    fn arcs(&self) -> impl Iterator<Item = (usize, usize)> + Clone + '_ {
        self.states
            .iter()
            .enumerate()
            .flat_map(|(q, s)| s.edges.iter().map(move |e| (q, e.target)))
    }

    /// Marks accepting every state on no cycle: a run visits it at most once, so its acceptance is
    /// irrelevant, and uniform acceptance lets such states merge with others.
    fn normalize_transient_acceptance(&mut self) {
        for (q, transient) in self.transient_states().into_iter().enumerate() {
            if transient {
                self.states[q].accepting = true;
            }
        }
    }

    /// The direct simulation preorder: `sim[q][r]` when r simulates q — r is accepting if q is, and every
    /// letter of a move of q is on a move of r into a state simulating q's target (each cube of q's
    /// move covered by the cubes of those moves of r: letter-wise, exactly). Greatest fixpoint by
    /// refinement.
    pub fn direct_simulation(&self) -> Vec<Vec<bool>> {
        let n = self.states.len();
        let sim: Vec<Vec<bool>> = (0..n)
            .map(|q| {
                (0..n)
                    .map(|r| !self.states[q].accepting || self.states[r].accepting)
                    .collect()
            })
            .collect();
        self.direct_simulation_below(sim)
    }

    /// [`Self::direct_simulation`] refined from `sim` instead of the acceptance preorder (the result is
    /// the same when `sim` contains it and is contained in the acceptance preorder).
    fn direct_simulation_below(&self, mut sim: Vec<Vec<bool>>) -> Vec<Vec<bool>> {
        let n = self.states.len();
        loop {
            let mut changed = false;
            for q in 0..n {
                for r in 0..n {
                    if q == r || !sim[q][r] {
                        continue;
                    }
                    let matched = self.states[q].edges.iter().all(|e| {
                        let mut cover: Option<Vec<Cube>> = None;
                        e.label.0.iter().all(|c| {
                            let into = || {
                                self.states[r]
                                    .edges
                                    .iter()
                                    .filter(|f| sim[e.target][f.target])
                            };
                            // Usually one weaker cube suffices; the exact cover check otherwise.
                            into().any(|f| f.label.0.iter().any(|d| c.implies(*d)))
                                || c.covered_by(cover.get_or_insert_with(|| {
                                    into().flat_map(|f| f.label.0.iter().copied()).collect()
                                }))
                        })
                    });
                    if !matched {
                        sim[q][r] = false;
                        changed = true;
                    }
                }
            }
            if !changed {
                return sim;
            }
        }
    }

    /// Quotient by direct-simulation equivalence, then removal of "little brothers": a move into q is
    /// dropped when the same source has a move on a weaker-or-equal condition into a state simulating q
    /// (Somenzi and Bloem, CAV 2000). Both preserve the language.
    ///
    /// Returns whether the result is settled for another round that takes the cube-by-cube way:
    /// when this one took it too (no backward simulation), since neither the quotient by the greatest
    /// direct simulation nor the removal of letters it dominates changes that simulation, the next
    /// round would find the same relation, without equivalent states or more to remove.
    fn simulation_reduce(&mut self) -> bool {
        if self.atoms.len() <= letters::MAX_ATOMS {
            self.letter_simulation_reduce();
            return false;
        }
        // Exact with letter classes; cube by cube past their limits (the simulation exact too, the
        // little brothers only those whose whole cubes are dominated).
        let classes = (self.states.len() <= CUBE_SIMULATION_LIMIT)
            .then(|| {
                LetterClasses::of_labels(
                    self.atoms.len(),
                    self.states
                        .iter()
                        .flat_map(|s| s.edges.iter().map(|e| &e.label)),
                )
            })
            .flatten();
        let sim = match &classes {
            Some(classes) => self.class_simulation(classes.count, |l| classes.of_label(l), false),
            None => {
                // The simulation over sample letters contains the letter-wise one, which contains the
                // cube-wise one: refining from it skips most of the cube comparisons.
                let samples = sample_letters(&self.states);
                let over = self.class_simulation(
                    samples.len(),
                    |l| ClassSet::of_letters(samples.iter().map(|&v| l.holds(v))),
                    false,
                );
                // On large automata the cube comparisons are worth making only where they may merge
                // states: where the sample letters leave two states equivalent.
                let n = over.len();
                let candidates = (0..n).any(|q| (0..q).any(|r| over[q][r] && over[r][q]));
                if n > CUBE_SIMULATION_LIMIT && !candidates {
                    return true;
                }
                self.direct_simulation_below(over)
            }
        };
        let n = self.states.len();
        let mut class: Vec<usize> = (0..n).collect();
        for q in 0..n {
            if let Some(r) = (0..q).find(|&r| class[r] == r && sim[q][r] && sim[r][q]) {
                class[q] = r;
            }
        }
        for st in &mut self.states {
            let edges = std::mem::take(&mut st.edges);
            let mut kept: Vec<Edge> = Vec::with_capacity(edges.len());
            for (i, e) in edges.iter().enumerate() {
                let bigger = || {
                    edges.iter().enumerate().filter(|&(j, f)| {
                        j != i && class[f.target] != class[e.target] && sim[e.target][f.target]
                    })
                };
                let covered: Box<dyn Fn(Cube) -> bool> = match &classes {
                    Some(classes) => {
                        let cover =
                            bigger().fold(ClassSet::empty(classes.count), |mut s, (_, f)| {
                                s.union_with(&classes.of_label(&f.label));
                                s
                            });
                        Box::new(move |c| classes.of_cube(c).is_subset(&cover))
                    }
                    None => {
                        let cover: Vec<Cube> = bigger()
                            .flat_map(|(_, f)| f.label.0.iter().copied())
                            .collect();
                        Box::new(move |c| c.covered_by(&cover))
                    }
                };
                let cubes: Vec<Cube> = e.label.0.iter().copied().filter(|c| !covered(*c)).collect();
                if !cubes.is_empty() {
                    kept.push(Edge {
                        label: Label(cubes),
                        target: e.target,
                    });
                }
            }
            st.edges = kept;
        }
        self.rename(&class);
        // Backward simulation (exact with classes only, formed again from the renamed labels):
        // equivalent states merged with all their edges.
        if classes.is_none() {
            return true;
        }
        self.prune_useless();
        let Some(classes) = LetterClasses::of_labels(
            self.atoms.len(),
            self.states
                .iter()
                .flat_map(|s| s.edges.iter().map(|e| &e.label)),
        ) else {
            return false;
        };
        let sim = self.class_simulation(classes.count, |l| classes.of_label(l), true);
        let n = self.states.len();
        let mut class: Vec<usize> = (0..n).collect();
        for q in 0..n {
            if let Some(r) = (0..q).find(|&r| class[r] == r && sim[q][r] && sim[r][q]) {
                class[q] = r;
                let moved = std::mem::take(&mut self.states[q].edges);
                self.states[r].edges.extend(moved);
            }
        }
        if class.iter().enumerate().any(|(q, &c)| c != q) {
            self.rename(&class);
        }
        false
    }

    /// Direct (or, with `backward`, backward) simulation over letter classes, with a state's
    /// acceptance as a mark on its edges (on the edges into it).
    fn class_simulation(
        &self,
        count: usize,
        classes_of: impl Fn(&Label) -> ClassSet,
        backward: bool,
    ) -> Vec<Vec<bool>> {
        let n = self.states.len();
        let sets: Vec<Vec<ClassSet>> = self
            .states
            .iter()
            .map(|s| s.edges.iter().map(|e| classes_of(&e.label)).collect())
            .collect();
        let mut moves = Vec::new();
        for (q, s) in self.states.iter().enumerate() {
            for (e, set) in s.edges.iter().zip(&sets[q]) {
                moves.push(if backward {
                    (e.target, set, q)
                } else {
                    (q, set, e.target)
                });
            }
        }
        let table = ClassTable::new(n, count, &moves);
        // Forwards, an accepting state's edges carry the mark; backwards, the edges into it (and a
        // state entered by no edge needs no match but the initial condition).
        let mut entered = vec![false; n];
        for s in &self.states {
            for e in &s.edges {
                entered[e.target] = true;
            }
        }
        let accepting = |q: usize| self.states[q].accepting;
        let sim: Vec<Vec<bool>> = (0..n)
            .map(|q| {
                (0..n)
                    .map(|r| {
                        if backward {
                            (q != self.initial || r == self.initial)
                                && (!entered[q] || !accepting(q) || accepting(r))
                        } else {
                            !accepting(q) || accepting(r)
                        }
                    })
                    .collect()
            })
            .collect();
        class_fixpoint(&table, sim)
    }

    /// [`Self::simulation_reduce`] with exact, letter-wise simulation (few propositions): a state's
    /// acceptance is a mark on each of its edges.
    fn letter_simulation_reduce(&mut self) {
        let atoms = self.atoms.len();
        let mut edges = self.letter_edges(|q, _| u64::from(self.states[q].accepting));
        // Letter sets that stay as they were keep their labels when those are single cubes (the
        // degeneralization's labels are unions of the generalized automaton's, worth rewriting).
        let mut labels: HashMap<letters::Letters, Label> = HashMap::default();
        for (out, st) in edges.iter().zip(&self.states) {
            for (e, original) in out.iter().zip(&st.edges) {
                if original.label.0.len() == 1 {
                    labels
                        .entry(e.letters)
                        .or_insert_with(|| original.label.clone());
                }
            }
        }
        let (class, _) = simulation_quotient(&mut edges);
        self.write_letter_edges(edges, &mut labels, atoms);
        self.rename(&class);
        self.prune_useless();
        // Backward simulation, with a state's acceptance as a mark on the edges into it.
        {
            let mut edges = self.letter_edges(|_, target| u64::from(self.states[target].accepting));
            let class = backward_quotient(&mut edges, self.initial);
            if class.iter().enumerate().any(|(q, &c)| c != q) {
                for out in &mut edges {
                    for e in out.iter_mut() {
                        e.marks = 0;
                    }
                }
                self.write_letter_edges(edges, &mut labels, atoms);
                self.rename(&class);
            }
        }
    }

    /// The edges as letter sets, with the marks `marks(source, target)`.
    fn letter_edges(&self, marks: impl Fn(usize, usize) -> u64) -> Vec<Vec<LetterEdge>> {
        let atoms = self.atoms.len();
        self.states
            .iter()
            .enumerate()
            .map(|(q, s)| {
                s.edges
                    .iter()
                    .map(|e| LetterEdge {
                        target: e.target,
                        letters: letters::of_label(&e.label, atoms),
                        marks: marks(q, e.target),
                    })
                    .collect()
            })
            .collect()
    }

    /// Replaces every state's edges by `edges` (letter sets back to labels, memoized in `labels`).
    fn write_letter_edges(
        &mut self,
        edges: Vec<Vec<LetterEdge>>,
        labels: &mut HashMap<letters::Letters, Label>,
        atoms: usize,
    ) {
        for (st, out) in self.states.iter_mut().zip(edges) {
            st.edges = out
                .into_iter()
                .map(|e| Edge {
                    label: labels
                        .entry(e.letters)
                        .or_insert_with(|| letters::to_label(e.letters, atoms))
                        .clone(),
                    target: e.target,
                })
                .collect();
        }
    }

    fn prune_useless(&mut self) {
        let useful = self.useful_states();
        if !useful[self.initial] {
            *self = BuchiAutomaton::empty(self.atoms.clone());
            return;
        }
        let rename: Vec<usize> = (0..self.states.len())
            .map(|q| if useful[q] { q } else { usize::MAX })
            .collect();
        self.rename(&rename);
    }

    /// Keeps the states mapped to themselves, redirects edges through `rename` (`usize::MAX` drops),
    /// merges parallel edges and renumbers states in order of discovery from the initial state.
    fn rename(&mut self, rename: &[usize]) {
        let mut order: Vec<usize> = Vec::new();
        let mut new_index = vec![usize::MAX; self.states.len()];
        let root = rename[self.initial];
        let mut stack = vec![root];
        new_index[root] = 0;
        order.push(root);
        while let Some(q) = stack.pop() {
            for e in &self.states[q].edges {
                let t = rename[e.target];
                if t != usize::MAX && new_index[t] == usize::MAX {
                    new_index[t] = order.len();
                    order.push(t);
                    stack.push(t);
                }
            }
        }
        let mut old = std::mem::take(&mut self.states);
        let states = order
            .iter()
            .map(|&q| {
                let st = std::mem::take(&mut old[q]);
                let mut edges: Vec<Edge> = st
                    .edges
                    .into_iter()
                    .filter_map(|mut e| {
                        let t = rename[e.target];
                        (t != usize::MAX).then(|| {
                            e.target = new_index[t];
                            e
                        })
                    })
                    .collect();
                edges.sort_by_key(|e| e.target);
                let mut merged: Vec<Edge> = Vec::with_capacity(edges.len());
                for e in edges {
                    match merged.last_mut() {
                        Some(last) if last.target == e.target => last.label.0.extend(e.label.0),
                        _ => merged.push(e),
                    }
                }
                for e in &mut merged {
                    e.label.absorb();
                }
                State {
                    accepting: st.accepting,
                    edges: merged,
                }
            })
            .collect();
        self.states = states;
        self.initial = 0;
    }

    /// The automaton of the empty language: one rejecting state without edges.
    pub fn empty(atoms: Vec<String>) -> Self {
        Self {
            atoms,
            states: vec![State::default()],
            initial: 0,
        }
    }

    /// Graphviz DOT, for people.
    pub fn to_dot(&self) -> String {
        let mut s = String::from(
            "digraph buchi {\n  rankdir=LR;\n  node [shape=circle];\n  init [shape=point];\n",
        );
        s.push_str(&format!("  init -> {};\n", self.initial));
        for (q, st) in self.states.iter().enumerate() {
            let shape = if st.accepting {
                "doublecircle"
            } else {
                "circle"
            };
            s.push_str(&format!("  {q} [shape={shape}];\n"));
            for e in &st.edges {
                s.push_str(&format!(
                    "  {q} -> {} [label=\"{}\"];\n",
                    e.target,
                    self.label_text(&e.label)
                ));
            }
        }
        s.push_str("}\n");
        s
    }

    /// A label with proposition names, e.g. `r4 & !grasp | r0`.
    pub fn label_text(&self, label: &Label) -> String {
        if label.0.is_empty() {
            return "false".into();
        }
        label
            .0
            .iter()
            .map(|c| {
                if *c == Cube::TRUE {
                    return "true".to_string();
                }
                (0..self.atoms.len())
                    .filter_map(|i| {
                        if c.pos >> i & 1 == 1 {
                            Some(self.atoms[i].clone())
                        } else if c.neg >> i & 1 == 1 {
                            Some(format!("!{}", self.atoms[i]))
                        } else {
                            None
                        }
                    })
                    .collect::<Vec<_>>()
                    .join(" & ")
            })
            .collect::<Vec<_>>()
            .join(" | ")
    }
}

#[cfg(test)]
mod tests {
    use super::{BuchiAutomaton, Cube, Edge, Label, State};

    #[test]
    fn a_state_on_no_cycle_merges_with_a_state_with_its_edges_whatever_its_acceptance() {
        let (a, b) = (Cube::literal(0, true), Cube::literal(1, true));
        let edge = |cube: Cube, target: usize| Edge {
            label: Label(vec![cube]),
            target,
        };
        let state = |accepting: bool, edges: Vec<Edge>| State { accepting, edges };
        // 0 → 1 on anything; 1 (accepting, on no cycle) and 2 (rejecting, looping on a) both go to 2
        // on a and to the accepting sink 3 on b. No simulation relates 1 and 2 (the marks differ).
        let mut ba = BuchiAutomaton {
            atoms: vec!["a".into(), "b".into()],
            states: vec![
                state(false, vec![edge(Cube::TRUE, 1)]),
                state(true, vec![edge(a, 2), edge(b, 3)]),
                state(false, vec![edge(a, 2), edge(b, 3)]),
                state(true, vec![edge(Cube::TRUE, 3)]),
            ],
            initial: 0,
        };
        let words: [(&[u64], &[u64], bool); 4] = [
            (&[0, 0b10], &[0], true),
            (&[0, 0b01, 0b01, 0b10], &[0], true),
            (&[0], &[0b01], false),
            (&[0, 0], &[0b10], false),
        ];
        for (prefix, cycle, accepted) in words {
            assert_eq!(
                ba.accepts_lasso(prefix, cycle),
                accepted,
                "{prefix:?} {cycle:?}"
            );
        }
        ba.reduce();
        assert_eq!(ba.states.len(), 3, "{ba:?}");
        for (prefix, cycle, accepted) in words {
            assert_eq!(
                ba.accepts_lasso(prefix, cycle),
                accepted,
                "{prefix:?} {cycle:?}"
            );
        }
    }

    #[test]
    fn cube_cover_agrees_with_enumerating_the_valuations() {
        let atoms = 8;
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut random_cube = |literals: u64| {
            let (mask, sign) = (next() & next() & literals, next());
            Cube {
                pos: mask & sign,
                neg: mask & !sign,
            }
        };
        let (mut covered, mut not_covered) = (0, 0);
        for _ in 0..2000 {
            let c = random_cube(0xFF);
            let count = random_cube(0xFF).pos % 6;
            let cubes: Vec<Cube> = (0..count).map(|_| random_cube(0xFF)).collect();
            let truth = (0..1u64 << atoms)
                .filter(|v| c.holds(*v))
                .all(|v| cubes.iter().any(|d| d.holds(v)));
            assert_eq!(c.covered_by(&cubes), truth, "{c:?} by {cubes:?}");
            if truth {
                covered += 1;
            } else {
                not_covered += 1;
            }
        }
        assert!(
            covered > 100 && not_covered > 100,
            "{covered} / {not_covered}"
        );
    }
}
