//! Lower bounds on what a piece of a lasso still costs, from the automaton's structure and the
//! transition system's distances: which propositions every run between two automaton states must read
//! (so the path must visit their regions), shortest distances to and from those regions, the cheapest
//! tour through several of them, and the cheapest edges into and out of each node.
//!
//! They order and prune the candidates of the lasso search and guide its cycle searches (A*); all are
//! admissible (never above the true cost), which is what keeps the search exactly optimal.

use rustc_hash::FxHashMap;

use super::frontier::Frontier;
use super::product::Product;
use crate::ltl::BuchiAutomaton;
use crate::world::fts::Fts;

/// Requirement sets larger than this are bounded atom by atom instead of by the cheapest tour
/// (the tour table has 2^k · k² entries).
const TOUR_ATOMS: usize = 8;

/// What every run between two automaton states must read, and the cheapest order to read it in.
struct Need {
    /// Automaton atoms (bit indices) every such run reads at some letter after its first state.
    atoms: Vec<usize>,
    /// Index into `Bounds::cycles` of the target's distances.
    cycle: usize,
    /// `path[i * k + j]`: the cheapest walk from a node of atom i to a node of atom j visiting every
    /// other atom's nodes on the way (k = atoms.len() ≤ [`TOUR_ATOMS`]; empty beyond).
    path: Vec<f64>,
}

/// Distances for the runs through one target automaton state t, over the nodes such a run can visit:
/// those whose letter some automaton edge between states on t's cycles reads (the others are dead
/// there — a region the task forbids, an action where it cannot happen).
struct CycleDistances {
    /// Per automaton atom that a need mentions: distance from each node, over one edge or more, to
    /// the nearest live node labelled with it (a need is read after the node it starts from), and
    /// from the nearest such node to each node (∞ if none; empty for atoms no need mentions).
    to_atom: Vec<Vec<f64>>,
    from_atom: Vec<Vec<f64>>,
}

/// The bounds for one product.
pub(super) struct Bounds {
    q: usize,
    /// `need[q * |Q| + t]`: index into `needs` of what every run of one step or more from q to t
    /// reads, for the states q that t's cycles pass (reachable from t and reaching it); None for the
    /// others.
    need: Vec<Option<u32>>,
    needs: Vec<Need>,
    cycles: Vec<CycleDistances>,
    /// The cheapest edge into and out of each node (∞ if none).
    min_in: Vec<f64>,
    min_out: Vec<f64>,
}

