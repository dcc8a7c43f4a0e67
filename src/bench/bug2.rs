//! `kestrel bench bug2`: the MF-BUG2 navigator's noise-robustness study (thesis ch. 4, Figs 4.1–4.2),
//! in the metrics of McGuire, de Croon and Tuyls (2019): over laser range noise σ × dropout
//! probability, on seeded random buildings (`buildings.rs`), the success rate (the cue found within
//! the time limit without a contact) and the path length against the omniscient shortest path —
//! kestrel's octree with the full map (free leaves of the map inflated by the safety radius,
//! Dijkstra between leaf centres, then shortened by line of sight), through the same goal estimates
//! in the same order, to the first point within the cue's detection radius. Each run is the full
//! simulator and controller; the buildings and every sensor stream are seeded.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector3;
use serde::Serialize;

use super::buildings::random_building;
use crate::dynamics::sim::{SimSettings, Vehicle};
use crate::mf_bug2::{Bug2Flight, Bug2Task, fly_building};
use crate::mission::Mission;
use crate::seed::derive_seed;
use crate::world::fts::Fts;
use crate::world::octree::Octree;

/// The laser noise levels of the sweep, m.
pub const SIGMAS: [f64; 6] = [0.0, 0.01, 0.02, 0.05, 0.1, 0.2];
/// The dropout probabilities of the sweep.
pub const DROPOUTS: [f64; 3] = [0.0, 0.05, 0.2];
/// Simulated time a search may take, s.
pub const TIME_LIMIT_S: f64 = 900.0;

/// One cell of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    pub sigma_m: f64,
    pub dropout: f64,
    pub runs: usize,
    pub successes: usize,
    pub success_rate: f64,
    /// Runs that touched something.
    pub collisions: usize,
    /// Runs that ran out of time, and runs that ended without the cue (trapped or exhausted).
    pub timeouts: usize,
    pub failed_searches: usize,
    /// BUG2 path over the omniscient path, successful runs.
    pub path_ratio_median: f64,
    pub path_ratio_p95: f64,
    pub time_median_s: f64,
    pub floors_visited_median: f64,
    pub hits_median: f64,
    /// The seeds of the buildings where it failed.
    pub failed_seeds: Vec<u64>,
}

/// One building of the study.
#[derive(Debug, Clone, Serialize)]
pub struct Building {
    pub seed: u64,
    pub floors: usize,
    /// The omniscient path through the same goal estimates to the cue, m.
    pub reference_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub buildings: Vec<Building>,
    pub cells: Vec<Cell>,
    /// What the lower layer keeps between decisions, bytes (the same in every building).
    pub memory_bytes: usize,
    pub wall_time_s: f64,
}

/// The omniscient path length through `waypoints` in `tree`'s free leaves (Dijkstra between leaf
/// centres, shortened by line of sight), the last leg ending at the first point within `stop` m of
/// the last waypoint; `None` if some leg has no path.
pub fn omniscient_length(
    tree: &Octree,
    fts: &Fts,
    waypoints: &[Vector3<f64>],
    stop: f64,
) -> Option<f64> {
    let node = |p: &Vector3<f64>| {
        fts.node_at(tree, p).or_else(|| {
            let leaf = tree.nearest_free_leaf(p)?;
            fts.node_at(tree, &tree.leaf_center(&tree.leaves[leaf]))
        })
    };
    let mut total = 0.0;
    let mut from = *waypoints.first()?;
    for (k, to) in waypoints.iter().enumerate().skip(1) {
        let last_leg = k + 1 == waypoints.len();
        let leg = node(&from)
            .zip(node(to))
            .and_then(|(a, b)| dijkstra(fts, a, b));
        let Some(leg) = leg else {
            // A goal estimate the full map cannot reach (inside furniture, or in a pocket too
            // narrow for the vehicle) is skipped, as the search skips it once found enclosed.
            if last_leg {
                return None;
            }
            continue;
        };
        let mut path: Vec<Vector3<f64>> = leg.into_iter().map(|n| fts.positions[n]).collect();
        path[0] = from;
        if let Some(last) = path.last_mut() {
            *last = *to;
        }
        let path = shortcut(tree, &path);
        let mut length = 0.0;
        for s in path.windows(2) {
            if last_leg && (s[1] - to).norm() <= stop {
                // The first point of this edge within `stop` of the end.
                let (d, f) = (s[1] - s[0], s[0] - to);
                let (qa, qb, qc) = (
                    d.norm_squared(),
                    2.0 * d.dot(&f),
                    f.norm_squared() - stop * stop,
                );
                let t = if qc <= 0.0 {
                    0.0
                } else {
                    (-qb - (qb * qb - 4.0 * qa * qc).max(0.0).sqrt()) / (2.0 * qa)
                };
                length += d.norm() * t.clamp(0.0, 1.0);
                break;
            }
            length += (s[1] - s[0]).norm();
        }
        total += length;
        from = *to;
    }
    Some(total)
}

