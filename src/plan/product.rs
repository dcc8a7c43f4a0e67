//! Product of a transition system with a Büchi automaton, built on the fly, and the optimal accepting
//! lasso: a prefix to an accepting product state p, then a cycle through p repeated forever, minimizing
//! cost(prefix) + β·cost(cycle) (β = `suffix_weight`, as in P_MAS_TG).
//!
//! Optimality with less than the naive quadratic work: one multi-source Dijkstra gives the prefix cost of
//! every reachable product state; accepting states are tried in order of prefix cost, only those whose
//! automaton state lies on a cycle of the automaton, in order of a lower bound on their lasso cost
//! (prefix cost + β × a cycle lower bound from the propositions every automaton cycle through the state
//! must see), stopping when that bound reaches the best lasso found; each cycle search from p is an A*
//! towards p (straight-line heuristic) cut off at (best − prefix(p)) / β. Any lasso skipped this way costs at least the best one found, so the
//! result is optimal; ties break on the smaller state id, so it is deterministic.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use rustc_hash::FxHashMap;

use crate::ltl::BuchiAutomaton;
use crate::world::fts::Fts;

/// Per-state search data: best cost, parent, and the search generation that wrote it and settled it.
#[derive(Debug, Clone, Copy)]
struct Slot {
    cost: f64,
    parent: StateId,
    seen: u32,
    settled: u32,
}

const EMPTY: Slot = Slot {
    cost: f64::INFINITY,
    parent: StateId::MAX,
    seen: 0,
    settled: 0,
};

/// Search tables reused across searches: dense over all product states when that fits in
/// [`DENSE_LIMIT`] slots (24 bytes each, no hashing, cleared in O(1) by bumping the generation), else a
/// hash map of the states actually reached.
struct Table {
    dense: Vec<Slot>,
    sparse: FxHashMap<StateId, Slot>,
    generation: u32,
    touched: usize,
}

/// Largest product (|states| × |Q|) searched with dense tables.
const DENSE_LIMIT: u64 = 1 << 22;

impl Table {
    fn new(product_size: u64) -> Self {
        Self {
            dense: if product_size <= DENSE_LIMIT {
                vec![EMPTY; product_size as usize]
            } else {
                Vec::new()
            },
            sparse: FxHashMap::default(),
            generation: 0,
            touched: 0,
        }
    }

    /// Starts a new search: forgets everything written before.
    fn reset(&mut self) {
        self.generation += 1;
        self.sparse.clear();
        self.touched = 0;
    }

    fn slot(&self, s: StateId) -> Slot {
        let slot = if self.dense.is_empty() {
            self.sparse.get(&s).copied().unwrap_or(EMPTY)
        } else {
            self.dense[s as usize]
        };
        if slot.seen == self.generation {
            slot
        } else {
            EMPTY
        }
    }

    fn slot_mut(&mut self, s: StateId) -> &mut Slot {
        let g = self.generation;
        let slot = if self.dense.is_empty() {
            self.sparse.entry(s).or_insert(EMPTY)
        } else {
            &mut self.dense[s as usize]
        };
        if slot.seen != g {
            *slot = Slot { seen: g, ..EMPTY };
            self.touched += 1;
        }
        slot
    }

    fn cost(&self, s: StateId) -> f64 {
        self.slot(s).cost
    }

    /// Records `cost` via `parent` if it improves on the known cost.
    fn relax(&mut self, s: StateId, cost: f64, parent: StateId) -> bool {
        let slot = self.slot_mut(s);
        if cost < slot.cost {
            slot.cost = cost;
            slot.parent = parent;
            true
        } else {
            false
        }
    }

    /// Marks `s` settled; false if it already was.
    fn settle(&mut self, s: StateId) -> bool {
        let g = self.generation;
        let slot = self.slot_mut(s);
        if slot.settled == g {
            return false;
        }
        slot.settled = g;
        true
    }

    /// The path ending at `end`, following parents back to a source.
    fn path_to(&self, end: StateId) -> Vec<StateId> {
        let mut path = vec![end];
        let mut cur = end;
        loop {
            let p = self.slot(cur).parent;
            if p == StateId::MAX {
                break;
            }
            path.push(p);
            cur = p;
        }
        path.reverse();
        path
    }
}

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