impl Bounds {
    /// Bounds for the cycles through `targets` (automaton states) and the runs leading to them.
    pub(super) fn new(product: &Product, targets: &[usize]) -> Self {
        let automaton = product.automaton;
        let fts = product.fts;
        let q = automaton.states.len();
        let letters = product.letters();
        let atom_count = automaton.atoms.len();
        let mut need = vec![None; q * q];
        let mut needs: Vec<Need> = Vec::new();
        let mut cycles = Vec::new();
        let all = usable_edges(automaton, letters, |_| true);
        for &t in targets {
            // The states on t's cycles, and the letters their edges read.
            let on_cycle: Vec<bool> = {
                let from_t = reachable_from(&all, t);
                let to_t = reaches_in_one_or_more(&all, t, None);
                (0..q).map(|s| from_t[s] && (to_t[s] || s == t)).collect()
            };
            let live: Vec<u64> = letters
                .iter()
                .copied()
                .filter(|&v| {
                    automaton.states.iter().enumerate().any(|(from, st)| {
                        on_cycle[from]
                            && st
                                .edges
                                .iter()
                                .any(|e| on_cycle[e.target] && e.label.holds(v))
                    })
                })
                .collect();
            let edges = usable_edges(automaton, &live, |s| on_cycle[s]);
            // Runs of ≥ 1 step from each state to t, then those avoiding each atom.
            let any = reaches_in_one_or_more(&edges, t, None);
            let avoiding: Vec<Vec<bool>> = (0..atom_count)
                .map(|a| reaches_in_one_or_more(&edges, t, Some(a)))
                .collect();
            let cycle = cycles.len();
            let mut masks: FxHashMap<u64, u32> = FxHashMap::default();
            let mut mentioned = 0u64;
            for from in (0..q).filter(|&s| on_cycle[s] && any[s]) {
                let mask = implied_dropped(
                    (0..atom_count)
                        .filter(|&a| !avoiding[a][from])
                        .fold(0u64, |m, a| m | 1 << a),
                    &live,
                );
                mentioned |= mask;
                let next = needs.len() as u32;
                let index = *masks.entry(mask).or_insert(next);
                if index == next {
                    needs.push(Need {
                        atoms: (0..atom_count).filter(|&a| mask >> a & 1 == 1).collect(),
                        cycle,
                        path: Vec::new(),
                    });
                }
                need[from * q + t] = Some(index);
            }
            let alive: Vec<bool> = (0..fts.len())
                .map(|n| live.contains(&product.letter(n)))
                .collect();
            let mut to_atom = vec![Vec::new(); atom_count];
            let mut from_atom = vec![Vec::new(); atom_count];
            let mut sources = vec![Vec::new(); atom_count];
            for a in (0..atom_count).filter(|&a| mentioned >> a & 1 == 1) {
                sources[a] = (0..fts.len())
                    .filter(|&n| alive[n] && product.letter(n) >> a & 1 == 1)
                    .collect();
                from_atom[a] = distances(fts, &sources[a], &alive, false);
                let to = distances(fts, &sources[a], &alive, true);
                to_atom[a] = (0..fts.len())
                    .map(|n| {
                        fts.successors(n)
                            .filter(|&(m, _)| alive[m])
                            .map(|(m, w)| w + to[m])
                            .fold(f64::INFINITY, f64::min)
                    })
                    .collect();
            }
            // Cheapest walks between atoms' node sets, then through each need's atoms in every order.
            let between = |i: usize, j: usize| {
                sources[j]
                    .iter()
                    .map(|&n| from_atom[i][n])
                    .fold(f64::INFINITY, f64::min)
            };
            for n in needs.iter_mut().filter(|n| n.cycle == cycle) {
                if n.atoms.len() >= 2 && n.atoms.len() <= TOUR_ATOMS {
                    n.path = cheapest_paths(&n.atoms, between);
                }
            }
            cycles.push(CycleDistances { to_atom, from_atom });
        }
        let mut min_in = vec![f64::INFINITY; fts.len()];
        let mut min_out = vec![f64::INFINITY; fts.len()];
        for (n, out) in min_out.iter_mut().enumerate() {
            for (t, w) in fts.successors(n) {
                *out = out.min(w);
                min_in[t] = min_in[t].min(w);
            }
        }
        Self {
            q,
            need,
            needs,
            cycles,
            min_in,
            min_out,
        }
    }

    /// A lower bound on any walk of one edge or more from node `n` to node `m` reading every atom
    /// of need `k` after `n`: the cheapest order of visiting their regions.
    fn tour(&self, k: u32, n: usize, m: usize) -> f64 {
        let need = &self.needs[k as usize];
        let atoms = &need.atoms;
        let CycleDistances { to_atom, from_atom } = &self.cycles[need.cycle];
        match atoms.len() {
            0 => 0.0,
            1 => to_atom[atoms[0]][n] + from_atom[atoms[0]][m],
            _ if need.path.is_empty() => atoms
                .iter()
                .map(|&a| to_atom[a][n] + from_atom[a][m])
                .fold(0.0, f64::max),
            k => {
                let mut best = f64::INFINITY;
                for (i, &a) in atoms.iter().enumerate() {
                    let to = to_atom[a][n];
                    if to >= best {
                        continue;
                    }
                    for (j, &b) in atoms.iter().enumerate() {
                        if i != j {
                            best = best.min(to + need.path[i * k + j] + from_atom[b][m]);
                        }
                    }
                }
                best
            }
        }
    }

    /// A lower bound on the cost of any cycle through product state (n, q): ∞ when the automaton
    /// cannot come back to q over the system's letters.
    pub(super) fn cycle(&self, n: usize, q: usize) -> f64 {
        match self.need[q * self.q + q] {
            None => f64::INFINITY,
            Some(k) => self.tour(k, n, n).max(self.min_in[n] + self.min_out[n]),
        }
    }

    /// A lower bound on the cost from product state (n, q) to a different state (m, t), for the
    /// cycle searches' A*: the straight line, the cheapest tour of what the automaton must read on
    /// the way, the edges that must leave n and enter m. ∞ when t cannot be reached from q.
    pub(super) fn remaining(&self, fts: &Fts, n: usize, q: usize, m: usize, t: usize) -> f64 {
        let Some(k) = self.need[q * self.q + t] else {
            return f64::INFINITY;
        };
        let edges = if n == m {
            self.min_out[n] + self.min_in[m]
        } else {
            self.min_out[n].max(self.min_in[m])
        };
        (fts.positions[n] - fts.positions[m])
            .norm()
            .max(self.tour(k, n, m))
            .max(edges)
    }
}

