//! The finite transition system of an agent (thesis §6.2.1): nodes are the free octree leaves, edges
//! join face-adjacent leaves (across levels) weighted by centre-to-centre distance, optionally raised
//! near obstacles; each node is labelled by the propositions of the regions containing it. An action the
//! agent may perform in some region adds, at every leaf of that region, an "acting" node labelled with
//! the action, reached by a self-loop costing the action's duration.

use nalgebra::Vector3;

use super::World;
use super::octree::{MAX_REGIONS, Octree};
use crate::geometry::Aabb;

/// An action as the transition system needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSpec {
    pub name: String,
    /// Indices of the world regions where it is allowed.
    pub regions: Vec<usize>,
    /// Cost (s, used as metres-equivalent) of performing it.
    pub duration: f64,
}

/// A node of the transition system: a free leaf, possibly while performing an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Node {
    pub leaf: u32,
    /// Index into [`Fts::actions`], when acting.
    pub action: Option<u16>,
}

/// The transition system: adjacency in CSR form over node indices.
#[derive(Debug, Clone)]
pub struct Fts {
    pub nodes: Vec<Node>,
    /// Centre of each node's leaf, m.
    pub positions: Vec<Vector3<f64>>,
    /// Propositions true at each node, as indices into `props`.
    pub labels: Vec<Vec<u16>>,
    /// Every proposition name: region propositions, then actions.
    pub props: Vec<String>,
    pub actions: Vec<ActionSpec>,
    offsets: Vec<u32>,
    targets: Vec<u32>,
    weights: Vec<f64>,
    /// The transposed adjacency (edges into each node), for searches run backwards.
    in_offsets: Vec<u32>,
    sources: Vec<u32>,
    in_weights: Vec<f64>,
}

