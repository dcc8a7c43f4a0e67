//! From a mission to the algorithms' inputs, in one place for every command and the agent: an agent's
//! configuration-space octree, transition system, automaton and optimal lasso (the plan as steps —
//! leaf centre, propositions, action — and waypoints), and the chapter-3 DMOC problem of a mission
//! and its solve ([`dmoc`]). The algorithm modules never see the file format; this module is the one
//! that maps it onto them.

pub mod dmoc;

use nalgebra::Vector3;

use crate::dmoc::so3xr3::{ShapeObstacle, So3xr3Problem, SphereObstacle};
use crate::geometry::shapes::Shape;
use crate::ltl::{BuchiAutomaton, TranslateError, TranslateOptions, translate};
use crate::mission::{Agent, Mission};
use crate::plan::{PlanOutcome, Product, Step, plan, plan_from};
use crate::world::World;
use crate::world::fts::{ActionSpec, Fts};
use crate::world::octree::{MAX_REGIONS, Octree};

/// One step of an agent's plan, as the executive and the user see it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlanStep {
    /// Centre of the octree leaf, m.
    pub position: [f64; 3],
    /// Propositions true there (regions, and the action while it is performed).
    pub props: Vec<String>,
    /// The action performed at this step, if any.
    pub action: Option<String>,
    /// Büchi state after the step.
    pub buchi: usize,
}

/// Everything planning produced for one agent.
#[derive(Debug, Clone)]
pub struct AgentPlan {
    pub agent: String,
    pub tree: Octree,
    pub fts: Fts,
    pub automaton: BuchiAutomaton,
    pub start_node: Option<usize>,
    pub outcome: PlanOutcome,
}

impl AgentPlan {
    fn steps(&self, steps: &[Step]) -> Vec<PlanStep> {
        steps
            .iter()
            .map(|s| {
                let node = self.fts.nodes[s.node];
                let p = self.fts.positions[s.node];
                PlanStep {
                    position: [p.x, p.y, p.z],
                    props: self
                        .fts
                        .label_names(s.node)
                        .into_iter()
                        .map(str::to_string)
                        .collect(),
                    action: node
                        .action
                        .map(|a| self.fts.actions[a as usize].name.clone()),
                    buchi: s.buchi,
                }
            })
            .collect()
    }

    /// (prefix, suffix) as plan steps, when a plan was found.
    pub fn lasso(&self) -> Option<(Vec<PlanStep>, Vec<PlanStep>)> {
        match &self.outcome {
            PlanOutcome::Found(p) => Some((self.steps(&p.prefix), self.steps(&p.suffix))),
            _ => None,
        }
    }
}

/// Waypoints of a step sequence: where the propositions change, an action happens, or the path turns.
pub fn waypoints(steps: &[PlanStep]) -> Vec<PlanStep> {
    let mut out: Vec<PlanStep> = Vec::new();
    for (i, s) in steps.iter().enumerate() {
        let keep = i == 0
            || i + 1 == steps.len()
            || s.props != steps[i - 1].props
            || s.action.is_some()
            || {
                let (a, b, c) = (
                    Vector3::from(steps[i - 1].position),
                    Vector3::from(s.position),
                    Vector3::from(steps[i + 1].position),
                );
                let (u, v) = (b - a, c - b);
                u.norm() > 0.0 && v.norm() > 0.0 && u.normalize().dot(&v.normalize()) < 0.999
            };
        if keep && out.last().is_none_or(|l| l != s) {
            out.push(s.clone());
        }
    }
    out
}

/// The indices (into the world's regions) of the regions `agent`'s plan reads: those whose
/// propositions its task mentions, and those where its actions may be performed. In a world of
/// more regions than an octree tags, each agent's octree holds only these ([`plan_regions`]).
pub fn agent_regions(mission: &Mission, agent: &Agent) -> Vec<usize> {
    mission.world.regions_read(
        &agent.task.formula.atoms(),
        agent
            .actions
            .iter()
            .flat_map(|a| a.regions.iter().map(String::as_str)),
    )
}

/// The regions of `agent`'s octree: every region of a world of at most [`MAX_REGIONS`] (the
/// octree tags leaves with all of them, as it always has), else only [`agent_regions`].
pub fn plan_regions(mission: &Mission, agent: &Agent) -> Vec<usize> {
    if mission.world.regions.len() <= MAX_REGIONS {
        (0..mission.world.regions.len()).collect()
    } else {
        agent_regions(mission, agent)
    }
}

/// The world as `agent`'s plan sees it: every obstacle, corridor and floor, and the regions of
/// [`plan_regions`] — in a world of more than [`MAX_REGIONS`], only those its task reads, so its
/// octree splits only around those and planning time does not grow with the regions its task
/// does not mention.
pub fn agent_world(mission: &Mission, agent: &Agent) -> World {
    let world = &mission.world;
    World {
        bounds: world.bounds,
        resolution: world.resolution,
        obstacles: world.obstacles.clone(),
        regions: plan_regions(mission, agent)
            .into_iter()
            .map(|i| world.regions[i].clone())
            .collect(),
        corridors: world.corridors.clone(),
        building: world.building.clone(),
    }
}

