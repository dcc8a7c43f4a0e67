//! `kestrel bench dmoc` (the chapter-3 problem, or seeded random flights) and `bench collocation`.

use super::*;

pub(super) fn collocation(args: &Args) -> Status {
    let (json, reps) = (args.json, args.reps);
    let rows = match kestrel::bench::collocation::run(reps) {
        Ok(rows) => rows,
        Err(e) => return usage_error(e),
    };
    emit(&rows, json, || {
        let order = |o: Option<f64>| o.map_or_else(|| "—".to_string(), |o| format!("{o:.2}"));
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

pub(super) fn dmoc_random(args: &Args) -> Status {
    let json = args.json;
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

pub(super) fn dmoc(args: &Args) -> Status {
    let (json, reps) = (args.json, args.reps);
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
