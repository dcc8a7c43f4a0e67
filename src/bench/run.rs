//! `kestrel bench run`: the executive on the embedded thesis mission, processes and recordings
//! included, with timed HL round trips over iceoryx2.

use crate::executive::RunSettings;
use crate::executive::coordinator::{self, RunArgs, thesis_mission};

/// One row of `kestrel bench run`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRun {
    pub mission: String,
    pub runs: usize,
    pub all_ok: bool,
    pub sim_time_s: f64,
    pub wall_time_s_median: f64,
    pub wall_time_s_max: f64,
    pub speed_vs_real_time_median: f64,
    pub speed_vs_real_time_min: f64,
    pub hl_planning_s_median: f64,
    pub ll_planning_s_median: f64,
    pub hl_round_trips: usize,
    pub hl_round_trip_us_median: f64,
    pub hl_round_trip_us_p95: f64,
    /// The same round trip with the spin disabled (pure blocking waits on the events).
    pub hl_round_trip_us_blocking_median: f64,
    pub hl_round_trip_us_blocking_p95: f64,
}

/// `kestrel bench run`: the embedded thesis mission `reps` times (planning and simulated execution,
/// processes and recordings included) with 1000 timed HL round trips per agent before each start.
pub fn run(reps: usize) -> Result<BenchRun, String> {
    let mission = thesis_mission()?;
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
            Err(e) => return Err(e.to_string()),
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let fold = |f: fn(&crate::executive::report::Report) -> f64| -> Vec<f64> {
        reports.iter().map(f).collect()
    };
    let agents_sum = |r: &crate::executive::report::Report,
                      f: fn(&crate::executive::report::AgentReport) -> f64| {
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
    Ok(row)
}
