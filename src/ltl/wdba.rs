//! Weak deterministic Büchi automata for obligation properties (Dax, Eisinger & Klaedtke, "Mechanizing
//! the powerset construction for restricted classes of ω-automata", ATVA 2007): the subset
//! construction of a Büchi automaton, with a strongly connected component accepting when some run of
//! the original automaton can cycle through an accepting state inside it. The result recognizes the
//! same language exactly when the language is an obligation; this is checked, not assumed, by two
//! emptiness tests against the automaton of the negated formula (Spot checks the same way). Then
//! partition refinement merges equivalent states. Gastin–Oddoux keeps the disjuncts of `G a | (b U a)`
//! as separate nondeterministic branches; the subset construction follows them together, which is
//! where most of the gap to Spot on the specification patterns comes from.

use std::collections::HashMap;

use super::automaton::{BuchiAutomaton, Cube, Edge, Label, State};

/// Most atoms for which letters are enumerated (2^8 = 256 letters).
const MAX_ATOMS: usize = 8;
/// Most subsets explored before giving up.
const MAX_SUBSETS: usize = 256;

/// The successors of `q` on letter `v`.
fn post(a: &BuchiAutomaton, q: usize, v: u64) -> impl Iterator<Item = usize> + '_ {
    a.states[q]
        .edges
        .iter()
        .filter(move |e| e.label.holds(v))
        .map(|e| e.target)
}

/// Strongly connected components (iterative Tarjan) of a graph given by successor lists; returns
/// the component of each node and, per component, whether it has a cycle.
fn sccs(succ: &[Vec<usize>]) -> (Vec<usize>, Vec<bool>) {
    let n = succ.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut comp = vec![usize::MAX; n];
    let mut cyclic = Vec::new();
    let mut next = 0;
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        let mut work = vec![(root, 0usize)];
        index[root] = next;
        low[root] = next;
        next += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut i)) = work.last_mut() {
            if *i < succ[v].len() {
                let w = succ[v][*i];
                *i += 1;
                if index[w] == usize::MAX {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    work.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                work.pop();
                if let Some(&(parent, _)) = work.last() {
                    low[parent] = low[parent].min(low[v]);
                }
                if low[v] == index[v] {
                    let c = cyclic.len();
                    let mut members = Vec::new();
                    while let Some(w) = stack.pop() {
                        on_stack[w] = false;
                        comp[w] = c;
                        members.push(w);
                        if w == v {
                            break;
                        }
                    }
                    let has_cycle = members.len() > 1 || succ[v].contains(&v);
                    cyclic.push(has_cycle);
                }
            }
        }
    }
    (comp, cyclic)
}

/// Successors of one side of a product on a letter.
type Step<'a> = &'a dyn Fn(usize, u64) -> Vec<usize>;
/// Whether a product component (its nodes) is accepting.
type Acceptance<'a> = &'a dyn Fn(&[(usize, usize)]) -> bool;