/// The automaton states with a run of one step or more to `target` over `edges` (taking only edges
/// usable without reading atom `avoid`, when given).
fn reaches_in_one_or_more(
    edges: &[Vec<(usize, u64)>],
    target: usize,
    avoid: Option<usize>,
) -> Vec<bool> {
    let usable = |without: u64| avoid.is_none_or(|a| without >> a & 1 == 1);
    let q = edges.len();
    let mut into: Vec<Vec<usize>> = vec![Vec::new(); q];
    for (from, out) in edges.iter().enumerate() {
        for &(to, without) in out {
            if usable(without) {
                into[to].push(from);
            }
        }
    }
    // States with a run of zero or more steps to target, then those with an edge into that set.
    let mut zero_or_more = vec![false; q];
    zero_or_more[target] = true;
    let mut stack = vec![target];
    while let Some(s) = stack.pop() {
        for &p in &into[s] {
            if !zero_or_more[p] {
                zero_or_more[p] = true;
                stack.push(p);
            }
        }
    }
    (0..q)
        .map(|from| {
            edges[from]
                .iter()
                .any(|&(to, without)| usable(without) && zero_or_more[to])
        })
        .collect()
}

/// `mask` without the atoms that another atom of it implies on every letter (a region holding an
/// action's nodes, say): reading the other reads them too. The tour bound stays valid with fewer
/// atoms, and without them it no longer lets an action's node count as the visit to its region
/// reached for free.
fn implied_dropped(mask: u64, letters: &[u64]) -> u64 {
    let implies = |j: usize, i: usize| letters.iter().all(|&v| v >> j & 1 == 0 || v >> i & 1 == 1);
    let mut kept = mask;
    for i in (0..64).filter(|&i| mask >> i & 1 == 1) {
        let redundant = (0..64)
            .any(|j| j != i && kept >> j & 1 == 1 && implies(j, i) && (!implies(i, j) || j < i));
        if redundant {
            kept &= !(1 << i);
        }
    }
    kept
}

/// The automaton states reachable from `source` over `edges` (zero steps or more).
fn reachable_from(edges: &[Vec<(usize, u64)>], source: usize) -> Vec<bool> {
    let mut seen = vec![false; edges.len()];
    seen[source] = true;
    let mut stack = vec![source];
    while let Some(s) = stack.pop() {
        for &(t, _) in &edges[s] {
            if !seen[t] {
                seen[t] = true;
                stack.push(t);
            }
        }
    }
    seen
}

/// Dijkstra over the `alive` nodes of the transition system from `sources` (or, `backwards`, to
/// them): the distance from the nearest source to every node (from every node to the nearest source).
fn distances(fts: &Fts, sources: &[usize], alive: &[bool], backwards: bool) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; fts.len()];
    let mut heap = Frontier::new();
    for &n in sources {
        dist[n] = 0.0;
        heap.push(0.0, n as u64);
    }
    let relax = |dist: &mut Vec<f64>, heap: &mut Frontier, t: usize, d: f64| {
        if alive[t] && d < dist[t] {
            dist[t] = d;
            heap.push(d, t as u64);
        }
    };
    while let Some((d, n)) = heap.pop() {
        let n = n as usize;
        if d > dist[n] {
            continue;
        }
        if backwards {
            for (t, w) in fts.predecessors(n) {
                relax(&mut dist, &mut heap, t, d + w);
            }
        } else {
            for (t, w) in fts.successors(n) {
                relax(&mut dist, &mut heap, t, d + w);
            }
        }
    }
    dist
}

