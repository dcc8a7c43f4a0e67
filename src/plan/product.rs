//! Product of a transition system with a Büchi automaton, built on the fly, and the optimal accepting
//! lasso: a prefix to an accepting product state p, then a cycle through p repeated forever, minimizing
//! cost(prefix) + β·cost(cycle) (β = `suffix_weight`, as in P_MAS_TG).
//!
//! Optimality with less than the naive quadratic work: one multi-source Dijkstra gives the prefix cost of
//! every reachable product state; accepting states are tried in order of prefix cost, only those whose
//! automaton state lies on a cycle of the automaton, and each cycle search from p is an A* towards p
//! (straight-line heuristic) cut off at (best − prefix(p)) / β. Any lasso skipped this way costs at least the best one found, so the result
//! is optimal; ties break on the smaller state id, so it is deterministic.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use rustc_hash::FxHashMap;

use crate::ltl::BuchiAutomaton;
use crate::world::fts::Fts;

/// A product state: transition-system node and automaton state, packed as `node * |Q| + q`.
pub type StateId = u64;

/// One step of a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// Transition-system node.
    pub node: usize,
    /// Büchi state after reading the node's label.
    pub buchi: usize,
}

/// An optimal lasso: `prefix` ends at the accepting state that `suffix` (ending there too) cycles through.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub prefix: Vec<Step>,
    pub suffix: Vec<Step>,
    pub prefix_cost: f64,
    pub suffix_cost: f64,
    /// prefix_cost + β · suffix_cost.
    pub total_cost: f64,
    /// Product states reached by the searches.
    pub product_states: usize,
}

/// What planning found.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanOutcome {
    Found(Plan),
    /// No word satisfies the task at all.
    Unsatisfiable,
    /// A region the task mentions cannot be reached from the start.
    Unreachable {
        region: String,
    },
    /// The start is not in free space.
    StartBlocked,
    /// Every region is reachable, but no run of this world satisfies the task.
    NoAcceptingRun,
}

/// The product, explored on demand.
pub struct Product<'a> {
    pub fts: &'a Fts,
    pub automaton: &'a BuchiAutomaton,
    /// Valuation (bit per automaton atom) of every transition-system node.
    valuation: Vec<u64>,
    q: u64,
}

