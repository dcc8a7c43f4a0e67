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
    loop {
        let mut changed = false;
        for q in 0..n {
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
                    changed = true;
                }
            }
        }
        if !changed {
            return sim;
        }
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
/// each state's class representative (the smallest equivalent state); `edges` holds the quotient,
/// with the states that are not representatives left without edges.
pub fn simulation_quotient(edges: &mut [Vec<LetterEdge>]) -> Vec<usize> {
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
    class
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
        let class = simulation_quotient(&mut quotient);
        assert_eq!(class, vec![0, 1, 1]);
        assert_eq!(quotient[1], vec![edge(1, 0b11, 1)]);
        // 0's unmarked edge on b is a little brother of nothing (no edge of 0 covers b with the mark).
        assert_eq!(quotient[0], vec![edge(1, 0b10, 0), edge(1, 0b01, 1)]);
    }
}