impl Fts {
    /// Builds the transition system of `tree` (built from `world`), with `actions` and a clearance
    /// penalty: an edge costs length × (1 + penalty / clearance) where clearance is the distance of its
    /// midpoint to the nearest obstacle (no penalty when `clearance_penalty` is 0).
    pub fn build(
        world: &World,
        tree: &Octree,
        actions: &[ActionSpec],
        clearance_penalty: f64,
    ) -> Fts {
        let mut props: Vec<String> = world
            .propositions()
            .into_iter()
            .map(str::to_string)
            .collect();
        let region_props: Vec<Vec<u16>> = world
            .regions
            .iter()
            .map(|r| {
                r.props
                    .iter()
                    .filter_map(|p| props.iter().position(|q| q == p).map(|i| i as u16))
                    .collect()
            })
            .collect();
        let action_base = props.len();
        props.extend(actions.iter().map(|a| a.name.clone()));

        let mut index_of_leaf = vec![u32::MAX; tree.leaves.len()];
        let mut nodes = Vec::new();
        for (i, l) in tree.leaves.iter().enumerate() {
            if !l.occupied {
                index_of_leaf[i] = nodes.len() as u32;
                nodes.push(Node {
                    leaf: i as u32,
                    action: None,
                });
            }
        }
        let free_count = nodes.len();
        let label_of_leaf = |leaf: usize| -> Vec<u16> {
            let mut v: Vec<u16> = Vec::new();
            for (g, ps) in region_props.iter().enumerate() {
                if g < MAX_REGIONS && tree.leaves[leaf].regions >> g & 1 == 1 {
                    v.extend(ps);
                }
            }
            v.sort_unstable();
            v.dedup();
            v
        };
        let mut adjacency: Vec<Vec<(u32, f64)>> = vec![Vec::new(); free_count];
        let positions_free: Vec<Vector3<f64>> = nodes
            .iter()
            .map(|n| tree.leaf_center(&tree.leaves[n.leaf as usize]))
            .collect();
        let eps = tree.resolution / 4.0;
        for (a, n) in nodes.iter().enumerate().take(free_count) {
            let b = tree.leaf_box(&tree.leaves[n.leaf as usize]);
            for axis in 0..3 {
                let mut min = b.min.add_scalar(eps);
                let mut max = b.max.add_scalar(-eps);
                min[axis] = b.max[axis];
                max[axis] = b.max[axis] + eps;
                // A neighbour at least as large is found by one point lookup just across the face;
                // a subdivided neighbourhood needs the box query.
                let mut probe = b.center();
                probe[axis] = b.max[axis] + eps;
                let level = tree.leaves[n.leaf as usize].level;
                let across = match tree.leaf_at(&probe) {
                    Some(l) if tree.leaves[l].level >= level => vec![l],
                    Some(_) => tree.leaves_overlapping(&Aabb::new(min, max)),
                    None => Vec::new(),
                };
                for other in across {
                    let j = index_of_leaf[other];
                    if j == u32::MAX {
                        continue;
                    }
                    let (pa, pb) = (positions_free[a], positions_free[j as usize]);
                    let mut w = (pa - pb).norm();
                    if clearance_penalty > 0.0 {
                        let clearance = (world.clearance(&((pa + pb) / 2.0)) - tree.inflation)
                            .max(tree.resolution / 2.0);
                        w *= 1.0 + clearance_penalty / clearance;
                    }
                    adjacency[a].push((j, w));
                    adjacency[j as usize].push((a as u32, w));
                }
            }
        }
        let mut labels: Vec<Vec<u16>> = nodes
            .iter()
            .map(|n| label_of_leaf(n.leaf as usize))
            .collect();
        let mut positions = positions_free;
        // Acting nodes: at each free leaf of an allowed region, a node labelled with the action too.
        for (k, action) in actions.iter().enumerate() {
            for a in 0..free_count {
                let leaf = nodes[a].leaf as usize;
                if action
                    .regions
                    .iter()
                    .any(|&g| g < MAX_REGIONS && tree.leaves[leaf].regions >> g & 1 == 1)
                {
                    let id = nodes.len() as u32;
                    nodes.push(Node {
                        leaf: leaf as u32,
                        action: Some(k as u16),
                    });
                    let mut label = labels[a].clone();
                    label.push((action_base + k) as u16);
                    labels.push(label);
                    positions.push(positions[a]);
                    adjacency[a].push((id, action.duration));
                    adjacency.push(vec![(a as u32, 0.0)]);
                }
            }
        }
        let mut offsets = Vec::with_capacity(nodes.len() + 1);
        let mut targets = Vec::new();
        let mut weights = Vec::new();
        offsets.push(0);
        for adj in &mut adjacency {
            adj.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
            adj.dedup_by_key(|x| x.0);
            for (t, w) in adj.iter() {
                targets.push(*t);
                weights.push(*w);
            }
            offsets.push(targets.len() as u32);
        }
        let (in_offsets, sources, in_weights) = transpose(&offsets, &targets, &weights);
        Fts {
            nodes,
            positions,
            labels,
            props,
            actions: actions.to_vec(),
            offsets,
            targets,
            weights,
            in_offsets,
            sources,
            in_weights,
        }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// The same system with no edge into a node for which `closed` holds (a region closed to
    /// traffic): the nodes stay, so node ids and labels are unchanged, but a run can no longer
    /// enter them. Edges out of them stay, so an agent inside one can leave it.
    pub fn without_entering(&self, closed: impl Fn(usize) -> bool) -> Fts {
        let mut offsets = Vec::with_capacity(self.offsets.len());
        let mut targets = Vec::with_capacity(self.targets.len());
        let mut weights = Vec::with_capacity(self.weights.len());
        offsets.push(0);
        for n in 0..self.len() {
            for (t, w) in self.successors(n) {
                if !closed(t) {
                    targets.push(t as u32);
                    weights.push(w);
                }
            }
            offsets.push(targets.len() as u32);
        }
        let (in_offsets, sources, in_weights) = transpose(&offsets, &targets, &weights);
        Fts {
            nodes: self.nodes.clone(),
            positions: self.positions.clone(),
            labels: self.labels.clone(),
            props: self.props.clone(),
            actions: self.actions.clone(),
            offsets,
            targets,
            weights,
            in_offsets,
            sources,
            in_weights,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn edge_count(&self) -> usize {
        self.targets.len()
    }

    /// Successors of node `n` with edge costs.
    pub fn successors(&self, n: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (a, b) = (self.offsets[n] as usize, self.offsets[n + 1] as usize);
        self.targets[a..b]
            .iter()
            .zip(&self.weights[a..b])
            .map(|(t, w)| (*t as usize, *w))
    }

    /// Predecessors of node `n` with the costs of their edges into `n`.
    pub fn predecessors(&self, n: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (a, b) = (self.in_offsets[n] as usize, self.in_offsets[n + 1] as usize);
        self.sources[a..b]
            .iter()
            .zip(&self.in_weights[a..b])
            .map(|(t, w)| (*t as usize, *w))
    }

    /// The free (non-acting) node whose leaf contains `p`.
    pub fn node_at(&self, tree: &Octree, p: &Vector3<f64>) -> Option<usize> {
        let leaf = tree.leaf_at(p)? as u32;
        self.nodes
            .iter()
            .position(|n| n.leaf == leaf && n.action.is_none())
    }

    /// The proposition names true at node `n`.
    pub fn label_names(&self, n: usize) -> Vec<&str> {
        self.labels[n]
            .iter()
            .map(|&i| self.props[i as usize].as_str())
            .collect()
    }
}

/// The transpose of a CSR graph: for each node, the nodes with an edge into it and those edges' weights
/// (sources in increasing order).
fn transpose(offsets: &[u32], targets: &[u32], weights: &[f64]) -> (Vec<u32>, Vec<u32>, Vec<f64>) {
    let n = offsets.len() - 1;
    let mut in_offsets = vec![0u32; n + 1];
    for &t in targets {
        in_offsets[t as usize + 1] += 1;
    }
    for i in 0..n {
        in_offsets[i + 1] += in_offsets[i];
    }
    let mut fill = in_offsets.clone();
    let mut sources = vec![0u32; targets.len()];
    let mut in_weights = vec![0.0; targets.len()];
    for from in 0..n {
        for e in offsets[from] as usize..offsets[from + 1] as usize {
            let t = targets[e] as usize;
            let slot = fill[t] as usize;
            sources[slot] = from as u32;
            in_weights[slot] = weights[e];
            fill[t] += 1;
        }
    }
    (in_offsets, sources, in_weights)
}
