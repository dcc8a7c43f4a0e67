//! The upper layer of MF-BUG2 (thesis ch. 4): Dijkstra over the graph of known passages. Its
//! nodes are the current position, each passage on each floor it connects, and the goal estimate
//! of the floor to reach; in-floor edges cost the straight-line distance (the walls are unknown),
//! vertical edges the difference of the floors' levels. A passage found unreachable on a floor is
//! left out of that floor, and the route is planned again.

use nalgebra::Vector2;
use petgraph::graph::{NodeIndex, UnGraph};

use crate::world::building::Building;

/// A node of the passage graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Node {
    /// Where the agent is, on its floor.
    Here,
    /// Passage `passage` on floor `floor`.
    Passage { passage: usize, floor: usize },
    /// The goal estimate of floor `floor`.
    Goal { floor: usize },
}

/// The passage graph of one query, with node positions.
#[derive(Debug, Clone)]
pub struct PassageGraph {
    pub graph: UnGraph<(Node, Vector2<f64>, usize), f64>,
    here: NodeIndex,
    goal: NodeIndex,
}

/// The cheapest way from here to the goal estimate of the floor to reach.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// The nodes from `Here` to `Goal`, with their horizontal position and floor.
    pub nodes: Vec<(Node, Vector2<f64>, usize)>,
    /// m.
    pub cost: f64,
}

impl Route {
    /// The first passage on the way and the floor it leads to, if the route leaves this floor.
    pub fn next_passage(&self) -> Option<(usize, usize)> {
        self.nodes.windows(2).find_map(|w| match (w[0].0, w[1].0) {
            (
                Node::Passage { passage, .. },
                Node::Passage {
                    passage: next,
                    floor,
                },
            ) if passage == next => Some((passage, floor)),
            _ => None,
        })
    }
}

impl PassageGraph {
    /// The graph for an agent at `here` on floor `floor` that must reach `goal` on floor `target`,
    /// without the (passage, floor) pairs in `blocked`.
    pub fn new(
        building: &Building,
        floor: usize,
        here: Vector2<f64>,
        target: usize,
        goal: Vector2<f64>,
        blocked: &[(usize, usize)],
    ) -> Self {
        let mut graph = UnGraph::new_undirected();
        let here_node = graph.add_node((Node::Here, here, floor));
        let goal_node = graph.add_node((Node::Goal { floor: target }, goal, target));
        let mut passage_nodes: Vec<Vec<(usize, NodeIndex)>> =
            vec![Vec::new(); building.passages.len()];
        for (i, p) in building.passages.iter().enumerate() {
            for &f in &p.floors {
                if !blocked.contains(&(i, f)) {
                    let n = graph.add_node((
                        Node::Passage {
                            passage: i,
                            floor: f,
                        },
                        p.center,
                        f,
                    ));
                    passage_nodes[i].push((f, n));
                }
            }
        }
        // In-floor edges between every pair of nodes on the same floor.
        let nodes: Vec<NodeIndex> = graph.node_indices().collect();
        for (k, &a) in nodes.iter().enumerate() {
            for &b in &nodes[k + 1..] {
                let ((_, pa, fa), (_, pb, fb)) = (graph[a], graph[b]);
                if fa == fb {
                    graph.add_edge(a, b, (pa - pb).norm());
                }
            }
        }
        // Vertical edges between the consecutive floors a passage connects.
        for ends in &mut passage_nodes {
            ends.sort_by_key(|(f, _)| *f);
            for w in ends.windows(2) {
                let (fa, fb) = (w[0].0, w[1].0);
                let lift = (building.floors[fb].level - building.floors[fa].level).abs();
                graph.add_edge(w[0].1, w[1].1, lift);
            }
        }
        Self {
            graph,
            here: here_node,
            goal: goal_node,
        }
    }

    /// The cheapest route, if the goal's floor can be reached through known passages.
    pub fn route(&self) -> Option<Route> {
        let (cost, path) = petgraph::algo::astar(
            &self.graph,
            self.here,
            |n| n == self.goal,
            |e| *e.weight(),
            |_| 0.0,
        )?;
        Some(Route {
            nodes: path.into_iter().map(|n| self.graph[n]).collect(),
            cost,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::building::{Floor, Passage};

    fn three_floors() -> Building {
        let floor = |name: &str, level: f64| Floor {
            name: name.into(),
            level,
            thickness: 0.2,
        };
        let passage = |name: &str, x: f64, y: f64, floors: Vec<usize>| Passage {
            name: name.into(),
            center: Vector2::new(x, y),
            radius: 0.6,
            floors,
        };
        Building {
            floors: vec![floor("g", 0.0), floor("f1", 3.0), floor("f2", 6.0)],
            passages: vec![
                passage("west", 1.0, 5.0, vec![0, 1]),
                passage("east", 9.0, 5.0, vec![0, 1]),
                passage("shaft", 5.0, 9.0, vec![1, 2]),
            ],
            cues: Vec::new(),
        }
    }

    /// Brute force: every passage sequence of up to three hops, costed the same way.
    fn brute_force(
        b: &Building,
        here: Vector2<f64>,
        goal: Vector2<f64>,
        blocked: &[(usize, usize)],
    ) -> Option<f64> {
        let mut best: Option<f64> = None;
        let n = b.passages.len();
        let mut consider = |seq: &[usize]| {
            let (mut at, mut floor, mut cost) = (here, 0usize, 0.0);
            for &p in seq {
                let pass = &b.passages[p];
                if !pass.floors.contains(&floor) || blocked.contains(&(p, floor)) {
                    return;
                }
                let next = *pass.floors.iter().find(|&&f| f != floor).unwrap_or(&floor);
                if blocked.contains(&(p, next)) {
                    return;
                }
                cost += (pass.center - at).norm()
                    + (b.floors[next].level - b.floors[floor].level).abs();
                at = pass.center;
                floor = next;
            }
            if floor == 2 {
                cost += (goal - at).norm();
                best = Some(best.map_or(cost, |c: f64| c.min(cost)));
            }
        };
        for a in 0..n {
            for c in 0..n {
                consider(&[a, c]);
                for d in 0..n {
                    consider(&[a, c, d]);
                }
            }
        }
        best
    }

    #[test]
    fn the_route_is_the_cheapest_passage_sequence_and_avoids_blocked_ones() {
        let b = three_floors();
        let goal = Vector2::new(5.0, 9.5);
        for here in [
            Vector2::new(0.0, 0.0),
            Vector2::new(10.0, 2.0),
            Vector2::new(6.0, 5.0),
        ] {
            for blocked in [
                vec![],
                vec![(0usize, 0usize)],
                vec![(1, 1)],
                vec![(0, 0), (1, 0)],
            ] {
                let g = PassageGraph::new(&b, 0, here, 2, goal, &blocked);
                let route = g.route();
                let expected = brute_force(&b, here, goal, &blocked);
                assert_eq!(route.is_some(), expected.is_some(), "{here:?} {blocked:?}");
                if let (Some(r), Some(e)) = (route, expected) {
                    assert!((r.cost - e).abs() < 1e-9, "{} vs {e}", r.cost);
                    let (p, to) = r.next_passage().expect("leaves the floor");
                    assert_eq!(to, 1);
                    assert!(!blocked.contains(&(p, 0)));
                }
            }
        }
    }
}
