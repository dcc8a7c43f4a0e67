//! `kestrel bench plan`: the product planner on generated worlds from ~10³ to ~10⁶ product states
//! (rooms of pillars, finer and larger), with the task φ1 = F r4 ∧ G F grasp ∧ F r0, and the octree's
//! point-lookup time; then every agent of the shipped thesis and warehouse missions at resolutions
//! finer than theirs, where regions hold thousands of leaves.

use std::time::Instant;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::geometry::{Aabb, Shape};
use crate::ltl::{TranslateOptions, parse, translate};
use crate::mission::thesis::embedded_thesis_mission;
use crate::mission::{Mission, inline_task_file};
use crate::plan::{PlanOutcome, plan};
use crate::scenario::prepare_agent;
use crate::world::fts::{ActionSpec, Fts};
use crate::world::octree::Octree;
use crate::world::{Obstacle, Region, World};

#[derive(Debug, Clone, Serialize)]
pub struct PlanRow {
    pub world: String,
    pub octree_leaves: usize,
    pub fts_nodes: usize,
    /// |FTS nodes| × |Büchi states|: the size of the full product.
    pub product_size: u64,
    /// Product states the searches reached.
    pub product_states: usize,
    pub cost: f64,
    /// Median over the repetitions, s (search only; the octree and FTS are built once).
    pub median_s: f64,
    pub max_s: f64,
    /// Octree + FTS + the two dense search tables, bytes.
    pub memory_bytes: usize,
    /// memory_bytes / product_states.
    pub bytes_per_product_state: f64,
    /// Median point → leaf lookup, ns.
    pub lookup_ns: f64,
}

/// One agent of a shipped mission at a given resolution.
#[derive(Debug, Clone, Serialize)]
pub struct MissionPlanRow {
    pub mission: String,
    pub agent: String,
    /// Octree resolution, m.
    pub resolution: f64,
    pub octree_leaves: usize,
    pub fts_nodes: usize,
    pub buchi_states: usize,
    /// |FTS nodes| × |Büchi states|.
    pub product_size: u64,
    /// Product states the searches reached (the prefix search's and every cycle search's).
    pub product_states: usize,
    /// product_states / product_size.
    pub explored_ratio: f64,
    pub cost: f64,
    /// The agent's octree (for its safety radius) and transition system, s.
    pub build_s: f64,
    /// Median and largest search time over the repetitions, s.
    pub median_s: f64,
    pub max_s: f64,
    /// Octree + FTS + the two dense search tables, bytes: what the planner holds at its peak.
    pub memory_bytes: usize,
}

/// Both tables of `kestrel bench plan`.
#[derive(Debug, Clone, Serialize)]
pub struct PlanBench {
    pub pillars: Vec<PlanRow>,
    pub missions: Vec<MissionPlanRow>,
}

const WAREHOUSE: &str = include_str!("../../missions/warehouse_three_agents.toml");
const DELIVER: &str = include_str!("../../specs/deliver.ltl");
const PATROL: &str = include_str!("../../specs/patrol.ltl");

/// The shipped missions and the resolutions they are planned at (m).
const MISSION_CASES: [(&str, f64); 5] = [
    ("thesis_two_agents", 0.1),
    ("thesis_two_agents", 0.05),
    ("thesis_two_agents", 0.025),
    ("warehouse_three_agents", 0.1),
    ("warehouse_three_agents", 0.05),
];

fn shipped_mission(name: &str) -> Option<Mission> {
    let text = match name {
        "thesis_two_agents" => embedded_thesis_mission(),
        _ => inline_task_file(
            &inline_task_file(WAREHOUSE, "../specs/deliver.ltl", DELIVER),
            "../specs/patrol.ltl",
            PATROL,
        ),
    };
    Mission::from_text(name, &text, std::path::Path::new(".")).ok()
}

/// Every agent of the shipped missions at each resolution of [`MISSION_CASES`], `reps` searches each.
pub fn missions(reps: usize) -> Vec<MissionPlanRow> {
    let mut rows = Vec::new();
    for (name, resolution) in MISSION_CASES {
        let Some(mut mission) = shipped_mission(name) else {
            continue;
        };
        mission.world.resolution = resolution;
        for agent in &mission.agents {
            let t = Instant::now();
            let Ok(mut prepared) = prepare_agent(&mission, agent) else {
                continue;
            };
            let build_s = t.elapsed().as_secs_f64();
            let mut times = Vec::new();
            for _ in 0..reps.max(1) {
                let t = Instant::now();
                prepared.solve(mission.planner.suffix_weight);
                times.push(t.elapsed().as_secs_f64());
            }
            times.sort_by(f64::total_cmp);
            let (cost, explored) = match &prepared.outcome {
                PlanOutcome::Found(p) => (p.total_cost, p.product_states),
                _ => (f64::NAN, 0),
            };
            let fts = &prepared.fts;
            let product_size = fts.len() as u64 * prepared.automaton.states.len() as u64;
            rows.push(MissionPlanRow {
                mission: name.to_string(),
                agent: agent.name.clone(),
                resolution,
                octree_leaves: prepared.tree.leaves.len(),
                fts_nodes: fts.len(),
                buchi_states: prepared.automaton.states.len(),
                product_size,
                product_states: explored,
                explored_ratio: explored as f64 / product_size.max(1) as f64,
                cost,
                build_s,
                median_s: times[times.len() / 2],
                max_s: times[times.len() - 1],
                memory_bytes: memory_bytes(&prepared.tree, fts, product_size),
            });
        }
    }
    rows
}

