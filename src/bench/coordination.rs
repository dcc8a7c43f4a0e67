//! `kestrel bench coordination`: seeded random missions in the style users write — 2–4 agents in a
//! room with a few obstacles and 4–7 regions, tasks from the usual patterns drawing on one pool of
//! regions (so agents want the same places) — flown end to end; deadlocks, yields, waits, time lost,
//! makespan against the longest single-agent plan, and separation.

use std::fmt::Write as _;
use std::ops::{Range, RangeInclusive};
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
    generate(seed, &ROOMS)
}

/// The crowded variant of seed `seed`: 3–4 agents in a smaller room (3.5–5 m × 2.5–3.5 m) with
/// small regions (radius 0.25–0.35 m), half of the agents starting — and so coming home to hover —
/// inside a region the others' tasks may need, and actions of 2–6 s: the shapes in which agents
/// hover in each other's way.
pub fn crowded_mission(seed: u64) -> GeneratedMission {
    generate(seed, &CROWDED)
}

/// A family of generated missions: what is drawn, from which ranges (m, s).
struct Style {
    /// Mission names are `{prefix}_{seed}`.
    prefix: &'static str,
    /// Mixed into the seed, so families draw unrelated missions.
    stream: u64,
    width: Range<f64>,
    depth: Range<f64>,
    boxes: RangeInclusive<usize>,
    regions: RangeInclusive<usize>,
    radii: Range<f64>,
    /// Least room between two regions.
    spacing: f64,
    agents: RangeInclusive<usize>,
    /// Whether the first half of the agents start at the centres of regions (their homes).
    homes_in_regions: bool,
    /// The action's duration: drawn from this range, or 1 s.
    action: Option<Range<f64>>,
}

const ROOMS: Style = Style {
    prefix: "random",
    stream: 0,
    width: 4.0..6.0,
    depth: 3.0..4.5,
    boxes: 2..=5,
    regions: 4..=7,
    radii: 0.3..0.45,
    spacing: 0.6,
    agents: 2..=4,
    homes_in_regions: false,
    action: None,
};

const CROWDED: Style = Style {
    prefix: "crowded",
    stream: 0x00c0_ffee_0000_0000,
    width: 3.5..5.0,
    depth: 2.5..3.5,
    boxes: 1..=3,
    regions: 4..=6,
    radii: 0.25..0.35,
    spacing: 0.4,
    agents: 3..=4,
    homes_in_regions: true,
    action: Some(2.0..6.0),
};

fn generate(seed: u64, style: &Style) -> GeneratedMission {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ style.stream);
    // A draw whose regions or starts do not fit is drawn again from the same stream.
    loop {
        if let Some(m) = draw(seed, style, &mut rng) {
            return m;
        }
    }
}

