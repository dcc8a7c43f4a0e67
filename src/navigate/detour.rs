//! Around the other agents in space and time, when no start delay clears a segment: safe-interval
//! planning ([`crate::trajectory::sipp`]) over the octree's free leaves against the motions the
//! others published, the result checked like every candidate segment.

use nalgebra::Vector3;

use crate::geometry::shapes::Shape;
use crate::path::bitrrt::Space;
use crate::trajectory::sipp::{self, SippOutcome, SippQuery, SpaceGraph};
use crate::trajectory::{Occupancy, TimingLimits, Trajectory, first_conflict};
use crate::world::World;
use crate::world::fts::Fts;
use crate::world::octree::Octree;

/// Resolution of the search's checks along time (s), the departures it tries (every s), how far
/// ahead it looks (s) and the states it expands at most.
const DT_S: f64 = 0.05;
const WAIT_STEP_S: f64 = 0.1;
const HORIZON_S: f64 = 60.0;
const MAX_EXPANSIONS: usize = 5_000;

/// The octree's free leaves as a graph: the transition system's nodes without actions (their
/// centres) and its moves, with each transition-system node's vertex.
pub struct LeafGraph {
    graph: SpaceGraph,
    vertex: Vec<Option<usize>>,
}

impl LeafGraph {
    pub fn new(fts: &Fts) -> Self {
        let mut vertex = vec![None; fts.len()];
        let mut positions = Vec::new();
        for (n, node) in fts.nodes.iter().enumerate() {
            if node.action.is_none() {
                vertex[n] = Some(positions.len());
                positions.push(fts.positions[n]);
            }
        }
        let edges: Vec<(usize, usize)> = (0..fts.len())
            .filter_map(|n| vertex[n].map(|a| (n, a)))
            .flat_map(|(n, a)| {
                let vertex = &vertex;
                fts.successors(n)
                    .filter_map(move |(m, _)| vertex[m].map(|b| (a, b)))
            })
            .collect();
        Self {
            graph: SpaceGraph::new(positions, &edges),
            vertex,
        }
    }

    /// Where `p` joins the graph: its leaf and the leaves around it (its own leaf's centre may be
    /// where another agent is in the way).
    fn joins(&self, fts: &Fts, tree: &Octree, p: &Vector3<f64>) -> Option<Vec<usize>> {
        let v = fts
            .node_at(tree, p)
            .and_then(|n| self.vertex.get(n).copied().flatten())?;
        Some(std::iter::once(v).chain(self.graph.neighbours(v)).collect())
    }
}

/// One segment to plan around the others: the agent, where it hovers and where it goes.
pub struct DetourRequest<'a> {
    pub world: &'a World,
    pub tree: &'a Octree,
    pub fts: &'a Fts,
    /// The agent's safety radius and the separation margin, m.
    pub radius: f64,
    pub margin: f64,
    pub limits: TimingLimits,
    /// Shapes the segment keeps out of (regions it must not cross), with their margins, m.
    pub keep_out: Vec<(Shape, f64)>,
    /// m.
    pub hold: Vector3<f64>,
    pub goal: Vector3<f64>,
    /// s.
    pub now: f64,
    /// The hover at the goal after arriving (the goal's action), s.
    pub action: f64,
    /// The resolution of the final conflict check, s.
    pub tick_s: f64,
}

/// A segment around the others: the trajectory (arrival hover included), when its motion ends,
/// how many waypoints it passes and how long it waits part-way, s.
pub struct Detour {
    pub trajectory: Trajectory,
    pub motion_end: f64,
    pub waypoints: usize,
    pub waited_s: f64,
}

/// The segment of `request` around `published`, or `None`: no safe arrival within the search's
/// horizon and budget, a way through a corridor (flown by the camera along its axis, which a
/// detour from leaf to leaf is not), or a conflict the final check finds.
pub fn detour(
    graph: &LeafGraph,
    request: &DetourRequest,
    published: &[Occupancy],
) -> Option<Detour> {
    let r = request;
    let start_vertices = graph.joins(r.fts, r.tree, &r.hold)?;
    let goal_vertices = graph.joins(r.fts, r.tree, &r.goal)?;
    let space = Space::new(r.world, r.tree, r.radius).with_keep_out(r.keep_out.clone());
    let edge_ok = |a: &Vector3<f64>, b: &Vector3<f64>| space.valid_edge(a, b);
    let query = SippQuery {
        start: r.hold,
        start_vertices: &start_vertices,
        goal: r.goal,
        goal_vertices: &goal_vertices,
        t0: r.now,
        radius: r.radius,
        margin: r.margin,
        limits: r.limits,
        dt: DT_S,
        wait_step: WAIT_STEP_S,
        horizon: HORIZON_S,
        edge_ok: &edge_ok,
        max_expansions: MAX_EXPANSIONS,
    };
    let SippOutcome::Found {
        trajectory,
        waypoints,
    } = sipp::plan(&graph.graph, &query, published)
    else {
        return None;
    };
    let corridors = &r.world.corridors;
    if trajectory
        .sample(r.tick_s)
        .iter()
        .any(|(_, p)| corridors.iter().any(|c| c.contains(p)))
    {
        return None;
    }
    let motion_end = trajectory.end_time();
    let candidate = trajectory.then_hold(r.action);
    if first_conflict(&candidate, r.radius, published, r.margin, r.tick_s).is_some() {
        return None;
    }
    let waited_s = candidate
        .pieces
        .iter()
        .filter(|p| p.from == p.to && p.start + p.duration <= motion_end + 1e-9)
        .map(|p| p.duration)
        .sum();
    Some(Detour {
        trajectory: candidate,
        motion_end,
        waypoints: waypoints.len(),
        waited_s,
    })
}