#[derive(PartialEq)]
struct Entry(f64, StateId);

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .0
            .total_cmp(&self.0)
            .then_with(|| other.1.cmp(&self.1))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl<'a> Product<'a> {
    pub fn new(fts: &'a Fts, automaton: &'a BuchiAutomaton) -> Self {
        let bit_of_prop: Vec<Option<usize>> = fts
            .props
            .iter()
            .map(|p| automaton.atoms.iter().position(|a| a == p))
            .collect();
        let valuation = fts
            .labels
            .iter()
            .map(|l| {
                l.iter()
                    .filter_map(|&p| bit_of_prop[p as usize])
                    .fold(0u64, |v, b| v | 1 << b)
            })
            .collect();
        Self {
            fts,
            automaton,
            valuation,
            q: automaton.states.len() as u64,
        }
    }

    pub fn id(&self, node: usize, buchi: usize) -> StateId {
        node as u64 * self.q + buchi as u64
    }

    pub fn split(&self, s: StateId) -> Step {
        Step {
            node: (s / self.q) as usize,
            buchi: (s % self.q) as usize,
        }
    }

    pub fn is_accepting(&self, s: StateId) -> bool {
        self.automaton.states[(s % self.q) as usize].accepting
    }

    /// Initial product states: the start node with every automaton state reached by reading its label.
    pub fn initial_states(&self, start: usize) -> Vec<StateId> {
        let v = self.valuation[start];
        let mut out: Vec<StateId> = self.automaton.states[self.automaton.initial]
            .edges
            .iter()
            .filter(|e| e.label.holds(v))
            .map(|e| self.id(start, e.target))
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Successors with costs: a transition-system move, reading the target's label.
    pub fn successors(&self, s: StateId, out: &mut Vec<(StateId, f64)>) {
        out.clear();
        let Step { node, buchi } = self.split(s);
        for (t, w) in self.fts.successors(node) {
            let v = self.valuation[t];
            for e in &self.automaton.states[buchi].edges {
                if e.label.holds(v) {
                    out.push((self.id(t, e.target), w));
                }
            }
        }
    }

    /// A* from `sources` (each at its given cost) towards `target` — or plain Dijkstra over everything
    /// reachable when there is none — cut off where cost + heuristic exceeds `bound`. The heuristic is the
    /// straight-line distance to the target's position, a lower bound on the remaining cost because
    /// every transition costs at least the distance between the leaf centres it joins. Returns the
    /// best-known cost and parent of every reached state, and the target's cost if reached.
    fn search(
        &self,
        sources: &[(StateId, f64)],
        target: Option<StateId>,
        bound: f64,
    ) -> (FxHashMap<StateId, (f64, StateId)>, Option<f64>) {
        let goal = target.map(|t| self.fts.positions[self.split(t).node]);
        let h =
            |s: StateId| goal.map_or(0.0, |g| (self.fts.positions[self.split(s).node] - g).norm());
        let mut best: FxHashMap<StateId, (f64, StateId)> = FxHashMap::default();
        let mut heap = BinaryHeap::new();
        for &(s, c) in sources {
            if c + h(s) <= bound && best.get(&s).is_none_or(|(d, _)| c < *d) {
                best.insert(s, (c, StateId::MAX));
                heap.push(Entry(c + h(s), s));
            }
        }
        let mut settled: rustc_hash::FxHashSet<StateId> = rustc_hash::FxHashSet::default();
        let mut succ = Vec::new();
        while let Some(Entry(f, s)) = heap.pop() {
            if f > bound {
                break;
            }
            if !settled.insert(s) {
                continue;
            }
            let d = best[&s].0;
            if Some(s) == target {
                return (best, Some(d));
            }
            self.successors(s, &mut succ);
            for &(t, w) in &succ {
                let nd = d + w;
                let nf = nd + h(t);
                if nf <= bound && best.get(&t).is_none_or(|(old, _)| nd < *old) {
                    best.insert(t, (nd, s));
                    heap.push(Entry(nf, t));
                }
            }
        }
        (best, None)
    }
}

/// Automaton states on some cycle of the automaton (only they can be visited infinitely often).
fn cyclic_states(a: &BuchiAutomaton) -> Vec<bool> {
    let mut g = petgraph::graph::DiGraph::<(), ()>::new();
    let nodes: Vec<_> = (0..a.states.len()).map(|_| g.add_node(())).collect();
    for (q, s) in a.states.iter().enumerate() {
        for e in &s.edges {
            g.add_edge(nodes[q], nodes[e.target], ());
        }
    }
    let mut cyclic = vec![false; a.states.len()];
    for comp in petgraph::algo::tarjan_scc(&g) {
        let single_loop = comp.len() == 1
            && a.states[comp[0].index()]
                .edges
                .iter()
                .any(|e| e.target == comp[0].index());
        if comp.len() > 1 || single_loop {
            for n in comp {
                cyclic[n.index()] = true;
            }
        }
    }
    cyclic
}

/// The path ending at `end`, following parents back to a source.
fn path_to(parents: &FxHashMap<StateId, (f64, StateId)>, end: StateId) -> Vec<StateId> {
    let mut path = vec![end];
    let mut cur = end;
    while let Some(&(_, p)) = parents.get(&cur) {
        if p == StateId::MAX {
            break;
        }
        path.push(p);
        cur = p;
    }
    path.reverse();
    path
}

/// The optimal accepting lasso of `automaton` over `fts` from node `start`.
pub fn plan(
    fts: &Fts,
    start: usize,
    automaton: &BuchiAutomaton,
    suffix_weight: f64,
) -> PlanOutcome {
    if automaton.is_empty() {
        return PlanOutcome::Unsatisfiable;
    }
    let product = Product::new(fts, automaton);
    let initial: Vec<(StateId, f64)> = product
        .initial_states(start)
        .into_iter()
        .map(|s| (s, 0.0))
        .collect();
    let (prefix, _) = product.search(&initial, None, f64::INFINITY);
    let cyclic = cyclic_states(automaton);
    let mut candidates: Vec<(f64, StateId)> = prefix
        .iter()
        .filter(|(s, _)| product.is_accepting(**s) && cyclic[(**s % product.q) as usize])
        .map(|(s, (d, _))| (*d, *s))
        .collect();
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut explored = prefix.len();
    let mut best: Option<(f64, f64, StateId, Vec<StateId>)> = None;
    let mut succ = Vec::new();
    for (d0, p) in candidates {
        let best_total = best.as_ref().map_or(f64::INFINITY, |b| b.0);
        if d0 >= best_total {
            break;
        }
        let bound = if suffix_weight > 0.0 {
            (best_total - d0) / suffix_weight
        } else {
            f64::INFINITY
        };
        product.successors(p, &mut succ);
        let sources: Vec<(StateId, f64)> = succ.clone();
        if sources.is_empty() {
            continue;
        }
        let (cycle_parents, found) = product.search(&sources, Some(p), bound);
        explored += cycle_parents.len();
        if let Some(c) = found {
            let total = d0 + suffix_weight * c;
            if total < best_total {
                let cycle = path_to(&cycle_parents, p);
                best = Some((total, c, p, cycle));
            }
        }
    }
    let Some((total, cycle_cost, p, cycle)) = best else {
        return unreachable_reason(fts, start, automaton);
    };
    let prefix_path = path_to(&prefix, p);
    let steps = |ids: &[StateId]| ids.iter().map(|&s| product.split(s)).collect::<Vec<_>>();
    PlanOutcome::Found(Plan {
        prefix: steps(&prefix_path),
        suffix: steps(&cycle),
        prefix_cost: prefix[&p].0,
        suffix_cost: cycle_cost,
        total_cost: total,
        product_states: explored,
    })
}

/// Why no lasso exists: a region the task needs cannot be reached, or the world allows no run.
fn unreachable_reason(fts: &Fts, start: usize, automaton: &BuchiAutomaton) -> PlanOutcome {
    let mut seen = vec![false; fts.len()];
    let mut stack = vec![start];
    seen[start] = true;
    while let Some(n) = stack.pop() {
        for (t, _) in fts.successors(n) {
            if !seen[t] {
                seen[t] = true;
                stack.push(t);
            }
        }
    }
    for atom in &automaton.atoms {
        let Some(p) = fts.props.iter().position(|x| x == atom) else {
            continue;
        };
        let anywhere = fts.labels.iter().any(|l| l.contains(&(p as u16)));
        let reachable = fts
            .labels
            .iter()
            .zip(&seen)
            .any(|(l, s)| *s && l.contains(&(p as u16)));
        if anywhere && !reachable {
            return PlanOutcome::Unreachable {
                region: atom.clone(),
            };
        }
    }
    PlanOutcome::NoAcceptingRun
}