/// The octree (for the agent's safety radius, over [`agent_world`]), transition system and
/// automaton of `agent`, without the search; [`AgentPlan::solve`] runs it.
pub fn prepare_agent(mission: &Mission, agent: &Agent) -> Result<AgentPlan, TranslateError> {
    prepare_agent_in(
        mission,
        agent,
        Octree::build(&agent_world(mission, agent), agent.safety_radius),
    )
}

/// As [`prepare_agent`], with the configuration-space octree of [`agent_world`] already built
/// (agents with equal safety radii and regions share one octree; see [`octrees_by_radius`]).
pub fn prepare_agent_in(
    mission: &Mission,
    agent: &Agent,
    tree: Octree,
) -> Result<AgentPlan, TranslateError> {
    let world = &agent_world(mission, agent);
    let actions: Vec<ActionSpec> = agent
        .actions
        .iter()
        .map(|a| ActionSpec {
            name: a.name.clone(),
            regions: a
                .regions
                .iter()
                .filter_map(|r| world.regions.iter().position(|g| &g.name == r))
                .collect(),
            duration: a.duration,
        })
        .collect();
    let fts = Fts::build(world, &tree, &actions, mission.planner.clearance_penalty);
    let automaton = translate(&agent.task.formula, TranslateOptions::default())?;
    let start_node = fts.node_at(&tree, &agent.start);
    Ok(AgentPlan {
        agent: agent.name.clone(),
        tree,
        fts,
        automaton,
        start_node,
        outcome: PlanOutcome::NoAcceptingRun,
    })
}

impl AgentPlan {
    /// The optimal lasso from where a run under way is — the node at `position` and the Büchi
    /// states `buchi` its monitor holds there — in the world with `closed` shapes (each with its
    /// margin, m) no longer entered: no edge into a node whose centre lies within the margin of
    /// one. Node ids are those of [`AgentPlan::fts`], so [`AgentPlan::lasso`] reads the result
    /// once stored in `outcome`.
    pub fn revise(
        &self,
        position: &Vector3<f64>,
        buchi: &[usize],
        closed: &[(Shape, f64)],
        suffix_weight: f64,
    ) -> PlanOutcome {
        self.revise_with(&self.automaton, position, buchi, closed, suffix_weight)
    }

    /// [`AgentPlan::revise`] for another automaton over the same transition system: the
    /// conjunction of tasks an agent flies once it took one over ([`crate::ltl::conjunction`]).
    pub fn revise_with(
        &self,
        automaton: &BuchiAutomaton,
        position: &Vector3<f64>,
        buchi: &[usize],
        closed: &[(Shape, f64)],
        suffix_weight: f64,
    ) -> PlanOutcome {
        let Some(node) = self.fts.node_at(&self.tree, position) else {
            return PlanOutcome::StartBlocked;
        };
        let fts = &self.fts;
        let is_closed = |n: usize| {
            closed
                .iter()
                .any(|(shape, margin)| shape.signed_distance(&fts.positions[n]) < *margin)
        };
        let open = fts.without_entering(is_closed);
        if !is_closed(node) {
            return plan_from(&open, node, Some(buchi), automaton, suffix_weight);
        }
        // Inside a closed region (or within its margin): the cheapest way out through it first,
        // read by the automaton as it is flown, then the plan from where it leaves.
        let Some((way, cost)) = way_out(fts, node, &is_closed) else {
            return plan_from(&open, node, Some(buchi), automaton, suffix_weight);
        };
        let product = Product::new(fts, automaton);
        let mut states = buchi.to_vec();
        let mut steps = Vec::with_capacity(way.len());
        let mut out = Vec::new();
        for (k, &n) in way.iter().enumerate() {
            if k > 0 {
                let from = way[k - 1];
                let mut next = Vec::new();
                for &q in &states {
                    product.successors(product.id(from, q), &mut out);
                    next.extend(
                        out.iter()
                            .map(|&(t, _)| product.split(t))
                            .filter(|s| s.node == n)
                            .map(|s| s.buchi),
                    );
                }
                next.sort_unstable();
                next.dedup();
                states = next;
            }
            let Some(&first) = states.first() else {
                return PlanOutcome::Unsatisfiable;
            };
            steps.push(Step {
                node: n,
                buchi: first,
            });
        }
        let exit = way[way.len() - 1];
        match plan_from(&open, exit, Some(&states), automaton, suffix_weight) {
            PlanOutcome::Found(mut p) => {
                steps.pop();
                steps.append(&mut p.prefix);
                p.prefix = steps;
                p.prefix_cost += cost;
                p.total_cost += cost;
                PlanOutcome::Found(p)
            }
            other => other,
        }
    }

