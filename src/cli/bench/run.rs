//! `kestrel bench run`: the executive on the thesis mission, on one host or two.

use super::*;

pub(super) fn run(args: &Args) -> Status {
    let (json, reps) = (args.json, args.reps);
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
