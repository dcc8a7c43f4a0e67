//! `kestrel bench <suite>`: one benchmark suite, its table or `--json`. The measurements live in the
//! library's `bench` module; this file prints them.

use std::path::Path;

use super::output::emit;
use super::status::{Status, usage_error};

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
    /// `coordination`: how many random missions, and the seed of the first.
    #[arg(long, default_value_t = 200)]
    missions: usize,
    /// `coordination`: how many crowded missions (smaller rooms and regions, agents at home in
    /// regions, long actions) after them, from the same first seed.
    #[arg(long, default_value_t = 100)]
    crowded: usize,
    /// `coordination` and `dmoc --random`: the seed of the first mission or problem.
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
    let (json, reps) = (args.json, args.reps);
    match args.suite {
        Suite::Run => {
            let single = match kestrel::bench::run::run(reps) {
                Ok(row) => row,
                Err(e) => return usage_error(e),
            };
            let mut rows = vec![single];
            if args.hosts == 2 {
                match two_hosts(reps) {
                    Ok(row) => rows.push(row),
                    Err(e) => return usage_error(e),
                }
            }
            let print = || {
                for row in &rows {
                    println!(
                        "{} on {} host(s): {} runs, {} — {:.1} s simulated in {:.2} s median wall ({:.0}× real time, min {:.0}×, {:.0} ticks/s); \
                 HL round trip {:.1} µs median, {:.1} µs p95 ({:.1} / {:.1} µs blocking only)",
                        row.mission,
                        row.hosts,
                        row.runs,
                        if row.all_ok { "all ok" } else { "FAILURES" },
                        row.sim_time_s,
                        row.wall_time_s_median,
                        row.speed_vs_real_time_median,
                        row.speed_vs_real_time_min,
                        row.ticks_per_s_median,
                        row.hl_round_trip_us_median,
                        row.hl_round_trip_us_p95,
                        row.hl_round_trip_us_blocking_median,
                        row.hl_round_trip_us_blocking_p95
                    );
                }
            };
            let status = if rows.len() == 1 {
                emit(&rows[0], json, print)
            } else {
                emit(&rows, json, print)
            };
            if !rows.iter().all(|r| r.all_ok) {
                return Status::FAILURE;
            }
            status
        }
        Suite::Coordination if args.movingai.is_some() => movingai(&args, json),
        Suite::Coordination => {
            let bench = match kestrel::bench::coordination::run(
                args.missions,
                args.crowded,
                args.first_seed,
                &args.fleet,
                &args.hall_draws,
                args.save.as_deref(),
            ) {
                Ok(bench) => bench,
                Err(e) => return usage_error(e),
            };
            emit(&bench, json, || {
                for r in &bench.runs {
                    println!(
                        "{:>12}: {} agents, {} satisfied, {} deadlocks, {} waits, {} yields, {:.1} s lost, makespan {:.1} s ({:.2}× the longest alone), separation {:.3} m (needs {:.3}){}",
                        r.name,
                        r.agents,
                        r.satisfied,
                        r.deadlocks,
                        r.waits,
                        r.yields,
                        r.lost_s,
                        r.makespan_s,
                        r.makespan_ratio,
                        r.min_separation_m,
                        r.required_separation_m,
                        if r.failures.is_empty() {
                            String::new()
                        } else {
                            format!(": {}", r.failures.join("; "))
                        }
                    );
                }
                for f in &bench.fleet {
                    println!(
                        "{}, {} agents: {} satisfied, {} deadlocks, {} waits, {} yields, makespan {:.1} s ({:.2}× the longest alone) at {:.1}× real time, first tick after {}; HL planning {:.3} s median, {:.3} s max per agent; LL {:.2} s median; separation {:.3} m (needs {:.3}){}",
                        f.name,
                        f.agents,
                        f.satisfied,
                        f.deadlocks,
                        f.waits,
                        f.yields,
                        f.makespan_s,
                        f.makespan_ratio,
                        f.speed_vs_real_time,
                        f.first_tick_s.map_or("-".into(), |s| format!("{s:.1} s")),
                        f.hl_planning_s_median,
                        f.hl_planning_s_max,
                        f.ll_planning_s_median,
                        f.min_separation_m,
                        f.required_separation_m,
                        if f.failures.is_empty() {
                            String::new()
                        } else {
                            format!(": {}", f.failures.join("; "))
                        }
                    );
                }
                println!(
                    "{} missions: {} with every task satisfied, {} deadlocks, {} separation violations, {} yields, {} waits; median time lost {:.1} s, median makespan {:.1} s, {:.2}× the longest agent alone (worst {:.2}×); {:.1} s wall",
                    bench.missions,
                    bench.all_satisfied,
                    bench.deadlocks,
                    bench.separation_violations,
                    bench.yields,
                    bench.waits,
                    bench.lost_s_median,
                    bench.makespan_s_median,
                    bench.makespan_ratio_median,
                    bench.makespan_ratio_max,
                    bench.wall_s
                );
            })
        }
        Suite::Collocation => {
            let rows = match kestrel::bench::collocation::run(reps) {
                Ok(rows) => rows,
                Err(e) => return usage_error(e),
            };
            emit(&rows, json, || {
                let order =
                    |o: Option<f64>| o.map_or_else(|| "—".to_string(), |o| format!("{o:.2}"));
                println!(
                    "{:>5} {:>14} {:>10} {:>6} {:>14} {:>6} {:>12} {:>6} {:>10} {:>9}",
                    "N",
                    "cost",
                    "|J − 12|",
                    "order",
                    "interior |Δu|",
                    "order",
                    "end |Δu|",
                    "order",
                    "max |Δx|",
                    "median ms"
                );
                for r in &rows {
                    println!(
                        "{:>5} {:>14.10} {:>10.3e} {:>6} {:>14.3e} {:>6} {:>12.3e} {:>6} {:>10.3e} {:>9.3}",
                        r.phases,
                        r.cost,
                        r.cost_error,
                        order(r.cost_order),
                        r.interior_control_error,
                        order(r.interior_control_order),
                        r.end_control_error,
                        order(r.end_control_order),
                        r.position_error,
                        r.median_s * 1e3
                    );
                }
            })
        }
        Suite::Ltl => {
            let rows = kestrel::bench::ltl::run(Path::new("specs"), reps);
            emit(&rows, json, || {
                println!(
                    "{:<22} {:>4} {:>7} {:>8} {:>10}",
                    "family", "n", "states", "edges", "median ms"
                );
                for r in &rows {
                    let n = r.n.map_or_else(String::new, |n| n.to_string());
                    println!(
                        "{:<22} {:>4} {:>7} {:>8} {:>10.3}",
                        r.family,
                        n,
                        r.states,
                        r.edges,
                        r.time_s * 1e3
                    );
                }
                for (family, title) in [("dwyer", "dwyer patterns"), ("random", "random formulas")]
                {
                    let of: Vec<_> = rows.iter().filter(|r| r.family == family).collect();
                    println!(
                        "{title}: {} formulas, {} states in total, {:.3} ms in total (medians)",
                        of.len(),
                        of.iter().map(|r| r.states).sum::<usize>(),
                        of.iter().map(|r| r.time_s).sum::<f64>() * 1e3
                    );
                }
            })
        }
        Suite::Bitrrt => {
            let rows = match kestrel::bench::bitrrt::run(Path::new("missions"), 300) {
                Ok(r) => r,
                Err(e) => return usage_error(format!("{e} (run from the repository root)")),
            };
            emit(&rows, json, || {
                for r in &rows {
                    println!(
                        "{:<12} cost={:<5} solved {}/{}  search median {:.3} ms  p95 {:.3} ms  max {:.3} ms  ({:.0} iterations)  smoothing {:.3} ms  length {:.2} m  path cost {:.3}  work {:.3}  clearance {:.3} m  collisions {}",
                        r.world,
                        r.cost,
                        r.solved,
                        r.runs,
                        r.median_ms,
                        r.p95_ms,
                        r.max_ms,
                        r.iterations,
                        r.smoothing_median_ms,
                        r.path_length,
                        r.path_cost,
                        r.mechanical_work,
                        r.min_clearance,
                        r.collisions
                    );
                }
            })
        }
        Suite::Plan => {
            let bench = kestrel::bench::plan::PlanBench {
                pillars: kestrel::bench::plan::run(reps),
                missions: kestrel::bench::plan::missions(reps),
            };
            emit(&bench, json, || {
                for r in &bench.pillars {
                    println!(
                        "{}: {} leaves, {} FTS nodes, product {} (explored {}), cost {:.2}, median {:.2} ms (max {:.2}), {:.1} MB ({:.0} B/state), lookup {:.0} ns",
                        r.world,
                        r.octree_leaves,
                        r.fts_nodes,
                        r.product_size,
                        r.product_states,
                        r.cost,
                        r.median_s * 1e3,
                        r.max_s * 1e3,
                        r.memory_bytes as f64 / 1e6,
                        r.bytes_per_product_state,
                        r.lookup_ns
                    );
                }
                for r in &bench.missions {
                    println!(
                        "{} at {} m, {}: {} leaves, {} FTS nodes × {} Büchi states = product {}, explored {} ({:.2}×), cost {:.3}, search median {:.1} ms (max {:.1}), octree and FTS {:.1} ms, {:.1} MB",
                        r.mission,
                        r.resolution,
                        r.agent,
                        r.octree_leaves,
                        r.fts_nodes,
                        r.buchi_states,
                        r.product_size,
                        r.product_states,
                        r.explored_ratio,
                        r.cost,
                        r.median_s * 1e3,
                        r.max_s * 1e3,
                        r.build_s * 1e3,
                        r.memory_bytes as f64 / 1e6,
                    );
                }
            })
        }
        Suite::Dmoc if args.random.is_some() => {
            let n = args.random.unwrap_or(0);
            let bench = kestrel::bench::dmoc_random::run(n, args.first_seed);
            emit(&bench, json, || {
                for r in &bench.rows {
                    println!(
                        "seed {:>4}: {} spheres, {:>5.2} m in {:.1} s: {:?} in {} iterations ({} QP iterations), objective {:.6}, violation {:.1e}, KKT {:.1e}, {:.1} ms{}",
                        r.seed,
                        r.spheres.len(),
                        nalgebra::Vector3::from(r.goal).norm(),
                        r.duration_s,
                        r.status,
                        r.iterations,
                        r.qp_iterations,
                        r.objective,
                        r.constraint_violation,
                        r.kkt_residual,
                        r.solve_s * 1e3,
                        r.qp_error
                            .as_ref()
                            .map_or_else(String::new, |e| format!(": {e}"))
                    );
                }
                println!(
                    "{} problems: {} solved; time median {:.1} ms, p95 {:.1} ms, max {:.1} ms; median {} iterations",
                    bench.problems,
                    bench.solved,
                    bench.median_s * 1e3,
                    bench.p95_s * 1e3,
                    bench.max_s * 1e3,
                    bench.median_iterations
                );
            })
        }
        Suite::Dmoc => {
            let rows = kestrel::bench::dmoc::run(reps);
            emit(&rows, json, || {
                for r in &rows {
                    println!(
                        "{:<6} {:<6}{} {:?} in {} iterations ({} QP iterations): objective {:.9} (IPOPT {}), violation {:.1e}, KKT {:.1e}; {} runs: median {:.1} ms, p95 {:.1} ms, max {:.1} ms (IPOPT {} iterations, {:.0} ms)",
                        r.transcription,
                        r.objective_kind,
                        if r.continuation {
                            " (continuation)"
                        } else {
                            ""
                        },
                        r.status,
                        r.iterations,
                        r.qp_iterations,
                        r.objective,
                        r.ipopt_objective
                            .map_or_else(|| "—".to_string(), |v| v.to_string()),
                        r.constraint_violation,
                        r.kkt_residual,
                        r.runs,
                        r.median_s * 1e3,
                        r.p95_s * 1e3,
                        r.max_s * 1e3,
                        r.ipopt_iterations,
                        r.ipopt_median_s * 1e3
                    );
                }
            })
        }
        Suite::Pbvs => {
            let report = match kestrel::bench::pbvs::run(Path::new("missions"), args.seeds) {
                Ok(r) => r,
                Err(e) => return usage_error(format!("{e} (run from the repository root)")),
            };
            emit(&report, json, || {
                for r in &report.cells {
                    println!(
                        "{:<18} σ {:>3} px: converged {}/{}  wall contacts {}  converge median {:.2} s max {:.2} s  RMS lateral median {:.1} mm p95 {:.1} mm max {:.1} mm  min clearance {:.3} m  features in {:.0}% of frames{}",
                        r.mission,
                        r.pixel_noise_px,
                        r.converged,
                        r.flights,
                        r.wall_contacts,
                        r.converge_time_median_s,
                        r.converge_time_max_s,
                        r.rms_lateral_median_m * 1e3,
                        r.rms_lateral_p95_m * 1e3,
                        r.rms_lateral_max_m * 1e3,
                        r.min_clearance_m,
                        r.feature_rate * 100.0,
                        if r.unconverged_starts.is_empty() {
                            String::new()
                        } else {
                            format!("  unconverged from {:?}", r.unconverged_starts)
                        }
                    );
                }
                for r in &report.extraction {
                    println!(
                        "feature extraction σ {:>3} px: {} frames, {:.0} edge pixels median, {:.1} µs median, {:.1} µs p95, {:.1} µs max",
                        r.pixel_noise_px,
                        r.frames,
                        r.edge_pixels_median,
                        r.median_us,
                        r.p95_us,
                        r.max_us
                    );
                }
            })
        }
        Suite::Bug2 => {
            if args
                .sigmas
                .iter()
                .any(|s| !(s.is_finite() && (0.0..=1.0).contains(s)))
                || args
                    .dropouts
                    .iter()
                    .any(|d| !(d.is_finite() && (0.0..0.9).contains(d)))
            {
                return usage_error("--sigmas must lie in [0, 1] m and --dropouts in [0, 0.9)");
            }
            let threads = args.threads.unwrap_or_else(|| {
                std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
            });
            let report = match kestrel::bench::bug2::run(
                args.runs,
                args.first_seed,
                &args.sigmas,
                &args.dropouts,
                threads,
                args.save.as_deref(),
            ) {
                Ok(r) => r,
                Err(e) => return usage_error(e),
            };
            emit(&report, json, || {
                println!(
                    "{} buildings (2–4 floors), {} runs per cell, lower layer {} bytes, {:.0} s wall",
                    report.buildings.len(),
                    report.buildings.len(),
                    report.memory_bytes,
                    report.wall_time_s
                );
                for c in &report.cells {
                    println!(
                        "σ {:>4.2} m dropout {:>4.2}: success {:>5.1}% ({}/{})  collisions {}  timeouts {}  no cue {}  path ratio median {:.2} p95 {:.2}  time median {:.0} s  floors {:.0}  hits {:.0}{}",
                        c.sigma_m,
                        c.dropout,
                        c.success_rate * 100.0,
                        c.successes,
                        c.runs,
                        c.collisions,
                        c.timeouts,
                        c.failed_searches,
                        c.path_ratio_median,
                        c.path_ratio_p95,
                        c.time_median_s,
                        c.floors_visited_median,
                        c.hits_median,
                        if c.failed_seeds.is_empty() {
                            String::new()
                        } else {
                            format!("  failed on {:?}", c.failed_seeds)
                        }
                    );
                }
            })
        }
        Suite::Lgvi => {
            let rows = kestrel::bench::lgvi::run(1_000_000, 0.05);
            emit(&rows, json, || {
                for r in &rows {
                    println!(
                        "{:<5} {} steps of {} s: energy error max {:.3e} final {:.3e}, momentum error {:.3e}, \
                         orthogonality error {:.3e}, {:.0} steps/s",
                        r.integrator,
                        r.steps,
                        r.step_s,
                        r.max_rel_energy_error,
                        r.final_rel_energy_error,
                        r.max_momentum_error,
                        r.max_orthogonality_error,
                        r.steps_per_s
                    );
                }
            })
        }
    }
}

