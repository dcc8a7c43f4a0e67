//! Direct simulation, letter by letter, on automata with transition-based acceptance marks (a
//! state-based Büchi automaton is the case where every edge of an accepting state carries mark 0), and
//! the two reductions it justifies: the quotient by simulation equivalence and the removal of "little
//! brothers" (Somenzi and Bloem, CAV 2000; Etessami, Wilke and Schuller, SIAM J. Comput. 2005). Exact
//! for conditions over at most [`super::letters::MAX_ATOMS`] propositions; [`class_fixpoint`] computes
//! the same preorders on letter classes ([`super::classes`]) past them.

use super::classes::ClassSet;
use super::letters::Letters;

/// An edge: into `target` on any letter of `letters`, carrying the acceptance marks `marks`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct LetterEdge {
    pub target: usize,
    pub letters: Letters,
    pub marks: u64,
}

/// The direct simulation preorder: `sim[q][r]` when r simulates q — for every edge of q and every
/// letter of it, r has an edge on that letter with at least q's marks into a state simulating q's
/// target. Greatest fixpoint by refinement.
pub fn direct_simulation(edges: &[Vec<LetterEdge>]) -> Vec<Vec<bool>> {
    let n = edges.len();
    greatest_fixpoint(edges, vec![vec![true; n]; n])
}

/// Refines `sim` until, for every pair it relates, each edge of q (its `target` being the state the
/// relation continues at) is matched letter by letter by edges of r with at least its marks whose
/// `target` is related to it.
fn greatest_fixpoint(edges: &[Vec<LetterEdge>], mut sim: Vec<Vec<bool>>) -> Vec<Vec<bool>> {
    let n = edges.len();
    // A pair that held stays held until a row of one of q's targets changes: rows changed in the
    // previous round or earlier in this one select the states q checked again.
    let mut changed_before = vec![true; n];
    loop {
        let mut changed = vec![false; n];
        let mut any = false;
        for q in 0..n {
            if !edges[q]
                .iter()
                .any(|e| changed_before[e.target] || changed[e.target])
            {
                continue;
            }
            for r in 0..n {
                if q == r || !sim[q][r] {
                    continue;
                }
                let matched = edges[q].iter().all(|e| {
                    let cover = edges[r]
                        .iter()
                        .filter(|f| e.marks & !f.marks == 0 && sim[e.target][f.target])
                        .fold(0, |acc, f| acc | f.letters);
                    e.letters & !cover == 0
                });
                if !matched {
                    sim[q][r] = false;
                    changed[q] = true;
                    any = true;
                }
            }
        }
        if !any {
            return sim;
        }
        changed_before = changed;
    }
}

/// The classes of the equivalence of a preorder (each state's smallest equivalent state), and the
/// edges of every state of a class moved to its representative, targets redirected and merged.
fn merge_classes(edges: &mut [Vec<LetterEdge>], sim: &[Vec<bool>]) -> Vec<usize> {
    let n = edges.len();
    let mut class: Vec<usize> = (0..n).collect();
    for q in 0..n {
        if let Some(r) = (0..q).find(|&r| class[r] == r && sim[q][r] && sim[r][q]) {
            class[q] = r;
        }
    }
    for q in 0..n {
        if class[q] != q {
            let moved = std::mem::take(&mut edges[q]);
            edges[class[q]].extend(moved);
        }
    }
    for out in edges.iter_mut() {
        for e in out.iter_mut() {
            e.target = class[e.target];
        }
        *out = merged(std::mem::take(out));
    }
    class
}