/// Octree + FTS + the prefix and cycle searches' dense tables (24 bytes per product state each).
fn memory_bytes(tree: &Octree, fts: &Fts, product_size: u64) -> usize {
    let fts_bytes = fts.len() * (std::mem::size_of::<Vector3<f64>>() + 16) + fts.edge_count() * 24;
    tree.memory_bytes() + fts_bytes + 2 * product_size as usize * 24
}

/// A room of `n × n` pillars, `size` metres wide, at `resolution`.
pub fn pillar_world(n: usize, size: f64, resolution: f64) -> World {
    let mut obstacles = Vec::new();
    let pitch = size / n as f64;
    for i in 0..n {
        for j in 0..n {
            if (i + j) % 3 == 0 {
                continue;
            }
            obstacles.push(Obstacle {
                name: format!("p{i}_{j}"),
                shape: Shape::Cylinder {
                    center: Vector3::new(
                        (i as f64 + 0.5) * pitch,
                        (j as f64 + 0.5) * pitch,
                        size / 8.0,
                    ),
                    radius: pitch * 0.2,
                    height: size / 4.0,
                },
            });
        }
    }
    let region = |name: &str, x: f64, y: f64| Region {
        name: name.into(),
        shape: Shape::Sphere {
            center: Vector3::new(x * size, y * size, size / 8.0),
            radius: pitch * 0.25,
        },
        props: vec![name.into()],
    };
    World {
        bounds: Aabb::new(Vector3::zeros(), Vector3::new(size, size, size / 4.0)),
        resolution,
        obstacles,
        regions: vec![
            region("r0", 0.02, 0.02),
            region("r3", 0.5, 0.98),
            region("r4", 0.98, 0.5),
        ],
        corridors: Vec::new(),
        building: Default::default(),
    }
}

pub fn run(reps: usize) -> Vec<PlanRow> {
    let cases = [
        (4, 8.0, 0.5),
        (6, 12.0, 0.25),
        (8, 16.0, 0.2),
        (10, 20.0, 0.125),
        (12, 24.0, 0.1),
        (16, 32.0, 0.08),
    ];
    let formula = parse("F r4 & G F grasp & F r0").map(|p| p.formula);
    let Ok(formula) = formula else {
        return Vec::new();
    };
    let Ok(automaton) = translate(&formula, TranslateOptions::default()) else {
        return Vec::new();
    };
    let mut rows = Vec::new();
    for (n, size, res) in cases {
        let world = pillar_world(n, size, res);
        let tree = Octree::build(&world, 0.0);
        let actions = [ActionSpec {
            name: "grasp".into(),
            regions: vec![1],
            duration: 2.0,
        }];
        let fts = Fts::build(&world, &tree, &actions, 0.0);
        let Some(start) = fts.node_at(&tree, &Vector3::new(size * 0.5, size * 0.02, size / 8.0))
        else {
            continue;
        };
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..reps.max(1) {
            let t = Instant::now();
            let outcome = plan(&fts, start, &automaton, 10.0);
            times.push(t.elapsed().as_secs_f64());
            last = Some(outcome);
        }
        times.sort_by(f64::total_cmp);
        let (cost, explored) = match last {
            Some(PlanOutcome::Found(p)) => (p.total_cost, p.product_states),
            _ => (f64::NAN, 0),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let points: Vec<Vector3<f64>> = (0..200_000)
            .map(|_| {
                Vector3::new(
                    rng.random_range(0.0..size),
                    rng.random_range(0.0..size),
                    rng.random_range(0.0..size / 4.0),
                )
            })
            .collect();
        let t = Instant::now();
        for p in &points {
            std::hint::black_box(tree.leaf_at(std::hint::black_box(p)));
        }
        let lookup_ns = t.elapsed().as_secs_f64() * 1e9 / points.len() as f64;
        let product_size = fts.len() as u64 * automaton.states.len() as u64;
        let memory = memory_bytes(&tree, &fts, product_size);
        rows.push(PlanRow {
            world: format!("pillars {n}×{n}, {size} m, resolution {res} m"),
            octree_leaves: tree.leaves.len(),
            fts_nodes: fts.len(),
            product_size,
            product_states: explored,
            cost,
            median_s: times[times.len() / 2],
            max_s: times[times.len() - 1],
            memory_bytes: memory,
            bytes_per_product_state: memory as f64 / explored.max(1) as f64,
            lookup_ns,
        });
    }
    rows
}