/// Whether the product of two automata over letters `0..letters`, from `starts`, has a reachable
/// strongly connected component with a cycle that `accept` (given the component's nodes) calls
/// accepting; `first` and `second` give each side's successors on a letter.
fn product_nonempty(
    starts: (usize, usize),
    letters: u64,
    first: Step,
    second: Step,
    accept: Acceptance,
) -> bool {
    let mut ids: HashMap<(usize, usize), usize> = HashMap::new();
    let mut nodes = vec![starts];
    ids.insert(starts, 0);
    let mut succ: Vec<Vec<usize>> = Vec::new();
    let mut i = 0;
    while i < nodes.len() {
        let (a, b) = nodes[i];
        let mut out = Vec::new();
        for v in 0..letters {
            for na in first(a, v) {
                for nb in second(b, v) {
                    let key = (na, nb);
                    let id = *ids.entry(key).or_insert_with(|| {
                        nodes.push(key);
                        nodes.len() - 1
                    });
                    out.push(id);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        succ.push(out);
        i += 1;
    }
    let (comp, cyclic) = sccs(&succ);
    let mut members: Vec<Vec<(usize, usize)>> = vec![Vec::new(); cyclic.len()];
    for (k, &c) in comp.iter().enumerate() {
        members[c].push(nodes[k]);
    }
    (0..cyclic.len()).any(|c| cyclic[c] && accept(&members[c]))
}

/// The valuation `v` over `from`'s atoms, re-expressed over `to`'s atoms.
fn remap(v: u64, from: &[String], to: &[String]) -> u64 {
    let mut out = 0;
    for (i, a) in from.iter().enumerate() {
        if v >> i & 1 == 1
            && let Some(j) = to.iter().position(|b| b == a)
        {
            out |= 1 << j;
        }
    }
    out
}

/// Merges minterms into larger cubes (pairs differing in one literal, until none do).
fn merge_cubes(mut cubes: Vec<Cube>) -> Vec<Cube> {
    loop {
        let mut merged = false;
        'outer: for i in 0..cubes.len() {
            for j in i + 1..cubes.len() {
                let (a, b) = (cubes[i], cubes[j]);
                let (sa, sb) = (a.pos | a.neg, b.pos | b.neg);
                if sa != sb {
                    continue;
                }
                let diff = a.pos ^ b.pos;
                if diff.count_ones() == 1 && (a.neg ^ b.neg) == diff {
                    let c = Cube {
                        pos: a.pos & !diff,
                        neg: a.neg & !diff,
                    };
                    cubes.swap_remove(j);
                    cubes[i] = c;
                    merged = true;
                    break 'outer;
                }
            }
        }
        if !merged {
            cubes.sort();
            cubes.dedup();
            return cubes;
        }
    }
}

/// A weak deterministic Büchi automaton equivalent to `ba`, when `ba`'s language is an obligation
/// and the construction stays small and smaller than `ba`; `negation` gives an automaton of the
/// complement of `ba`'s language (built only when a smaller candidate needs checking).
pub fn minimize_obligation(
    ba: &BuchiAutomaton,
    negation: impl FnOnce() -> Option<BuchiAutomaton>,
) -> Option<BuchiAutomaton> {
    minimize(ba, negation, true)
}

/// [`minimize_obligation`], also checking (and returning) candidates no smaller than `ba` unless
/// `smaller_only`.
fn minimize(
    ba: &BuchiAutomaton,
    negation: impl FnOnce() -> Option<BuchiAutomaton>,
    smaller_only: bool,
) -> Option<BuchiAutomaton> {
    let k = ba.atoms.len();
    if k > MAX_ATOMS {
        return None;
    }
    let letters: u64 = 1 << k;
    // Subset construction (the empty set is the rejecting sink).
    let mut ids: HashMap<Vec<usize>, usize> = HashMap::new();
    let mut subsets: Vec<Vec<usize>> = vec![vec![ba.initial]];
    ids.insert(vec![ba.initial], 0);
    let mut delta: Vec<Vec<usize>> = Vec::new();
    let mut i = 0;
    while i < subsets.len() {
        let mut row = Vec::with_capacity(letters as usize);
        for v in 0..letters {
            let mut next: Vec<usize> = subsets[i].iter().flat_map(|&q| post(ba, q, v)).collect();
            next.sort_unstable();
            next.dedup();
            let id = match ids.get(&next) {
                Some(&id) => id,
                None => {
                    if subsets.len() >= MAX_SUBSETS {
                        return None;
                    }
                    subsets.push(next.clone());
                    ids.insert(next, subsets.len() - 1);
                    subsets.len() - 1
                }
            };
            row.push(id);
        }
        delta.push(row);
        i += 1;
    }
    let succ: Vec<Vec<usize>> = delta
        .iter()
        .map(|r| {
            let mut s = r.clone();
            s.sort_unstable();
            s.dedup();
            s
        })
        .collect();
    let (comp, cyclic) = sccs(&succ);
    // A component is accepting when a run of `ba` cycles through an accepting state inside it.
    let mut comp_accepting = vec![false; cyclic.len()];
    for c in 0..cyclic.len() {
        if !cyclic[c] {
            continue;
        }
        let mut pid: HashMap<(usize, usize), usize> = HashMap::new();
        let mut nodes: Vec<(usize, usize)> = Vec::new();
        for (s, set) in subsets.iter().enumerate() {
            if comp[s] == c {
                for &q in set {
                    pid.insert((s, q), nodes.len());
                    nodes.push((s, q));
                }
            }
        }
        let psucc: Vec<Vec<usize>> = nodes
            .iter()
            .map(|&(s, q)| {
                let mut out = Vec::new();
                for v in 0..letters {
                    let t = delta[s][v as usize];
                    if comp[t] != c {
                        continue;
                    }
                    for q2 in post(ba, q, v) {
                        if let Some(&id) = pid.get(&(t, q2)) {
                            out.push(id);
                        }
                    }
                }
                out.sort_unstable();
                out.dedup();
                out
            })
            .collect();
        let (pc, pcyc) = sccs(&psucc);
        comp_accepting[c] =
            (0..nodes.len()).any(|n| pcyc[pc[n]] && ba.states[nodes[n].1].accepting);
    }
    let accepting: Vec<bool> = (0..subsets.len())
        .map(|s| comp_accepting[comp[s]])
        .collect();

    // Partition refinement (Moore) on the complete deterministic automaton.
    let mut class: Vec<usize> = accepting.iter().map(|&a| usize::from(a)).collect();
    loop {
        let mut sig: HashMap<(usize, Vec<usize>), usize> = HashMap::new();
        let mut next = vec![0; subsets.len()];
        for s in 0..subsets.len() {
            let key = (class[s], delta[s].iter().map(|&t| class[t]).collect());
            let len = sig.len();
            next[s] = *sig.entry(key).or_insert(len);
        }
        // Each round refines the last; the same number of classes means the same partition.
        let stable = sig.len() == class.iter().copied().max().map_or(0, |m| m + 1);
        class = next;
        if stable {
            break;
        }
    }
    let classes = class.iter().copied().max().map_or(0, |m| m + 1);
    let mut repr = vec![usize::MAX; classes];
    for (s, &c) in class.iter().enumerate() {
        if repr[c] == usize::MAX {
            repr[c] = s;
        }
    }
    let states: Vec<State> = (0..classes)
        .map(|c| {
            let s = repr[c];
            let mut by_target: Vec<(usize, Vec<Cube>)> = Vec::new();
            for v in 0..letters {
                let t = class[delta[s][v as usize]];
                let minterm = Cube {
                    pos: v,
                    neg: !v & (letters - 1),
                };
                match by_target.iter_mut().find(|(x, _)| *x == t) {
                    Some((_, cubes)) => cubes.push(minterm),
                    None => by_target.push((t, vec![minterm])),
                }
            }
            State {
                accepting: accepting[s],
                edges: by_target
                    .into_iter()
                    .map(|(target, cubes)| Edge {
                        label: Label(merge_cubes(cubes)),
                        target,
                    })
                    .collect(),
            }
        })
        .collect();
    let mut w = BuchiAutomaton {
        atoms: ba.atoms.clone(),
        states,
        initial: class[0],
    };
    w.reduce();
    if smaller_only && w.states.len() >= ba.states.len() {
        return None;
    }
    // Only a smaller candidate is worth the negation's automaton and the check. Equivalence: L(W) ∩ L(¬φ) = ∅ and L(φ) ∩ complement(L(W)) = ∅.
    let w_next = |s: usize, v: u64| vec![delta[s][v as usize]];
    let negation = &negation()?;
    let n_next = |q: usize, v: u64| -> Vec<usize> {
        post(negation, q, remap(v, &ba.atoms, &negation.atoms)).collect()
    };
    let ba_next = |q: usize, v: u64| -> Vec<usize> { post(ba, q, v).collect() };
    let bad_1 = product_nonempty((0, negation.initial), letters, &w_next, &n_next, &|m| {
        accepting[m[0].0] && m.iter().any(|&(_, q)| negation.states[q].accepting)
    });
    if bad_1 {
        return None;
    }
    let bad_2 = product_nonempty((ba.initial, 0), letters, &ba_next, &w_next, &|m| {
        !accepting[m[0].1] && m.iter().any(|&(q, _)| ba.states[q].accepting)
    });
    if bad_2 {
        return None;
    }

    Some(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::lasso::Lasso;
    use crate::ltl::{TranslateOptions, parse, translate};

    fn automata(text: &str) -> (crate::ltl::Formula, BuchiAutomaton, BuchiAutomaton) {
        let f = parse(text).expect("parses").formula;
        let plain = TranslateOptions {
            reduce: true,
            obligations: false,
            containment: true,
        };
        let ba = translate(&f, plain).expect("translates");
        let neg =
            translate(&crate::ltl::Formula::Not(Box::new(f.clone())), plain).expect("negation");
        (f, ba, neg)
    }

    #[test]
    fn obligations_become_small_deterministic_automata_with_the_same_words() {
        let (f, ba, neg) = automata("F p0 -> (p1 U p0)");
        assert_eq!(ba.states.len(), 4);
        let w = minimize(&ba, || Some(neg.clone()), false).expect("an obligation");
        assert_eq!(w.states.len(), 3, "Spot's size");
        for s in &w.states {
            for v in 0..4u64 {
                assert!(
                    s.edges.iter().filter(|e| e.label.holds(v)).count() <= 1,
                    "deterministic"
                );
            }
        }
        // Every lasso of length ≤ 2 + 2 over {p0, p1}: the automaton agrees with the formula.
        let letters: Vec<Vec<&str>> = vec![vec![], vec!["p0"], vec!["p1"], vec!["p0", "p1"]];
        for a in 0..4 {
            for b in 0..4 {
                for c in 0..4 {
                    for d in 0..4 {
                        let word = Lasso {
                            prefix: vec![letters[a].clone(), letters[b].clone()],
                            cycle: vec![letters[c].clone(), letters[d].clone()],
                        };
                        let val = |l: &Vec<&str>| w.valuation(l.iter().copied());
                        let (u, v): (Vec<u64>, Vec<u64>) = (
                            word.prefix.iter().map(val).collect(),
                            word.cycle.iter().map(val).collect(),
                        );
                        assert_eq!(w.accepts_lasso(&u, &v), word.satisfies(&f), "{word:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn recurrence_properties_are_left_alone() {
        let (_, ba, neg) = automata("G F p0 & G F p1");
        assert!(
            minimize(&ba, || Some(neg.clone()), false).is_none(),
            "GF is not an obligation"
        );
        let (_, ba, neg) = automata("G (p0 -> F p1)");
        assert!(minimize(&ba, || Some(neg.clone()), false).is_none());
    }
}
