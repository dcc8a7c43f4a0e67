//! `kestrel bench bitrrt`: 300 seeded BiTRRT queries per benchmark world (missions/bench_boxes.toml,
//! missions/bench_wall.toml), with and without the clearance cost.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::mission;
use crate::path::bitrrt::{BitrrtOutcome, Space, plan, resample, smooth, steering_range};
use crate::world::octree::Octree;

#[derive(Debug, Clone, Serialize)]
pub struct BitrrtRow {
    pub world: String,
    pub cost: bool,
    pub solved: usize,
    pub runs: usize,
    /// The search alone, until the trees join (what OMPL's benchmark reports as solve time), ms.
    pub median_ms: f64,
    pub p95_ms: f64,
    pub max_ms: f64,
    /// Shortcutting, smoothing and resampling of the joined path, ms.
    pub smoothing_median_ms: f64,
    pub smoothing_p95_ms: f64,
    /// Search and post-processing together, ms.
    pub total_median_ms: f64,
    pub total_p95_ms: f64,
    /// Median of the iterations (samples drawn) until the trees joined.
    pub iterations: f64,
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
            // The search runs without post-processing, which is timed on its own below.
            let settings = crate::path::bitrrt::settings::BitrrtSettings {
                clearance_cost: cost,
                smoothing: false,
                ..m.planner.bitrrt.clone()
            };
            let range = steering_range(&settings, &m.world);
            let (mut times, mut lengths, mut costs, mut clearances, mut work) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let (mut smoothing, mut totals, mut iterations) = (Vec::new(), Vec::new(), Vec::new());
            let (mut solved, mut collisions) = (0, 0);
            for seed in 0..runs as u64 {
                let started = Instant::now();
                let limit = settings.time_limit_s;
                let outcome = plan(&space, agent.start, goal, &settings, seed, &|| {
                    started.elapsed().as_secs_f64() > limit
                });
                let search_ms = started.elapsed().as_secs_f64() * 1e3;
                times.push(search_ms);
                if let BitrrtOutcome::Found(p) = outcome {
                    solved += 1;
                    iterations.push(p.iterations as f64);
                    let post = Instant::now();
                    let smoothed = smooth(&space, &p.raw, cost);
                    std::hint::black_box(resample(&smoothed, range));
                    let post_ms = post.elapsed().as_secs_f64() * 1e3;
                    smoothing.push(post_ms);
                    totals.push(search_ms + post_ms);
                    lengths.push(smoothed.windows(2).map(|w| (w[1] - w[0]).norm()).sum());
                    costs.push(space.path_cost(&smoothed, 0.01));
                    work.push(space.mechanical_work(&smoothed, 0.01));
                    let c = space.min_clearance(&smoothed, 0.01);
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
                smoothing_median_ms: median(&mut smoothing.clone()),
                smoothing_p95_ms: percentile(&mut smoothing, 0.95),
                total_median_ms: median(&mut totals.clone()),
                total_p95_ms: percentile(&mut totals, 0.95),
                iterations: median(&mut iterations),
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
