//! `kestrel bench run`: the executive on the embedded thesis mission, processes and recordings
//! included, with timed HL round trips over iceoryx2.

use crate::executive::RunSettings;
use crate::executive::coordinator::{self, RunArgs};
use crate::mission::thesis::thesis_mission;

/// One row of `kestrel bench run`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRun {
    pub mission: String,
    /// Hosts the agents ran on (2: uav2 on a second iceoryx2 domain, linked over Zenoh on loopback).
    pub hosts: usize,
    pub runs: usize,
    pub all_ok: bool,
    pub sim_time_s: f64,
    pub wall_time_s_median: f64,
    pub wall_time_s_max: f64,
    pub speed_vs_real_time_median: f64,
    pub speed_vs_real_time_min: f64,
    /// Lockstep ticks per second of wall time over the whole run (planning included).
    pub ticks_per_s_median: f64,
    pub hl_planning_s_median: f64,
    pub ll_planning_s_median: f64,
    pub hl_round_trips: usize,
    /// On two hosts: the round trip to the agent on the other host, across both links.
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
            deployment: Default::default(),
        };
        match coordinator::run(&args) {
            Ok(o) if spin_us == 0 => blocking = o.report.hl_round_trip_us,
            Ok(o) => reports.push(o.report),
            Err(e) => return Err(e.to_string()),
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    Ok(summarize(&mission, 1, &reports, blocking, |r| {
        r.hl_round_trip_us
    }))
}

/// The figures of `reports`; `round_trip` picks the round trip a row reports.
fn summarize(
    mission: &crate::mission::Mission,
    hosts: usize,
    reports: &[crate::executive::report::Report],
    blocking: Option<[f64; 2]>,
    round_trip: fn(&crate::executive::report::Report) -> Option<[f64; 2]>,
) -> BenchRun {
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
    BenchRun {
        mission: mission.name.clone(),
        hosts,
        runs: reports.len(),
        all_ok: reports.iter().all(|r| r.ok),
        sim_time_s: reports.first().map_or(0.0, |r| r.sim_time_s),
        wall_time_s_median: median(fold(|r| r.wall_time_s)),
        wall_time_s_max: fold(|r| r.wall_time_s).into_iter().fold(0.0, f64::max),
        speed_vs_real_time_median: median(fold(|r| r.speed_vs_real_time)),
        speed_vs_real_time_min: fold(|r| r.speed_vs_real_time)
            .into_iter()
            .fold(f64::INFINITY, f64::min),
        ticks_per_s_median: median(fold(|r| r.ticks as f64 / r.wall_time_s.max(1e-9))),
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
        hl_round_trip_us_median: median(
            reports
                .iter()
                .map(|r| round_trip(r).map_or(f64::NAN, |x| x[0]))
                .collect(),
        ),
        hl_round_trip_us_p95: median(
            reports
                .iter()
                .map(|r| round_trip(r).map_or(f64::NAN, |x| x[1]))
                .collect(),
        ),
        hl_round_trip_us_blocking_median: blocking.map_or(f64::NAN, |x| x[0]),
        hl_round_trip_us_blocking_p95: blocking.map_or(f64::NAN, |x| x[1]),
    }
}

/// `kestrel bench run --hosts 2`: the embedded thesis mission `reps` times with uav2 on a second
/// "host" — a `kestrel serve` process on an iceoryx2 domain of its own (another root directory),
/// joined to this one only by the two links over Zenoh on loopback — with 1000 timed HL round trips
/// per agent before each start.
#[cfg(feature = "multi-host")]
pub fn run_two_hosts(reps: usize) -> Result<BenchRun, String> {
    use crate::executive::deployment::Deployment;
    let mission = thesis_mission()?;
    let base = std::env::temp_dir().join(format!("kestrel-bench-hosts-{}", std::process::id()));
    std::fs::create_dir_all(&base).map_err(|e| format!("cannot create {}: {e}", base.display()))?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| format!("no free loopback port: {e}"))?
        .port();
    let scouting = "scouting: { multicast: { enabled: false }, gossip: { enabled: false } }";
    let zenoh_a = base.join("a.json5");
    let zenoh_b = base.join("b.json5");
    let write = |path: &std::path::Path, text: String| {
        std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
    };
    write(
        &zenoh_a,
        format!(
            "{{ mode: \"peer\", listen: {{ endpoints: [\"tcp/127.0.0.1:{port}\"] }}, {scouting} }}"
        ),
    )?;
    write(
        &zenoh_b,
        format!(
            "{{ mode: \"peer\", listen: {{ endpoints: [] }}, connect: {{ endpoints: [\"tcp/127.0.0.1:{port}\"] }}, {scouting} }}"
        ),
    )?;
    let exe =
        std::env::current_exe().map_err(|e| format!("cannot find the kestrel binary: {e}"))?;
    let mut reports = Vec::new();
    for k in 0..reps.max(1) {
        let served = std::process::Command::new(&exe)
            .env(crate::comm::services::ROOT_VARIABLE, base.join("iox-b"))
            .arg("serve")
            .arg("--zenoh")
            .arg(&zenoh_b)
            .arg("--out")
            .arg(base.join(format!("b-{k}")))
            .args(["--wait", "120", "-q"])
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start kestrel serve: {e}"))?;
        let args = RunArgs {
            mission_path: None,
            mission: mission.clone(),
            out: Some(base.join(format!("a-{k}"))),
            recording_id: None,
            settings: RunSettings {
                ping_rounds: 1000,
                ..RunSettings::default()
            },
            progress: false,
            deployment: Deployment {
                remote: vec![1],
                zenoh_config: Some(zenoh_a.clone()),
            },
        };
        let outcome = coordinator::run(&args);
        let served = served.wait_with_output();
        match (outcome, served) {
            (Ok(o), Ok(s)) if s.status.success() => {
                for f in &o.report.failures {
                    eprintln!("run {k} on two hosts: {f}");
                }
                reports.push(o.report)
            }
            (Ok(o), Ok(s)) => {
                return Err(format!(
                    "kestrel serve ended with {} (run ok: {})",
                    s.status, o.report.ok
                ));
            }
            (Err(e), _) => return Err(e.to_string()),
            (_, Err(e)) => return Err(format!("kestrel serve: {e}")),
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    Ok(summarize(&mission, 2, &reports, None, |r| {
        r.agents.get(1).and_then(|a| a.hl_round_trip_us)
    }))
}