/// For atoms 0..k with pairwise costs `between(i, j)`: the cheapest walk from atom i to atom j
/// through all the others, for every ordered pair (Held–Karp over subsets), as a k × k table.
fn cheapest_paths(atoms: &[usize], between: impl Fn(usize, usize) -> f64) -> Vec<f64> {
    let k = atoms.len();
    let full = (1usize << k) - 1;
    let mut out = vec![f64::INFINITY; k * k];
    let mut dp = vec![f64::INFINITY; (full + 1) * k];
    for start in 0..k {
        dp.fill(f64::INFINITY);
        dp[(1 << start) * k + start] = 0.0;
        for set in 1..=full {
            if set >> start & 1 == 0 {
                continue;
            }
            for last in 0..k {
                let d = dp[set * k + last];
                if d == f64::INFINITY {
                    continue;
                }
                for next in (0..k).filter(|&x| set >> x & 1 == 0) {
                    let grown = set | 1 << next;
                    let c = d + between(atoms[last], atoms[next]);
                    if c < dp[grown * k + next] {
                        dp[grown * k + next] = c;
                    }
                }
            }
        }
        for end in 0..k {
            out[start * k + end] = dp[full * k + end];
        }
    }
    out
}

/// The automaton's edges between states that `keep`, each that some of `letters` takes, with the
/// atoms some such letter lacks (the edge can be taken without reading them).
fn usable_edges(
    automaton: &BuchiAutomaton,
    letters: &[u64],
    keep: impl Fn(usize) -> bool,
) -> Vec<Vec<(usize, u64)>> {
    automaton
        .states
        .iter()
        .enumerate()
        .map(|(from, state)| {
            if !keep(from) {
                return Vec::new();
            }
            state
                .edges
                .iter()
                .filter(|e| keep(e.target))
                .filter_map(|e| {
                    let mut without = 0u64;
                    let mut usable = false;
                    for &v in letters.iter().filter(|&&v| e.label.holds(v)) {
                        usable = true;
                        without |= !v;
                    }
                    usable.then_some((e.target, without))
                })
                .collect()
        })
        .collect()
}

/// The accepting automaton states that can come back to themselves over the system's letters.
pub(super) fn cyclic_accepting(product: &Product) -> Vec<usize> {
    let automaton = product.automaton;
    let edges = usable_edges(automaton, product.letters(), |_| true);
    (0..automaton.states.len())
        .filter(|&t| automaton.states[t].accepting && reaches_in_one_or_more(&edges, t, None)[t])
        .collect()
}

#[cfg(test)]
mod tests {
    use std::collections::BinaryHeap;

    use nalgebra::Vector3;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::geometry::{Aabb, Shape};
    use crate::ltl::{TranslateOptions, parse, translate};
    use crate::plan::product::StateId;
    use crate::plan::search::Entry;
    use crate::world::fts::ActionSpec;
    use crate::world::octree::Octree;
    use crate::world::{Obstacle, Region, World};

    /// A room with a few boxes and three regions a, b, c (b holding the action `act`, and c
    /// overlapping a's neighbourhood so that letters mix).
    fn room(rng: &mut ChaCha8Rng) -> (World, Vec<ActionSpec>) {
        let obstacles = (0..rng.random_range(1..4))
            .map(|i| {
                let min = Vector3::new(rng.random_range(0.0..1.6), rng.random_range(0.0..1.6), 0.0);
                Obstacle {
                    name: format!("o{i}"),
                    shape: Shape::Box {
                        min,
                        max: min + Vector3::new(0.4, rng.random_range(0.2..0.8), 0.8),
                    },
                }
            })
            .collect();
        let regions = ["a", "b", "c"]
            .iter()
            .map(|n| Region {
                name: n.to_string(),
                shape: Shape::Sphere {
                    center: Vector3::new(
                        rng.random_range(0.2..1.8),
                        rng.random_range(0.2..1.8),
                        rng.random_range(0.2..0.8),
                    ),
                    radius: 0.35,
                },
                props: vec![n.to_string()],
            })
            .collect();
        let world = World {
            bounds: Aabb::new(Vector3::zeros(), Vector3::new(2.0, 2.0, 1.0)),
            resolution: 0.2,
            obstacles,
            regions,
            corridors: Vec::new(),
            building: Default::default(),
        };
        let actions = vec![ActionSpec {
            name: "act".into(),
            regions: vec![1],
            duration: 1.3,
        }];
        (world, actions)
    }

    /// Exact product distances from the successors of `from` (each at its edge's cost).
    fn exact_from(product: &Product, from: StateId) -> FxHashMap<StateId, f64> {
        let mut dist: FxHashMap<StateId, f64> = FxHashMap::default();
        let mut heap = BinaryHeap::new();
        let mut succ = Vec::new();
        product.successors(from, &mut succ);
        for &(s, c) in &succ {
            if dist.get(&s).is_none_or(|&d| c < d) {
                dist.insert(s, c);
                heap.push(Entry(c, s));
            }
        }
        while let Some(Entry(d, s)) = heap.pop() {
            if d > dist[&s] {
                continue;
            }
            product.successors(s, &mut succ);
            for &(t, w) in &succ {
                if dist.get(&t).is_none_or(|&old| d + w < old) {
                    dist.insert(t, d + w);
                    heap.push(Entry(d + w, t));
                }
            }
        }
        dist
    }

