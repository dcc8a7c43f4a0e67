//! `kestrel bench coordination`: seeded random missions in the style users write — 2–4 agents in a
//! room with a few obstacles and 4–7 regions, tasks from the usual patterns drawing on one pool of
//! regions (so agents want the same places) — flown end to end; deadlocks, yields, waits, time lost,
//! makespan against the longest single-agent plan, and separation.

use std::fmt::Write as _;
use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::executive::RunSettings;
use crate::executive::coordinator::{self, RunArgs};
use crate::mission::Mission;

/// A generated mission: its name and TOML text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GeneratedMission {
    pub name: String,
    pub text: String,
}

/// A box obstacle standing on the floor: min and max corners.
type Block = ([f64; 3], [f64; 3]);

/// The random mission of `seed`: always valid (starts and regions clear of the obstacles and of each
/// other), with every task drawn from patrol, response, ordered visits, reach-avoid and actions.
pub fn random_mission(seed: u64) -> GeneratedMission {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // A draw whose regions or starts do not fit is drawn again from the same stream.
    loop {
        if let Some(m) = draw(seed, &mut rng) {
            return m;
        }
    }
}

fn draw(seed: u64, rng: &mut ChaCha8Rng) -> Option<GeneratedMission> {
    let (w, d, h): (f64, f64, f64) = (rng.random_range(4.0..6.0), rng.random_range(3.0..4.5), 2.5);
    let round = |v: f64| (v * 100.0).round() / 100.0;
    let mut blocks: Vec<Block> = Vec::new();
    let mut centres: Vec<([f64; 3], f64)> = Vec::new();
    let clear_of_blocks = |p: &[f64; 3], room: f64, blocks: &[Block]| {
        blocks.iter().all(|(lo, hi)| {
            let dx = (lo[0] - p[0]).max(p[0] - hi[0]).max(0.0);
            let dy = (lo[1] - p[1]).max(p[1] - hi[1]).max(0.0);
            let dz = (lo[2] - p[2]).max(p[2] - hi[2]).max(0.0);
            (dx * dx + dy * dy + dz * dz).sqrt() >= room
        })
    };
    for _ in 0..rng.random_range(2..=5) {
        // Blocks keep 0.8 m from the walls, so every room stays connected around them.
        let sx = rng.random_range(0.4..(w - 2.0).min(1.4));
        let sy = rng.random_range(0.4..(d - 2.0).min(1.4));
        let x = rng.random_range(0.8..w - 0.8 - sx);
        let y = rng.random_range(0.8..d - 0.8 - sy);
        let top = rng.random_range(0.8..h);
        blocks.push((
            [round(x), round(y), 0.0],
            [round(x + sx), round(y + sy), round(top)],
        ));
    }
    let regions = rng.random_range(4..=7);
    let mut attempts = 0;
    while centres.len() < regions && attempts < 2000 {
        attempts += 1;
        let r = round(rng.random_range(0.3..0.45));
        let p = [
            round(rng.random_range(0.6..w - 0.6)),
            round(rng.random_range(0.6..d - 0.6)),
            round(rng.random_range(0.9..1.6)),
        ];
        let apart = centres.iter().all(|(q, rq)| dist(&p, q) >= r + rq + 0.6);
        if apart && clear_of_blocks(&p, r + 0.35, &blocks) {
            centres.push((p, r));
        }
    }
    if centres.len() < 4 {
        return None;
    }
    let agents = rng.random_range(2..=4);
    let mut starts: Vec<[f64; 3]> = Vec::new();
    attempts = 0;
    while starts.len() < agents && attempts < 2000 {
        attempts += 1;
        let p = [
            round(rng.random_range(0.4..w - 0.4)),
            round(rng.random_range(0.4..d - 0.4)),
            round(rng.random_range(0.5..1.5)),
        ];
        let apart = starts.iter().all(|q| dist(&p, q) >= 0.6)
            && centres.iter().all(|(q, r)| dist(&p, q) >= r + 0.25);
        if apart && clear_of_blocks(&p, 0.3, &blocks) {
            starts.push(p);
        }
    }
    if starts.len() < agents {
        return None;
    }
    let name = format!("random_{seed}");
    let mut text = String::new();
    let _ = writeln!(text, "schema_version = 1\nname = \"{name}\"");
    let _ = writeln!(
        text,
        "\n[world]\nbounds = {{ min = [0.0, 0.0, 0.0], max = [{}, {}, {h}] }}\nresolution = 0.1",
        round(w),
        round(d)
    );
    for (i, (lo, hi)) in blocks.iter().enumerate() {
        let _ = writeln!(
            text,
            "\n[[world.obstacles]]\nname = \"block{i}\"\nshape = \"box\"\nmin = {lo:?}\nmax = {hi:?}"
        );
    }
    for (i, (c, r)) in centres.iter().enumerate() {
        let _ = writeln!(
            text,
            "\n[[world.regions]]\nname = \"r{i}\"\nshape = \"sphere\"\ncenter = {c:?}\nradius = {r}"
        );
    }
    let _ = writeln!(text, "\n[planner]\nseed = {seed}\ncycles = 2");
    let n = centres.len();
    for (k, start) in starts.iter().enumerate() {
        // Three distinct regions of the shared pool.
        let a = rng.random_range(0..n);
        let b = (a + rng.random_range(1..n)) % n;
        let c = (0..n).find(|&c| c != a && c != b).unwrap_or(a);
        let (task, actions) = match rng.random_range(0..5) {
            0 => (format!("G F r{a} & G F r{b}"), String::new()),
            1 => (format!("G F r{a} & G (r{a} -> F r{b})"), String::new()),
            2 => (format!("F (r{a} & F r{b})"), String::new()),
            3 => (format!("F r{a} & F r{b} & G !r{c}"), String::new()),
            _ => (
                format!("G F work & G F r{a}"),
                format!(
                    "actions = [{{ name = \"work\", regions = [\"r{b}\"], duration = 1.0 }}]\n"
                ),
            ),
        };
        let _ = writeln!(
            text,
            "\n[[agents]]\nname = \"uav{}\"\nstart = {start:?}\nvehicle = \"crazyflie\"\ntask = '{task}'\nsafety_radius = 0.1\n{actions}",
            k + 1
        );
    }
    Some(GeneratedMission { name, text })
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// One random mission flown.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CoordinationRun {
    pub seed: u64,
    pub agents: usize,
    pub ok: bool,
    pub satisfied: usize,
    /// Failures that are a cycle of waits ("blocked by").
    pub deadlocks: usize,
    pub waits: u32,
    pub yields: u32,
    pub lost_s: f64,
    /// When the last agent finished, s of simulated time.
    pub makespan_s: f64,
    pub min_separation_m: f64,
    pub required_separation_m: f64,
    pub failures: Vec<String>,
}