#[cfg(feature = "multi-host")]
fn two_hosts(reps: usize) -> Result<kestrel::bench::run::BenchRun, String> {
    kestrel::bench::run::run_two_hosts(reps)
}

#[cfg(not(feature = "multi-host"))]
fn two_hosts(_reps: usize) -> Result<kestrel::bench::run::BenchRun, String> {
    Err(
        "--hosts 2 needs the multi-host build: `cargo build --release` (the default features)"
            .into(),
    )
}

/// `kestrel bench coordination --movingai MAP --scen FILE`: the MAPF instances flown end to end.
fn movingai(args: &Args, json: bool) -> Status {
    let (Some(map_path), Some(scen_path)) = (&args.movingai, &args.scen) else {
        return usage_error("--movingai needs --scen");
    };
    let read = |p: &std::path::Path| {
        std::fs::read_to_string(p)
            .map_err(|e| usage_error(format!("cannot read {}: {e}", p.display())))
    };
    let (map_text, scen_text) = match (read(map_path), read(scen_path)) {
        (Ok(m), Ok(s)) => (m, s),
        (Err(status), _) | (_, Err(status)) => return status,
    };
    let name = map_path.file_stem().map_or_else(
        || "movingai".to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    let runs = match kestrel::bench::coordination::run_movingai(
        &name,
        &map_text,
        &scen_text,
        &args.agents,
        args.save.as_deref(),
    ) {
        Ok(runs) => runs,
        Err(e) => return usage_error(e),
    };
    emit(&runs, json, || {
        for r in &runs {
            println!(
                "{}: {}/{} at their goals, makespan {:.1} s, flowtime {:.1} s ({:.2}× alone), {} waits, {} yields, {:.1} s wall ({:.1}× real time), first tick after {}, {} separation and {} clearance violations{}",
                r.name,
                r.satisfied,
                r.agents,
                r.makespan_s,
                r.flowtime_s,
                r.flowtime_ratio,
                r.waits,
                r.yields,
                r.wall_s,
                r.speed_vs_real_time,
                r.first_tick_s
                    .map_or_else(|| "—".to_string(), |t| format!("{t:.1} s")),
                r.separation_violations,
                r.clearance_violations,
                if r.failures.is_empty() {
                    String::new()
                } else {
                    format!(": {}", r.failures.join("; "))
                }
            );
        }
    })
}
