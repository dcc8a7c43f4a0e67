//! `kestrel bench ltl`, `bench bitrrt` and `bench plan`: the translator, BiTRRT and the planner.

use super::*;

pub(super) fn ltl(args: &Args) -> Status {
    let (json, reps) = (args.json, args.reps);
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
        for (family, title) in [("dwyer", "dwyer patterns"), ("random", "random formulas")] {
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

pub(super) fn bitrrt(args: &Args) -> Status {
    let json = args.json;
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

pub(super) fn plan(args: &Args) -> Status {
    let (json, reps) = (args.json, args.reps);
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