fn dijkstra(fts: &Fts, from: usize, to: usize) -> Option<Vec<usize>> {
    let mut dist = vec![f64::INFINITY; fts.len()];
    let mut parent = vec![usize::MAX; fts.len()];
    let mut heap = BinaryHeap::new();
    dist[from] = 0.0;
    heap.push(Reverse((ordered(0.0), from)));
    while let Some(Reverse((d, n))) = heap.pop() {
        let d = f64::from_bits(d);
        if d > dist[n] {
            continue;
        }
        if n == to {
            let mut path = vec![to];
            while let Some(&p) = path.last().map(|&l| &parent[l]) {
                if p == usize::MAX {
                    break;
                }
                path.push(p);
            }
            path.reverse();
            return Some(path);
        }
        for (m, w) in fts.successors(n) {
            if m != n && d + w < dist[m] {
                dist[m] = d + w;
                parent[m] = n;
                heap.push(Reverse((ordered(d + w), m)));
            }
        }
    }
    None
}

/// The `q` quantile of `values` (NaN for none).
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    if sorted.is_empty() {
        f64::NAN
    } else {
        super::dmoc::quantile(&sorted, q)
    }
}

/// A non-negative f64 as bits that order like the number.
fn ordered(x: f64) -> u64 {
    x.to_bits()
}

/// The path with every vertex skipped that the free line of sight allows (greedy, farthest first).
fn shortcut(tree: &Octree, path: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let mut out = vec![path[0]];
    let mut i = 0;
    while i + 1 < path.len() {
        let mut j = path.len() - 1;
        while j > i + 1 && !tree.segment_is_free(&path[i], &path[j]) {
            j -= 1;
        }
        out.push(path[j]);
        i = j;
    }
    out
}