    /// Searches the product for the optimal lasso with suffix weight β.
    pub fn solve(&mut self, suffix_weight: f64) {
        self.outcome = match self.start_node {
            Some(s) => plan(&self.fts, s, &self.automaton, suffix_weight),
            None => PlanOutcome::StartBlocked,
        };
    }
}

/// The cheapest path from `start` through nodes for which `closed` holds to the first node for
/// which it does not (Dijkstra over the transition system), with its cost; `None` when the closed
/// nodes around `start` lead nowhere else.
fn way_out(fts: &Fts, start: usize, closed: &dyn Fn(usize) -> bool) -> Option<(Vec<usize>, f64)> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let mut cost = vec![f64::INFINITY; fts.len()];
    let mut parent = vec![usize::MAX; fts.len()];
    let mut heap = BinaryHeap::new();
    cost[start] = 0.0;
    // Non-negative costs order like their bits.
    heap.push(Reverse((0.0f64.to_bits(), start)));
    while let Some(Reverse((bits, n))) = heap.pop() {
        let c = f64::from_bits(bits);
        if c > cost[n] {
            continue;
        }
        if !closed(n) {
            let mut path = vec![n];
            while let Some(&p) = path.last().map(|&m| &parent[m]) {
                if p == usize::MAX {
                    break;
                }
                path.push(p);
            }
            path.reverse();
            return Some((path, c));
        }
        for (t, w) in fts.successors(n) {
            if c + w < cost[t] {
                cost[t] = c + w;
                parent[t] = n;
                heap.push(Reverse(((c + w).to_bits(), t)));
            }
        }
    }
    None
}

/// One configuration-space octree per distinct (safety radius, [`plan_regions`]) among `agents`,
/// in first-use order, with the agents (by position in `agents`) each serves.
pub fn octrees_by_radius<'a>(
    mission: &Mission,
    agents: impl IntoIterator<Item = &'a Agent>,
) -> Vec<(f64, Vec<usize>, Octree)> {
    let mut keys: Vec<(f64, Vec<usize>)> = Vec::new();
    let mut out: Vec<(f64, Vec<usize>, Octree)> = Vec::new();
    for (k, a) in agents.into_iter().enumerate() {
        let key = (a.safety_radius, plan_regions(mission, a));
        match keys.iter().position(|x| *x == key) {
            Some(i) => out[i].1.push(k),
            None => {
                keys.push(key);
                let tree = Octree::build(&agent_world(mission, a), a.safety_radius);
                out.push((a.safety_radius, vec![k], tree));
            }
        }
    }
    out
}

/// Plans `agent` of `mission` (the octree is built for the agent's safety radius).
pub fn plan_agent(mission: &Mission, agent: &Agent) -> Result<AgentPlan, TranslateError> {
    let mut p = prepare_agent(mission, agent)?;
    p.solve(mission.planner.suffix_weight);
    Ok(p)
}

/// Why a mission has no DMOC problem of the asked kind.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("the mission has no agent")]
    NoAgent,
    #[error("the mission has no region")]
    NoRegion,
    #[error("no region named {0}")]
    UnknownRegion(String),
}

/// The start of the mission's first agent and the centre of region `to` (default: the first).
pub fn dmoc_ends(
    mission: &Mission,
    to: Option<&str>,
) -> Result<(Vector3<f64>, Vector3<f64>), ScenarioError> {
    let agent = mission.agents.first().ok_or(ScenarioError::NoAgent)?;
    let region = match to {
        Some(name) => mission
            .world
            .region(name)
            .ok_or_else(|| ScenarioError::UnknownRegion(name.to_string()))?,
        None => mission
            .world
            .regions
            .first()
            .ok_or(ScenarioError::NoRegion)?,
    };
    Ok((agent.start, region.shape.center()))
}

/// The so3xr3 problem of `mission`: its first agent from its start to the centre of region `to`
/// (default: the first region), past the mission's obstacles: spheres as |p − c|² ≥ r² rows, boxes and
/// cylinders through their signed distance.
pub fn dmoc_problem(mission: &Mission, to: Option<&str>) -> Result<So3xr3Problem, ScenarioError> {
    let agent = mission.agents.first().ok_or(ScenarioError::NoAgent)?;
    let (start, goal) = dmoc_ends(mission, to)?;
    let (mut obstacles, mut shaped) = (Vec::new(), Vec::new());
    for o in &mission.world.obstacles {
        match o.shape {
            Shape::Sphere { center, radius } => obstacles.push(SphereObstacle {
                center,
                radius: radius + agent.safety_radius,
            }),
            shape => shaped.push(ShapeObstacle {
                shape,
                margin: agent.safety_radius,
            }),
        }
    }
    let settings = &mission.planner.dmoc;
    let duration = settings
        .duration_s
        .unwrap_or_else(|| ((goal - start).norm() / settings.cruise_speed).max(1.0));
    Ok(So3xr3Problem {
        vehicle: agent.vehicle.clone(),
        phases: settings.phases as usize,
        duration,
        start,
        goal,
        obstacles,
        corridor: Vec::new(),
        shaped,
    })
}