/// Merges simulation-equivalent states and drops little brothers: the letters of an edge that
/// another edge of the same state covers with at least its marks, into a state strictly simulating
/// its target (or into the same state with strictly more marks). Both preserve the language. Returns
/// each state's class representative (the smallest equivalent state) and the preorder (on
/// representatives, language inclusion in the quotient too); `edges` holds the quotient, with the
/// states that are not representatives left without edges.
pub fn simulation_quotient(edges: &mut [Vec<LetterEdge>]) -> (Vec<usize>, Vec<Vec<bool>>) {
    let sim = direct_simulation(edges);
    let class = merge_classes(edges, &sim);
    for out in edges.iter_mut() {
        // On representatives the preorder is a partial order, so every letter keeps a maximal edge.
        let covered: Vec<Letters> = out
            .iter()
            .map(|e| {
                out.iter()
                    .filter(|f| {
                        (f.target, f.marks) != (e.target, e.marks)
                            && e.marks & !f.marks == 0
                            && sim[e.target][f.target]
                    })
                    .fold(0, |acc, f| acc | f.letters)
            })
            .collect();
        for (e, c) in out.iter_mut().zip(covered) {
            e.letters &= !c;
        }
        out.retain(|e| e.letters != 0);
    }
    (class, sim)
}

/// Whether every word of q is one of r's, seen one step ahead: each letter of an edge of q is on an
/// edge of r into a state simulating its target (`sim` a preorder implying language inclusion).
/// The marks of that first step are ignored, which is sound where they cannot matter.
fn included_one_step(edges: &[Vec<LetterEdge>], sim: &[Vec<bool>], q: usize, r: usize) -> bool {
    edges[q].iter().all(|e| {
        let cover = edges[r]
            .iter()
            .filter(|f| sim[e.target][f.target])
            .fold(0, |acc, f| acc | f.letters);
        e.letters & !cover == 0
    })
}

/// Replaces each state on no cycle by a state with the same language that does not reach it (the
/// edges into it and the initial state redirected; its own edges dropped). A run crosses a state on
/// no cycle at most once, so the marks of its edges are irrelevant and the languages are compared
/// one step ahead ([`included_one_step`] both ways), which direct simulation cannot do when the
/// other state's edges carry marks. Redirecting closes no cycle: a new one would pass through the
/// replacement and so reach the replaced state. Returns whether a state was replaced.
pub fn replace_transient(
    edges: &mut [Vec<LetterEdge>],
    sim: &[Vec<bool>],
    initial: &mut usize,
) -> bool {
    let n = edges.len();
    let on_cycle = on_cycle(edges);
    let mut replaced = false;
    for q in 0..n {
        if edges[q].is_empty() || on_cycle[q] {
            continue;
        }
        let reaches = |edges: &[Vec<LetterEdge>], from: usize, to: usize| {
            let mut seen = vec![false; n];
            let mut stack = vec![from];
            seen[from] = true;
            while let Some(s) = stack.pop() {
                if s == to {
                    return true;
                }
                for e in &edges[s] {
                    if !seen[e.target] {
                        seen[e.target] = true;
                        stack.push(e.target);
                    }
                }
            }
            false
        };
        let Some(r) = (0..n).find(|&r| {
            r != q
                && !edges[r].is_empty()
                && included_one_step(edges, sim, q, r)
                && included_one_step(edges, sim, r, q)
                && !reaches(edges, r, q)
        }) else {
            continue;
        };
        for out in edges.iter_mut() {
            if out.iter().any(|e| e.target == q) {
                for e in out.iter_mut().filter(|e| e.target == q) {
                    e.target = r;
                }
                *out = merged(std::mem::take(out));
            }
        }
        edges[q].clear();
        if *initial == q {
            *initial = r;
        }
        replaced = true;
    }
    replaced
}

/// Whether each state lies on a cycle.
fn on_cycle(edges: &[Vec<LetterEdge>]) -> Vec<bool> {
    super::components::on_cycle(
        edges.len(),
        edges
            .iter()
            .enumerate()
            .flat_map(|(q, out)| out.iter().map(move |e| (q, e.target))),
    )
}

