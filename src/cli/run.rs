//! `kestrel run`: the coordinator of a run — one `kestrel agent` process per agent over iceoryx2,
//! lockstep simulated time, the report and the recordings in the run folder.

use std::path::PathBuf;

use kestrel::executive::RunSettings;
use kestrel::executive::coordinator::{self, RunArgs};
use kestrel::executive::deployment::Deployment;
use kestrel::navigate::NavigatorSettings;

use super::input::{agent_indices, mission_or_thesis};
use super::status::{Status, usage_error};

#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML); default: the thesis's two-agent mission, built in.
    mission: Option<PathBuf>,
    /// Run folder (default `runs/<mission>-<UTC time>/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Recording id shared by every process's recording (default: the run folder's name).
    #[arg(long)]
    recording_id: Option<String>,
    /// Pace the simulation at wall-clock speed (for demonstrations).
    #[arg(long)]
    realtime: bool,
    /// Declare an agent dead after this long without a heartbeat, s.
    #[arg(long = "heartbeat-timeout", default_value_t = 1.0)]
    heartbeat_timeout_s: f64,
    /// Agents move aside only when the coordinator breaks a cycle of waits, not when another
    /// agent's intent passes them (for comparison with the default).
    #[arg(long)]
    no_intent_yielding: bool,
    /// Agents only delay their start or wait when another's motion is in the way, instead of
    /// planning around it in space and time first (for comparison with the default).
    #[arg(long)]
    no_detours: bool,
    /// Agents that fly on other hosts, each served there by `kestrel serve` (comma-separated names;
    /// needs the `multi-host` build).
    #[arg(long, value_delimiter = ',', value_name = "AGENTS")]
    remote: Vec<String>,
    /// Zenoh configuration (JSON5) of the link to the other hosts: endpoints, scouting, TLS,
    /// authentication (default: Zenoh's, a peer found by multicast scouting).
    #[arg(long, value_name = "FILE")]
    zenoh: Option<PathBuf>,
    /// Agent processes must send their first heartbeat within this long of their launch, s
    /// (the heartbeat timeout applies from then on).
    #[arg(long = "start-timeout", default_value_t = 60.0)]
    start_timeout_s: f64,
    /// Agents on other hosts must start within this long, s.
    #[arg(long = "host-join-timeout", default_value_t = 15.0)]
    host_join_timeout_s: f64,
    /// Before the start, time this many HL round trips to each agent (reported as
    /// `hl_round_trip_us`, median and p95, per agent and overall).
    #[arg(long, default_value_t = 0)]
    ping_rounds: u32,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// No progress display and no summary.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(options: Args) -> Status {
    let mission = match mission_or_thesis(options.mission.as_deref()) {
        Ok(m) => m,
        Err(status) => return status,
    };
    if options.heartbeat_timeout_s.is_nan() || options.heartbeat_timeout_s <= 0.0 {
        return usage_error("--heartbeat-timeout must be a positive number of seconds");
    }
    if options.start_timeout_s.is_nan() || options.start_timeout_s <= 0.0 {
        return usage_error("--start-timeout must be a positive number of seconds");
    }
    if options.host_join_timeout_s.is_nan() || options.host_join_timeout_s <= 0.0 {
        return usage_error("--host-join-timeout must be a positive number of seconds");
    }
    let remote = match agent_indices(&mission, &options.remote, "--remote") {
        Ok(r) => r,
        Err(status) => return status,
    };
    if options.zenoh.is_some() && remote.is_empty() {
        return usage_error(
            "--zenoh configures the link to other hosts: name their agents with --remote",
        );
    }
    let settings = RunSettings {
        realtime: options.realtime,
        heartbeat_timeout_s: options.heartbeat_timeout_s,
        host_join_timeout_s: options.host_join_timeout_s,
        start_timeout_s: options.start_timeout_s,
        ping_rounds: options.ping_rounds,
        navigation: NavigatorSettings {
            yield_to_intents: !options.no_intent_yielding,
            space_time_detours: !options.no_detours,
            ..NavigatorSettings::default()
        },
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
        deployment: Deployment {
            remote,
            zenoh_config: options.zenoh.clone(),
        },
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
            Status::from_code(outcome.exit_code)
        }
        Err(e) => usage_error(e),
    }
}
