//! `kestrel run` (the coordinator) and `kestrel agent` (one agent process, started by the coordinator).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use kestrel::executive::RunSettings;
use kestrel::executive::agent::{AgentArgs, run_agent};
use kestrel::executive::coordinator::{self, RunArgs, embedded_thesis_mission};
use kestrel::mission::Mission;

/// Options of `kestrel run`.
pub struct RunOptions {
    pub mission: Option<PathBuf>,
    pub out: Option<PathBuf>,
    pub recording_id: Option<String>,
    pub realtime: bool,
    pub heartbeat_timeout_s: f64,
    pub json: bool,
    pub quiet: bool,
}

pub fn run(options: RunOptions, load: impl Fn(&Path) -> Result<Mission, ExitCode>) -> ExitCode {
    let mission = match &options.mission {
        Some(path) => match load(path) {
            Ok(m) => m,
            Err(code) => return code,
        },
        None => match Mission::from_text(
            "thesis_two_agents",
            &embedded_thesis_mission(),
            Path::new("."),
        ) {
            Ok(m) => m,
            Err(d) => {
                eprintln!(
                    "error: the embedded mission is invalid ({} problems)",
                    d.len()
                );
                return ExitCode::from(2);
            }
        },
    };
    if options.heartbeat_timeout_s.is_nan() || options.heartbeat_timeout_s <= 0.0 {
        eprintln!("error: --heartbeat-timeout must be a positive number of seconds");
        return ExitCode::from(2);
    }
    let settings = RunSettings {
        realtime: options.realtime,
        heartbeat_timeout_s: options.heartbeat_timeout_s,
        ..RunSettings::default()
    };
    if !options.quiet {
        eprintln!(
            "kestrel run {} — {} agent(s), one process each",
            mission.name,
            mission.agents.len()
        );
    }
    let args = RunArgs {
        mission_path: options.mission.clone(),
        mission,
        out: options.out.clone(),
        recording_id: options.recording_id.clone(),
        settings,
        progress: !options.quiet,
    };
    match coordinator::run(&args) {
        Ok(outcome) => {
            if options.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&outcome.report).unwrap_or_default()
                );
            } else if !options.quiet {
                print!("{}", outcome.report.human());
            }
            ExitCode::from(outcome.exit_code.clamp(0, 255) as u8)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// `kestrel agent`: internal, started by `kestrel run`.
pub fn agent(
    mission: PathBuf,
    run_dir: PathBuf,
    token: String,
    index: usize,
    recording_id: String,
    settings: &str,
) -> ExitCode {
    let settings: RunSettings = match serde_json::from_str(settings) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: bad --settings: {e}");
            return ExitCode::from(2);
        }
    };
    let args = AgentArgs {
        mission,
        run_dir,
        token,
        index,
        recording_id,
        settings,
    };
    match run_agent(&args) {
        Ok(code) => ExitCode::from(code.clamp(0, 255) as u8),
        Err(e) => {
            eprintln!("error: agent {index}: {e}");
            ExitCode::from(2)
        }
    }
}

/// One row of `kestrel bench run`.
#[derive(serde::Serialize)]
struct BenchRun {
    mission: String,
    runs: usize,
    all_ok: bool,
    sim_time_s: f64,
    wall_time_s_median: f64,
    wall_time_s_max: f64,
    speed_vs_real_time_median: f64,
    speed_vs_real_time_min: f64,
    hl_planning_s_median: f64,
    ll_planning_s_median: f64,
    hl_round_trips: usize,
    hl_round_trip_us_median: f64,
    hl_round_trip_us_p95: f64,
    /// The same round trip with the spin disabled (pure blocking waits on the events).
    hl_round_trip_us_blocking_median: f64,
    hl_round_trip_us_blocking_p95: f64,
}