/// The backward (reverse) simulation preorder with the marks on the edges *into* a state and
/// `initial` the initial state: `sim[q][r]` when r is initial if q is, and every edge into q is
/// matched, letter by letter, by edges into r with at least its marks from states that simulate its
/// source backwards (Somenzi and Bloem, CAV 2000; Spot's cosimulation). Greatest fixpoint.
pub fn backward_simulation(edges: &[Vec<LetterEdge>], initial: usize) -> Vec<Vec<bool>> {
    let n = edges.len();
    // Edges into each state, as (source, letters, marks).
    let mut into: Vec<Vec<LetterEdge>> = vec![Vec::new(); n];
    for (p, out) in edges.iter().enumerate() {
        for e in out {
            into[e.target].push(LetterEdge {
                target: p,
                letters: e.letters,
                marks: e.marks,
            });
        }
    }
    let sim: Vec<Vec<bool>> = (0..n)
        .map(|q| (0..n).map(|r| q != initial || r == initial).collect())
        .collect();
    greatest_fixpoint(&into, sim)
}

/// Merges backward-simulation-equivalent states (language-preserving for Büchi automata with the
/// marks on the edges into states). Returns each state's representative, `edges` as for
/// [`simulation_quotient`].
pub fn backward_quotient(edges: &mut [Vec<LetterEdge>], initial: usize) -> Vec<usize> {
    let sim = backward_simulation(edges, initial);
    merge_classes(edges, &sim)
}

/// The moves of every state per letter class, for automata whose conditions are sets of classes
/// ([`super::classes`]): row (q, k) is the set of states q can move to on a letter of class k, as a
/// bitset. Acceptance is left to the relation the refinement starts from (each row's moves carry the
/// same marks in a state-based automaton, forwards and backwards).
pub struct ClassTable {
    classes: usize,
    /// Words of a bitset over the states.
    words: usize,
    /// Row (q, k) is `rows[(q * classes + k) * words..][..words]`.
    rows: Vec<u64>,
}

impl ClassTable {
    /// The table of `states` states with the moves `(state, classes, target)`.
    pub fn new(states: usize, classes: usize, moves: &[(usize, &ClassSet, usize)]) -> Self {
        let words = states.div_ceil(64);
        let mut rows = vec![0u64; states * classes * words];
        for &(q, set, target) in moves {
            for k in set.iter() {
                rows[(q * classes + k) * words + target / 64] |= 1 << (target % 64);
            }
        }
        ClassTable {
            classes,
            words,
            rows,
        }
    }

    fn row(&self, q: usize, k: usize) -> &[u64] {
        &self.rows[(q * self.classes + k) * self.words..][..self.words]
    }
}

