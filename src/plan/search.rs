//! The optimal accepting lasso of a product: a prefix to an accepting product state p, then a cycle
//! through p repeated forever, minimizing cost(prefix) + β·cost(cycle) (β = `suffix_weight`, as in
//! P_MAS_TG).
//!
//! Exactly optimal with far less than the naive work (a Dijkstra from every accepting state). One
//! Dijkstra gives prefix costs; each accepting state it settles becomes a candidate with the lower bound
//! prefix + β × (a bound on any cycle through it: the cheapest tour of the regions every automaton cycle
//! through its state must visit, and the cheapest edges in and out — an action's duration among them).
//! Candidates are evaluated in order of that bound once nothing the prefix search has yet to settle could
//! bound lower, and the search stops when nothing left can beat the best lasso found. Each evaluation is
//! an A* back to the candidate, guided by the same bounds and cut off at (best − prefix) / β. Any lasso
//! skipped costs at least the best one found, so the result is optimal; ties go to the first candidate
//! evaluated, so it is deterministic.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use rustc_hash::FxHashMap;

use super::bounds::{Bounds, cyclic_accepting};
use super::frontier::Frontier;
use super::product::{Product, StateId, Step};
use crate::ltl::BuchiAutomaton;
use crate::world::fts::Fts;

/// A heap entry: smallest cost first, then smallest state id (deterministic ties).
#[derive(PartialEq)]
pub(super) struct Entry(pub f64, pub StateId);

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

/// An A* heap entry: smallest estimate f = g + h first, then smallest state id; g tells a stale entry
/// (its state was reached more cheaply since) from a live one.
struct Estimate {
    f: f64,
    g: f64,
    state: StateId,
}

impl PartialEq for Estimate {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Estimate {}

impl Ord for Estimate {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| other.state.cmp(&self.state))
            .then_with(|| other.g.total_cmp(&self.g))
    }
}

impl PartialOrd for Estimate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The cheapest cycle through `p`: A* from p's successors back to p, in the cleared `table`, cut off
/// where cost + heuristic exceeds `bound`. The heuristic ([`Bounds::remaining`]) is admissible but not
/// always consistent (it changes with the automaton state), so a state reached more cheaply after its
/// expansion is expanded again; the first time p leaves the heap its cost is optimal.
fn cheapest_cycle(
    product: &Product,
    bounds: &Bounds,
    table: &mut Table,
    p: StateId,
    bound: f64,
) -> Option<f64> {
    table.reset();
    let target = product.split(p);
    let h = |s: StateId| {
        if s == p {
            return 0.0;
        }
        let Step { node, buchi } = product.split(s);
        bounds.remaining(product.fts, node, buchi, target.node, target.buchi)
    };
    let mut heap = BinaryHeap::new();
    let mut succ = Vec::new();
    product.successors(p, &mut succ);
    for &(s, c) in &succ {
        let f = c + h(s);
        if f.is_finite() && f <= bound && table.relax(s, c, StateId::MAX) {
            heap.push(Estimate { f, g: c, state: s });
        }
    }
    while let Some(Estimate { f, g, state: s }) = heap.pop() {
        if f > bound {
            break;
        }
        if g > table.cost(s) {
            continue;
        }
        if s == p {
            return Some(g);
        }
        product.successors(s, &mut succ);
        for &(t, w) in &succ {
            let nd = g + w;
            if nd >= table.cost(t) {
                continue;
            }
            let nf = nd + h(t);
            if nf.is_finite() && nf <= bound {
                table.relax(t, nd, s);
                heap.push(Estimate {
                    f: nf,
                    g: nd,
                    state: t,
                });
            }
        }
    }
    None
}

/// The best lasso so far: total cost, cycle cost, its accepting state and the cycle's states.
struct Best {
    total: f64,
    cycle_cost: f64,
    state: StateId,
    cycle: Vec<StateId>,
}

/// The optimal accepting lasso of `automaton` over `fts` from node `start`.
pub fn plan(
    fts: &Fts,
    start: usize,
    automaton: &BuchiAutomaton,
    suffix_weight: f64,
) -> PlanOutcome {
    plan_from(fts, start, None, automaton, suffix_weight)
}

