//! `kestrel bench <suite>`: one benchmark suite, its table or `--json`. The measurements live in the
//! library's `bench` module; this file prints them.

use std::path::Path;

use super::output::emit;
use super::status::{Status, usage_error};

mod coordination;
mod dmoc;
mod flight;
mod planning;
mod run;

/// The benchmark suites.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Suite {
    /// LTL → Büchi translation on formula families and `specs/`.
    Ltl,
    /// The Lie-group variational integrator against RK4 on a tumbling body.
    Lgvi,
    /// The product planner on generated pillar rooms.
    Plan,
    /// BiTRRT on the box and wall worlds, 300 seeds each.
    Bitrrt,
    /// DMOC on the chapter-3 problem, beside CasADi + IPOPT's figures.
    Dmoc,
    /// Trapezoidal collocation of the chapter-2 sliding block: errors and convergence order.
    Collocation,
    /// Seeded random multi-agent missions flown end to end: deadlocks, yields, waits, separation.
    Coordination,
    /// The random missions with a region closed or an agent lost mid-run: revision from the
    /// product state, lost agents' tasks taken over.
    Revision,
    /// The executive on the thesis mission, with HL round trips.
    Run,
    /// The corridor navigator flown by the camera from a grid of starts and pixel noises.
    Pbvs,
    /// MF-BUG2 on seeded random buildings over laser noise × dropout.
    Bug2,
}

