//! `kestrel bitrrt`: one BiTRRT query from an agent's start to a region's centre; the trees and paths
//! are recorded.

use std::path::PathBuf;

use kestrel::path::bitrrt::{BitrrtOutcome, BitrrtSettings, Space, plan};
use kestrel::record;

use super::input::{find_agent, find_region, load_mission};
use super::output::{RecordingTitle, write_recording};
use super::status::{Status, failure, usage_error};

/// Plan one BiTRRT path for an agent, from its start to a region, and record the trees and paths.
///
/// One BiTRRT query from the agent's start to a region's centre in the agent's configuration space
/// (octree + exact obstacle checks), with the clearance cost unless `--no-cost`; records both
/// trees, the raw and the smoothed path and the waypoints.
#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML).
    mission: PathBuf,
    /// The agent (default: the first).
    #[arg(long)]
    agent: Option<String>,
    /// The region to reach (its centre); default: the first region.
    #[arg(long)]
    to: Option<String>,
    /// Plain bidirectional RRT (no clearance cost).
    #[arg(long)]
    no_cost: bool,
    /// Seed (default: the mission's).
    #[arg(long)]
    seed: Option<u64>,
    /// Output recording; default `<mission>-<agent>-bitrrt.rrd`.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

pub fn run(args: Args) -> Status {
    let path = &args.mission;
    let mission = match load_mission(path) {
        Ok(m) => m,
        Err(status) => return status,
    };
    let (agent, region) = match find_agent(&mission, path, args.agent.as_deref())
        .and_then(|(_, a)| Ok((a, find_region(&mission, args.to.as_deref())?)))
    {
        Ok(found) => found,
        Err(status) => return status,
    };
    let tree = kestrel::world::octree::Octree::build(&mission.world, agent.safety_radius);
    let space = Space::new(&mission.world, &tree, agent.safety_radius);
    let settings = BitrrtSettings {
        clearance_cost: !args.no_cost && mission.planner.bitrrt.clearance_cost,
        ..mission.planner.bitrrt.clone()
    };
    let started = std::time::Instant::now();
    let limit = settings.time_limit_s;
    let outcome = plan(
        &space,
        agent.start,
        region.shape.center(),
        &settings,
        args.seed.unwrap_or(mission.planner.seed),
        &|| started.elapsed().as_secs_f64() > limit,
    );
    let ms = started.elapsed().as_secs_f64() * 1e3;
    let found = match outcome {
        BitrrtOutcome::Found(p) => p,
        BitrrtOutcome::NoPath { reason, .. } => {
            return failure(format!("{} to {}: {reason}", agent.name, region.name));
        }
        BitrrtOutcome::InvalidEndpoint { which } => {
            return failure(format!(
                "{} to {}: the {which} is not in free space",
                agent.name, region.name
            ));
        }
    };
    let length: f64 = found
        .smoothed
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .sum();
    println!(
        "{} → {}: {} iterations, {:.2} ms, trees {} + {} states, path {:.2} m ({} waypoints), path cost {:.3}, min clearance {:.3} m",
        agent.name,
        region.name,
        found.iterations,
        ms,
        found.start_tree.states.len(),
        found.goal_tree.states.len(),
        length,
        found.waypoints.len(),
        space.path_cost(&found.smoothed, 0.01),
        space.min_clearance(&found.smoothed, 0.01)
    );
    let out = args
        .output
        .unwrap_or_else(|| PathBuf::from(format!("{}-{}-bitrrt.rrd", mission.name, agent.name)));
    let title = RecordingTitle {
        stream: "bitrrt",
        recording_id: format!("bitrrt-{}-{}", mission.name, agent.name),
        name: format!("{} — {} BiTRRT", mission.name, agent.name),
    };
    let written = write_recording(
        &out,
        &title,
        &record::scene::world_blueprint(),
        &mission,
        |rec| record::plan::log_bitrrt(rec, &format!("agents/{}/bitrrt/0", agent.name), &found),
    );
    match written {
        Ok(()) => {
            println!("wrote {}", out.display());
            Status::SUCCESS
        }
        Err(e) => usage_error(e),
    }
}