    #[test]
    fn cycle_and_remaining_bounds_never_exceed_the_exact_costs() {
        let tasks = [
            "G F a & G F b",
            "G F act & F c",
            "G F a & G F act & G F c",
            "G F act & G (act -> (!c U a))",
            "F G b",
            "G (a -> F (b & F c)) & G F a",
            "G F (act & X F (c & X F a))",
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(0x626f756e64);
        let mut checked_cycles = 0;
        let mut tight = 0;
        for round in 0..21 {
            let (world, actions) = room(&mut rng);
            let tree = Octree::build(&world, 0.0);
            let fts = Fts::build(&world, &tree, &actions, [0.0, 0.3][round % 2]);
            let text = tasks[round % tasks.len()];
            let automaton = translate(
                &parse(text).expect("parses").formula,
                TranslateOptions::default(),
            )
            .expect("translates");
            let product = Product::new(&fts, &automaton);
            let targets = cyclic_accepting(&product);
            let bounds = Bounds::new(&product, &targets);
            for &t in &targets {
                let enterable: Vec<usize> = (0..fts.len())
                    .filter(|&m| product.can_enter(m, t))
                    .collect();
                for _ in 0..12.min(enterable.len()) {
                    let m = enterable[rng.random_range(0..enterable.len())];
                    let target = product.id(m, t);
                    let exact = exact_from(&product, target);
                    let cycle = exact.get(&target).copied().unwrap_or(f64::INFINITY);
                    let bound = bounds.cycle(m, t);
                    assert!(
                        bound <= cycle + 1e-9,
                        "{text}: cycle bound {bound} > {cycle}"
                    );
                    if cycle.is_finite() {
                        checked_cycles += 1;
                        tight += usize::from(bound > cycle - 1e-9);
                    }
                    // Every state a cycle search from the target meets: its bound to the target.
                    for (&s, _) in exact.iter().step_by(13) {
                        if s == target {
                            continue;
                        }
                        let to_target = exact_from(&product, s);
                        let d = to_target.get(&target).copied().unwrap_or(f64::INFINITY);
                        let step = product.split(s);
                        let h = bounds.remaining(&fts, step.node, step.buchi, m, t);
                        assert!(h <= d + 1e-9, "{text}: remaining {h} > {d}");
                    }
                }
            }
        }
        assert!(checked_cycles >= 40, "only {checked_cycles} cycles checked");
        // The bounds are meant to be tight on most states, not just admissible.
        assert!(
            tight * 4 >= checked_cycles,
            "{tight} of {checked_cycles} tight"
        );
    }

    #[test]
    fn cheapest_paths_match_every_order() {
        // Four atoms on a line at 0, 3, 1, 7 (distance = |difference|, with one asymmetric pair).
        let at: [f64; 4] = [0.0, 3.0, 1.0, 7.0];
        let between = |i: usize, j: usize| {
            let d = (at[i] - at[j]).abs();
            if (i, j) == (1, 3) { d + 0.5 } else { d }
        };
        let atoms = [0, 1, 2, 3];
        let table = cheapest_paths(&atoms, between);
        let mut perms = Vec::new();
        for a in 0..4 {
            for b in 0..4 {
                for c in 0..4 {
                    for d in 0..4 {
                        let p = [a, b, c, d];
                        let mut seen = [false; 4];
                        p.iter().for_each(|&x| seen[x] = true);
                        if seen.iter().all(|&s| s) {
                            perms.push(p.to_vec());
                        }
                    }
                }
            }
        }
        for i in 0..4 {
            for j in (0..4).filter(|&j| j != i) {
                let brute = perms
                    .iter()
                    .filter(|p| p[0] == i && p[3] == j)
                    .map(|p| p.windows(2).map(|w| between(w[0], w[1])).sum::<f64>())
                    .fold(f64::INFINITY, f64::min);
                assert!((table[i * 4 + j] - brute).abs() < 1e-12, "{i}->{j}");
            }
        }
    }
}