impl PlanOutcome {
    /// Why no plan was found, for people (None when one was).
    pub fn failure(&self, agent: &str) -> Option<String> {
        match self {
            PlanOutcome::Found(_) => None,
            PlanOutcome::Unsatisfiable => Some("the task is unsatisfiable".to_string()),
            PlanOutcome::Unreachable { region } => Some(format!(
                "region {region} is unreachable from {agent}'s start: enclosed by obstacles"
            )),
            PlanOutcome::StartBlocked => Some(format!("{agent}'s start is not in free space")),
            PlanOutcome::NoAcceptingRun => {
                Some("no run in this world satisfies the task".to_string())
            }
        }
    }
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

    /// Number of product states (|nodes| × |Q|).
    pub fn size(&self) -> u64 {
        self.fts.len() as u64 * self.q
    }

    /// A* from `sources` (each at its given cost) towards `target`, cut off where cost + heuristic
    /// exceeds `bound`, in the cleared `table`. The heuristic is the straight-line distance to the
    /// target's position, a lower bound on the remaining cost because every transition costs at least
    /// the distance between the leaf centres it joins. Returns the target's cost if reached.
    fn search(
        &self,
        table: &mut Table,
        sources: &[(StateId, f64)],
        target: StateId,
        bound: f64,
    ) -> Option<f64> {
        table.reset();
        let goal = self.fts.positions[self.split(target).node];
        let h = |s: StateId| (self.fts.positions[self.split(s).node] - goal).norm();
        let mut heap = BinaryHeap::new();
        for &(s, c) in sources {
            if c + h(s) <= bound && table.relax(s, c, StateId::MAX) {
                heap.push(Entry(c + h(s), s));
            }
        }
        let mut succ = Vec::new();
        while let Some(Entry(f, s)) = heap.pop() {
            if f > bound {
                break;
            }
            if !table.settle(s) {
                continue;
            }
            let d = table.cost(s);
            if s == target {
                return Some(d);
            }
            self.successors(s, &mut succ);
            for &(t, w) in &succ {
                let nd = d + w;
                let nf = nd + h(t);
                if nf <= bound && table.relax(t, nd, s) {
                    heap.push(Entry(nf, t));
                }
            }
        }
        None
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

/// A lower bound on the cost of any cycle through a product state, from the propositions every
/// automaton cycle through its Büchi state must see: if the automaton cannot cycle through q without
/// reading proposition a, a cycle through (n, q) goes from n to an a-node and back, costing at least
/// twice the transition-system distance from the a-nodes to n.
struct CycleLowerBound {
    /// For each Büchi state, the atoms (indices into `distance`) every cycle through it must see.
    required: Vec<Vec<usize>>,
    /// Per required atom, the distance from its nodes to every node (∞ where unreachable).
    distance: Vec<Vec<f64>>,
}

impl CycleLowerBound {
    fn new(fts: &Fts, automaton: &BuchiAutomaton) -> Self {
        let mut distance = Vec::new();
        let mut atom_slot: Vec<Option<usize>> = vec![None; automaton.atoms.len()];
        let mut required = vec![Vec::new(); automaton.states.len()];
        for (bit, atom) in automaton.atoms.iter().enumerate() {
            // Edges usable with the atom false.
            let mut g = petgraph::graph::DiGraph::<(), ()>::new();
            let nodes: Vec<_> = (0..automaton.states.len())
                .map(|_| g.add_node(()))
                .collect();
            for (q, st) in automaton.states.iter().enumerate() {
                for e in &st.edges {
                    if e.label.0.iter().any(|c| c.pos >> bit & 1 == 0) {
                        g.add_edge(nodes[q], nodes[e.target], ());
                    }
                }
            }
            let mut on_cycle = vec![false; automaton.states.len()];
            for comp in petgraph::algo::tarjan_scc(&g) {
                let q0 = comp[0].index();
                let looped = comp.len() > 1 || g.contains_edge(nodes[q0], nodes[q0]);
                for n in comp {
                    on_cycle[n.index()] = looped;
                }
            }
            for q in 0..automaton.states.len() {
                if automaton.states[q].accepting && !on_cycle[q] {
                    let slot = *atom_slot[bit].get_or_insert_with(|| {
                        distance.push(distances_from_label(fts, atom));
                        distance.len() - 1
                    });
                    required[q].push(slot);
                }
            }
        }
        Self { required, distance }
    }

    fn bound(&self, node: usize, buchi: usize) -> f64 {
        self.required[buchi]
            .iter()
            .map(|&a| 2.0 * self.distance[a][node])
            .fold(0.0, f64::max)
    }
}

/// Dijkstra over the transition system from every node labelled `prop`.
fn distances_from_label(fts: &Fts, prop: &str) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; fts.len()];
    let Some(p) = fts.props.iter().position(|x| x == prop) else {
        return dist;
    };
    let mut heap = BinaryHeap::new();
    for (n, label) in fts.labels.iter().enumerate() {
        if label.contains(&(p as u16)) {
            dist[n] = 0.0;
            heap.push(Entry(0.0, n as StateId));
        }
    }
    while let Some(Entry(d, n)) = heap.pop() {
        let n = n as usize;
        if d > dist[n] {
            continue;
        }
        for (t, w) in fts.successors(n) {
            if d + w < dist[t] {
                dist[t] = d + w;
                heap.push(Entry(d + w, t as StateId));
            }
        }
    }
    dist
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
    let cyclic = cyclic_states(automaton);
    let lower = CycleLowerBound::new(fts, automaton);
    // The prefix Dijkstra runs interleaved with the cycle searches: an accepting state settled at
    // prefix cost d becomes a candidate with lower bound d + β·(cycle lower bound); candidates are
    // evaluated in order of that bound once the prefix frontier has passed it, and the prefix search
    // stops when its frontier reaches the best lasso found (nothing beyond can be cheaper).
    let mut prefix = Table::new(product.size());
    prefix.reset();
    let cycle_table = std::cell::RefCell::new(Table::new(product.size()));
    let mut heap = BinaryHeap::new();
    for s in product.initial_states(start) {
        prefix.relax(s, 0.0, StateId::MAX);
        heap.push(Entry(0.0, s));
    }
    let mut candidates: BinaryHeap<Entry> = BinaryHeap::new();
    let mut explored = 0usize;
    let mut best: Option<(f64, f64, StateId, Vec<StateId>)> = None;
    let mut succ = Vec::new();
    let evaluate = |p: StateId,
                    d0: f64,
                    best: &mut Option<(f64, f64, StateId, Vec<StateId>)>,
                    explored: &mut usize| {
        let best_total = best.as_ref().map_or(f64::INFINITY, |b| b.0);
        let bound = if suffix_weight > 0.0 {
            (best_total - d0) / suffix_weight
        } else {
            f64::INFINITY
        };
        let mut first = Vec::new();
        product.successors(p, &mut first);
        if first.is_empty() {
            return;
        }
        let mut table = cycle_table.borrow_mut();
        let found = product.search(&mut table, &first, p, bound);
        *explored += table.touched;
        if let Some(c) = found {
            let total = d0 + suffix_weight * c;
            if total < best_total || (total == best_total && best.as_ref().is_some_and(|b| p < b.2))
            {
                *best = Some((total, c, p, table.path_to(p)));
            }
        }
    };
    loop {
        let frontier = heap.peek().map_or(f64::INFINITY, |e| e.0);
        // Candidates whose bound the frontier has passed, cheapest bound first.
        while let Some(Entry(lower_total, p)) = candidates.peek() {
            let (lower_total, p) = (*lower_total, *p);
            if lower_total > frontier {
                break;
            }
            candidates.pop();
            if lower_total < best.as_ref().map_or(f64::INFINITY, |b| b.0) {
                evaluate(p, prefix.cost(p), &mut best, &mut explored);
            }
        }
        if frontier == f64::INFINITY || frontier >= best.as_ref().map_or(f64::INFINITY, |b| b.0) {
            break;
        }
        let Some(Entry(d, s)) = heap.pop() else { break };
        if !prefix.settle(s) {
            continue;
        }
        if product.is_accepting(s) && cyclic[(s % product.q) as usize] {
            let step = product.split(s);
            candidates.push(Entry(
                d + suffix_weight * lower.bound(step.node, step.buchi),
                s,
            ));
        }
        product.successors(s, &mut succ);
        for &(t, w) in &succ {
            if prefix.relax(t, d + w, s) {
                heap.push(Entry(d + w, t));
            }
        }
    }
    explored += prefix.touched;
    let Some((total, cycle_cost, p, cycle)) = best else {
        return unreachable_reason(fts, start, automaton);
    };
    let prefix_path = prefix.path_to(p);
    let steps = |ids: &[StateId]| ids.iter().map(|&s| product.split(s)).collect::<Vec<_>>();
    PlanOutcome::Found(Plan {
        prefix: steps(&prefix_path),
        suffix: steps(&cycle),
        prefix_cost: prefix.cost(p),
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