/// The greatest relation below `sim` such that for every pair (q, r) it relates and every class k,
/// each state q moves to on k is related to one r moves to on k: the direct simulation when the table
/// holds the edges, the backward one when it holds them reversed. Each round first forms, for every
/// row of r, the states related to one of its targets, so a pair costs one bitset inclusion per class.
pub fn class_fixpoint(table: &ClassTable, sim: Vec<Vec<bool>>) -> Vec<Vec<bool>> {
    let n = sim.len();
    let words = table.words;
    let set = |v: &mut [u64], i: usize| v[i / 64] |= 1 << (i % 64);
    let meets = |a: &[u64], b: &[u64]| a.iter().zip(b).any(|(x, y)| x & y != 0);
    let mut bits: Vec<u64> = vec![0; n * words];
    for (q, row) in sim.iter().enumerate() {
        for (r, &related) in row.iter().enumerate() {
            if related {
                set(&mut bits[q * words..][..words], r);
            }
        }
    }
    let related = |bits: &[u64], q: usize, r: usize| bits[q * words + r / 64] >> (r % 64) & 1 == 1;
    // Every state q moves to, on any class.
    let mut successors = vec![0u64; n * words];
    for q in 0..n {
        for k in 0..table.classes {
            for (s, r) in successors[q * words..][..words]
                .iter_mut()
                .zip(table.row(q, k))
            {
                *s |= r;
            }
        }
    }
    let mut covered = vec![0u64; table.rows.len()];
    let mut column = vec![0u64; n * words];
    // The states whose row (related states) and column (states related to them) changed in the last
    // round: only pairs whose q moves to a changed row can change, only covers of rows through a
    // changed column must be formed again.
    let mut changed_rows = vec![u64::MAX; words];
    let mut changed_columns = vec![u64::MAX; words];
    loop {
        column.fill(0);
        for t in 0..n {
            for u in (0..n).filter(|&u| related(&bits, t, u)) {
                set(&mut column[u * words..][..words], t);
            }
        }
        for (row, out) in table.rows.chunks(words).zip(covered.chunks_mut(words)) {
            if !meets(row, &changed_columns) {
                continue;
            }
            out.fill(0);
            for (w, &word) in row.iter().enumerate() {
                let mut targets = word;
                while targets != 0 {
                    let u = w * 64 + targets.trailing_zeros() as usize;
                    targets &= targets - 1;
                    for (o, c) in out.iter_mut().zip(&column[u * words..][..words]) {
                        *o |= c;
                    }
                }
            }
        }
        let mut rows_now = vec![0u64; words];
        let mut columns_now = vec![0u64; words];
        for q in 0..n {
            if !meets(&successors[q * words..][..words], &changed_rows) {
                continue;
            }
            for r in 0..n {
                if q == r || !related(&bits, q, r) {
                    continue;
                }
                let matched = (0..table.classes).all(|k| {
                    let cover = &covered[(r * table.classes + k) * words..][..words];
                    table.row(q, k).iter().zip(cover).all(|(a, c)| a & !c == 0)
                });
                if !matched {
                    bits[q * words + r / 64] &= !(1 << (r % 64));
                    set(&mut rows_now, q);
                    set(&mut columns_now, r);
                }
            }
        }
        if rows_now.iter().all(|w| *w == 0) {
            return (0..n)
                .map(|q| (0..n).map(|r| related(&bits, q, r)).collect())
                .collect();
        }
        changed_rows = rows_now;
        changed_columns = columns_now;
    }
}

