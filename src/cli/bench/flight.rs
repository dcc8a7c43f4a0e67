//! `kestrel bench pbvs`, `bench bug2` and `bench lgvi`: the corridor navigator, MF-BUG2 and the
//! integrator.

use super::*;

pub(super) fn pbvs(args: &Args) -> Status {
    let json = args.json;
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
                r.pixel_noise_px, r.frames, r.edge_pixels_median, r.median_us, r.p95_us, r.max_us
            );
        }
    })
}

pub(super) fn bug2(args: &Args) -> Status {
    let json = args.json;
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
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get));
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

pub(super) fn lgvi(args: &Args) -> Status {
    let json = args.json;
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
