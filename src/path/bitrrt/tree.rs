//! One of BiTRRT's two trees: states, their costs and parents, a k-d tree for nearest neighbours, and
//! the tree's own transition-test state.

use kiddo::{KdTree, SquaredEuclidean};
use nalgebra::Vector3;

/// A tree grown by BiTRRT, with its own transition-test state: the two trees climb different parts of
/// the cost map (in the wall world, opposite sides of the window), and one shared temperature, cooled
/// by the uphill steps of either, kept the colder tree from ever warming enough to climb.
#[derive(Debug, Clone)]
pub struct Tree {
    pub states: Vec<Vector3<f64>>,
    pub costs: Vec<f64>,
    pub parents: Vec<Option<usize>>,
    /// k-d tree over the states (kiddo), for nearest-neighbour queries.
    index: KdTree<f64, 3>,
    /// The temperature of the transition test.
    pub(super) temperature: f64,
    /// The smallest and largest state cost in the tree (the cost range that scales the cooling).
    pub(super) best_cost: f64,
    pub(super) worst_cost: f64,
}

impl Tree {
    pub(super) fn new(root: Vector3<f64>, cost: f64, temperature: f64) -> Self {
        let mut t = Tree {
            states: Vec::new(),
            costs: Vec::new(),
            parents: Vec::new(),
            index: KdTree::new(),
            temperature,
            best_cost: cost,
            worst_cost: cost,
        };
        t.add(root, cost, None);
        t
    }

    pub(super) fn add(&mut self, p: Vector3<f64>, cost: f64, parent: Option<usize>) -> usize {
        let i = self.states.len();
        self.best_cost = self.best_cost.min(cost);
        self.worst_cost = self.worst_cost.max(cost);
        self.states.push(p);
        self.costs.push(cost);
        self.parents.push(parent);
        self.index.add(&[p.x, p.y, p.z], i as u64);
        i
    }

    pub(super) fn nearest(&self, p: &Vector3<f64>) -> usize {
        self.index
            .nearest_one::<SquaredEuclidean>(&[p.x, p.y, p.z])
            .item as usize
    }

    /// The states from the root to `i`.
    pub(super) fn branch(&self, mut i: usize) -> Vec<Vector3<f64>> {
        let mut out = vec![self.states[i]];
        while let Some(p) = self.parents[i] {
            out.push(self.states[p]);
            i = p;
        }
        out.reverse();
        out
    }

    /// Edges (parent, child) for drawing.
    pub fn edges(&self) -> Vec<[Vector3<f64>; 2]> {
        self.parents
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.map(|p| [self.states[p], self.states[i]]))
            .collect()
    }
}
