//! The generalized Büchi automaton of the VWAA (Gastin & Oddoux 2001, §3): built on the fly, emptiness,
//! simulation-based reduction, acceptance marks simplified, and degeneralized into a Büchi automaton.

use super::*;

/// A TGBA transition: condition, target set, and the obligations it fulfils (bit i = obligation i).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct TEdge {
    pub(super) cube: Cube,
    pub(super) target: usize,
    pub(super) marks: u64,
}

pub(super) struct Tgba {
    /// Transitions per state; index 0 is a virtual initial state used when there are several initial sets.
    pub(super) edges: Vec<Vec<TEdge>>,
    pub(super) initial: usize,
    pub(super) obligations: usize,
}

impl Tgba {
    /// The automaton of the sets reachable from `initial`; `None` when it would have more than
    /// `limit` states.
    pub(super) fn build(vwaa: &mut Vwaa, initial: Vec<StateSet>, limit: usize) -> Option<Tgba> {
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
    pub(super) fn nonempty(&self) -> bool {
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
    pub(super) fn reduce(&mut self, atoms: usize, backward: bool) {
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
    pub(super) fn one_mark_round(
        ba: &BuchiAutomaton,
        atoms: &[String],
        entering: bool,
    ) -> BuchiAutomaton {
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
    pub(super) fn of_buchi(ba: &BuchiAutomaton, entering: bool) -> Tgba {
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
    pub(super) fn by_source_marks(&self, atoms: Vec<String>) -> Option<BuchiAutomaton> {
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

    pub(super) fn full_marks(&self) -> u64 {
        if self.obligations == 64 {
            u64::MAX
        } else {
            (1u64 << self.obligations) - 1
        }
    }

    /// Strongly connected component of every TGBA state (Tarjan, via petgraph).
    pub(super) fn scc_index(&self) -> Vec<usize> {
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
    pub(super) fn degeneralize(&self, atoms: Vec<String>, order: &[usize]) -> BuchiAutomaton {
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
pub(super) fn edges_by_target(moves: impl IntoIterator<Item = (usize, Cube)>) -> Vec<Edge> {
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
pub(super) const TGBA_SIMULATION_LIMIT: usize = 200;

/// Strongly connected component of every state of a letter-edge automaton.
pub(super) fn scc_of(edges: &[Vec<LetterEdge>]) -> Vec<usize> {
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
pub(super) fn useful_states(edges: &[Vec<LetterEdge>], scc: &[usize], full: u64) -> Vec<bool> {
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
pub(super) fn simplify_marks(edges: &mut [Vec<LetterEdge>], scc: &[usize], full: u64) {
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
pub(super) const FULL_PRUNE_LIMIT: usize = 512;

/// [`prune_marked`] past [`FULL_PRUNE_LIMIT`] transitions: absorption inside each group of one target
/// set and marks, and between groups only for a repeated cube.
pub(super) fn prune_grouped(v: Vec<(Cube, StateSet, u64)>) -> Vec<(Cube, StateSet, u64)> {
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
pub(super) fn prune_marked(mut v: Vec<(Cube, StateSet, u64)>) -> Vec<(Cube, StateSet, u64)> {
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