fn draw(seed: u64, style: &Style, rng: &mut ChaCha8Rng) -> Option<GeneratedMission> {
    let (w, d, h): (f64, f64, f64) = (
        rng.random_range(style.width.clone()),
        rng.random_range(style.depth.clone()),
        2.5,
    );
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
    for _ in 0..rng.random_range(style.boxes.clone()) {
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
    let regions = rng.random_range(style.regions.clone());
    let mut attempts = 0;
    while centres.len() < regions && attempts < 2000 {
        attempts += 1;
        let r = round(rng.random_range(style.radii.clone()));
        let p = [
            round(rng.random_range(0.6..w - 0.6)),
            round(rng.random_range(0.6..d - 0.6)),
            round(rng.random_range(0.9..1.6)),
        ];
        let apart = centres
            .iter()
            .all(|(q, rq)| dist(&p, q) >= r + rq + style.spacing);
        if apart && clear_of_blocks(&p, r + 0.35, &blocks) {
            centres.push((p, r));
        }
    }
    if centres.len() < 4 {
        return None;
    }
    let agents = rng.random_range(style.agents.clone());
    // With homes in regions, half of the agents start at the centre of a region of their own.
    let homes = if style.homes_in_regions {
        agents / 2
    } else {
        0
    };
    let mut starts: Vec<[f64; 3]> = centres.iter().take(homes).map(|(c, _)| *c).collect();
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
    let name = format!("{}_{seed}", style.prefix);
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
        // Never told to avoid the region it starts in (its home).
        let home = (k < homes).then_some(k);
        let c = (0..n)
            .find(|&c| c != a && c != b && Some(c) != home)
            .unwrap_or(a);
        let (task, actions) = match rng.random_range(0..5) {
            0 => (format!("G F r{a} & G F r{b}"), String::new()),
            1 => (format!("G F r{a} & G (r{a} -> F r{b})"), String::new()),
            2 => (format!("F (r{a} & F r{b})"), String::new()),
            3 => (format!("F r{a} & F r{b} & G !r{c}"), String::new()),
            _ => (
                format!("G F work & G F r{a}"),
                format!(
                    "actions = [{{ name = \"work\", regions = [\"r{b}\"], duration = {:.1} }}]\n",
                    style
                        .action
                        .clone()
                        .map_or(1.0, |range| rng.random_range(range))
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

/// Regions of the fleet hall, each agent patrolling two of them.
const HALL_REGIONS: usize = 12;

/// The fleet hall: 20 m × 20 m × 3 m with a 4 × 4 grid of pillars, 12 regions between them, and `n`
/// agents starting in a row across the hall, each patrolling two regions (`G F ri & G F rj`) once:
/// agent a the regions a mod 12 and (5a + 3) mod 12 (the shipped `missions/fleet_hall_*.toml`).
pub fn fleet_hall(n: usize) -> GeneratedMission {
    hall(format!("fleet_hall_{n}"), n, |a| {
        let i = a % HALL_REGIONS;
        let j = (5 * a + 3) % HALL_REGIONS;
        (i, if j == i { (j + 1) % HALL_REGIONS } else { j })
    })
}

/// The fleet hall with its patrol tasks drawn from `draw`: each agent two distinct regions, uniformly
/// (so regions are shared unevenly, as in a user's fleet, not the shipped hall's even spread).
pub fn fleet_hall_drawn(n: usize, draw: u64) -> GeneratedMission {
    let mut rng = ChaCha8Rng::seed_from_u64(draw);
    let tasks: Vec<(usize, usize)> = (0..n)
        .map(|_| {
            let i = rng.random_range(0..HALL_REGIONS);
            let j = (i + rng.random_range(1..HALL_REGIONS)) % HALL_REGIONS;
            (i, j)
        })
        .collect();
    hall(format!("fleet_hall_{n}_draw{draw}"), n, |a| tasks[a])
}

/// The hall of `n` agents named `name`, agent a patrolling the regions `tasks(a)`.
fn hall(name: String, n: usize, tasks: impl Fn(usize) -> (usize, usize)) -> GeneratedMission {
    // The schema line of the shipped missions (`missions/fleet_hall_{8,16}.toml` are these).
    let mut text = format!(
        "#:schema ../schema/mission.schema.json\nschema_version = 1\nname = \"{name}\"\ndescription = \"{n} agents patrolling two regions \
         each in a 20 m x 20 m hall with a grid of 16 pillars.\"\n\n[world]\nbounds = {{ min = \
         [0.0, 0.0, 0.0], max = [20.0, 20.0, 3.0] }}\nresolution = 0.2\n"
    );
    for i in 0..4 {
        for j in 0..4 {
            let _ = writeln!(
                text,
                "\n[[world.obstacles]]\nname = \"pillar{}\"\nshape = \"cylinder\"\ncenter = [{:.1}, \
                 {:.1}, 1.5]\nradius = 0.3\nheight = 3.0",
                4 * i + j,
                f64::from(4 + 4 * i),
                f64::from(4 + 4 * j)
            );
        }
    }
    let spots = [
        (2, 6),
        (2, 10),
        (2, 14),
        (6, 2),
        (10, 2),
        (14, 2),
        (18, 6),
        (18, 10),
        (18, 14),
        (6, 18),
        (10, 18),
        (14, 18),
    ];
    for (r, (x, y)) in spots.iter().enumerate() {
        let _ = writeln!(
            text,
            "\n[[world.regions]]\nname = \"r{r}\"\nshape = \"sphere\"\ncenter = [{:.1}, {:.1}, 1.5]\n\
             radius = 0.4",
            f64::from(*x),
            f64::from(*y)
        );
    }
    let _ = writeln!(text, "\n[planner]\ncycles = 1");
    for a in 0..n {
        let x = 1.0 + 18.0 * a as f64 / (n.max(2) - 1) as f64;
        let (i, j) = tasks(a);
        let _ = writeln!(
            text,
            "\n[[agents]]\nname = \"uav{}\"\nstart = [{x:.2}, 10.0, 0.5]\nvehicle = \"crazyflie\"\n\
             task = 'G F r{i} & G F r{j}'\nsafety_radius = 0.1",
            a + 1
        );
    }
    GeneratedMission { name, text }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// One random mission flown.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CoordinationRun {
    /// The mission's name: its family (`random`, `crowded`) and seed.
    pub name: String,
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
    /// The longest of the agents' runs when each flies its task alone, s of simulated time.
    pub solo_makespan_s: f64,
    /// `makespan_s / solo_makespan_s`: what sharing the space cost.
    pub makespan_ratio: f64,
    pub min_separation_m: f64,
    pub required_separation_m: f64,
    pub failures: Vec<String>,
}

/// One fleet hall flown.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FleetRun {
    /// `fleet_hall_N` (the shipped tasks) or `fleet_hall_N_drawD` (tasks drawn from D).
    pub name: String,
    pub agents: usize,
    pub satisfied: usize,
    pub deadlocks: usize,
    pub waits: u32,
    pub yields: u32,
    pub makespan_s: f64,
    /// The longest of the agents' runs alone, s, and `makespan_s` over it.
    pub solo_makespan_s: f64,
    pub makespan_ratio: f64,
    /// Times the hall was flown (`--hall-reps`); the run is deterministic, so every repetition
    /// flies the same (checked: `repeatable`), and only the wall-clock figures vary.
    pub reps: usize,
    /// Whether every repetition gave the same outcome (satisfied, waits, yields, makespan).
    pub repeatable: bool,
    /// Simulated over wall time: the median of the repetitions, and the slowest and fastest.
    pub speed_vs_real_time: f64,
    pub speed_vs_real_time_min: f64,
    pub speed_vs_real_time_max: f64,
    /// Low-level planning of all agents together, s (planning turns are taken one at a time, so
    /// this is wall time every agent waits for): the median of the repetitions.
    pub ll_planning_s_total: f64,
    /// High-level planning per agent (each in its own process, concurrently), s: median and max.
    pub hl_planning_s_median: f64,
    pub hl_planning_s_max: f64,
    /// Low-level planning per agent over the whole run, s: median.
    pub ll_planning_s_median: f64,
    pub min_separation_m: f64,
    pub required_separation_m: f64,
    /// Wall time from the launch to the first tick, s.
    pub first_tick_s: Option<f64>,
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
    /// Makespan over the longest single-agent run: median and worst.
    pub makespan_ratio_median: f64,
    pub makespan_ratio_max: f64,
    pub wall_s: f64,
    pub runs: Vec<CoordinationRun>,
    pub fleet: Vec<FleetRun>,
}

/// `generated` with only its agent `agent` (the generators write the agents last, each from an
/// `[[agents]]` header on); `None` past the last agent.
fn solo(generated: &GeneratedMission, agent: usize) -> Option<GeneratedMission> {
    let mut blocks = generated.text.split("\n[[agents]]");
    let world = blocks.next()?;
    let own = blocks.nth(agent)?;
    Some(GeneratedMission {
        name: format!("{}-solo{}", generated.name, agent + 1),
        text: format!("{world}\n[[agents]]{own}"),
    })
}

/// The median of `v` (the upper one of an even count), its smallest and its largest; NaN when empty.
pub(crate) fn median_and_range(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    match (v.first(), v.last()) {
        (Some(&lo), Some(&hi)) => (v[v.len() / 2], lo, hi),
        _ => (f64::NAN, f64::NAN, f64::NAN),
    }
}

/// The longest run of `generated`'s agents, each flown alone, s of simulated time.
fn solo_makespan(generated: &GeneratedMission, base: &Path) -> Result<f64, String> {
    let mut longest = 0.0f64;
    for agent in 0.. {
        let Some(alone) = solo(generated, agent) else {
            break;
        };
        longest = longest.max(fly(&alone, base, None)?.sim_time_s);
    }
    Ok(longest)
}

/// Writes `generated` under `base`, flies it there (the agents load it from the file, as in any run)
/// and returns its report; with `save`, the mission file is kept in that folder too.
pub(crate) fn fly(
    generated: &GeneratedMission,
    base: &Path,
    save: Option<&Path>,
) -> Result<crate::executive::report::Report, String> {
    let mission = Mission::from_text(&generated.name, &generated.text, Path::new("."))
        .map_err(|d| format!("{} is invalid ({} problems)", generated.name, d.len()))?;
    let file = base.join(format!("{}.toml", generated.name));
    std::fs::create_dir_all(base)
        .and_then(|()| std::fs::write(&file, &generated.text))
        .map_err(|e| format!("cannot write {}: {e}", file.display()))?;
    let args = RunArgs {
        mission_path: Some(file.clone()),
        mission,
        out: Some(base.join(&generated.name)),
        recording_id: None,
        // The same settings as `kestrel run` with no flags.
        settings: RunSettings::default(),
        progress: false,
        deployment: Default::default(),
    };
    let outcome = coordinator::run(&args).map_err(|e| e.to_string())?;
    let _ = std::fs::remove_dir_all(base.join(&generated.name));
    if let Some(dir) = save {
        let kept = dir.join(format!("{}.toml", generated.name));
        std::fs::create_dir_all(dir)
            .and_then(|()| std::fs::copy(&file, &kept))
            .map_err(|e| format!("cannot write {}: {e}", kept.display()))?;
    }
    let _ = std::fs::remove_file(&file);
    Ok(outcome.report)
}

/// Flies `missions` random missions and `crowded` crowded ones from seed `first_seed` on, then the fleet hall with each of
/// `fleet` agents (its shipped tasks, or with `draws` one hall per draw of the tasks), each in its own run folder under the system's temporary folder (removed
/// afterwards); with `save`, each mission file is kept there.
pub fn run(
    missions: usize,
    crowded: usize,
    first_seed: u64,
    fleet: &[usize],
    draws: &[u64],
    hall_reps: usize,
    save: Option<&Path>,
) -> Result<CoordinationBench, String> {
    let base =
        std::env::temp_dir().join(format!("kestrel-bench-coordination-{}", std::process::id()));
    let started = std::time::Instant::now();
    let mut runs = Vec::new();
    let drawn = (first_seed..first_seed + missions as u64)
        .map(|seed| (seed, random_mission(seed)))
        .chain((first_seed..first_seed + crowded as u64).map(|seed| (seed, crowded_mission(seed))));
    for (seed, generated) in drawn {
        let report = fly(&generated, &base, save)?;
        let mut run = summarize(seed, &report);
        run.solo_makespan_s = solo_makespan(&generated, &base)?;
        run.makespan_ratio = run.makespan_s / run.solo_makespan_s;
        runs.push(run);
    }
    let median = |v: Vec<f64>| median_and_range(v).0;
    let mut fleets = Vec::new();
    let halls = fleet.iter().flat_map(|&n| {
        let drawn = draws.iter().map(move |&d| fleet_hall_drawn(n, d));
        let shipped = draws.is_empty().then(|| fleet_hall(n));
        shipped.into_iter().chain(drawn).map(move |hall| (n, hall))
    });
    for (n, hall) in halls {
        let reports = (0..hall_reps.max(1))
            .map(|_| fly(&hall, &base, save))
            .collect::<Result<Vec<_>, _>>()?;
        let outcome = |r: &crate::executive::report::Report| {
            let s = summarize(0, r);
            (s.satisfied, s.waits, s.yields, r.sim_time_s.to_bits())
        };
        let repeatable = reports.iter().all(|r| outcome(r) == outcome(&reports[0]));
        let speeds = median_and_range(reports.iter().map(|r| r.speed_vs_real_time).collect());
        let ll_total = median(
            reports
                .iter()
                .map(|r| r.agents.iter().map(|a| a.agent.ll_planning_s).sum())
                .collect(),
        );
        // The figures of the repetition of median speed.
        let report = reports
            .iter()
            .find(|r| r.speed_vs_real_time == speeds.0)
            .unwrap_or(&reports[0]);
        let summary = summarize(0, report);
        let solo_makespan_s = solo_makespan(&hall, &base)?;
        let agents = &report.agents;
        fleets.push(FleetRun {
            name: hall.name.clone(),
            agents: n,
            satisfied: summary.satisfied,
            deadlocks: summary.deadlocks,
            waits: summary.waits,
            yields: summary.yields,
            makespan_s: report.sim_time_s,
            solo_makespan_s,
            makespan_ratio: report.sim_time_s / solo_makespan_s,
            reps: reports.len(),
            repeatable,
            speed_vs_real_time: speeds.0,
            speed_vs_real_time_min: speeds.1,
            speed_vs_real_time_max: speeds.2,
            ll_planning_s_total: ll_total,
            hl_planning_s_median: median(agents.iter().map(|a| a.agent.hl_planning_s).collect()),
            hl_planning_s_max: agents
                .iter()
                .map(|a| a.agent.hl_planning_s)
                .fold(0.0, f64::max),
            ll_planning_s_median: median(agents.iter().map(|a| a.agent.ll_planning_s).collect()),
            min_separation_m: summary.min_separation_m,
            required_separation_m: summary.required_separation_m,
            first_tick_s: report.first_tick_s,
            failures: summary.failures,
        });
    }
    let _ = std::fs::remove_dir_all(&base);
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
        makespan_ratio_median: median(runs.iter().map(|r| r.makespan_ratio).collect()),
        makespan_ratio_max: runs.iter().map(|r| r.makespan_ratio).fold(0.0, f64::max),
        wall_s: started.elapsed().as_secs_f64(),
        runs,
        fleet: fleets,
    })
}

/// One MovingAI MAPF instance flown end to end ([`crate::movingai`]).
#[derive(Debug, Clone, serde::Serialize)]
pub struct MapfRun {
    /// The mission's name: map, scenario, number of agents.
    pub name: String,
    pub agents: usize,
    /// Agents whose task was satisfied (their goal reached).
    pub satisfied: usize,
    pub ok: bool,
    /// When the last agent reached its goal, s of simulated time.
    pub makespan_s: f64,
    /// The sum of the agents' flight times to their goals, s, and the same sum when each agent
    /// flies alone; their ratio (1 = no agent lost time to the others).
    pub flowtime_s: f64,
    pub solo_flowtime_s: f64,
    pub flowtime_ratio: f64,
    pub waits: u32,
    pub yields: u32,
    pub wall_s: f64,
    pub speed_vs_real_time: f64,
    /// Wall time from the launch to the first tick, s.
    pub first_tick_s: Option<f64>,
    pub separation_violations: usize,
    pub clearance_violations: usize,
    pub failures: Vec<String>,
}

/// How long each agent of `generated` takes to be done when it flies alone, s of simulated time
/// (the end of the run where it never is).
fn solo_times(generated: &GeneratedMission, base: &Path) -> Result<Vec<f64>, String> {
    let mut out = Vec::new();
    for agent in 0.. {
        let Some(alone) = solo(generated, agent) else {
            break;
        };
        let report = fly(&alone, base, None)?;
        out.push(
            done_or_end(&report)
                .first()
                .copied()
                .unwrap_or(report.sim_time_s),
        );
    }
    Ok(out)
}

/// When each agent of `report` was done, s (the end of the run where it never was).
fn done_or_end(report: &crate::executive::report::Report) -> Vec<f64> {
    report
        .agents
        .iter()
        .map(|a| a.agent.done_s.unwrap_or(report.sim_time_s))
        .collect()
}

/// Flies the first `n` agents of the scenario on the map, for each `n` of `agents`, with the
/// settings of `kestrel run`, and each of its agents alone in the same world (for the flowtime
/// ratio). With `save`, the missions are kept there.
pub fn run_movingai(
    map_name: &str,
    map_text: &str,
    scenario_text: &str,
    agents: &[usize],
    save: Option<&Path>,
) -> Result<Vec<MapfRun>, String> {
    use crate::movingai::{GridMap, mission, parse_scenario};
    let map = GridMap::parse(map_text).map_err(|e| format!("{map_name}: {e}"))?;
    let scenario = parse_scenario(scenario_text).map_err(|e| format!("the scenario: {e}"))?;
    let base = std::env::temp_dir().join(format!("kestrel-bench-movingai-{}", std::process::id()));
    let mut out = Vec::new();
    for &n in agents {
        let (name, text) = mission(map_name, &map, &scenario, n).map_err(|e| e.to_string())?;
        let generated = GeneratedMission { name, text };
        let started = std::time::Instant::now();
        let report = fly(&generated, &base, save)?;
        let wall_s = started.elapsed().as_secs_f64();
        let summary = summarize(0, &report);
        let done = done_or_end(&report);
        let flowtime_s: f64 = done.iter().sum();
        let solo_flowtime_s: f64 = solo_times(&generated, &base)?.iter().sum();
        out.push(MapfRun {
            name: generated.name,
            agents: n,
            satisfied: summary.satisfied,
            ok: summary.ok,
            makespan_s: done.iter().copied().fold(0.0, f64::max),
            flowtime_s,
            solo_flowtime_s,
            flowtime_ratio: flowtime_s / solo_flowtime_s,
            waits: summary.waits,
            yields: summary.yields,
            wall_s,
            speed_vs_real_time: report.speed_vs_real_time,
            first_tick_s: report.first_tick_s,
            separation_violations: report
                .agents
                .iter()
                .filter(|a| a.min_separation_m < a.required_separation_m)
                .count(),
            clearance_violations: report
                .agents
                .iter()
                .filter(|a| a.min_clearance_m < a.safety_radius_m)
                .count(),
            failures: summary.failures,
        });
    }
    let _ = std::fs::remove_dir_all(&base);
    Ok(out)
}

/// What one run's report says about coordination.
pub fn summarize(seed: u64, report: &crate::executive::report::Report) -> CoordinationRun {
    let agents = &report.agents;
    CoordinationRun {
        name: report.mission.clone(),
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
        solo_makespan_s: f64::NAN,
        makespan_ratio: f64::NAN,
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
    fn the_shipped_fleet_missions_are_the_generated_halls() {
        for n in [8, 16] {
            let hall = fleet_hall(n);
            let path = format!("{}/missions/{}.toml", env!("CARGO_MANIFEST_DIR"), hall.name);
            let shipped = std::fs::read_to_string(&path).expect("shipped");
            assert_eq!(shipped, hall.text, "{path} is `fleet_hall({n})`");
            let mission =
                Mission::from_text(&hall.name, &hall.text, Path::new(".")).expect("valid");
            assert_eq!(mission.agents.len(), n);
            assert_eq!(mission.world.obstacles.len(), 16);
            assert_eq!(mission.world.regions.len(), 12);
        }
    }

    #[test]
    fn a_solo_mission_keeps_the_world_and_one_agent() {
        for generated in [random_mission(3), fleet_hall(8)] {
            let full = Mission::from_text(&generated.name, &generated.text, Path::new("."))
                .expect("valid");
            for (i, agent) in full.agents.iter().enumerate() {
                let alone = solo(&generated, i).expect("an agent");
                let mission =
                    Mission::from_text(&alone.name, &alone.text, Path::new(".")).expect("valid");
                assert_eq!(mission.world, full.world);
                assert_eq!(mission.planner, full.planner);
                assert_eq!(mission.agents.len(), 1);
                assert_eq!(mission.agents[0].name, agent.name);
                assert_eq!(mission.agents[0].start, agent.start);
            }
            assert_eq!(solo(&generated, full.agents.len()), None);
        }
    }

    #[test]
    fn crowded_missions_are_valid_with_agents_at_home_in_regions() {
        for seed in 0..40 {
            let m = crowded_mission(seed);
            assert_eq!(m, crowded_mission(seed));
            let mission = Mission::from_text(&m.name, &m.text, Path::new("."))
                .unwrap_or_else(|d| panic!("seed {seed}: {:?}\n{}", d, m.text));
            assert!((3..=4).contains(&mission.agents.len()));
            let at_home = mission
                .agents
                .iter()
                .filter(|a| {
                    mission
                        .world
                        .regions
                        .iter()
                        .any(|r| r.shape.contains_point(&a.start))
                })
                .count();
            assert!(at_home >= 1, "seed {seed}");
        }
    }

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