/// One edge per (target, marks), letters united, sorted.
pub fn merged(mut edges: Vec<LetterEdge>) -> Vec<LetterEdge> {
    edges.sort_by_key(|e| (e.target, e.marks));
    let mut out: Vec<LetterEdge> = Vec::with_capacity(edges.len());
    for e in edges {
        match out.last_mut() {
            Some(last) if (last.target, last.marks) == (e.target, e.marks) => {
                last.letters |= e.letters;
            }
            _ => out.push(e),
        }
    }
    out.retain(|e| e.letters != 0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(target: usize, letters: Letters, marks: u64) -> LetterEdge {
        LetterEdge {
            target,
            letters,
            marks,
        }
    }

    #[test]
    fn simulation_is_letter_wise_and_respects_marks() {
        // 0 --{a}/m--> 2, 0 --{b}--> 2; 1 --{a,b}/m--> 2; 2 --all/m--> 2. 1 simulates 0, not back? 0
        // lacks the mark on b, so 0 does not simulate 1.
        let edges = vec![
            vec![edge(2, 0b01, 1), edge(2, 0b10, 0)],
            vec![edge(2, 0b11, 1)],
            vec![edge(2, 0b11, 1)],
        ];
        let sim = direct_simulation(&edges);
        assert!(sim[0][1]);
        assert!(!sim[1][0]);
        assert!(sim[1][2] && sim[2][1], "1 and 2 are equivalent");
        let mut quotient = edges.clone();
        let (class, _) = simulation_quotient(&mut quotient);
        assert_eq!(class, vec![0, 1, 1]);
        assert_eq!(quotient[1], vec![edge(1, 0b11, 1)]);
        // 0's unmarked edge on b is a little brother of nothing (no edge of 0 covers b with the mark).
        assert_eq!(quotient[0], vec![edge(1, 0b10, 0), edge(1, 0b01, 1)]);
    }

    /// Whether the one-mark automaton `edges` from `initial` accepts `prefix · cycle^ω` (letters are
    /// letter indices): some strongly connected part of its product with the lasso, reachable and
    /// within the cycle, holds a marked edge.
    fn accepts(edges: &[Vec<LetterEdge>], initial: usize, prefix: &[u32], cycle: &[u32]) -> bool {
        let len = prefix.len() + cycle.len();
        let letter = |i: usize| {
            prefix
                .get(i)
                .copied()
                .unwrap_or_else(|| cycle[i - prefix.len()])
        };
        let succ = |i: usize| if i + 1 < len { i + 1 } else { prefix.len() };
        // The reachable product edges (source, target, marked), then their components.
        let mut arcs: Vec<(usize, usize, bool)> = Vec::new();
        let mut seen = vec![false; edges.len() * len];
        let mut stack = vec![(initial, 0)];
        seen[initial * len] = true;
        while let Some((q, i)) = stack.pop() {
            for e in edges[q].iter().filter(|e| e.letters >> letter(i) & 1 == 1) {
                let (t, j) = (e.target, succ(i));
                arcs.push((q * len + i, t * len + j, e.marks & 1 == 1));
                if !std::mem::replace(&mut seen[t * len + j], true) {
                    stack.push((t, j));
                }
            }
        }
        let component = crate::ltl::components::component_index(
            edges.len() * len,
            arcs.iter().map(|&(from, to, _)| (from, to)),
        );
        arcs.iter()
            .any(|&(from, to, marked)| marked && component[from] == component[to])
    }

    /// Random one-mark automata over two propositions: the quotient followed by the replacement of
    /// transient states accepts exactly the lassos (prefix and cycle up to two letters) the original
    /// does, and the replacement fires on some of them.
    #[test]
    fn replacing_transient_states_keeps_the_language() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        let words: Vec<Vec<u32>> = (0..4u32)
            .map(|a| vec![a])
            .chain((0..16u32).map(|w| vec![w / 4, w % 4]))
            .collect();
        let mut fired = 0;
        for _ in 0..400 {
            let n = rng.random_range(2..=5usize);
            let mut edges: Vec<Vec<LetterEdge>> = (0..n)
                .map(|q| {
                    let mut out: Vec<LetterEdge> = (0..rng.random_range(1..=3))
                        .map(|_| {
                            // Targets mostly forward, so that many states lie on no cycle.
                            let target = if rng.random_bool(0.7) {
                                rng.random_range(q..n)
                            } else {
                                rng.random_range(0..n)
                            };
                            edge(target, rng.random_range(1..16), rng.random_range(0..2))
                        })
                        .collect();
                    out.sort();
                    out
                })
                .collect();
            // Half the time state 0 copies another state's edges without their marks: a state on
            // no cycle whose language is that state's, which direct simulation cannot merge.
            if rng.random_bool(0.5) {
                let model = rng.random_range(1..n);
                edges[0] = edges[model]
                    .iter()
                    .map(|e| edge(e.target, e.letters, 0))
                    .collect();
            }
            let original = edges.clone();
            let (class, sim) = simulation_quotient(&mut edges);
            let mut initial = class[0];
            fired += usize::from(replace_transient(&mut edges, &sim, &mut initial));
            for prefix in std::iter::once(&vec![]).chain(&words) {
                for cycle in &words {
                    assert_eq!(
                        accepts(&original, 0, prefix, cycle),
                        accepts(&edges, initial, prefix, cycle),
                        "{original:?} on {prefix:?}·{cycle:?}ω"
                    );
                }
            }
        }
        assert!(fired > 100, "the replacement fired only {fired} times");
    }

    /// The case direct simulation cannot merge: a transient initial state with the same edges as
    /// its accepting successor but without the mark is replaced by it.
    #[test]
    fn a_transient_state_differing_only_in_first_marks_is_replaced() {
        let mut edges = vec![vec![edge(1, 0b11, 0)], vec![edge(1, 0b11, 1)]];
        let (class, sim) = simulation_quotient(&mut edges);
        assert_eq!(class, vec![0, 1], "direct simulation keeps both");
        let mut initial = 0;
        assert!(replace_transient(&mut edges, &sim, &mut initial));
        assert_eq!(initial, 1);
        assert!(edges[0].is_empty());
    }
}