/// The sweep on `runs` buildings from `first_seed`, over `sigmas` × `dropouts`, on `threads`
/// threads; `save` keeps the buildings' missions.
pub fn run(
    runs: usize,
    first_seed: u64,
    sigmas: &[f64],
    dropouts: &[f64],
    threads: usize,
    save: Option<&Path>,
) -> Result<Report, String> {
    let started = std::time::Instant::now();
    let mut missions = Vec::new();
    let mut buildings = Vec::new();
    for seed in first_seed..first_seed + runs as u64 {
        let g = random_building(seed);
        if let Some(dir) = save {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
            let path = dir.join(format!("{}.toml", g.name));
            std::fs::write(&path, &g.text)
                .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        }
        let m = Mission::from_text(&g.name, &g.text, Path::new("."))
            .map_err(|d| format!("generated building {seed} is invalid: {d:?}"))?;
        let task = m
            .agents
            .first()
            .and_then(|a| a.bug2().cloned())
            .ok_or(format!("generated building {seed} has no MF-BUG2 scout"))?;
        let reference =
            reference_length(&m).ok_or(format!("building {seed}: no omniscient path"))?;
        buildings.push(Building {
            seed,
            floors: m.world.building.floors.len(),
            reference_m: reference,
        });
        missions.push((m, task));
    }
    let cells: Vec<(f64, f64)> = sigmas
        .iter()
        .flat_map(|&s| dropouts.iter().map(move |&d| (s, d)))
        .collect();
    let jobs = cells.len() * missions.len();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Bug2Flight>>> = Mutex::new(vec![None; jobs]);
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| {
                loop {
                    let job = next.fetch_add(1, Ordering::Relaxed);
                    if job >= jobs {
                        break;
                    }
                    let (cell, building) = (job / missions.len(), job % missions.len());
                    let (sigma, dropout) = cells[cell];
                    let (mission, task) = &missions[building];
                    let flight = fly(mission, task, sigma, dropout, cell as u64);
                    if let Ok(mut r) = results.lock() {
                        r[job] = Some(flight);
                    }
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| "a worker panicked".to_string())?;
    let mut out = Vec::new();
    for (c, &(sigma, dropout)) in cells.iter().enumerate() {
        let flights: Vec<&Bug2Flight> = (0..missions.len())
            .filter_map(|b| results[c * missions.len() + b].as_ref())
            .collect();
        let ok: Vec<usize> = (0..flights.len()).filter(|&i| flights[i].success).collect();
        let ratios: Vec<f64> = ok
            .iter()
            .map(|&i| flights[i].path_m / buildings[i].reference_m.max(1e-9))
            .collect();
        let times: Vec<f64> = ok.iter().map(|&i| flights[i].duration_s).collect();
        let floors: Vec<f64> = flights.iter().map(|f| f.floors_visited as f64).collect();
        let hits: Vec<f64> = flights.iter().map(|f| f64::from(f.hits)).collect();
        out.push(Cell {
            sigma_m: sigma,
            dropout,
            runs: flights.len(),
            successes: ok.len(),
            success_rate: ok.len() as f64 / flights.len().max(1) as f64,
            collisions: flights.iter().filter(|f| f.contact).count(),
            timeouts: flights.iter().filter(|f| f.outcome.is_none()).count(),
            failed_searches: flights
                .iter()
                .filter(|f| f.outcome.as_ref().is_some_and(|o| !o.success()))
                .count(),
            path_ratio_median: quantile(&ratios, 0.5),
            path_ratio_p95: quantile(&ratios, 0.95),
            time_median_s: quantile(&times, 0.5),
            floors_visited_median: quantile(&floors, 0.5),
            hits_median: quantile(&hits, 0.5),
            failed_seeds: (0..flights.len())
                .filter(|&i| !flights[i].success)
                .map(|i| buildings[i].seed)
                .collect(),
        });
    }
    Ok(Report {
        buildings,
        cells: out,
        memory_bytes: crate::mf_bug2::bug2::Bug2::MEMORY_BYTES,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// The scout's search (`task`, the first agent's) of `mission` with the laser's noise and dropouts
/// set; its sensors seeded by the mission's name and `stream`.
pub fn fly(
    mission: &Mission,
    task: &Bug2Task,
    sigma: f64,
    dropout: f64,
    stream: u64,
) -> Bug2Flight {
    let agent = &mission.agents[0];
    let mut task = task.clone();
    task.laser.sigma = sigma;
    task.laser.dropout = dropout;
    let sim = SimSettings {
        seed: derive_seed(mission.planner.seed, &agent.name, "sim"),
        ..SimSettings::default()
    };
    let mut vehicle = Vehicle::hovering(agent.vehicle.clone(), sim, agent.start, agent.yaw);
    let seed = derive_seed(stream, &mission.name, "sensors");
    fly_building(
        &mut vehicle,
        &mission.world,
        &task,
        &mission.planner.bug2,
        seed,
        TIME_LIMIT_S,
        &|_| Vec::new(),
        &mut |_, _, _| {},
    )
}

/// The omniscient path of `mission`'s scout: from its start through each floor's goal estimate in
/// the search's order, to within the cue's radius (or to the last goal estimate).
pub fn reference_length(mission: &Mission) -> Option<f64> {
    let agent = mission.agents.first()?;
    let task = agent.bug2()?;
    let building = &mission.world.building;
    let tree = Octree::build(&mission.world, agent.safety_radius);
    let fts = Fts::build(&mission.world, &tree, &[], 0.0);
    let first = building.floor_at(agent.start.z)?;
    let order: Vec<usize> = match task.direction {
        crate::mf_bug2::Direction::Up => (first..building.floors.len()).collect(),
        crate::mf_bug2::Direction::Down => (0..=first).rev().collect(),
    };
    let mut waypoints = vec![agent.start];
    for &f in &order {
        let g = task.goals[f];
        waypoints.push(Vector3::new(
            g.x,
            g.y,
            building.floors[f].level + task.altitude,
        ));
    }
    let stop = match task.cue.and_then(|c| building.cues.get(c)) {
        Some(cue) => {
            if let Some(last) = waypoints.last_mut() {
                *last = cue.position;
            }
            cue.radius
        }
        None => mission.planner.bug2.goal_tolerance,
    };
    omniscient_length(&tree, &fts, &waypoints, stop)
}
