//! `kestrel bench coordination`: random and crowded missions, the fleet halls, MovingAI instances.

use super::*;

pub(super) fn coordination(args: &Args) -> Status {
    let json = args.json;
    let bench = match kestrel::bench::coordination::run(
        args.missions,
        args.crowded,
        args.first_seed,
        &args.fleet,
        &args.hall_draws,
        args.hall_reps as usize,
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
                "{}, {} agents: {} satisfied, {} deadlocks, {} waits, {} yields, makespan {:.1} s ({:.2}× the longest alone) at {:.1}× real time{}, first tick after {}; HL planning {:.3} s median, {:.3} s max per agent; LL {:.2} s median per agent, {:.1} s in all; separation {:.3} m (needs {:.3}){}",
                f.name,
                f.agents,
                f.satisfied,
                f.deadlocks,
                f.waits,
                f.yields,
                f.makespan_s,
                f.makespan_ratio,
                f.speed_vs_real_time,
                match (f.reps, f.repeatable) {
                    (1, _) => String::new(),
                    (n, true) => format!(
                        " (median of {n}, {:.1}–{:.1}×)",
                        f.speed_vs_real_time_min, f.speed_vs_real_time_max
                    ),
                    (n, false) => format!(
                        " (median of {n}, {:.1}–{:.1}×; the repetitions DIFFERED)",
                        f.speed_vs_real_time_min, f.speed_vs_real_time_max
                    ),
                },
                f.first_tick_s.map_or("-".into(), |s| format!("{s:.1} s")),
                f.hl_planning_s_median,
                f.hl_planning_s_max,
                f.ll_planning_s_median,
                f.ll_planning_s_total,
                f.min_separation_m,
                f.required_separation_m,
                if f.failures.is_empty() {
                    String::new()
                } else {
                    format!(": {}", f.failures.join("; "))
                }
            );
        }
        if bench.missions == 0 {
            return;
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

/// `kestrel bench coordination --movingai MAP --scen FILE`: the MAPF instances flown end to end.
pub(super) fn movingai(args: &Args, json: bool) -> Status {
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

pub(super) fn revision(args: &Args) -> Status {
    let bench = match kestrel::bench::revision::run(args.missions, args.first_seed) {
        Ok(bench) => bench,
        Err(e) => return usage_error(e),
    };
    emit(&bench, args.json, || {
        for r in &bench.runs {
            let event = match (&r.lost, r.opened_at_s) {
                (Some(lost), _) => format!(
                    "{lost} lost at {:.2} s, its task {}",
                    r.closed_at_s,
                    match (&r.taken_by, r.taken_satisfied) {
                        (Some(by), Some(true)) => format!("taken over by {by}, satisfied"),
                        (Some(by), _) => format!("taken over by {by}, NOT satisfied"),
                        (None, _) => format!(
                            "not taken over: {}",
                            r.take_over.as_deref().unwrap_or("no offer")
                        ),
                    }
                ),
                (None, Some(o)) => format!("{} closed {:.2}–{o:.2} s", r.region, r.closed_at_s),
                (None, None) => format!("{} closed at {:.2} s", r.region, r.closed_at_s),
            };
            match &r.error {
                Some(e) => println!("{:>12}: {event}: NOT FLOWN: {e}", r.name),
                None => println!(
                    "{:>12}: {event}: {}/{} satisfied ({} satisfiable), {} revisions, {} unsatisfiable after it, makespan {:.1} s ({}), separation {:.3} m (needs {:.3})",
                    r.name,
                    r.satisfied,
                    r.agents,
                    r.satisfiable,
                    r.revisions,
                    r.revision_failures,
                    r.makespan_s,
                    if r.makespan_ratio.is_finite() {
                        format!(
                            "{:.2}× the oracle's {:.1} s",
                            r.makespan_ratio, r.oracle_makespan_s
                        )
                    } else if r.oracle_makespan_s.is_finite() {
                        format!(
                            "not comparable with the oracle's {:.1} s",
                            r.oracle_makespan_s
                        )
                    } else {
                        "no oracle".to_string()
                    },
                    r.min_separation_m,
                    r.required_separation_m
                ),
            }
        }
        println!(
            "{} missions ({} not flown), {} agents: {}/{} satisfiable tasks satisfied; {} agents lost, {} of their tasks taken over, {} of those satisfied; {} said unsatisfiable after the event, {} revisions, {} separation violations; revision latency {:.1} ms median, {:.1} ms p95; where both satisfied every task ({} missions), makespan {:.2}× the oracle's (median), {:.2}× p95, {:.2}× worst; {:.0} s",
            bench.missions,
            bench.errors,
            bench.agents,
            bench.satisfiable_satisfied,
            bench.satisfiable,
            bench.losses,
            bench.take_overs,
            bench.taken_satisfied,
            bench.revision_failures,
            bench.revisions,
            bench.separation_violations,
            bench.latency_median_s * 1e3,
            bench.latency_p95_s * 1e3,
            bench.comparable,
            bench.makespan_ratio_median,
            bench.makespan_ratio_p95,
            bench.makespan_ratio_max,
            bench.wall_s
        );
    })
}