/// The whole benchmark: the runs and their summary.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CoordinationBench {
    pub missions: usize,
    pub all_satisfied: usize,
    pub deadlocks: usize,
    pub separation_violations: usize,
    pub yields: u32,
    pub waits: u32,
    pub lost_s_median: f64,
    pub makespan_s_median: f64,
    pub wall_s: f64,
    pub runs: Vec<CoordinationRun>,
}

/// Flies `missions` random missions from seed `first_seed` on, each in its own run folder under the
/// system's temporary folder (removed afterwards); with `save`, each mission file is kept there.
pub fn run(
    missions: usize,
    first_seed: u64,
    save: Option<&Path>,
) -> Result<CoordinationBench, String> {
    let base =
        std::env::temp_dir().join(format!("kestrel-bench-coordination-{}", std::process::id()));
    let started = std::time::Instant::now();
    let mut runs = Vec::new();
    for seed in first_seed..first_seed + missions as u64 {
        let generated = random_mission(seed);
        let mission = Mission::from_text(&generated.name, &generated.text, Path::new("."))
            .map_err(|d| format!("generated mission {seed} is invalid ({} problems)", d.len()))?;
        // The agents load the mission from a file, as they do in any run.
        let file = base.join(format!("{}.toml", generated.name));
        std::fs::create_dir_all(&base)
            .and_then(|()| std::fs::write(&file, &generated.text))
            .map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        let args = RunArgs {
            mission_path: Some(file.clone()),
            mission,
            out: Some(base.join(&generated.name)),
            recording_id: None,
            settings: RunSettings::default(),
            progress: false,
        };
        let outcome = coordinator::run(&args).map_err(|e| e.to_string())?;
        runs.push(summarize(seed, &outcome.report));
        let _ = std::fs::remove_dir_all(base.join(&generated.name));
        if let Some(dir) = save {
            let kept = dir.join(format!("{}.toml", generated.name));
            std::fs::create_dir_all(dir)
                .and_then(|()| std::fs::copy(&file, &kept))
                .map_err(|e| format!("cannot write {}: {e}", kept.display()))?;
        }
        let _ = std::fs::remove_file(&file);
    }
    let _ = std::fs::remove_dir_all(&base);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    Ok(CoordinationBench {
        missions: runs.len(),
        all_satisfied: runs.iter().filter(|r| r.satisfied == r.agents).count(),
        deadlocks: runs.iter().map(|r| r.deadlocks).sum(),
        separation_violations: runs
            .iter()
            .filter(|r| r.min_separation_m < r.required_separation_m)
            .count(),
        yields: runs.iter().map(|r| r.yields).sum(),
        waits: runs.iter().map(|r| r.waits).sum(),
        lost_s_median: median(runs.iter().map(|r| r.lost_s).collect()),
        makespan_s_median: median(runs.iter().map(|r| r.makespan_s).collect()),
        wall_s: started.elapsed().as_secs_f64(),
        runs,
    })
}

/// What one run's report says about coordination.
pub fn summarize(seed: u64, report: &crate::executive::report::Report) -> CoordinationRun {
    let agents = &report.agents;
    CoordinationRun {
        seed,
        agents: agents.len(),
        ok: report.ok,
        satisfied: agents.iter().filter(|a| a.agent.satisfied).count(),
        deadlocks: report
            .failures
            .iter()
            .filter(|f| f.contains("blocked by"))
            .count(),
        waits: agents.iter().map(|a| a.agent.waits).sum(),
        yields: agents.iter().map(|a| a.agent.yields).sum(),
        lost_s: agents.iter().map(|a| a.agent.lost_s).sum(),
        makespan_s: report.sim_time_s,
        min_separation_m: agents
            .iter()
            .map(|a| a.min_separation_m)
            .fold(f64::INFINITY, f64::min),
        required_separation_m: agents
            .iter()
            .map(|a| a.required_separation_m)
            .fold(0.0, f64::max),
        failures: report.failures.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_missions_are_valid_and_reproducible() {
        for seed in 0..40 {
            let m = random_mission(seed);
            assert_eq!(m, random_mission(seed));
            let mission = Mission::from_text(&m.name, &m.text, Path::new("."))
                .unwrap_or_else(|d| panic!("seed {seed}: {:?}\n{}", d, m.text));
            assert!((2..=4).contains(&mission.agents.len()));
            assert!(
                (4..=7).contains(&mission.world.regions.len()),
                "seed {seed}"
            );
        }
    }
}
