//! Strongly connected components of the automata's state graphs (Tarjan, via petgraph), shared by the
//! reductions that ask which states lie on cycles and which components mix acceptance.

/// The strongly connected component of each of `n` nodes joined by `arcs`, numbered successors first.
pub fn component_index(n: usize, arcs: impl Iterator<Item = (usize, usize)>) -> Vec<usize> {
    let mut g = petgraph::graph::DiGraph::<(), ()>::new();
    let nodes: Vec<_> = (0..n).map(|_| g.add_node(())).collect();
    for (from, to) in arcs {
        g.add_edge(nodes[from], nodes[to], ());
    }
    let mut index = vec![0; n];
    for (i, comp) in petgraph::algo::tarjan_scc(&g).into_iter().enumerate() {
        for node in comp {
            index[node.index()] = i;
        }
    }
    index
}

/// Whether each of `n` nodes joined by `arcs` lies on a cycle: some arc stays inside its component
/// (a self-loop, or any arc between two nodes of one component).
pub fn on_cycle(n: usize, arcs: impl Iterator<Item = (usize, usize)> + Clone) -> Vec<bool> {
    let index = component_index(n, arcs.clone());
    let mut cyclic = vec![false; n];
    for (from, to) in arcs.filter(|&(from, to)| index[from] == index[to]) {
        cyclic[from] = true;
        cyclic[to] = true;
    }
    cyclic
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycles_and_components_of_a_small_graph() {
        // 0 → 1 → 2 → 1, 2 → 3, 3 → 3, 4 alone.
        let arcs = [(0, 1), (1, 2), (2, 1), (2, 3), (3, 3)];
        let index = component_index(5, arcs.iter().copied());
        assert_eq!(index[1], index[2]);
        assert!(index[0] != index[1] && index[3] != index[1] && index[4] != index[0]);
        assert!(
            index[3] < index[1] && index[1] < index[0],
            "successors first"
        );
        assert_eq!(
            on_cycle(5, arcs.iter().copied()),
            vec![false, true, true, true, false]
        );
    }
}
