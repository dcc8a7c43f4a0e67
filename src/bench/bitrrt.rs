//! `kestrel bench bitrrt`: 300 seeded BiTRRT queries per benchmark world (missions/bench_boxes.toml,
//! missions/bench_wall.toml), with and without the clearance cost.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::mission;
use crate::motion::bitrrt::{BitrrtOutcome, Space, plan};
use crate::world::octree::Octree;

#[derive(Debug, Clone, Serialize)]
pub struct BitrrtRow {
    pub world: String,
    pub cost: bool,
    pub solved: usize,
    pub runs: usize,
    pub median_ms: f64,
    pub p95_ms: f64,
    pub max_ms: f64,
    /// Median length of the smoothed path, m.
    pub path_length: f64,
    /// Median of the state cost integrated along the smoothed path sampled every 0.01 m.
    pub path_cost: f64,
    /// Median of OMPL's mechanical-work cost of the smoothed path (what OMPL's BiTRRT reports).
    pub mechanical_work: f64,
    /// Median of the smallest exact clearance along the path, m.
    pub min_clearance: f64,
    /// Paths whose dense exact check (every 0.01 m) finds a point inside an obstacle.
    pub collisions: usize,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[((v.len() as f64 - 1.0) * q).round() as usize]
    }
}

/// Runs the suite; missions are read from `missions_dir`.
pub fn run(missions_dir: &Path, runs: usize) -> Result<Vec<BitrrtRow>, mission::LoadError> {
    let mut rows = Vec::new();
    for name in ["bench_boxes", "bench_wall"] {
        let m = mission::load(&missions_dir.join(format!("{name}.toml")))?;
        let agent = &m.agents[0];
        let goal = m
            .world
            .region("goal")
            .map_or(agent.start, |r| r.shape.center());
        let tree = Octree::build(&m.world, agent.safety_radius);
        let space = Space::new(&m.world, &tree, agent.safety_radius);
        for cost in [true, false] {
            let settings = crate::mission::settings::BitrrtSettings {
                clearance_cost: cost,
                ..m.planner.bitrrt.clone()
            };
            let (mut times, mut lengths, mut costs, mut clearances, mut work) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let (mut solved, mut collisions) = (0, 0);
            for seed in 0..runs as u64 {
                let started = Instant::now();
                let limit = settings.time_limit_s;
                let outcome = plan(&space, agent.start, goal, &settings, seed, &|| {
                    started.elapsed().as_secs_f64() > limit
                });
                times.push(started.elapsed().as_secs_f64() * 1e3);
                if let BitrrtOutcome::Found(p) = outcome {
                    solved += 1;
                    lengths.push(p.smoothed.windows(2).map(|w| (w[1] - w[0]).norm()).sum());
                    costs.push(space.path_cost(&p.smoothed, 0.01));
                    work.push(space.mechanical_work(&p.smoothed, 0.01));
                    let c = space.min_clearance(&p.smoothed, 0.01);
                    clearances.push(c);
                    if c < 0.0 {
                        collisions += 1;
                    }
                }
            }
            rows.push(BitrrtRow {
                world: name.to_string(),
                cost,
                solved,
                runs,
                median_ms: median(&mut times.clone()),
                p95_ms: percentile(&mut times.clone(), 0.95),
                max_ms: percentile(&mut times, 1.0),
                path_length: median(&mut lengths),
                path_cost: median(&mut costs),
                mechanical_work: median(&mut work),
                min_clearance: median(&mut clearances),
                collisions,
            });
        }
    }
    Ok(rows)
}