/// `kestrel bench run`: the embedded thesis mission `reps` times (planning and simulated execution,
/// processes and recordings included) with 1000 timed HL round trips per agent before each start.
pub fn bench_run(json: bool, reps: usize) -> ExitCode {
    let mission = match Mission::from_text(
        "thesis_two_agents",
        &embedded_thesis_mission(),
        Path::new("."),
    ) {
        Ok(m) => m,
        Err(_) => return ExitCode::from(2),
    };
    let base = std::env::temp_dir().join(format!("kestrel-bench-run-{}", std::process::id()));
    let mut reports = Vec::new();
    let mut blocking = None;
    for k in 0..=reps.max(1) {
        // The last run only times the round trips with blocking waits; it is not in the medians.
        let spin_us = if k == reps.max(1) {
            0
        } else {
            RunSettings::default().spin_us
        };
        let args = RunArgs {
            mission_path: None,
            mission: mission.clone(),
            out: Some(base.join(format!("run-{k}"))),
            recording_id: None,
            settings: RunSettings {
                ping_rounds: 1000,
                spin_us,
                ..RunSettings::default()
            },
            progress: false,
        };
        match coordinator::run(&args) {
            Ok(o) if spin_us == 0 => blocking = o.report.hl_round_trip_us,
            Ok(o) => reports.push(o.report),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let fold = |f: fn(&kestrel::executive::report::Report) -> f64| -> Vec<f64> {
        reports.iter().map(f).collect()
    };
    let agents_sum = |r: &kestrel::executive::report::Report,
                      f: fn(&kestrel::executive::report::AgentReport) -> f64| {
        r.agents.iter().map(f).fold(0.0, f64::max)
    };
    let row = BenchRun {
        mission: mission.name.clone(),
        runs: reports.len(),
        all_ok: reports.iter().all(|r| r.ok),
        sim_time_s: reports.first().map_or(0.0, |r| r.sim_time_s),
        wall_time_s_median: median(fold(|r| r.wall_time_s)),
        wall_time_s_max: fold(|r| r.wall_time_s).into_iter().fold(0.0, f64::max),
        speed_vs_real_time_median: median(fold(|r| r.speed_vs_real_time)),
        speed_vs_real_time_min: fold(|r| r.speed_vs_real_time)
            .into_iter()
            .fold(f64::INFINITY, f64::min),
        hl_planning_s_median: median(
            reports
                .iter()
                .map(|r| agents_sum(r, |a| a.agent.hl_planning_s))
                .collect(),
        ),
        ll_planning_s_median: median(
            reports
                .iter()
                .map(|r| agents_sum(r, |a| a.agent.ll_planning_s))
                .collect(),
        ),
        hl_round_trips: 1000 * mission.agents.len() * reports.len(),
        hl_round_trip_us_median: median(fold(|r| r.hl_round_trip_us.map_or(f64::NAN, |x| x[0]))),
        hl_round_trip_us_p95: median(fold(|r| r.hl_round_trip_us.map_or(f64::NAN, |x| x[1]))),
        hl_round_trip_us_blocking_median: blocking.map_or(f64::NAN, |x| x[0]),
        hl_round_trip_us_blocking_p95: blocking.map_or(f64::NAN, |x| x[1]),
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&row).unwrap_or_default());
    } else {
        println!(
            "{}: {} runs, {} — {:.1} s simulated in {:.2} s median wall ({:.0}× real time, min {:.0}×); \
             HL round trip {:.1} µs median, {:.1} µs p95 ({:.1} / {:.1} µs blocking only)",
            row.mission,
            row.runs,
            if row.all_ok { "all ok" } else { "FAILURES" },
            row.sim_time_s,
            row.wall_time_s_median,
            row.speed_vs_real_time_median,
            row.speed_vs_real_time_min,
            row.hl_round_trip_us_median,
            row.hl_round_trip_us_p95,
            row.hl_round_trip_us_blocking_median,
            row.hl_round_trip_us_blocking_p95
        );
    }
    if row.all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