/// The optimal accepting lasso from the product states (`start`, q) for q in `buchi` — where a
/// run already under way is, its progress through the task kept (revision: Guo, Johansson &
/// Dimarogonas, ICRA 2013) — or with `None` from the start of the task (the states reached by
/// reading `start`'s label from the initial state). The states in `buchi` have read `start`'s
/// label already, as a runtime monitor's have read the current letter.
pub fn plan_from(
    fts: &Fts,
    start: usize,
    buchi: Option<&[usize]>,
    automaton: &BuchiAutomaton,
    suffix_weight: f64,
) -> PlanOutcome {
    if automaton.is_empty() || buchi.is_some_and(|b| b.is_empty()) {
        return PlanOutcome::Unsatisfiable;
    }
    let product = Product::new(fts, automaton);
    let targets = cyclic_accepting(&product);
    let bounds = Bounds::new(&product, &targets);
    let q = automaton.states.len();
    let q_count = q;
    let mut is_target = vec![false; q];
    for &t in &targets {
        is_target[t] = true;
    }
    // The least cycle bound of any candidate the prefix search may still settle: a lasso through a
    // state settled at prefix cost d costs at least d + β × this.
    let least_cycle = (0..fts.len())
        .flat_map(|n| targets.iter().map(move |&t| (n, t)))
        .filter(|&(n, t)| product.can_enter(n, t))
        .map(|(n, t)| bounds.cycle(n, t))
        .fold(f64::INFINITY, f64::min);
    let reserve = if suffix_weight > 0.0 {
        suffix_weight * least_cycle
    } else {
        0.0
    };
    let mut prefix = Table::new(product.size());
    prefix.reset();
    let mut cycle_table = Table::new(product.size());
    let mut heap = Frontier::new();
    let initial = match buchi {
        None => product.initial_states(start),
        Some(states) => states
            .iter()
            .filter(|&&q| q < q_count)
            .map(|&q| product.id(start, q))
            .collect(),
    };
    for s in initial {
        prefix.relax(s, 0.0, StateId::MAX);
        heap.push(0.0, s);
    }
    let mut candidates: BinaryHeap<Entry> = BinaryHeap::new();
    let mut explored = 0usize;
    let mut best: Option<Best> = None;
    let mut succ = Vec::new();
    loop {
        // The cheapest state not yet settled: nothing it leads to has a lasso bound below horizon.
        let next = heap.pop();
        let frontier = next.map_or(f64::INFINITY, |(d, _)| d);
        let horizon = frontier + reserve;
        while let Some(&Entry(lower_total, p)) = candidates.peek() {
            if lower_total > horizon {
                break;
            }
            candidates.pop();
            let best_total = best.as_ref().map_or(f64::INFINITY, |b| b.total);
            if lower_total >= best_total {
                continue;
            }
            let d0 = prefix.cost(p);
            let bound = if suffix_weight > 0.0 {
                (best_total - d0) / suffix_weight
            } else {
                f64::INFINITY
            };
            let found = cheapest_cycle(&product, &bounds, &mut cycle_table, p, bound);
            explored += cycle_table.touched;
            if let Some(c) = found {
                let total = d0 + suffix_weight * c;
                if total < best_total {
                    best = Some(Best {
                        total,
                        cycle_cost: c,
                        state: p,
                        cycle: cycle_table.path_to(p),
                    });
                }
            }
        }
        let best_total = best.as_ref().map_or(f64::INFINITY, |b| b.total);
        let Some((d, s)) = next else { break };
        if horizon >= best_total {
            break;
        }
        if !prefix.settle(s) {
            continue;
        }
        let step = product.split(s);
        if is_target[step.buchi] {
            let cycle = bounds.cycle(step.node, step.buchi);
            if cycle.is_finite() {
                let lower = if suffix_weight > 0.0 {
                    d + suffix_weight * cycle
                } else {
                    d
                };
                candidates.push(Entry(lower, s));
            }
        }
        product.successors(s, &mut succ);
        for &(t, w) in &succ {
            if prefix.relax(t, d + w, s) {
                heap.push(d + w, t);
            }
        }
    }
    explored += prefix.touched;
    let Some(best) = best else {
        return unreachable_reason(fts, start, automaton);
    };
    let prefix_path = prefix.path_to(best.state);
    let steps = |ids: &[StateId]| ids.iter().map(|&s| product.split(s)).collect::<Vec<_>>();
    PlanOutcome::Found(Plan {
        prefix: steps(&prefix_path),
        suffix: steps(&best.cycle),
        prefix_cost: prefix.cost(best.state),
        suffix_cost: best.cycle_cost,
        total_cost: best.total,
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