/// Run a benchmark suite and print its table (or `--json`).
///
/// Each suite measures one part of kestrel against its reference; the figures it gives on this
/// project's machine, and how they compare, are in `docs/studies.md`.
///
/// `kestrel bench plan [--json] [--reps N]`: The planner on generated pillar rooms from ~10³ to
/// ~3·10⁶ product states: explored states, median time, memory per explored state, octree
/// point-lookup time; then every agent of the thesis mission at 0.1, 0.05 and 0.025 m and of the
/// warehouse at 0.1 and 0.05 m: leaves, FTS nodes, Büchi states, product size, states explored and
/// their ratio to the product, cost, search time (median and max), octree and FTS time, memory
/// (octree, FTS and the search tables).
///
/// `kestrel bench bitrrt [--json]`: BiTRRT on `missions/bench_boxes.toml` and
/// `missions/bench_wall.toml`, 300 seeded queries each, with and without the clearance cost:
/// solved, median/p95/max search time (until the trees join, what OMPL's benchmarks report), median
/// iterations, smoothing time, path length, path cost (state cost integrated every 0.01 m), OMPL's
/// mechanical work, minimum clearance, collisions (dense exact check). Run from the repository
/// root.
///
/// `kestrel bench bug2 [--json] [--runs N] [--first-seed S] [--sigmas …] [--dropouts …] [--threads
/// T] [--save DIR]`: The MF-BUG2 noise study: N (default 100) seeded random buildings — 2–4 floors,
/// rooms, a corridor, doors, U-traps, furniture, passages at their own places per floor — each
/// searched once per cell of laser σ ∈ {0, 0.01, 0.02, 0.05, 0.1, 0.2} m × dropout ∈ {0, 0.05,
/// 0.2}: success rate (the cue found within 900 s without a contact), collisions, timeouts,
/// searches that ended without the cue, path length over the omniscient path (median, p95; McGuire
/// et al. 2019's metric), time, floors visited, hit points, and the lower layer's memory.
///
/// The omniscient path is kestrel's octree with the full map (free leaves inflated by the safety
/// radius, Dijkstra between leaf centres, shortened by line of sight) through the same goal
/// estimates in the same order, to the first point within the cue's detection radius. `--save`
/// keeps the buildings' missions.
///
/// `kestrel bench pbvs [--json] [--seeds N]`: The corridor navigator's study on
/// `missions/corridor_straight.toml` (20 m) and `missions/corridor_l_turn.toml` (10 m + 10 m):
/// starts at lateral offsets {0, 0.2, 0.4} × the half-width and headings {0°, ±15°, ±30°}, pixel
/// noise σ ∈ {0, 0.5, 1, 2} px, N seeds each (default 20): converged flights, wall contacts, time
/// to converge, RMS lateral error after convergence (median, p95, max), smallest clearance, frames
/// with features; and the feature extraction's time per frame (line fits and features on ~110 edge
/// pixels). Run from the repository root.
///
/// `kestrel bench lgvi [--json]`: A torque-free body with J = diag(1, 2.8, 3.2) tumbling near its
/// intermediate axis for 10⁶ steps of 0.05 s, by the LGVI and by RK4: energy, angular-momentum and
/// orthogonality errors and steps per second.
///
/// `kestrel bench coordination [--json] [--missions N] [--crowded M] [--first-seed S] [--fleet
/// 8,16,32] [--hall-draws 1,2,3] [--save DIR]`, or `… --movingai MAP.map --scen FILE.scen [--agents
/// 8,16,32,64]`: N (default 200) seeded random missions in the style users write — 2–4 agents in a
/// room with 2–5 boxes and 4–7 regions, tasks drawn from patrol, response, ordered visits,
/// reach-avoid and actions on one shared pool of regions — then M (default 100) crowded ones — 3–4
/// agents in a smaller room with small regions, half of them starting (and so coming home to hover)
/// inside a region the others may need, actions of 2–6 s — then the fleet hall with each number of
/// agents, all flown end to end: missions with every task satisfied, deadlocks (failures that are a
/// cycle of waits), separation violations, yields, waits, time lost, makespan, and makespan over
/// the longest run of one agent flying its task alone (each agent is also flown alone); per fleet
/// the speed against real time and the planning time per agent.
///
/// `--save` keeps the missions, to fly one again with `kestrel run`; `--fleet` alone flies no hall;
/// `--hall-draws` flies each hall once per seed with its patrol tasks drawn from it (two distinct
/// regions per agent, uniformly) instead of the shipped tasks.
///
/// With `--movingai`, instead: the MAPF benchmark instance (MovingAI grid map and scenario,
/// `src/movingai.rs`: a cell a 1 m column, blocked cells floor-to-ceiling boxes, one layer at 1 m,
/// each agent `F goal` with `at_end = "stay"`) with the first N agents of the scenario for each N:
/// agents at their goals, makespan, flowtime over the agents' solo flowtime, waits, yields, wall
/// time, speed, time to the first tick, separation and clearance violations (`tests/data/movingai/`
/// has two maps).
///
/// `kestrel bench revision [--json] [--missions N] [--first-seed S]`: the random missions of
/// `coordination` (default 200), each with a random event at a random time while the agents fly
/// (15–70 % of the event-free makespan) — in two thirds one of its regions closed (and in half of
/// those opened again later), in one third an agent lost (its process killed) — flown end to end
/// with `kestrel run`'s defaults three times: without the event, with it, and by the oracle that
/// knew it in advance (the region closed from the start; for a loss, the team without the lost
/// agent, the agent that took its task over flying both from the start, where such a team can):
/// runs that could not be flown, agents whose task remained satisfiable and were satisfied (a lost
/// agent's task by whoever took it over), tasks taken over and satisfied, agents that said no plan
/// satisfies the rest of their task, revisions, separation violations, revision latency per
/// revising agent (the product search from its product state and the first segment after it, and
/// for a take-over its bid: median and p95), and the makespan over the oracle's (median, p95,
/// worst).
///
/// `kestrel bench collocation [--json] [--reps N]`: The thesis's chapter-2 sliding block (ẍ = u,
/// rest to rest over 1 s, min ∫u²) by trapezoidal collocation on N = 5…640 intervals: the cost and
/// its error against the optimum 12, the largest control errors against u = 6 − 12t at the interior
/// and end nodes, the position error, and the observed order of each error between consecutive
/// grids (2 for the cost and the interior controls, 1 at the ends, whose trapezoid weight is
/// halved).
///
/// `kestrel bench ltl [--json] [--reps N]`: Translation size and median time on the families GF p1
/// ∧ … ∧ GF pn (n ≤ 12), F p1 ∧ … ∧ F pn (n ≤ 10), ∧ G(pᵢ → F qᵢ) (n ≤ 6), the 55 Dwyer patterns,
/// every formula in `specs/` and 200 seeded random formulas (sizes 10–20 over 4 or 5 propositions,
/// operators drawn as Spot's randltl draws them), with totals for the patterns and the random
/// family. Run it from the repository root, in release mode. `tests/tools/spot_crosscheck.py` puts
/// every one of them beside Spot's automaton (equivalence, states, time per family).
///
/// `kestrel bench dmoc [--json] [--reps N] [--random N [--first-seed S]]`: The chapter-3 problem
/// from the straight-line guess — so3xr3 with both objectives, directly and by continuation, the
/// thesis transcription with the energy — N times: status, iterations, objective, violation, KKT
/// residual, median/p95/max solve time, beside CasADi + IPOPT's figures. With `--random N`: N
/// seeded problems no one tuned for — Hummingbird rest to rest, N = 100, from the origin to a goal
/// 3–10 m away in any direction past 1–4 spheres near the straight line (a quarter of them centred
/// on it), T = 1.4 √distance s — solved by continuation as `kestrel dmoc` does: per problem the
/// problem itself (goal, duration, spheres, for another solver to run on), status, iterations,
/// objective, violation, time; then solved count, median/p95/max time.
///
/// A continuation stage that fails is preceded by one halfway to it (up to four times), and if the
/// continuation still fails the direct solve is tried. `tests/data/reference/dmoc_random_ipopt.csv`
/// holds IPOPT's results on the same problems, which a test compares against.
///
/// `kestrel bench run [--json] [--reps N] [--hosts 2]`: The built-in thesis mission N times:
/// simulated seconds per wall second, ticks per second, planning times, and the HL round trip over
/// iceoryx2 (1000 pings per agent), with and without the short spin before blocking. `--hosts 2`
/// (the `multi-host` build) adds a row with uav2 on a second "host" — a `kestrel serve` on an
/// iceoryx2 domain of its own, reached only through the two links over Zenoh on loopback — whose
/// round trip is the one to uav2, across both links.
#[derive(clap::Args)]
pub struct Args {
    /// The suite to run.
    #[arg(value_enum)]
    suite: Suite,
    /// JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Repetitions per case (the median is reported).
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// `coordination` and `revision`: how many random missions.
    #[arg(long, default_value_t = 200)]
    missions: usize,
    /// `coordination`: how many crowded missions (smaller rooms and regions, agents at home in
    /// regions, long actions) after them, from the same first seed.
    #[arg(long, default_value_t = 100)]
    crowded: usize,
    /// `coordination`, `revision` and `dmoc --random`: the seed of the first mission or problem.
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// `dmoc`: instead of the chapter-3 problem, this many seeded random flights past spheres.
    #[arg(long)]
    random: Option<usize>,
    /// `coordination`: the fleet halls flown after the random missions, by number of agents
    /// (`--fleet` alone: none).
    #[arg(long, value_delimiter = ',', num_args = 0.., default_values_t = [8, 16, 32])]
    fleet: Vec<usize>,
    /// `coordination`: fly each fleet hall with its patrol tasks drawn from these seeds instead of
    /// the shipped tasks (`--hall-draws 1,2,3`).
    #[arg(long, value_delimiter = ',')]
    hall_draws: Vec<u64>,
    /// `coordination`: fly each fleet hall this many times and report the median speed with the
    /// slowest and fastest (the flights themselves are the same: the run is deterministic).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    hall_reps: u64,
    /// `coordination`: instead of the random missions and the halls, fly this MovingAI grid map
    /// (`.map`) with the agents of `--scen` (one cell a 1 m column, each agent `F goal`, staying
    /// there).
    #[arg(long, value_name = "MAP", requires = "scen")]
    movingai: Option<std::path::PathBuf>,
    /// `coordination --movingai`: the scenario file (`.scen`) whose first agents fly.
    #[arg(long, value_name = "FILE", requires = "movingai")]
    scen: Option<std::path::PathBuf>,
    /// `coordination --movingai`: the instance sizes flown (the first N agents of the scenario).
    #[arg(long, value_delimiter = ',', default_values_t = [8, 16, 32, 64])]
    agents: Vec<usize>,
    /// `coordination`: keep every mission flown in this folder (to fly one again with `kestrel run`).
    #[arg(long)]
    save: Option<std::path::PathBuf>,
    /// `pbvs`: seeds per start of the grid.
    #[arg(long, default_value_t = 20)]
    seeds: u64,
    /// `bug2`: buildings (runs per cell of the sweep).
    #[arg(long, default_value_t = 100)]
    runs: usize,
    /// `bug2`: the laser noise levels, m.
    #[arg(long, value_delimiter = ',', default_values_t = kestrel::bench::bug2::SIGMAS)]
    sigmas: Vec<f64>,
    /// `bug2`: the dropout probabilities.
    #[arg(long, value_delimiter = ',', default_values_t = kestrel::bench::bug2::DROPOUTS)]
    dropouts: Vec<f64>,
    /// `bug2`: worker threads (default: the machine's cores).
    #[arg(long)]
    threads: Option<usize>,
    /// `run`: 2 also flies the mission with uav2 on a second host (another iceoryx2 domain, linked
    /// over Zenoh on loopback; needs the `multi-host` build) and prints both rows.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    hosts: u8,
}

pub fn run(args: Args) -> Status {
    match args.suite {
        Suite::Run => run::run(&args),
        Suite::Coordination if args.movingai.is_some() => coordination::movingai(&args, args.json),
        Suite::Coordination => coordination::coordination(&args),
        Suite::Revision => coordination::revision(&args),
        Suite::Collocation => dmoc::collocation(&args),
        Suite::Dmoc if args.random.is_some() => dmoc::dmoc_random(&args),
        Suite::Dmoc => dmoc::dmoc(&args),
        Suite::Ltl => planning::ltl(&args),
        Suite::Bitrrt => planning::bitrrt(&args),
        Suite::Plan => planning::plan(&args),
        Suite::Pbvs => flight::pbvs(&args),
        Suite::Bug2 => flight::bug2(&args),
        Suite::Lgvi => flight::lgvi(&args),
    }
}
